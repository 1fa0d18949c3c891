"""Units (blender/bridge.py, blender/settings.py): real mm meshes in a default scene, length
properties that hold mm whatever the scene, typed units, the septal snapping tolerance in mm."""

import bpy
import numpy as np
import pytest

from conftest import (
    ROOT,
    activate,
    draw,
    expect_error,
    import_ply as _import_ply,
    mesh_object,
    pick,
    triangles_of as _faces,
)

DATA = ROOT / "data"


def _world(ob):
    co = np.array([tuple(v.co) for v in ob.data.vertices], dtype=np.float64)
    M = np.array(ob.matrix_world)
    return co @ M[:3, :3].T + M[:3, 3]


def test_mm_ply_in_a_default_scene_builds_a_frame_through_the_operators(addon, core, tmp_path):
    bridge = addon.cardiomap_addon.blender.bridge
    assert bpy.context.scene.unit_settings.scale_length == 1.0           # 1 unit = 1 m
    lv = _import_ply(DATA / "cobiveco_geo2" / "heart_endo_lv.ply", "LV")
    mm, text = bridge.mesh_unit(lv, bpy.context.scene)
    assert mm == 1.0 and text.startswith("mm (automatic")
    # the add-on's VTK importer ends at the same scale as Blender's PLY importer
    V, F = core.read_mesh(DATA / "cobiveco_geo2" / "heart_endo_lv.ply")[:2]
    core.write_mesh(tmp_path / "lv.vtk", V, F)
    assert bpy.ops.cardiomap.import_vtk(filepath=str(tmp_path / "lv.vtk")) == {'FINISHED'}
    vtk = bpy.data.objects["lv"]
    np.testing.assert_allclose(_world(vtk), _world(lv), atol=1e-4)
    # Build Frame through the operators equals the engine on the file's mm
    lv.cardiomap.role = 'SURFACE'
    lv.cardiomap.voxel_size = 1.5
    assert pick(lv, 717, "SEPTAL_LEFT") == {'FINISHED'}
    assert pick(lv, 4468, "SEPTAL_RIGHT") == {'FINISHED'}
    activate(lv)
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    frame = addon.cardiomap_addon.jobs.cache.MEMORY[lv.cardiomap.frame_key]
    direct = core.build_frame(_world(lv), _faces(lv), "LV", (717, 4468), voxel_size=1.5)
    np.testing.assert_allclose(frame.surface_uv, direct.surface_uv, atol=1e-5)
    # results are made in the source's unit: the flat disk is 2 x Reference Size mm across
    assert bpy.ops.cardiomap.flatten_surface() == {'FINISHED'}
    flat = [ob for ob in bpy.data.objects if ob.cardiomap.result == 'FLAT'][0]
    size = bridge.reference_size_mm(bpy.context.scene, lv)          # 0: the default, 40 mm
    assert np.ptp(_world(flat)[:, :2], axis=0).max() == pytest.approx(2 * size, rel=0.05)


def test_an_implausible_size_is_refused_with_a_units_message(addon, core):
    V, F = core.read_mesh(DATA / "cobiveco_geo2" / "heart_endo_lv.ply")[:2]
    ob = mesh_object("tiny", V * 1e-5, F)        # 0.9 mm across in metres: no unit fits
    ob.cardiomap.role = 'SURFACE'
    ob.cardiomap.septal_left, ob.cardiomap.septal_right = 717, 4468
    activate(ob)
    text = expect_error(bpy.ops.cardiomap.build_frame, "a heart is 20-300 mm across")
    assert "voxel_size" not in text
    ob.cardiomap.length_unit = 'METRE'
    mm, label = addon.cardiomap_addon.blender.bridge.mesh_unit(ob, bpy.context.scene)
    assert mm == 1000.0 and label == "m (set)"


def test_septal_landmarks_follow_the_engines_snapping_rule(addon, core):
    V, F = core.read_mesh(DATA / "cobiveco_geo2" / "heart_endo_lv.ply")[:2]
    V, F = np.asarray(V), np.asarray(F)
    ob = mesh_object("LV", V, F)
    ob.cardiomap.role = 'SURFACE'
    loop = core.boundary_loops(F)[0]
    ring = np.setdiff1d(np.unique(F[np.isin(F, [loop[0]]).any(axis=1)]), loop)
    near = int(ring[np.argmin(np.linalg.norm(V[ring] - V[loop[0]], axis=1))])
    assert np.linalg.norm(V[near] - V[loop], axis=1).min() <= core.septal_snap_tolerance(V, loop)
    assert pick(ob, near, "SEPTAL_LEFT") == {'FINISHED'}       # within the tolerance: accepted
    far = int(np.argmax(np.linalg.norm(V - V[loop].mean(axis=0), axis=1)))
    with pytest.raises(RuntimeError, match=r"mm from the base edge, farther than.*the nearest one"):
        pick(ob, far, "SEPTAL_LEFT")


