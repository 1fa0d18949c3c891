"""Automatic landmarks on the real Cobiveco LV/RV: the operators equal direct engine calls."""

import bpy
import pytest

from conftest import (
    ROOT,
    activate,
    draw,
    expect_error,
    import_ply as _import_ply,
    pick,
    scene_state,
    snapshot,
    triangles_of as _faces,
    world_mm,
)

DATA = ROOT / "data" / "cobiveco_geo2"
PLACE = dict(scale=(0.1, 0.1, 0.1), rotation_euler=(0.4, -0.2, 1.0), location=(3.0, -1.0, 2.0))


class Heart:
    """The Cobiveco LV and RV endocardia, imported with Blender's PLY importer, moved alike.

    Scene unit scale 0.01 (1 unit = 10 mm) and object scale 0.1: world mm = the file's mm,
    rotated and shifted.
    """

    def __init__(self):
        bpy.context.scene.unit_settings.scale_length = 0.01
        self.LV = _import_ply(DATA / "heart_endo_lv.ply", "LV")
        self.RV = _import_ply(DATA / "heart_endo_rv.ply", "RV")
        for ob, ventricle in ((self.LV, 'LV'), (self.RV, 'RV')):
            for key, value in PLACE.items():
                setattr(ob, key, value)
            ob.cardiomap.role, ob.cardiomap.ventricle = 'SURFACE', ventricle
        bpy.context.view_layer.update()

    def arrays(self, name):
        ob = getattr(self, name)
        return world_mm(ob), _faces(ob)


@pytest.fixture
def heart(addon):
    return Heart()


def _auto(core):
    return core


def _selected(ob):
    return sorted(v.index for v in ob.data.vertices if v.select)


def test_propose_rv_insertions_equals_the_engine(core, heart, capfd):
    lv_before, rv_before = snapshot(heart.LV), snapshot(heart.RV)
    activate(heart.RV)
    heart.LV.select_set(True)                   # the LV: the other selected surface
    assert bpy.ops.cardiomap.propose_rv_insertions() == {'FINISHED'}
    i, j, info = _auto(core).propose_rv_insertions(*heart.arrays("LV"), *heart.arrays("RV"))
    s = heart.RV.cardiomap
    assert (s.septal_left, s.septal_right) == (i, j)
    VL, FL = core.read_mesh(str(DATA / "heart_endo_lv.ply"))[:2]     # the file, unmoved
    VR, FR = core.read_mesh(str(DATA / "heart_endo_rv.ply"))[:2]
    assert _auto(core).propose_rv_insertions(VL, FL, VR, FR)[:2] == (i, j)
    assert s.other_ventricle == heart.LV
    assert heart.RV.mode == 'EDIT'              # shown: the two proposals selected
    bpy.ops.object.mode_set(mode='OBJECT')
    assert _selected(heart.RV) == sorted((i, j))
    out = capfd.readouterr().out
    assert f"septal left = vertex {i}, right = vertex {j}" in out
    assert f"{info.distances[0]:.1f} and {info.distances[1]:.1f} mm from LV" in out
    assert snapshot(heart.LV) == lv_before
    after = snapshot(heart.RV)
    assert after["co"] == rv_before["co"] and after["n_faces"] == rv_before["n_faces"]
    assert after["matrix"] == rv_before["matrix"]


def test_lv_septal_from_rv_equals_the_engine(core, heart, capfd):
    i, j, _ = _auto(core).propose_rv_insertions(*heart.arrays("LV"), *heart.arrays("RV"))
    assert pick(heart.RV, i, "SEPTAL_LEFT") == {'FINISHED'}      # the Septal buttons
    assert pick(heart.RV, j, "SEPTAL_RIGHT") == {'FINISHED'}
    rv_before = snapshot(heart.RV)
    heart.LV.cardiomap.other_ventricle = heart.RV
    activate(heart.LV)
    assert bpy.ops.cardiomap.lv_septal_from_rv() == {'FINISHED'}
    VL, FL = heart.arrays("LV")
    VR, _ = heart.arrays("RV")
    left, right, info = _auto(core).lv_septal_from_rv(VL, FL, VR[[i, j]])
    assert (heart.LV.cardiomap.septal_left, heart.LV.cardiomap.septal_right) == (left, right)
    assert heart.LV.mode == 'EDIT'
    bpy.ops.object.mode_set(mode='OBJECT')
    assert _selected(heart.LV) == sorted((left, right))
    assert snapshot(heart.RV) == rv_before
    out = capfd.readouterr().out
    assert f"septal left = vertex {left}, right = vertex {right}" in out
    assert info.notes and all(note in out for note in info.notes)   # e.g. a ray that missed
    # found without the property: the RV names this LV as its other ventricle
    heart.LV.cardiomap.other_ventricle = None
    heart.LV.cardiomap.septal_left = heart.LV.cardiomap.septal_right = -1
    heart.RV.cardiomap.other_ventricle = heart.LV
    activate(heart.LV)
    assert bpy.ops.cardiomap.lv_septal_from_rv() == {'FINISHED'}
    assert (heart.LV.cardiomap.septal_left, heart.LV.cardiomap.septal_right) == (left, right)


