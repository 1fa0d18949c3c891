"""The properties (ui/props.py) survive a .blend save and reload (landmarks, results); the
viewport overlay (ui/overlay.py) draws the landmarks."""

import bpy
import numpy as np

from conftest import Hearts, activate, world_mm


def test_landmark_overlay_points(addon, core):
    hearts = Hearts(core)
    overlay = addon.cardiomap_addon.ui.overlay
    points = overlay.landmark_points(bpy.context.scene)
    assert sum(len(p) for p in points.values()) == 6          # 2 surfaces x (2 septal + auto apex)
    v = hearts.S.matrix_world @ hearts.S.data.vertices[hearts.landmarks_S[0]].co
    assert tuple(v) in points[overlay.COLORS["septal_left"]]
    assert not overlay._handles                              # no draw handler in background


def _blue_yellow(c):
    """Where a colour lies on the blue-yellow axis, which red/green colour blindness keeps."""
    return c[2] - (c[0] + c[1]) / 2


def test_overlay_labels_every_landmark_the_automatic_apex_and_keeps_its_state(addon, core, monkeypatch):
    hearts = Hearts(core)
    overlay = addon.cardiomap_addon.ui.overlay
    S = hearts.S
    for name, i in (("pm anterior", 40), ("pm posterior", 80)):
        item = S.cardiomap.named_landmarks.add()
        item.label, item.vertex = name, i
    T = hearts.T
    T.cardiomap.apex_auto = False
    T.cardiomap.apex = int(hearts.landmarks_T[2])
    calls = []
    real = core.apex_auto
    monkeypatch.setattr(core, "apex_auto", lambda *a, **k: calls.append(1) or real(*a, **k))
    marks = overlay.landmark_marks(bpy.context.scene)
    by_label = {}
    for label, color, pos in marks:
        by_label.setdefault(label, []).append((color, pos))
    assert {k: len(v) for k, v in by_label.items()} == {
        "septal left": 2, "septal right": 2, "apex": 1, "apex (automatic)": 1, "pm anterior": 1,
        "pm posterior": 1}
    apex = real(*_world_mm_and_faces(S))                     # the engine's pick, on S as the frame
    assert by_label["apex (automatic)"][0][1] == tuple(S.matrix_world @ S.data.vertices[apex].co)
    assert by_label["apex"][0][1] == tuple(T.matrix_world @ T.data.vertices[T.cardiomap.apex].co)
    assert by_label["pm anterior"][0][1] == tuple(S.matrix_world @ S.data.vertices[40].co)
    colors = {c for v in by_label.values() for c, _p in v}
    assert len(colors) == 5                                  # each named landmark its own colour
    left, right = by_label["septal left"][0][0], by_label["septal right"][0][0]
    assert abs(_blue_yellow(left) - _blue_yellow(right)) > 0.5          # not a red/green pair
    assert len(calls) == 1                                   # the state is computed once ...
    for _ in range(5):
        assert overlay.landmark_marks(bpy.context.scene) == marks
    assert len(calls) == 1
    S.location.x += 1.0                                      # a move: drawn moved, no new pick
    bpy.context.view_layer.update()
    moved = dict((label, pos) for label, _c, pos in overlay.landmark_marks(bpy.context.scene))
    assert len(calls) == 1
    assert moved["apex (automatic)"] == tuple(S.matrix_world @ S.data.vertices[apex].co)
    S.scale = (1.0, 1.0, 3.0)                                # a stretch: the engine picks again
    bpy.context.view_layer.update()
    stretched = dict((label, pos) for label, _c, pos in overlay.landmark_marks(bpy.context.scene))
    apex = real(*_world_mm_and_faces(S))
    assert len(calls) == 2
    assert stretched["apex (automatic)"] == tuple(S.matrix_world @ S.data.vertices[apex].co)
    S.data.vertices[apex].co.z += 0.01                       # an edit: picked again
    S.data.update()
    bpy.context.view_layer.update()
    overlay.landmark_marks(bpy.context.scene)
    assert len(calls) == 3


def _world_mm_and_faces(ob):
    F = np.array([tuple(p.vertices) for p in ob.data.polygons], np.int64)
    return world_mm(ob), F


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
