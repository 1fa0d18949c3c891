"""The properties (ui/props.py) survive a .blend save and reload (landmarks, results); the
viewport overlay (ui/overlay.py) draws the landmarks."""

import bpy
import numpy as np

from conftest import Hearts, activate


def test_landmark_overlay_points(addon, core):
    hearts = Hearts(core)
    overlay = addon.cardiomap_addon.ui.overlay
    points = overlay.landmark_points(bpy.context.scene)
    assert sum(len(p) for p in points.values()) == 4          # 2 surfaces x 2 septal points
    v = hearts.S.matrix_world @ hearts.S.data.vertices[hearts.landmarks_S[0]].co
    assert tuple(v) in points[overlay.COLORS["septal_left"]]
    assert not overlay._handle                               # no draw handler in background


def test_blend_round_trip_keeps_landmarks_and_results(addon, core, tmp_path):
    hearts = Hearts(core)
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    read = addon.cardiomap_addon.blender.bridge.read_point_attribute
    result = next(ob for ob in bpy.data.objects if ob.cardiomap.result == 'TRANSFER')
    depth, result_name = read(result.data, "cardiomap_depth"), result.name
    landmarks = (hearts.S.cardiomap.septal_left, hearts.S.cardiomap.septal_right)
    path = str(tmp_path / "hearts.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    assert "S" not in bpy.data.objects
    bpy.ops.wm.open_mainfile(filepath=path)
    S, M = bpy.data.objects["S"], bpy.data.objects["M"]
    assert (S.cardiomap.septal_left, S.cardiomap.septal_right) == landmarks
    assert S.cardiomap.role == 'SURFACE' and M.cardiomap.surface == S
    assert bpy.context.scene.cardiomap.target.name == "T"
    result = bpy.data.objects[result_name]
    assert result.name in bpy.data.collections["CardioMap"].objects
    np.testing.assert_array_equal(read(result.data, "cardiomap_depth"), depth)
    activate(M)                                 # the frames come from the cache now
    assert bpy.ops.cardiomap.map_to_reference() == {'FINISHED'}