def test_landmark_sensitivity_reports_and_stores(core, heart, capfd):
    VL, FL = heart.arrays("LV")
    VR, _ = heart.arrays("RV")
    i, j, _ = _auto(core).propose_rv_insertions(VL, FL, VR, heart.arrays("RV")[1])
    left, right, _ = _auto(core).lv_septal_from_rv(VL, FL, VR[[i, j]])
    s = heart.LV.cardiomap
    s.septal_left, s.septal_right = left, right
    s.sensitivity_tolerance = 0.05
    before = snapshot(heart.LV)
    activate(heart.LV)
    assert bpy.ops.cardiomap.landmark_sensitivity() == {'FINISHED'}
    direct = _auto(core).landmark_sensitivity(VL, FL, "LV", (left, right), tol=0.05)
    text = s.sensitivity
    head, *lines = text.split("; ")
    assert head == "Tolerance 0.05:" and len(lines) == 3
    for line, r, index in zip(lines, direct, (left, right, "auto")):
        assert line.startswith(f"{r.name} {index}: "), line
        if r.steps:
            assert f": {r.steps} " in line and f"/ {r.distance_mm:.1f} mm" in line, line
        else:
            assert "under 1" in line and f"{r.changes[1]:.3f}" in line, line
    assert any(r.steps for r in direct)          # at this tolerance something may move
    out = capfd.readouterr().out
    assert all(line in out for line in lines)
    after = snapshot(heart.LV)
    assert after == dict(before, sensitivity=text)
    log = draw("CARDIOMAP_PT_landmarks", bpy.context)
    assert all(("label", line) in log for line in [head, *lines])


def test_no_rv_landmarks_is_an_error(heart):
    heart.LV.cardiomap.other_ventricle = heart.RV
    activate(heart.LV)
    expect_error(bpy.ops.cardiomap.lv_septal_from_rv, "RV: the septal left landmark is not set")


def test_no_other_ventricle_is_an_error(heart):
    activate(heart.RV)
    expect_error(bpy.ops.cardiomap.propose_rv_insertions, "no LV surface", "Other Ventricle")
    heart.LV.cardiomap.ventricle = 'RV'          # two RVs: neither is the LV
    activate(heart.RV)
    heart.LV.select_set(True)
    expect_error(bpy.ops.cardiomap.propose_rv_insertions, "no LV surface")
    heart.RV.cardiomap.other_ventricle = heart.LV
    expect_error(bpy.ops.cardiomap.propose_rv_insertions, "LV is not a bounding surface with "
                 "Ventricle LV")


def test_surfaces_of_different_hearts_are_an_error_from_the_engine(heart):
    heart.RV.location = (300.0, 0.0, 0.0)       # 3 m away: no septum along the LV
    bpy.context.view_layer.update()
    heart.RV.cardiomap.other_ventricle = heart.LV
    activate(heart.RV)
    expect_error(bpy.ops.cardiomap.propose_rv_insertions, "no septal stretch found")


def test_sensitivity_without_landmarks_is_an_error(heart):
    activate(heart.LV)
    expect_error(bpy.ops.cardiomap.landmark_sensitivity, "LV: the septal left landmark is not set")


def test_wrong_object_type_or_role_greys_the_buttons_out(heart):
    ops = (bpy.ops.cardiomap.propose_rv_insertions, bpy.ops.cardiomap.lv_septal_from_rv,
           bpy.ops.cardiomap.landmark_sensitivity)
    activate(heart.RV)
    assert [op.poll() for op in ops] == [True, False, True]
    activate(heart.LV)
    assert [op.poll() for op in ops] == [False, True, True]
    heart.LV.cardiomap.role = 'DETAILED'
    bpy.ops.object.empty_add()
    for ob in (heart.LV, bpy.context.active_object):
        activate(ob)
        before = scene_state()
        for op in ops:
            assert not op.poll()
            with pytest.raises(RuntimeError, match="poll"):
                op()
        assert scene_state() == before