# --- length properties: mm of the heart, shown in mm, typed units converted -------------------
def _request(addon, ob):
    activate(ob)
    return addon.cardiomap_addon.jobs.frame_requests.frame_request(bpy.context, ob)


def _shown(value):
    """A length property's value as Blender shows it (its camera-length unit: mm, any scene)."""
    return bpy.utils.units.to_string('METRIC', 'CAMERA', value, precision=4)


def test_length_properties_hold_mm_whatever_the_scene(addon):
    ob = mesh_object("any", np.zeros((3, 3)), np.array([[0, 1, 2]]))
    ops = bpy.ops.cardiomap
    for rna, name in ((ob.cardiomap.bl_rna, "voxel_size"),
                      (ob.cardiomap.bl_rna, "hemisphere_radius"),
                      (bpy.context.scene.cardiomap.bl_rna, "reference_size"),
                      (ops.add_cut_plane.get_rna_type(), "margin"),
                      (ops.add_cut_plane.get_rna_type(), "depth"),
                      (ops.repair_surface.get_rna_type(), "tolerance"),
                      (ops.extract_surface.get_rna_type(), "voxel_size"),
                      (ops.extract_surface.get_rna_type(), "dilation"),
                      (ops.extract_surface.get_rna_type(), "closing")):
        prop = rna.properties[name]
        assert (prop.subtype, prop.unit) == ('DISTANCE_CAMERA', 'CAMERA'), (rna, name)
        assert "(mm)" not in prop.name                  # Blender shows the mm itself


def test_typed_units_do_what_they_say(addon):
    typed = addon.cardiomap_addon.blender.bridge.typed_length_mm
    for text, mm in (("1 mm", 1.0), ("1", 1.0), ("0.1 cm", 1.0), ("0.001 m", 1.0),
                     ("1.5mm", 1.5), ("2 cm", 20.0), ("500 um", 0.5)):
        assert typed(text) == pytest.approx(mm, rel=1e-6), text
    for scale in (1.0, 0.01, 0.001):                   # the scene's unit scale changes nothing
        bpy.context.scene.unit_settings.scale_length = scale
        assert typed("1 mm") == pytest.approx(1.0) and _shown(1.0) == "1 mm"


def test_typed_1_mm_voxel_on_a_mm_heart_in_a_default_scene_builds_a_1_mm_frame(addon, core):
    us = bpy.context.scene.unit_settings
    assert (us.system, us.scale_length) == ('METRIC', 1.0)         # 1 unit = 1 m
    pkg = addon.cardiomap_addon
    lv = _import_ply(DATA / "cobiveco_geo2" / "heart_endo_lv.ply", "LV mm")
    assert pkg.blender.bridge.mesh_unit(lv, bpy.context.scene)[1].startswith("mm (automatic")
    lv.cardiomap.role = 'SURFACE'
    assert pick(lv, 717, "SEPTAL_LEFT") == {'FINISHED'}
    assert pick(lv, 4468, "SEPTAL_RIGHT") == {'FINISHED'}
    lv.cardiomap.voxel_size = pkg.blender.bridge.typed_length_mm("1 mm")   # what the field stores
    assert _shown(lv.cardiomap.voxel_size) == "1 mm"
    activate(lv)
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    assert lv.cardiomap.frame_info.startswith("LV, 1 mm voxels")
    direct = core.FrameSettings(ventricle="LV", voxel_size=1.0)
    assert lv.cardiomap.frame_key == direct.cache_key(_world(lv), _faces(lv), septal=(717, 4468))
    log = draw("CARDIOMAP_PT_frame", bpy.context)
    assert ("label", f"For the engine: 1 mm voxels, hemisphere "
                     f"{core.constants.DEFAULT_HEMISPHERE_RADIUS:g} mm") in log
    assert ("label", "Cached: mapping reuses it") in log


