"""core.common.geometry: the vectorized kernels every stage uses, on small exact cases."""

import numpy as np
import pytest

from core import synthetic
from core.common.geometry import (
    TriangleIndex3D,
    TriangleLocator2D,
    barycentric_2d,
    closest_points_on_triangles,
    corner_angles,
    cross_rows,
    face_areas,
    face_normals,
    points_inside_closed,
    segment_triangle_intersections,
    signed_areas_2d,
    triangle_angles,
    triangle_min_angles,
    vertex_normals,
)

TET_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])      # outward winding


def _cube(a=1.0):
    V = np.array([[x, y, z] for x in (0, a) for y in (0, a) for z in (0, a)], float)
    F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return V, F


def test_cross_rows_is_np_cross():
    u, v = np.random.default_rng(0).normal(size=(2, 50, 3))
    np.testing.assert_array_equal(cross_rows(u, v), np.cross(u, v))


def test_face_normals_areas_and_vertex_normals_of_a_tetrahedron():
    n = face_normals(TET_V, TET_F)
    s = 1 / np.sqrt(3)
    np.testing.assert_allclose(n, [[0, 0, -1], [0, -1, 0], [-1, 0, 0], [s, s, s]], atol=1e-15)
    raw = face_normals(TET_V, TET_F, unit=False)
    np.testing.assert_allclose(np.linalg.norm(raw, axis=1), 2 * face_areas(TET_V, TET_F))
    np.testing.assert_allclose(face_areas(TET_V, TET_F), [0.5, 0.5, 0.5, np.sqrt(3) / 2])
    vn = vertex_normals(TET_V, TET_F)
    np.testing.assert_allclose(vn[0], -np.ones(3) / np.sqrt(3), atol=1e-15)     # symmetric corner
    np.testing.assert_allclose(np.linalg.norm(vn, axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", vn, TET_V - TET_V.mean(0)) > 0)          # outward


def test_degenerate_triangles_and_unused_vertices_get_zero():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [5, 5, 5]])   # collinear + an unused vertex
    F = np.array([[0, 1, 2]])
    np.testing.assert_array_equal(face_normals(V, F), 0.0)
    assert face_areas(V, F)[0] == 0.0
    np.testing.assert_array_equal(vertex_normals(V, F), 0.0)
    V2 = np.array([[0.0, 0, 0], [0, 0, 0], [1, 0, 0]])              # a repeated point
    np.testing.assert_array_equal(triangle_angles(V2, [[0, 1, 2]])[0, :2], 0.0)
    assert triangle_min_angles(V2, [[0, 1, 2]])[0] == 0.0
    assert face_normals(V, np.zeros((0, 3), int)).shape == (0, 3)
    assert triangle_min_angles(V, np.zeros((0, 3), int)).shape == (0,)


def test_angles_of_known_triangles():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0.5, np.sqrt(3) / 2, 0]])
    A = triangle_angles(V, [[0, 1, 2], [0, 1, 3]])
    np.testing.assert_allclose(A, [[90, 45, 45], [60, 60, 60]], atol=1e-12)
    np.testing.assert_allclose(A.sum(axis=1), 180.0)
    np.testing.assert_allclose(triangle_min_angles(V, [[0, 1, 2], [0, 1, 3]]), [45, 60])
    np.testing.assert_allclose(corner_angles(V[[0]], V[[1]], V[[2]]), [90.0])


def test_angles_sum_to_180_on_a_real_mesh():
    V, F = synthetic.hemisphere(20.0, 2.0)
    A = triangle_angles(V, F)
    np.testing.assert_allclose(A.sum(axis=1), 180.0, atol=1e-9)
    assert A.min() > 25.0


