"""Named landmarks (ops/landmarks.py, blender/named_landmarks.py): picked in Edit Mode, they
steer Transfer, follow their vertex through edits and are cleared with the other landmarks."""

import bpy
import numpy as np
import pytest

from conftest import FRAME, MM_PER_UNIT, activate, delete_vertex, draw, in_edit_mode, world_mm


def _name_vertex(ob, index, name):
    """Select vertex ``index`` alone in Edit Mode and add it as the named landmark ``name``."""
    return in_edit_mode(ob, index, lambda: bpy.ops.cardiomap.add_named_landmark('EXEC_DEFAULT', name=name))


def _interior(core, ob, k):
    """k interior vertices of a surface, spread out (farthest from its boundary first)."""
    F = np.array([tuple(p.vertices) for p in ob.data.polygons])
    V = world_mm(ob)
    rim = np.concatenate(core.boundary_loops(F))
    d = np.min(np.linalg.norm(V[:, None] - V[rim][None], axis=2), axis=1)
    return [int(i) for i in np.argsort(-d, kind="stable")[5:5 + 40:40 // k][:k]]


def _transferred(kind="TRANSFER"):
    obs = [ob for ob in bpy.data.collections["CardioMap"].objects if ob.cardiomap.result == kind]
    assert len(obs) == 1
    return np.array([tuple(v.co) for v in obs[0].data.vertices]) * MM_PER_UNIT


def _counterparts(core, hearts, s_idx):
    """T's vertices nearest to where the plain transfer puts S's vertices ``s_idx``: pairs that
    agree with the frames' correspondence up to the mesh spacing (so the warp cannot fold),
    whatever order the ties of :func:`_interior` come in on this CPU."""
    S, T = hearts.frame(core, "S"), hearts.frame(core, "T")
    P = core.transfer(S.vertices[s_idx], S, T)
    return [int(np.argmin(np.linalg.norm(T.vertices - p, axis=1))) for p in P]


def test_named_landmarks_steer_transfer(core, hearts, capfd):
    s_idx = _interior(core, hearts.S, 2)
    t_idx = _counterparts(core, hearts, s_idx)
    for name, i, j in zip(("pm anterior", "pm posterior"), s_idx[::-1], t_idx):
        assert _name_vertex(hearts.S, i, name) == {'FINISHED'}
        assert _name_vertex(hearts.T, j, name) == {'FINISHED'}
    assert _name_vertex(hearts.T, 3, "only on the target") == {'FINISHED'}
    assert [(it.label, it.vertex) for it in hearts.S.cardiomap.named_landmarks] == \
        [("pm anterior", s_idx[1]), ("pm posterior", s_idx[0])]
    assert _name_vertex(hearts.S, s_idx[0], "pm anterior") == {'FINISHED'}   # same name: moved
    assert _name_vertex(hearts.S, s_idx[1], "pm posterior") == {'FINISHED'}
    assert len(hearts.S.cardiomap.named_landmarks) == 2
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    assert "named landmarks matched by name: pm anterior, pm posterior" in capfd.readouterr().out
    pairs = np.array([[s_idx[0], t_idx[0]], [s_idx[1], t_idx[1]]])
    S, T = hearts.frame(core, "S"), hearts.frame(core, "T")
    expected = core.transfer(world_mm(hearts.M), S, T, landmarks=pairs, return_flags=True)[0]
    np.testing.assert_allclose(_transferred(), expected, atol=1e-3)
    plain = core.transfer(world_mm(hearts.M), S, T, return_flags=True)[0]
    assert np.abs(expected - plain).max() > 0.05          # the landmarks did change the result
    lands = core.transfer(S.vertices[pairs[:, 0]], S, T, landmarks=pairs, return_flags=True)[0]
    np.testing.assert_allclose(lands, T.vertices[pairs[:, 1]], atol=1e-6)


def test_transfer_without_shared_names_is_the_plain_transfer(core, hearts, capfd):
    assert _name_vertex(hearts.S, _interior(core, hearts.S, 1)[0], "only on S") == {'FINISHED'}
    activate(hearts.M)
    capfd.readouterr()
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    out = capfd.readouterr().out
    assert "no named landmark matched by name" in out and "only on S: only on S" in out, out
    plain = core.transfer(world_mm(hearts.M), hearts.frame(core, "S"), hearts.frame(core, "T"),
                          return_flags=True)[0]
    np.testing.assert_allclose(_transferred(), plain, atol=1e-3)


def test_add_named_landmark_needs_one_vertex_and_a_name(core, hearts):
    with pytest.raises(RuntimeError, match="exactly one vertex"):
        _name_vertex(hearts.S, [1, 2], "two")
    with pytest.raises(RuntimeError, match="name"):
        _name_vertex(hearts.S, 1, "  ")
    assert len(hearts.S.cardiomap.named_landmarks) == 0


def test_named_landmark_on_the_rim_paired_with_an_interior_one_is_refused(core, hearts):
    F = np.array([tuple(p.vertices) for p in hearts.S.data.polygons])
    rim = int(core.boundary_loops(F)[0][0])
    assert _name_vertex(hearts.S, rim, "mark") == {'FINISHED'}
    assert _name_vertex(hearts.T, _interior(core, hearts.T, 1)[0], "mark") == {'FINISHED'}
    activate(hearts.M)
    with pytest.raises(RuntimeError, match="rim point can only correspond to a rim point"):
        bpy.ops.cardiomap.transfer()


def test_landmarks_panel_lists_and_removes_named_landmarks(core, hearts):
    assert _name_vertex(hearts.S, 5, "mark") == {'FINISHED'}
    activate(hearts.S)
    shown = draw("CARDIOMAP_PT_landmarks", bpy.context)
    assert ("label", "vertex 5") in shown and ("operator", "cardiomap.remove_named_landmark") in shown
    assert ("prop", "label") in shown and ("prop", "name") not in shown
    assert bpy.ops.cardiomap.remove_named_landmark(index=0) == {'FINISHED'}
    assert len(hearts.S.cardiomap.named_landmarks) == 0


def test_the_name_field_has_its_own_tooltip(addon):
    """The field the panel shows is ``label``: its description is the tooltip (the built-in
    ``name``'s is Blender's "Unique name used in the code and scripting")."""
    rna = addon.cardiomap_addon.ui.props.CardioMapNamedLandmark.bl_rna.properties
    assert "Transfer to Target" in rna["label"].description
    assert rna["name"].description != rna["label"].description


def test_named_landmarks_of_an_older_file_keep_their_names(core, hearts, tmp_path, capfd):
    """A file saved before ``label`` holds the name in the built-in ``name``: it is read from
    there, shown, and moved into ``label`` when the file is opened."""
    s_idx = _interior(core, hearts.S, 1)
    t_idx = _counterparts(core, hearts, s_idx)
    for ob, i in ((hearts.S, s_idx[0]), (hearts.T, t_idx[0])):
        assert _name_vertex(ob, i, "pm") == {'FINISHED'}
        item = ob.cardiomap.named_landmarks[0]
        item.label, item.name = "", "pm"                   # as the add-on before labels saved it
    activate(hearts.S)
    assert ("prop", "name") in draw("CARDIOMAP_PT_landmarks", bpy.context)     # its name shown
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    assert "named landmarks matched by name: pm" in capfd.readouterr().out
    blend = str(tmp_path / "older.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    bpy.ops.wm.open_mainfile(filepath=blend)
    items = [ob.cardiomap.named_landmarks[0] for ob in bpy.data.objects if ob.cardiomap.named_landmarks]
    assert sorted((it.label, it.name) for it in items) == [("pm", ""), ("pm", "")]


def _rim_away_from_septal(core, ob):
    """A base-edge vertex of ``ob`` not next to a septal landmark."""
    s = ob.cardiomap
    loop = core.boundary_loops(np.array([tuple(p.vertices) for p in ob.data.polygons]))[0]
    return next(int(v) for v in loop if min(abs(int(v) - s.septal_left),
                                            abs(int(v) - s.septal_right)) > 3)


def _counterpart(ob, i, other):
    """The vertex of ``other`` at vertex ``i`` of ``ob``'s place, both scaled to a unit box."""
    def unit(o):
        co = np.array([tuple(v.co) for v in o.data.vertices])
        return (co - co.min(axis=0)) / np.ptp(co, axis=0)
    return int(np.argmin(np.linalg.norm(unit(other) - unit(ob)[i], axis=1)))


def test_named_landmark_follows_its_vertex_through_an_edit(addon, core, hearts, capfd):
    i = len(hearts.S.data.vertices) // 2                # mid-height; j: the same place on T
    j = _counterpart(hearts.S, i, hearts.T)
    V = world_mm(hearts.S)
    victim = 1 + int(np.argmax(np.linalg.norm(V[1:i] - V[i], axis=1)))    # not the apex (0)
    assert _name_vertex(hearts.S, i, "pm root") == {'FINISHED'}
    assert _name_vertex(hearts.T, j, "pm root") == {'FINISHED'}
    item = hearts.S.cardiomap.named_landmarks[0]
    at = tuple(hearts.S.data.vertices[i].co)
    delete_vertex(hearts.S, victim, dissolve=True)      # renumbers vertex i (and all after it)
    overlay = addon.cardiomap_addon.ui.overlay
    wrong = tuple(hearts.S.matrix_world @ hearts.S.data.vertices[i].co)   # another vertex now
    named = [pos for label, _c, pos in overlay.landmark_marks(bpy.context.scene) if label == "pm root"]
    assert wrong not in named and len(named) == 1       # T's is drawn, S's is not misplaced
    activate(hearts.S)
    assert ("label", "vertex %d?: mesh edited, re-found on next use" % i) in \
        draw("CARDIOMAP_PT_landmarks", bpy.context)
    activate(hearts.M)
    capfd.readouterr()
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    assert f"the named landmark 'pm root' followed its vertex after the edit (vertex {i} is now " \
        f"vertex {i - 1})" in capfd.readouterr().out
    assert item.vertex == i - 1 and tuple(hearts.S.data.vertices[item.vertex].co) == at
    s = hearts.S.cardiomap                              # the septal ones followed too
    V = world_mm(hearts.S)
    hearts.S.data.calc_loop_triangles()                 # the dissolved vertex left an n-gon
    F = np.array([tuple(t.vertices) for t in hearts.S.data.loop_triangles], dtype=np.int64)
    S = core.build_frame(V, F, "LV", (s.septal_left, s.septal_right), None, **FRAME)
    pairs = np.array([[i - 1, j]])
    expected = core.transfer(world_mm(hearts.M), S, hearts.frame(core, "T"), landmarks=pairs,
                             return_flags=True)[0]
    np.testing.assert_allclose(_transferred(), expected, atol=1e-3)   # the same vertex steered it


def test_named_landmark_whose_vertex_is_deleted_is_cleared_not_moved(core, hearts):
    mark = _rim_away_from_septal(core, hearts.S)
    assert _name_vertex(hearts.S, mark, "mark") == {'FINISHED'}
    assert _name_vertex(hearts.T, _interior(core, hearts.T, 1)[0], "mark") == {'FINISHED'}
    delete_vertex(hearts.S, mark)                       # the landmark's own vertex is gone
    activate(hearts.M)
    with pytest.raises(RuntimeError, match=f"named landmark 'mark' \\(vertex {mark}: 1 vertices were "
                                           "deleted.*no longer exist.*cleared.*Add Named Landmark 'mark'"):
        bpy.ops.cardiomap.transfer()
    assert hearts.S.cardiomap.named_landmarks[0].vertex == -1
    with pytest.raises(RuntimeError, match="landmark 'mark' is not set.*pick it again"):
        bpy.ops.cardiomap.transfer()                    # still refused, never transferred without it


def test_clear_landmarks_clears_the_named_ones_too(core, hearts):
    assert _name_vertex(hearts.S, _interior(core, hearts.S, 1)[0], "pm anterior") == {'FINISHED'}
    activate(hearts.S)
    assert bpy.ops.cardiomap.clear_landmarks() == {'FINISHED'}
    s = hearts.S.cardiomap
    assert len(s.named_landmarks) == 0 and (s.septal_left, s.septal_right) == (-1, -1)
