"""Tests of core.mesh.surface: topology and validation on tiny hand-checked meshes."""

import numpy as np
import pytest

from core.errors import InputError
from core.mesh.surface import (
    boundary_loops,
    connected_components,
    edge_topology,
    face_areas,
    face_normals,
    require_bounding_surface,
    validate_surface,
)

from surface_meshes import grid

SQUARE_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
SQUARE_F = np.array([[0, 1, 2], [2, 1, 3]])
TET_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
TET_F = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])


def square_with_hole():
    """3x3 grid with the middle quad removed: 2 boundary loops (12 and 4 vertices)."""
    V, F = grid(3, 3)
    centre = V[F].mean(axis=1)
    inner = (np.abs(centre[:, 0] - 1.5) < 0.5) & (np.abs(centre[:, 1] - 1.5) < 0.5)
    return V, F[~inner]


def codes(report):
    return {p.code for p in report.problems}


def test_single_triangle():
    V = np.eye(3)
    F = np.array([[0, 1, 2]])
    r = validate_surface(V, F)
    assert r.is_valid_bounding_surface, r.summary()
    assert [lp.tolist() for lp in r.boundary_loops] == [[0, 1, 2]]
    assert r.n_components == 1
    np.testing.assert_allclose(face_areas(V, F), [np.sqrt(3) / 2])
    np.testing.assert_allclose(face_normals(V, F), [np.ones(3) / np.sqrt(3)])


def test_two_triangles_topology_and_loop_orientation():
    edges, count, fe = edge_topology(SQUARE_F)
    assert edges.tolist() == [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]
    assert count.tolist() == [1, 1, 2, 1, 1]
    assert fe.tolist() == [[0, 2, 1], [2, 3, 4]]
    loops = boundary_loops(SQUARE_F)
    assert [lp.tolist() for lp in loops] == [[0, 1, 3, 2]]
    # reversing every face reverses the loop
    loops = boundary_loops(SQUARE_F[:, ::-1])
    assert [lp.tolist() for lp in loops] == [[0, 2, 3, 1]]
    V2, F2, loop = require_bounding_surface(SQUARE_V, SQUARE_F)
    assert loop.tolist() == [0, 1, 3, 2]
    assert V2.dtype == np.float64 and F2.dtype == np.int64 and V2.flags.c_contiguous


def test_loop_follows_winding_on_a_grid():
    V, F = grid(4, 3)
    loop = boundary_loops(F)[0]
    assert len(loop) == 14
    he = {(a, b) for f in F.tolist() for a, b in zip(f, f[1:] + f[:1])}
    assert all((a, b) in he for a, b in zip(loop, np.roll(loop, -1)))
    # CCW faces seen from +z -> CCW loop: positive signed area of the loop polygon
    x, y = V[loop, 0], V[loop, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(12.0)


def test_closed_tetrahedron():
    r = validate_surface(TET_V, TET_F)
    assert r.boundary_loops == []
    assert codes(r) == {"closed"}
    assert len(r.inconsistent_winding_edges) == 0
    with pytest.raises(InputError, match="closed .*cut_by_plane") as e:
        require_bounding_surface(TET_V, TET_F)
    assert e.value.report.n_faces == 4


def test_square_with_hole_two_loops():
    V, F = square_with_hole()
    r = validate_surface(V, F)
    assert [len(lp) for lp in r.boundary_loops] == [12, 4]
    assert codes(r) == {"boundary_loops"}
    # the hole's loop runs the other way round (clockwise seen from +z)
    hole = r.boundary_loops[1]
    x, y = V[hole, 0], V[hole, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(-1.0)
    with pytest.raises(InputError, match=r"2 openings \(boundary loops of 12, 4 vertices\).*"
                                         r"fix: cut_by_plane"):
        require_bounding_surface(V, F)


def test_bowtie_nonmanifold_vertex():
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [-1, 0, 0], [-1, -1, 0]], float)
    F = np.array([[0, 1, 2], [0, 3, 4]])
    r = validate_surface(V, F)
    assert r.nonmanifold_vertices.tolist() == [0]
    assert not r.is_valid_bounding_surface
    with pytest.raises(InputError, match=r"vertices have other than 2 boundary edges \(0\)"):
        boundary_loops(F)
    with pytest.raises(InputError, match="bowtie"):
        require_bounding_surface(V, F)


def test_closed_fans_meeting_at_a_vertex():
    # two tetrahedra sharing only vertex 0: every edge manifold, vertex 0 is not
    V = np.concatenate([TET_V, -TET_V[1:]])
    F = np.concatenate([TET_F, np.where(TET_F == 0, 0, TET_F + 3)[:, ::-1]])
    r = validate_surface(V, F)
    assert len(r.nonmanifold_edges) == 0
    assert r.nonmanifold_vertices.tolist() == [0]


def test_three_faces_on_an_edge():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    r = validate_surface(V, F)
    assert r.nonmanifold_edges.tolist() == [[0, 1]]
    assert {0, 1} <= set(r.nonmanifold_vertices.tolist())
    with pytest.raises(InputError, match=r"shared by more than two faces \(edges \(0, 1\)\)"):
        require_bounding_surface(V, F)


