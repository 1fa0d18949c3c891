"""The fast paths of the mapping and the build against their plain definitions.

InsideGrid (inside test from a voxel grid, exact only near S), the bucket-grid candidates of
TriangleIndex3D, the z-line parity of the field's domain, the in-place thin plate spline, and
the multigrid options object.
"""

import os

import numpy as np
import pytest

import core
from core import synthetic
from core.common.geometry import (
    InsideGrid,
    TriangleIndex3D,
    closest_points_on_triangles,
    grid_line_crossings,
    points_inside_closed,
)
from core.frame.field import _grid_geometry, _inside_nodes, estimate_unknowns
from core.frame.tps import thin_plate_spline_eval, thin_plate_spline_fit

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
LV = os.path.join(ROOT, "data", "cobiveco_geo2", "heart_endo_lv.ply")


def _closed(V, F):
    """S closed by a fan over its boundary loop: (m, 3, 3) triangles."""
    loop = core.boundary_loops(F)[0]
    c = V[loop].mean(axis=0)
    cap = np.stack([np.broadcast_to(c, (len(loop), 3)), V[loop], V[np.roll(loop, -1)]], axis=1)
    return np.concatenate([V[F], cap])


@pytest.fixture(scope="module")
def lv_closed():
    V, F = core.read_mesh(LV)
    return _closed(np.asarray(V, float), np.asarray(F))


@pytest.mark.parametrize("spacing", [0.5, 1.3])
def test_inside_grid_equals_ray_parity(lv_closed, spacing):
    T = lv_closed
    rng = np.random.default_rng(3)
    lo, hi = T.reshape(-1, 3).min(0) - 3, T.reshape(-1, 3).max(0) + 3
    X = rng.uniform(lo, hi, (60000, 3))
    # and points very close to S, where the grid must hand over to the exact test
    tri = rng.integers(len(T), size=5000)
    w = rng.dirichlet(np.ones(3), size=5000)
    nrm = np.cross(T[tri, 1] - T[tri, 0], T[tri, 2] - T[tri, 0])
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    near = np.einsum("ij,ijk->ik", w, T[tri]) + nrm * rng.uniform(-0.05, 0.05, (5000, 1))
    X = np.concatenate([X, near])
    grid = InsideGrid(T, spacing)
    got = grid.contains(X)
    want = points_inside_closed(T, X)
    assert np.array_equal(got, want)
    assert 0.1 < want.mean() < 0.9


@pytest.mark.parametrize("tol", [1e-3, 0.05])
def test_inside_grid_farther_than_is_a_proof(tol):
    V, F = synthetic.hemisphere(12.0, 1.5)
    T = _closed(np.asarray(V, float), np.asarray(F))
    grid = InsideGrid(T, 0.7)
    rng = np.random.default_rng(5)
    lo, hi = T.reshape(-1, 3).min(0) - 1, T.reshape(-1, 3).max(0) + 1
    tri = rng.integers(len(T), size=1000)
    w = rng.dirichlet(np.ones(3), size=1000)
    near = np.einsum("ij,ijk->ik", w, T[tri]) + rng.normal(0, 0.3, (1000, 3))
    X = np.concatenate([rng.uniform(lo, hi, (1500, 3)), near])
    far = grid.farther_than(X, tol)
    q = np.repeat(np.arange(len(X)), len(T))
    P, _ = closest_points_on_triangles(X[q], T[np.tile(np.arange(len(T)), len(X))])
    dist = np.linalg.norm(P - X[q], axis=1).reshape(len(X), len(T)).min(axis=1)
    assert np.all(dist[far] > tol)                   # never claims "far" for a point within tol
    assert far.mean() > 0.2                          # and proves many points far
    assert not far[dist <= tol].any()