def test_panel_shows_the_automatic_landmark_buttons(heart):
    logs = {}
    for ob in (heart.LV, heart.RV):
        activate(ob)
        logs[ob.name] = draw("CARDIOMAP_PT_landmarks", bpy.context)
    assert ("label", "Automatic landmarks") in logs["LV"]
    for name, op in (("LV", "cardiomap.lv_septal_from_rv"), ("RV", "cardiomap.propose_rv_insertions")):
        assert ("operator", op) in logs[name]
        assert ("operator", "cardiomap.landmark_sensitivity") in logs[name]
        assert ("prop", "other_ventricle") in logs[name]
        assert ("prop", "sensitivity_tolerance") in logs[name]
    assert ("operator", "cardiomap.propose_rv_insertions") not in logs["LV"]
    heart.RV.cardiomap.sensitivity = "Tolerance 0.01:; left 3: under 1 vertex; right 7: 2 vertices"
    log = draw("CARDIOMAP_PT_landmarks", bpy.context)
    assert ("label", "right 7: 2 vertices") in log


BIVME = ROOT / "data" / "bivme_patient1"


def _prepared(name, ventricle):
    """A biv-me surface as the README's route makes it: OBJ import, Prepare Surface (no cut)."""
    before = set(bpy.data.objects)
    assert bpy.ops.wm.obj_import(filepath=str(BIVME / f"patient1_{name}_ENDOCARDIAL_000.obj")) == {'FINISHED'}
    (raw,) = [o for o in bpy.data.objects if o not in before]
    activate(raw)
    assert bpy.ops.cardiomap.prepare_surface() == {'FINISHED'}
    ob = bpy.context.active_object
    assert ob is not raw and ob.cardiomap.role == 'SURFACE'
    ob.cardiomap.ventricle = ventricle
    return ob


def test_automatic_landmarks_on_prepared_surfaces_with_openings(core, addon, capfd):
    lv, rv = _prepared("LV", 'LV'), _prepared("RV", 'RV')
    for ob in (lv, rv):
        assert len(core.boundary_loops(_faces(ob))) == 2            # valve openings kept
    activate(rv)
    lv.select_set(True)
    assert bpy.ops.cardiomap.propose_rv_insertions() == {'FINISHED'}
    bpy.ops.object.mode_set(mode='OBJECT')
    VL, FL = world_mm(lv), _faces(lv)
    VR, FR = world_mm(rv), _faces(rv)
    i, j, _ = core.propose_rv_insertions(VL, FL, VR, FR)
    assert (rv.cardiomap.septal_left, rv.cardiomap.septal_right) == (i, j)
    lv.cardiomap.other_ventricle = rv
    activate(lv)
    assert bpy.ops.cardiomap.lv_septal_from_rv() == {'FINISHED'}
    bpy.ops.object.mode_set(mode='OBJECT')
    left, right, _ = core.lv_septal_from_rv(VL, FL, VR[[i, j]])
    assert (lv.cardiomap.septal_left, lv.cardiomap.septal_right) == (left, right)
    out = capfd.readouterr().out
    assert "boundary loops" not in out and "WARNING" not in out, out
    # and Build Frame takes the same landmarks on the same surfaces
    for ob in (lv, rv):
        ob.cardiomap.voxel_size = 1.5
        activate(ob)
        assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}


def test_swapped_septal_landmarks_are_reported_and_swap_septal_fixes_them(core, addon, heart):
    VL, FL = heart.arrays("LV")
    VR, FR = heart.arrays("RV")
    i, j, _ = core.propose_rv_insertions(VL, FL, VR, FR)
    left, right, _ = core.lv_septal_from_rv(VL, FL, VR[[i, j]])
    addon_ = addon.cardiomap_addon
    s = heart.LV.cardiomap

    def warnings():
        activate(heart.LV)
        ob = heart.LV
        V, F = addon_.blender.bridge.mesh_to_arrays(ob, bpy.context.scene)
        fi = addon_.blender.landmarks.check_landmarks(ob, V, F, addon_.jobs.frame_requests.frame_settings(ob))
        return [addon_.blender.messages.for_ui(w) for w in fi.warnings]

    assert pick(heart.LV, right, "SEPTAL_LEFT") == {'FINISHED'}        # each is a valid base vertex
    assert pick(heart.LV, left, "SEPTAL_RIGHT") == {'FINISHED'}
    (w,) = warnings()                                                   # what Build Frame reports
    assert "septal landmarks look swapped" in w and w.endswith("[Swap Septal]") and "fix:" not in w
    activate(heart.LV)
    assert bpy.ops.cardiomap.swap_septal() == {'FINISHED'}
    assert (s.septal_left, s.septal_right) == (left, right)
    assert warnings() == []
    # a mirror image (negative scale: left-handed world coordinates) of the same heart
    heart.LV.scale = (-0.1, 0.1, 0.1)
    bpy.context.view_layer.update()
    (w,) = warnings()
    assert "swapped" in w and "unless the mesh is mirrored" in w
    activate(heart.LV)
    log = draw("CARDIOMAP_PT_landmarks", bpy.context)
    assert ("operator", "cardiomap.swap_septal") in log
    assert any(kind == "label" and "inferior insertion" in str(text) for kind, text in log)
