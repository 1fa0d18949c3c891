"""Tests of core.mesh.repair: each repair does what its log says, never touches the input."""

import numpy as np
import pytest

from core.errors import InputError
from core.mesh.repair import (
    keep_largest_component,
    make_winding_consistent,
    merge_duplicate_vertices,
    remove_degenerate_faces,
    remove_duplicate_faces,
    remove_unreferenced_vertices,
    repair_surface,
)
from core.mesh.surface import validate_surface

from surface_meshes import grid

TET_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
TET_F = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])


def codes(V, F):
    return {p.code for p in validate_surface(V, F).problems}


def test_merge_duplicate_vertices_exact_and_tolerance():
    V, F = grid(2, 1)                       # vertices 0..5, x = 0, 1, 2
    V = np.concatenate([V, V[[4]], V[[1]] + 1e-4])       # 6 == 4, 7 ~ 1
    F = F.copy()
    F[F == 4] = 6                           # face uses the copy: a seam
    V0, F0 = V.copy(), F.copy()
    V2, F2, log = merge_duplicate_vertices(V, F)
    np.testing.assert_array_equal(V, V0)
    np.testing.assert_array_equal(F, F0)
    assert log.merged_vertices.tolist() == [[6, 4]]
    assert len(V2) == 7 and log.vertex_map[6] == log.vertex_map[4] == 4
    np.testing.assert_array_equal(V2[log.vertex_map], V)
    assert codes(V2, F2) == {"unreferenced_vertices"}    # 7 is still there, unused
    V3, F3, log = merge_duplicate_vertices(V, F, tolerance=1e-3)
    assert log.merged_vertices.tolist() == [[6, 4], [7, 1]]
    assert len(V3) == 6 and validate_surface(V3, F3).is_valid_bounding_surface
    with pytest.raises(InputError, match="tolerance must be"):
        merge_duplicate_vertices(V, F, tolerance=-1.0)


def test_remove_degenerate_faces():
    V, F = grid(2, 2)
    V = np.concatenate([V, [[0.5, 0, 0]]])            # 9 on the edge 0-3 (x axis)
    F = np.concatenate([F, [[0, 9, 3], [4, 4, 5]]])   # 8: zero area, 9: repeated index
    V2, F2, log = remove_degenerate_faces(V, F)
    assert log.removed_faces.tolist() == [8, 9]
    assert log.removed_vertices.tolist() == [9]       # left without a face
    assert "1 faces with a repeated vertex and 1 of zero area" in log.summary()
    assert validate_surface(V2, F2).is_valid_bounding_surface
    np.testing.assert_array_equal(F2, F[:8])


def test_remove_duplicate_faces_keeps_first():
    V, F = grid(2, 2)
    F2in = np.concatenate([F[:3], F[[1]][:, [1, 2, 0]], F[3:], F[[1]][:, ::-1]])
    V2, F2, log = remove_duplicate_faces(V, F2in)
    assert log.removed_faces.tolist() == [3, 9]
    np.testing.assert_array_equal(F2, F)


def test_keep_largest_component():
    V, F = grid(2, 2)
    V2 = np.concatenate([V, V[:3] + 10, [[99.0, 0, 0]]])
    F2 = np.concatenate([[[9, 10, 11]], F])
    V3, F3, log = keep_largest_component(V2, F2)
    assert log.removed_faces.tolist() == [0]
    assert log.removed_vertices.tolist() == [9, 10, 11, 12]
    np.testing.assert_array_equal(V3, V)
    np.testing.assert_array_equal(F3, F)


def test_make_winding_consistent_open_keeps_majority():
    V, F = grid(3, 3)
    Fb = F.copy()
    Fb[[2, 7, 11]] = Fb[[2, 7, 11]][:, ::-1]
    V2, F2, log = make_winding_consistent(V, Fb)
    assert log.flipped_faces.tolist() == [2, 7, 11]
    assert len(validate_surface(V2, F2).inconsistent_winding_edges) == 0
    # same faces as the original winding (each face up to a cyclic rotation)
    n2 = np.cross(V2[F2[:, 1]] - V2[F2[:, 0]], V2[F2[:, 2]] - V2[F2[:, 0]])
    assert np.all(n2[:, 2] > 0)


def test_make_winding_consistent_closed_points_outward():
    Fin = TET_F[:, ::-1].copy()            # all inward
    Fin[1] = Fin[1, ::-1]                  # ... and one outward
    V2, F2, log = make_winding_consistent(TET_V, Fin)
    a, b, c = V2[F2[:, 0]], V2[F2[:, 1]], V2[F2[:, 2]]
    assert np.einsum("ij,ij->", a, np.cross(b, c)) > 0
    assert sorted(log.flipped_faces.tolist()) == [0, 2, 3]