def test_signed_areas_and_barycentrics_in_the_plane():
    uv = np.array([[0.0, 0], [2, 0], [0, 2]])
    assert signed_areas_2d(uv, np.array([[0, 1, 2]]))[0] == 2.0
    assert signed_areas_2d(uv, np.array([[0, 2, 1]]))[0] == -2.0
    p = np.array([[0.5, 0.5], [0.0, 0.0], [2.0, 2.0]])
    a, b, c = (np.broadcast_to(x, (3, 2)) for x in uv)
    bc = barycentric_2d(p, a, b, c)
    np.testing.assert_allclose(bc, [[0.5, 0.25, 0.25], [1, 0, 0], [-1, 1, 1]], atol=1e-15)
    np.testing.assert_allclose(bc.sum(axis=1), 1.0)


def test_point_location_in_a_planar_triangulation():
    n = 8
    g = np.linspace(0, 1, n + 1)
    uv = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    F = np.concatenate([np.stack([a, a + n + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + 1], 1)])
    loc = TriangleLocator2D(uv, F)
    P = np.random.default_rng(0).uniform(0, 1, (500, 2))
    tri, bary = loc.locate(P)
    assert np.all(tri >= 0) and np.all(bary >= -1e-12)
    np.testing.assert_allclose(np.einsum("ij,ijk->ik", bary, uv[F[tri]]), P, atol=1e-12)
    out, _ = loc.locate(np.array([[1.5, 0.5], [-0.1, 0.2]]))
    np.testing.assert_array_equal(out, -1)


def test_segment_triangle_intersections():
    T = np.broadcast_to(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), (4, 3, 3))
    p0 = np.array([[0.2, 0.2, 1.0], [0.2, 0.2, 1.0], [0.8, 0.8, 1.0], [0.2, 0.2, -1.0]])
    p1 = np.array([[0.2, 0.2, -1.0], [0.2, 0.2, 0.5], [0.8, 0.8, -1.0], [0.2, 0.2, -0.5]])
    hit, t, bc = segment_triangle_intersections(p0, p1, T)
    np.testing.assert_array_equal(hit, [True, False, False, False])   # short, outside, below
    assert t[0] == pytest.approx(0.5)
    np.testing.assert_allclose(bc[0], [0.6, 0.2, 0.2])


def test_closest_points_in_every_region():
    tri = np.broadcast_to(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), (5, 3, 3))
    p = np.array([[0.2, 0.3, 2.0], [-1.0, -1.0, 0.5], [0.5, -2.0, 0.0], [2.0, 2.0, 0.0], [3.0, -0.5, 1.0]])
    q, bc = closest_points_on_triangles(p, tri)
    np.testing.assert_allclose(q, [[0.2, 0.3, 0], [0, 0, 0], [0.5, 0, 0], [0.5, 0.5, 0], [1, 0, 0]],
                               atol=1e-15)
    np.testing.assert_allclose(np.einsum("ij,ijk->ik", bc, tri), q, atol=1e-15)


def test_triangle_index_finds_every_triangle_near_a_point():
    V, F = synthetic.hemisphere(20.0, 2.0)
    idx = TriangleIndex3D(V, F)
    C = np.random.default_rng(1).uniform(-20, 20, (40, 3))
    r = np.full(40, 4.0)
    q, t = idx.candidates(C, r)
    P = np.repeat(C, len(F), 0)                                   # brute force: every pair
    near, _ = closest_points_on_triangles(P, np.tile(V[F], (40, 1, 1)))
    dist = np.linalg.norm(near - P, axis=1).reshape(40, len(F))
    want = set(zip(*np.nonzero(dist <= 4.0)))
    assert want and want <= set(zip(q.tolist(), t.tolist()))


def test_inside_a_closed_surface():
    V, F = _cube(2.0)
    T = V[F]
    X = np.array([[1.0, 1, 1], [0.1, 1.9, 0.5], [3, 1, 1], [-0.1, 1, 1], [1, 1, 2.5]])
    np.testing.assert_array_equal(points_inside_closed(T, X), [True, True, False, False, False])
    P = np.random.default_rng(2).uniform(-1, 3, (2000, 3))
    want = np.all((P > 0) & (P < 2), axis=1)
    np.testing.assert_array_equal(points_inside_closed(T, P), want)