def test_box_candidates_contain_every_overlapping_triangle():
    V, F = synthetic.hemisphere(30.0, 2.0)
    index = TriangleIndex3D(V, F)
    rng = np.random.default_rng(0)
    c = V[rng.integers(len(V), size=300)] + rng.normal(0, 0.5, (300, 3))
    half = rng.uniform(0.01, 2.0, (300, 1))
    lo, hi = c - half, c + half
    q, t = index.box_candidates(lo, hi)
    T = V[F]
    tlo, thi = T.min(axis=1), T.max(axis=1)
    overlap = np.all((tlo[None] <= hi[:, None]) & (thi[None] >= lo[:, None]), axis=2)   # (300, m)
    found = np.zeros_like(overlap)
    found[q, t] = True
    assert np.all(found[overlap])                    # nothing missed
    assert found.sum() <= 8 * max(overlap.sum(), 1)  # and not the whole mesh


def test_maybe_within_never_rules_out_a_point_within_tol():
    """The prefilter of the on-S test: False only where every triangle is farther than tol
    (brute force over all triangles), and it does rule out most points that are far."""
    V, F = core.read_mesh(LV)
    V, F = np.asarray(V, float), np.asarray(F)
    index = TriangleIndex3D(V, F)
    rng = np.random.default_rng(1)
    X = V[rng.integers(len(V), size=1000)] + rng.normal(0, 0.6, (1000, 3))
    tol = 0.25
    T = V[F]
    dist = np.full(len(X), np.inf)
    for s in range(0, len(X), 100):                  # exact distance to the nearest triangle
        x = np.repeat(X[s:s + 100], len(T), axis=0)
        cp = closest_points_on_triangles(x, np.tile(T, (len(x) // len(T), 1, 1)))[0]
        dist[s:s + 100] = np.linalg.norm(cp - x, axis=1).reshape(-1, len(T)).min(1)
    maybe = index.maybe_within(X, tol)
    assert maybe[dist <= tol].all()                  # nothing near is ruled out
    far = dist > 2 * tol
    assert far.sum() > 300 and maybe[far].mean() < 0.2


def test_field_domain_parity_matches_ray_parity():
    V, F = synthetic.hemisphere(12.0, 1.5)
    X = np.asarray(V, float)
    T = _closed(X, np.asarray(F))
    grid = _grid_geometry(X, 0.7, 3.0)
    inside = _inside_nodes(grid, grid_line_crossings(T, grid.lo, grid.h, grid.shape, 2))
    idx = np.argwhere(np.ones(tuple(grid.shape[:2]) + (grid.nzd,), bool))
    P = grid.lo + grid.h * idx
    assert np.array_equal(inside[tuple(idx.T)], points_inside_closed(T, P))
    assert not inside[:, :, grid.nzd:].any()
    # the unknowns estimate of the memory guard: nodes inside minus the half ball
    est = estimate_unknowns(T, 0.7, 3.0)
    ball = np.linalg.norm(P, axis=1) < 3.0
    true = int(np.count_nonzero(inside[tuple(idx.T)] & ~ball))
    assert abs(est - true) < 0.05 * true


def test_thin_plate_spline_eval_matches_the_kernel_sum():
    rng = np.random.default_rng(1)
    ctrl = rng.uniform(-10, 10, (40, 2))
    coef = thin_plate_spline_fit(ctrl, rng.normal(size=(40, 2)))
    q = np.concatenate([rng.uniform(-12, 12, (500, 2)), ctrl])
    r2 = ((q[:, None, :] - ctrl[None]) ** 2).sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        K = np.where(r2 > 0, 0.5 * r2 * np.log(r2), 0.0)
    want = K @ coef[:40] + np.hstack([np.ones((len(q), 1)), q]) @ coef[40:]
    got = thin_plate_spline_eval(ctrl, coef, q, chunk=77)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-10)


def test_multigrid_options_are_checked():
    with pytest.raises(core.InputError, match="overcorrect"):
        core.MultigridOptions(overcorrect=2.5)
    with pytest.raises(core.InputError, match="gamma"):
        core.MultigridOptions(gamma=0)
    A, b, gi, _ = synthetic.gibou_system(2.0, ((0, 0, 0), (12.0,) * 3, -1.0), [((0, 0, 0), (3.0,) * 3, 1.0)])
    with pytest.raises(core.InputError, match="MultigridOptions"):
        core.LaplaceSolver(A, gi, options=dict(gamma=1))
    x1, i1 = core.LaplaceSolver(A, gi).solve(b)
    x2, i2 = core.LaplaceSolver(A, gi, options=core.MultigridOptions(gamma=1, overcorrect=1.0)).solve(b)
    assert np.linalg.norm(b - A @ x2) <= 1e-10 * np.linalg.norm(b)
    assert i2.iterations >= i1.iterations           # the plain V-cycle needs at least as many


def test_threaded_gradient_gives_the_same_numbers(monkeypatch):
    """map_coordinates releases the GIL: the gradient is split over threads, bit-identically;
    and a large trace is split into pieces traced whole in threads, bit-identically too."""
    V, F = synthetic.hemisphere(30.0, 2.0)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    fr = core.build_frame(V, F, "LV", (il, ir), apex=ap, voxel_size=1.5, radial_exponent=1.0)
    rng = np.random.default_rng(2)
    r, th, ph = rng.uniform(8, 27, 6000), np.arccos(rng.uniform(0, 1, 6000)), rng.uniform(-np.pi, np.pi, 6000)
    P = np.stack([r * np.sin(th) * np.cos(ph), r * np.sin(th) * np.sin(ph), -r * np.cos(th)], 1)
    out = {}
    for n in ("1", "3"):
        monkeypatch.setenv("CARDIOMAP_THREADS", n)
        c = fr.forward(P, return_flags=True)[0]
        out[n] = (c, fr.inverse(c, return_flags=True)[0])
    assert np.array_equal(out["1"][0], out["3"][0])
    assert np.array_equal(out["1"][1], out["3"][1])
    from core.frame import streamlines
    monkeypatch.setattr(streamlines, "TRACE_MIN_POINTS_PER_THREAD", 500)
    assert streamlines._pieces(len(P)) == 6            # 3 threads, two pieces each
    c = fr.forward(P, return_flags=True)[0]
    assert np.array_equal(c, out["1"][0])
    assert np.array_equal(fr.inverse(c, return_flags=True)[0], out["1"][1])
    for n in (2, 5):                                   # other splits: the same numbers
        monkeypatch.setenv("CARDIOMAP_THREADS", str(n))
        assert np.array_equal(fr.forward(P, return_flags=True)[0], out["1"][0])
    monkeypatch.setenv("CARDIOMAP_THREADS", "3")
    # a thread_limit (as a cohort worker sets it) wins over the environment, only in its block
    # and only for the thread that set it
    import threading

    from core.common.parallel import thread_count, thread_limit
    seen = []
    with thread_limit(1):
        assert thread_count() == 1
        with thread_limit(2):
            assert thread_count() == 2
        assert thread_count() == 1
        t = threading.Thread(target=lambda: seen.append(thread_count()))
        t.start()
        t.join()
        c = fr.forward(P, return_flags=True)[0]
    assert seen == [3] and thread_count() == 3
    assert np.array_equal(out["3"][0], c)


def test_nested_thread_work_runs_serially_in_the_pool(monkeypatch):
    """Work started from one of the pool's own threads runs there, serially: queued to the pool
    it would wait on itself (with two threads busy waiting, nothing would ever run)."""
    from core.common.parallel import thread_count, thread_map
    monkeypatch.setenv("CARDIOMAP_THREADS", "2")
    inner = thread_map(lambda i: (thread_count(), thread_map(lambda j: i * j, range(4))), range(4))
    assert inner == [(1, [i * j for j in range(4)]) for i in range(4)]
    assert thread_count() == 2