def test_voxel_size_in_a_default_scene_for_mesh_units_mm_m_and_cm(addon, core):
    """1 unit = 1 m: 1.5 on the mm, m and cm hearts is 1.5 mm for each, shown "1.5 mm"."""
    assert bpy.context.scene.unit_settings.scale_length == 1.0
    lv = _import_ply(DATA / "cobiveco_geo2" / "heart_endo_lv.ply", "LV mm")
    V, F = _world(lv), _faces(lv)
    bridge = addon.cardiomap_addon.blender.bridge
    obs = [(lv, 1.0, "mm"), (mesh_object("LV m", V / 1000.0, F), 1000.0, "m"),
           (mesh_object("LV cm", V / 10.0, F), 10.0, "cm")]
    expected = core.FrameSettings(ventricle="LV", voxel_size=1.5)
    for ob, mm, unit in obs:
        scale, text = bridge.mesh_unit(ob, bpy.context.scene)[:2]
        assert text.startswith(f"{unit} (automatic"), text
        assert scale == pytest.approx(mm), (unit, scale)       # mm per mesh unit
        ob.cardiomap.role = 'SURFACE'
        ob.cardiomap.voxel_size = 1.5
        assert _shown(ob.cardiomap.voxel_size) == "1.5 mm"
        assert pick(ob, 717, "SEPTAL_LEFT") == {'FINISHED'}
        assert pick(ob, 4468, "SEPTAL_RIGHT") == {'FINISHED'}
        req = _request(addon, ob)
        assert req.settings == expected           # voxel 1.5 mm, default hemisphere (mm)
        assert req.settings.voxel_size == 1.5     # the float32 nearest, exactly as typed
        np.testing.assert_allclose(req.V, V, atol=1e-3)                # positions in mm
        assert req.key == expected.cache_key(req.V, req.F, septal=(717, 4468))
        log = draw("CARDIOMAP_PT_frame", bpy.context)
        assert ("label", f"For the engine: 1.5 mm voxels, hemisphere "
                         f"{core.constants.DEFAULT_HEMISPHERE_RADIUS:g} mm") in log
    direct = expected.cache_key(V, F, septal=(717, 4468))
    assert _request(addon, lv).key == direct     # the mm heart: the direct engine call on the file


def test_voxel_size_in_a_scene_in_millimetres(addon, core):
    us = bpy.context.scene.unit_settings
    us.scale_length, us.length_unit = 0.001, 'MILLIMETERS'
    lv = _import_ply(DATA / "cobiveco_geo2" / "heart_endo_lv.ply", "LV")
    lv.cardiomap.role = 'SURFACE'
    assert pick(lv, 717, "SEPTAL_LEFT") == {'FINISHED'}
    assert pick(lv, 4468, "SEPTAL_RIGHT") == {'FINISHED'}
    prefs = addon.cardiomap_addon.blender.settings.preferences(bpy.context)
    req = _request(addon, lv)                    # not set: the Preferences' default, in mm
    assert req.settings.voxel_size == pytest.approx(prefs.default_voxel_size)
    lv.cardiomap.voxel_size = 1.5
    assert _shown(lv.cardiomap.voxel_size) == "1.5 mm"
    req = _request(addon, lv)
    direct = core.FrameSettings(ventricle="LV", voxel_size=1.5)
    assert req.settings == direct
    assert req.key == direct.cache_key(_world(lv), _faces(lv), septal=(717, 4468))
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    assert lv.cardiomap.frame_key == req.key
    assert lv.cardiomap.frame_info.startswith("LV, 1.5 mm voxels")


def test_operator_lengths_follow_the_mesh_unit(addon, core):
    """Add Cut Plane's margin: mm, for meshes in mm and in m alike; the same plane."""
    V, F = core.read_mesh(DATA / "cobiveco_geo2" / "heart_endo_lv.ply")[:2]
    origins = []
    for name, scale in (("mm", 1.0), ("m", 1e-3)):
        ob = mesh_object(name, np.asarray(V) * scale, F)
        activate(ob)
        assert bpy.ops.cardiomap.add_cut_plane('INVOKE_DEFAULT') == {'FINISHED'}
        origins.append(np.array(ob.cardiomap.cut_plane.matrix_world)[:3, 3] / scale)
        activate(ob)                                  # an explicit margin: mm for both
        assert bpy.ops.cardiomap.add_cut_plane(margin=4.0) == {'FINISHED'}
        origins.append(np.array(ob.cardiomap.cut_plane.matrix_world)[:3, 3] / scale)
    np.testing.assert_allclose(origins[2], origins[0], atol=1e-3)
    np.testing.assert_allclose(origins[3], origins[1], atol=1e-3)
    assert np.linalg.norm(origins[1] - origins[0]) > 0.5      # 4 mm is not the default margin
