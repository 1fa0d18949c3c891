"""Clean runs say nothing alarming: every operator on the embedded (Cobiveco) and shared
(biv-me) hearts reports INFO only -- the engine's notes carry their level, and its thresholds
(cut area, landmark sensitivity gain, rim deviation) are met by these clean hearts."""

import bpy

from conftest import (
    ROOT,
    activate,
    import_ply,
    mesh_object,
)

COBIVECO = ROOT / "data" / "cobiveco_geo2"
BIVME = ROOT / "data" / "bivme_patient1"


def _quiet(capfd):
    out = capfd.readouterr().out
    assert "WARNING" not in out and "Warning:" not in out, out
    return out


def _obj(name):
    before = set(bpy.data.objects)
    assert bpy.ops.wm.obj_import(filepath=str(BIVME / f"patient1_{name}_ENDOCARDIAL_000.obj")) == {'FINISHED'}
    (ob,) = [o for o in bpy.data.objects if o not in before]
    return ob


def _surfaces(lv, rv):
    for ob, v in ((lv, 'LV'), (rv, 'RV')):
        ob.cardiomap.role, ob.cardiomap.ventricle = 'SURFACE', v
    rv.cardiomap.other_ventricle = lv
    lv.cardiomap.other_ventricle = rv


def _landmarks_and_frame(lv, rv, capfd, voxel=1.5):
    activate(rv)
    assert bpy.ops.cardiomap.propose_rv_insertions() == {'FINISHED'}
    bpy.ops.object.mode_set(mode='OBJECT')
    activate(lv)
    assert bpy.ops.cardiomap.lv_septal_from_rv() == {'FINISHED'}
    bpy.ops.object.mode_set(mode='OBJECT')
    for ob in (lv, rv):
        activate(ob)
        ob.cardiomap.sensitivity_tolerance = 0.01          # the default tolerance
        assert bpy.ops.cardiomap.landmark_sensitivity() == {'FINISHED'}
        ob.cardiomap.voxel_size = voxel
        assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    return _quiet(capfd)


def test_embedded_heart_every_operator_reports_info_only(addon, capfd):
    lv = import_ply(COBIVECO / "heart_endo_lv.ply", "LV")
    rv = import_ply(COBIVECO / "heart_endo_rv.ply", "RV")
    for ob in (lv, rv):
        activate(ob)
        assert bpy.ops.cardiomap.validate_surface() == {'FINISHED'}
        assert bpy.ops.cardiomap.prepare_surface() == {'FINISHED'}
    _quiet(capfd)
    _surfaces(lv, rv)
    out = _landmarks_and_frame(lv, rv, capfd)
    assert "septal left = vertex" in out


def test_shared_heart_prepare_validate_cut_and_landmarks_report_info_only(addon, capfd):
    raw = {v: _obj(v) for v in ("LV", "RV")}
    prepared = {}
    for v, ob in raw.items():
        activate(ob)
        assert bpy.ops.cardiomap.prepare_surface() == {'FINISHED'}
        prepared[v] = bpy.context.active_object
        assert bpy.ops.cardiomap.validate_surface(select=False) == {"FINISHED"}   # openings: info
        assert bpy.ops.cardiomap.add_cut_plane() == {'FINISHED'}
        activate(prepared[v])
        assert bpy.ops.cardiomap.cut_at_plane() == {'FINISHED'}       # 13-38 % removed: information
    out = _quiet(capfd)
    assert "openings" in out and "% of the area" in out
    _surfaces(prepared["LV"], prepared["RV"])                         # with their openings
    _landmarks_and_frame(prepared["LV"], prepared["RV"], capfd)


# --- warnings that mean something -----------------------------------------------------------
def test_clean_cobiveco_build_reports_no_warning(addon, core, capfd, tmp_path):
    V, F = core.read_mesh(str(COBIVECO / "heart_endo_lv.ply"))[:2]
    VR, FR = core.read_mesh(str(COBIVECO / "heart_endo_rv.ply"))[:2]
    i, j, _ = core.propose_rv_insertions(V, F, VR, FR)
    left, right, _ = core.lv_septal_from_rv(V, F, VR[[i, j]])
    bpy.context.scene.unit_settings.scale_length = 0.001
    S = mesh_object("Cobiveco LV", V, F)
    S.cardiomap.role, S.cardiomap.voxel_size = 'SURFACE', 1.5
    S.cardiomap.septal_left, S.cardiomap.septal_right = int(left), int(right)
    activate(S)
    cache = addon.cardiomap_addon.jobs.cache
    prefs = addon.cardiomap_addon.blender.settings.preferences(bpy.context)
    prefs.cache_folder = str(tmp_path)          # an empty cache: the first build is a build,
    cache.clear_memory()                        # whichever test built this frame before
    try:
        capfd.readouterr()
        assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
        out = capfd.readouterr().out
        assert "frame built in" in out and "Warning" not in out, out
        assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}      # reused: said so, as INFO
        out = capfd.readouterr().out
        assert "Info" in out and "reused" in out and "Warning" not in out, out
    finally:
        prefs.cache_folder = ""
        cache.clear_memory()