def test_flipped_face():
    V, F = grid(2, 2)
    F = F.copy()
    F[3] = F[3, ::-1]
    r = validate_surface(V, F)
    assert len(r.inconsistent_winding_edges) > 0
    assert codes(r) == {"inconsistent_winding"}
    edges = {tuple(e) for e in r.inconsistent_winding_edges.tolist()}
    assert all(set(e) <= set(F[3].tolist()) for e in edges)
    with pytest.raises(InputError, match="rewind them.*fix: repair_surface"):
        require_bounding_surface(V, F)


def test_duplicate_face_regardless_of_order():
    V, F = grid(2, 2)
    F = np.concatenate([F, F[[2]][:, ::-1], F[[5]]])
    r = validate_surface(V, F)
    assert r.duplicate_faces.tolist() == [8, 9]
    assert codes(r) == {"duplicate_faces"}    # not also reported as non-manifold
    with pytest.raises(InputError, match="duplicate an earlier face.*fix: repair_surface"):
        require_bounding_surface(V, F)


def test_nan_vertex():
    V, F = grid(2, 2)
    V = V.copy()
    V[4, 1] = np.nan
    r = validate_surface(V, F)
    assert r.nonfinite_vertices.tolist() == [4]
    with pytest.raises(InputError, match=r"NaN/inf coordinates \(vertices 4\)"):
        require_bounding_surface(V, F)


def test_zero_area_degenerate_and_duplicate_vertices():
    V, F = grid(2, 2)
    V = np.concatenate([V, [[0.5, 0, 0], [2, 2, 0]]])   # vertex 9 on edge 0-3, 10 dup of 8
    F = np.concatenate([F, [[0, 9, 3], [1, 1, 4]]])
    r = validate_surface(V, F)
    assert r.zero_area_faces.tolist() == [8]
    assert r.degenerate_faces.tolist() == [9]
    assert r.duplicate_vertices.tolist() == [[8, 10]]
    assert r.unreferenced_vertices.tolist() == [10]


def test_components_and_unreferenced():
    V, F = grid(2, 2)
    V2 = np.concatenate([V, V[:3] + 10.0, [[50.0, 0, 0]]])
    F2 = np.concatenate([F, [[9, 10, 11]]])
    n, labels = connected_components(F2, len(V2))
    assert n == 2
    assert labels[:9].tolist() == [0] * 9 and labels[9:12].tolist() == [1] * 3
    assert labels[12] == -1
    r = validate_surface(V2, F2)
    assert r.component_sizes.tolist() == [8, 1]
    comp = [p for p in r.problems if p.code == "components"][0]
    assert comp.indices.tolist() == [9, 10, 11] and comp.element == "vertex"   # to select
    with pytest.raises(InputError, match="2 separate components.*keep the largest.*fix: repair_surface"):
        require_bounding_surface(V2, F2)


def test_out_of_range_faces_reported_not_raised():
    V, F = grid(1, 1)
    F = np.concatenate([F, [[0, 1, 7], [-1, 0, 2]]])
    r = validate_surface(V, F)
    assert r.out_of_range_faces.tolist() == [2, 3]
    assert "out_of_range_faces" in codes(r)


def test_empty_mesh():
    r = validate_surface(np.zeros((0, 3)), np.zeros((0, 3), int))
    assert codes(r) == {"empty"}
    r = validate_surface([], [])
    assert r.n_vertices == 0 and not r.is_valid_bounding_surface
    with pytest.raises(InputError, match="no faces"):
        require_bounding_surface(np.zeros((4, 3)), np.zeros((0, 3), int))


def test_wrong_shapes_raise_quoting_shapes():
    with pytest.raises(InputError, match=r"\(4, 2\)"):
        validate_surface(np.zeros((4, 2)), [[0, 1, 2]])
    with pytest.raises(InputError, match=r"\(1, 4\).*Triangulate"):
        validate_surface(np.zeros((4, 3)), [[0, 1, 2, 3]])
    with pytest.raises(InputError, match="integer"):
        validate_surface(np.zeros((4, 3)), np.array([[0.0, 1, 2]]))


def test_several_problems_in_one_message():
    V, F = square_with_hole()
    V = V.copy()
    V[0, 0] = np.inf
    F = np.concatenate([F, F[:1]])
    with pytest.raises(InputError) as e:
        require_bounding_surface(V, F)
    msg = str(e.value)
    assert "3 problems" in msg and "NaN/inf" in msg and "duplicate" in msg and "2 openings" in msg


def test_inputs_not_modified():
    V, F = grid(2, 2)
    V0, F0 = V.copy(), F.copy()
    V2, F2, _ = require_bounding_surface(V, F)
    V2[:] = 0
    F2[:] = 0
    np.testing.assert_array_equal(V, V0)
    np.testing.assert_array_equal(F, F0)