def test_moebius_strip_refused():
    k = 9
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    radial = np.stack([np.cos(t), np.sin(t), np.zeros(k)], 1)
    width = np.cos(t / 2)[:, None] * radial + np.sin(t / 2)[:, None] * [0, 0, 1]
    V = np.concatenate([3 * radial + 0.5 * width, 3 * radial - 0.5 * width])  # top i, bottom k+i
    F = []
    for i in range(k - 1):
        F += [[i, i + 1, k + i + 1], [i, k + i + 1, k + i]]
    F += [[k - 1, k, 0], [k - 1, 0, 2 * k - 1]]      # the half twist: top joins bottom
    F = np.array(F)
    r = validate_surface(V, F)
    assert len(r.nonmanifold_edges) == 0 and len(r.nonmanifold_vertices) == 0
    assert [len(lp) for lp in r.boundary_loops] == [2 * k]    # one boundary: a Moebius strip
    with pytest.raises(InputError, match="not orientable") as e:
        make_winding_consistent(V, F)
    assert e.value.element == "face" and len(e.value.indices)


def test_nonmanifold_refused_with_indices():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    for fn in (make_winding_consistent, repair_surface):
        with pytest.raises(InputError, match=r"not manifold.*edges \(0, 1\)") as e:
            fn(V, F)
        assert set(e.value.indices.tolist()) >= {0, 1}
        assert e.value.edges.tolist() == [[0, 1]]


def test_out_of_range_refused():
    V, F = grid(1, 1)
    with pytest.raises(InputError, match="outside"):
        remove_duplicate_faces(V, np.concatenate([F, [[0, 1, 9]]]))


def test_repair_surface_all_steps_and_maps():
    V, F = grid(3, 2)
    n, m = len(V), len(F)
    V_in = np.concatenate([V, V[[5]], V[:3] + [0, 0, 10], [[7.0, 7, 7]]])
    F_in = F.copy()
    F_in[F_in == 5] = n                            # seam at vertex 5 (copy n)
    F_in[[1, 4]] = F_in[[1, 4]][:, ::-1]           # flipped faces
    F_in = np.concatenate([F_in, F_in[[2]], [[n + 1, n + 2, n + 3]], [[0, 0, 1]]])
    V0, F0 = V_in.copy(), F_in.copy()
    V2, F2, log = repair_surface(V_in, F_in)
    np.testing.assert_array_equal(V_in, V0)
    np.testing.assert_array_equal(F_in, F0)
    assert validate_surface(V2, F2).is_valid_bounding_surface
    assert log.merged_vertices.tolist() == [[n, 5]]
    assert sorted(log.removed_faces.tolist()) == [m, m + 1, m + 2]
    assert sorted(log.removed_vertices.tolist()) == [n + 1, n + 2, n + 3, n + 4]
    assert sorted(log.flipped_faces.tolist()) == [1, 4]
    np.testing.assert_array_equal(V2, V)
    kept = log.face_map >= 0
    assert np.array_equal(np.sort(F2[log.face_map[kept]], 1), np.sort(log.vertex_map[F_in[kept]], 1))
    assert len(log.notes) == 6 and log.changed


def test_repair_biv_me_rv_seam():
    """The biv-me RV is two sheets (free wall, septum) with 80 duplicated seam vertices and
    opposite windings: repairing gives one consistently wound component with 2 openings."""
    import os

    from core.io.meshio import read_mesh
    V, F = read_mesh(os.path.join(os.path.dirname(__file__), "..", "..", "..", "data",
                                  "bivme_patient1", "patient1_RV_ENDOCARDIAL_000.obj"))
    r = validate_surface(V, F)
    assert r.n_components == 2 and len(r.duplicate_vertices) == 80
    V2, F2, log = repair_surface(V, F)
    r2 = validate_surface(V2, F2)
    assert len(log.merged_vertices) == 80 and len(log.flipped_faces) == 1408
    assert r2.n_components == 1 and {p.code for p in r2.problems} == {"boundary_loops"}
    assert [len(lp) for lp in r2.boundary_loops] == [40, 32]


def test_unknown_step():
    V, F = grid(1, 1)
    with pytest.raises(InputError, match="unknown repair step"):
        repair_surface(V, F, steps=("fix_everything",))


def test_remove_unreferenced_vertices():
    V, F = grid(1, 1)
    V2 = np.concatenate([[[5.0, 5, 5]], V])
    V3, F3, log = remove_unreferenced_vertices(V2, F + 1)
    np.testing.assert_array_equal(F3, F)
    assert log.removed_vertices.tolist() == [0]
