"""Landmarks survive ordinary edits (Apply Rotation, Smooth Vertices, a 0.3 mm move) and are
cleared, saying which edit, only when their vertex is gone; a failed Build Frame keeps them."""


import bpy
import numpy as np
import pytest

from conftest import (
    ROOT,
    Hearts,
    activate,
    delete_vertex,
    mesh_object,
    pick,
)

DATA = ROOT / "data" / "cobiveco_geo2"


@pytest.fixture
def lv(core, addon):
    """The embedded LV in a default scene (1 unit = 1 mm) with its automatic septal landmarks."""
    VL, FL = core.read_mesh(DATA / "heart_endo_lv.ply")[:2]
    VR, FR = core.read_mesh(DATA / "heart_endo_rv.ply")[:2]
    i, j, _ = core.propose_rv_insertions(VL, FL, VR, FR)
    left, right, _ = core.lv_septal_from_rv(VL, FL, VR[[i, j]])
    ob = mesh_object("LV", VL, FL)
    ob.cardiomap.role = 'SURFACE'
    assert pick(ob, left, "SEPTAL_LEFT") == {'FINISHED'}
    assert pick(ob, right, "SEPTAL_RIGHT") == {'FINISHED'}
    return ob


def _request(addon, ob):
    activate(ob)
    return addon.cardiomap_addon.jobs.frame_requests.frame_request(bpy.context, ob)


def _world(ob, i):
    return np.array(ob.matrix_world @ ob.data.vertices[i].co)


def test_apply_rotation_keeps_the_landmarks(addon, lv):
    s = lv.cardiomap
    pair = (s.septal_left, s.septal_right)
    lv.rotation_euler = (0.4, -0.3, 1.1)
    bpy.context.view_layer.update()
    before = [_world(lv, i) for i in pair]
    activate(lv)
    assert bpy.ops.object.transform_apply(location=False, rotation=True, scale=False) == {'FINISHED'}
    req = _request(addon, lv)
    assert (s.septal_left, s.septal_right) == pair and req.septal == pair
    assert any("a transform was applied" in n for n in req.notes)
    assert np.allclose([_world(lv, i) for i in pair], before, atol=1e-3)   # the same vertices
    _request(addon, lv)                                   # recorded again: nothing more to say


def test_smoothing_and_a_small_move_keep_the_landmarks(addon, lv):
    s = lv.cardiomap
    pair = (s.septal_left, s.septal_right)
    activate(lv)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    assert bpy.ops.mesh.vertices_smooth(factor=0.5, repeat=1) == {'FINISHED'}
    bpy.ops.object.mode_set(mode='OBJECT')
    req = _request(addon, lv)
    assert (s.septal_left, s.septal_right) == pair
    assert any("moved" in n and "within the" in n for n in req.notes), req.notes
    lv.data.vertices[pair[0]].co.x += 0.3                 # 0.3 mm (1 unit = 1 mm)
    req = _request(addon, lv)
    assert s.septal_left == pair[0] and any("moved 0.30 mm" in n for n in req.notes), req.notes


def test_deleting_the_vertex_clears_it_and_says_so(addon, lv):
    s = lv.cardiomap
    gone, kept = s.septal_left, s.septal_right
    delete_vertex(lv, gone)
    activate(lv)
    with pytest.raises(RuntimeError, match="septal left landmark.*1 vertices were deleted.*pick them again"):
        bpy.ops.cardiomap.build_frame()
    assert s.septal_left == -1 and s.septal_right == (kept - 1 if gone < kept else kept)


def test_a_failed_build_frame_keeps_the_landmarks(addon, lv):
    s = lv.cardiomap
    pair = (s.septal_left, s.septal_right)
    far = int(np.argmax([v.co.z for v in lv.data.vertices]))
    far = far if far not in pair else far + 1
    lv.data.vertices[far].co = (float("nan"),) * 3         # a NaN vertex after the landmarks were set
    activate(lv)
    with pytest.raises(RuntimeError, match="NaN") as e:
        bpy.ops.cardiomap.build_frame()
    assert "no longer exist" not in str(e.value)
    assert (s.septal_left, s.septal_right) == pair


# --- landmarks that survive edits -----------------------------------------------------------
def test_deleting_vertices_never_moves_a_landmark_silently(addon, core, capfd):
    hearts = Hearts(core)
    S = hearts.S
    s = S.cardiomap
    left, right = s.septal_left, s.septal_right
    pos = {a: tuple(S.data.vertices[getattr(s, a)].co) for a in ("septal_left", "septal_right")}
    loop = core.boundary_loops(np.array([tuple(p.vertices) for p in S.data.polygons]))[0]
    victim = int(min(v for v in loop if v < min(left, right) and abs(int(v) - left) > 3
                     and abs(int(v) - right) > 3))
    delete_vertex(S, victim)                   # renumbers every later vertex
    overlay = addon.cardiomap_addon.ui.overlay
    wrong = tuple(S.matrix_world @ S.data.vertices[left].co)     # another vertex now
    assert wrong not in overlay.landmark_points(bpy.context.scene)[overlay.COLORS["septal_left"]]
    activate(S)
    capfd.readouterr()
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    assert "followed its vertex" in capfd.readouterr().out
    assert (s.septal_left, s.septal_right) == (left - 1, right - 1)
    for a in ("septal_left", "septal_right"):   # the same vertices, by position
        assert tuple(S.data.vertices[getattr(s, a)].co) == pos[a]
    gone, kept = s.septal_left, s.septal_right
    delete_vertex(S, gone)                     # the landmark's own vertex is gone
    with pytest.raises(RuntimeError, match="septal left landmark.*no longer exist.*pick"):
        bpy.ops.cardiomap.build_frame()
    assert s.septal_left == -1 and s.septal_right == (kept - 1 if gone < kept else kept)
    assert tuple(S.data.vertices[s.septal_right].co) == pos["septal_right"]
