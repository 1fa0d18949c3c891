"""Tests of core.frame.solver on the kind of matrix the field stage builds.

The helper :func:`gibou_system` makes the 7-point Laplacian on a voxel grid for a domain
bounded by axis-aligned ellipsoids (Dirichlet, sub-voxel crossing fractions after Gibou et al.
2002, computed exactly) and optionally a plane ``z = plane_z`` above which links are dropped
(zero flux, Neumann).  bench/bench_solver.py reuses it.
"""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg  # noqa: F401  (sp.linalg)

from core.errors import ComputationError, InputError
from core.frame.solver import LaplaceSolver, SolveInfo, solve_laplace

THETA_MIN = 1e-6   # crossing fractions are clipped here: diagonal <= ~1e6 / h^2


def gibou_system(h, outer, inners=(), plane_z=None, offset=(0.5, 0.5, 0.5), theta_min=THETA_MIN):
    """7-point Laplace system with sub-voxel Dirichlet boundaries on a voxel grid.

    Parameters
    ----------
    h : float
        Grid spacing, mm.
    outer : (center (3,), semi_axes (3,), value)
        The domain lies inside this ellipsoid; its surface carries ``u = value``.
    inners : sequence of (center, semi_axes, value)
        Ellipsoids cut out of the domain (Dirichlet ``u = value`` on their surface).
    plane_z : float or None
        If given, the domain is ``z < plane_z``; links across the plane are dropped (Neumann).
        Nodes beyond the plane are never Dirichlet values for nodes below it.
    offset : (3,) float
        Node ``(i, j, k)`` lies at ``h * ((i, j, k) + offset)``.

    Returns
    -------
    A : (n, n) scipy.sparse.csr_matrix, float64, SPD, units 1/mm^2
    b : (n,) float64
    grid_index : (n, 3) int64
    points : (n, 3) float64, mm
    """
    c0, a0, _ = outer
    c0 = np.asarray(c0, float)
    a0 = np.asarray(a0, float)
    off = np.asarray(offset, float)
    lo = np.floor((c0 - a0) / h - off).astype(np.int64) - 1
    hi = np.ceil((c0 + a0) / h - off).astype(np.int64) + 1
    axes = [np.arange(lo[d], hi[d] + 1) for d in range(3)]
    shape = tuple(len(ax) for ax in axes)
    coords = [h * (ax + off[d]) for d, ax in enumerate(axes)]
    X, Y, Z = np.meshgrid(*coords, indexing="ij")
    P = np.stack([X, Y, Z], axis=-1)

    surfaces = [(np.asarray(c, float), np.asarray(a, float), float(v), True) for c, a, v in [outer]]
    surfaces += [(np.asarray(c, float), np.asarray(a, float), float(v), False) for c, a, v in inners]

    def level(c, a):
        return np.sum(((P - c) / a) ** 2, axis=-1) - 1.0

    ok_surf = np.ones(shape, bool)
    for c, a, _, is_outer in surfaces:
        g = level(c, a)
        ok_surf &= (g < 0) if is_outer else (g > 0)
    beyond = np.zeros(shape, bool) if plane_z is None else (Z >= plane_z)
    inside = ok_surf & ~beyond
    ids = -np.ones(shape, np.int64)
    n = int(inside.sum())
    ids[inside] = np.arange(n)
    grid_index = np.argwhere(inside).astype(np.int64) + lo
    points = P[inside]

    rows, cols = [], []
    diag = np.zeros(n)
    b = np.zeros(n)
    for d in range(3):
        for s in (-1, 1):
            src = [slice(None)] * 3
            dst = [slice(None)] * 3
            if s == 1:
                src[d], dst[d] = slice(0, -1), slice(1, None)
            else:
                src[d], dst[d] = slice(1, None), slice(0, -1)
            src, dst = tuple(src), tuple(dst)
            p_in = inside[src]
            q_in = inside[dst]
            i_p = ids[src]
            i_q = ids[dst]
            link = p_in & q_in
            rows.append(i_p[link])
            cols.append(i_q[link])
            diag[i_p[link]] += 1.0 / h ** 2
            cross = p_in & ~q_in & ~beyond[dst]      # beyond the plane: Neumann, link dropped
            ip = i_p[cross]
            pp = P[src][cross]
            theta = np.full(ip.size, np.inf)
            ub = np.zeros(ip.size)
            qq = P[dst][cross]
            for c, a, v, is_outer in surfaces:
                gq = np.sum(((qq - c) / a) ** 2, axis=-1) - 1.0
                viol = (gq >= 0) if is_outer else (gq <= 0)
                w = 1.0 - np.sum(np.delete((pp - c) / a, d, axis=1) ** 2, axis=1)
                root = a[d] * np.sqrt(np.maximum(w, 0.0))
                t1 = (c[d] - root - pp[:, d]) / (s * h)
                t2 = (c[d] + root - pp[:, d]) / (s * h)
                t1 = np.where(t1 > 0, t1, np.inf)
                t2 = np.where(t2 > 0, t2, np.inf)
                t = np.minimum(t1, t2)
                t = np.where(viol & (w >= 0), t, np.inf)
                better = t < theta
                theta[better] = t[better]
                ub[better] = v
            assert np.all(np.isfinite(theta)), "every boundary crossing has a fraction"
            theta = np.clip(theta, theta_min, 1.0)
            np.add.at(diag, ip, 1.0 / (theta * h ** 2))
            np.add.at(b, ip, ub / (theta * h ** 2))
    r = np.concatenate(rows)
    cidx = np.concatenate(cols)
    A = sp.csr_matrix((np.full(r.size, -1.0 / h ** 2), (r, cidx)), shape=(n, n))
    A = (A + sp.diags(diag)).tocsr()
    A.sort_indices()
    return A, b, grid_index, points


R_OUT, R_IN = 30.0, 5.0


def sphere_exact(points, r_out=R_OUT, r_in=R_IN, u_out=-1.0, u_in=1.0):
    """Harmonic u = a + b / r with u(r_out) = u_out, u(r_in) = u_in."""
    bb = (u_in - u_out) / (1.0 / r_in - 1.0 / r_out)
    aa = u_out - bb / r_out
    return aa + bb / np.linalg.norm(points, axis=1)


def sphere_system(h, **kw):
    return gibou_system(h, ((0, 0, 0), (R_OUT,) * 3, -1.0), [((0, 0, 0), (R_IN,) * 3, 1.0)], **kw)


def relres(A, x, b):
    return np.linalg.norm(b - A @ x) / np.linalg.norm(b)


@pytest.fixture(scope="module")
def sphere_small():
    return sphere_system(1.5)


def test_sphere_solution_converges_and_is_second_order():
    errs = []
    for h in (2.0, 1.0):
        A, b, gi, pts = sphere_system(h)
        x, info = solve_laplace(A, b, gi, rtol=1e-10)
        assert isinstance(info, SolveInfo)
        assert info.converged
        assert info.relative_residual <= 1e-10
        assert relres(A, x, b) <= 1e-10
        assert info.levels[0] == A.shape[0] and len(info.levels) >= 2
        e = x - sphere_exact(pts)
        errs.append((np.sqrt(np.mean(e ** 2)), np.abs(e).max()))
    (rms2, max2), (rms1, max1) = errs
    assert rms1 < 2e-3 and max1 < 2e-2
    assert rms2 / rms1 > 3.0          # O(h^2): ~4x per halving of h
    assert max2 / max1 > 2.0


def test_reuse_for_two_right_hand_sides(sphere_small):
    A, b, gi, pts = sphere_small
    S = LaplaceSolver(A, gi, rtol=1e-9)
    x1, i1 = S.solve(b)
    b2 = np.random.default_rng(1).standard_normal(b.size)
    x2, i2 = S.solve(b2)
    assert relres(A, x1, b) <= 1e-9 and relres(A, x2, b2) <= 1e-9
    assert i1.setup_seconds == i2.setup_seconds
    # x0 = the solution: nothing to do
    x3, i3 = S.solve(b, x0=x1)
    assert i3.iterations == 0 and relres(A, x3, b) <= 1e-9


def test_not_converging_raises(sphere_small):
    A, b, gi, _ = sphere_small
    S = LaplaceSolver(A, gi, rtol=1e-12, maxiter=1)
    with pytest.raises(ComputationError, match="relative residual"):
        S.solve(b)


def test_progress_exception_propagates(sphere_small):
    A, b, gi, _ = sphere_small
    calls = []

    class Stop(Exception):
        pass

    def progress(frac, msg):
        calls.append(frac)
        assert 0.0 <= frac <= 1.0 and isinstance(msg, str)
        if len(calls) == 3:
            raise Stop()

    with pytest.raises(Stop):
        LaplaceSolver(A, gi).solve(b, progress=progress)
    assert len(calls) == 3


def test_half_space_neumann_plane():
    # hemisphere r < 30 below z = 0, ball r < 5 centred on the plane; zero flux through the
    # plane (halfway between node layers), so u = a + b/r holds exactly in the continuum.
    h = 1.0
    A, b, gi, pts = sphere_system(h, plane_z=0.0)
    assert np.all(pts[:, 2] < 0)
    S = LaplaceSolver(A, gi)
    x, info = S.solve(b)
    assert relres(A, x, b) <= 1e-10
    rows = np.asarray(abs(A).sum(axis=1)).ravel()
    # rows of the top layer: 5 links, diagonal 5 / h^2 (the sixth link dropped, not Dirichlet)
    top = np.isclose(A.diagonal(), 5.0 / h ** 2) & np.isclose(rows, 10.0 / h ** 2)
    assert np.count_nonzero(top) > 1000
    e = x - sphere_exact(pts)
    assert np.sqrt(np.mean(e ** 2)) < 2e-3


def test_bad_input_errors():
    A, b, gi, _ = sphere_system(3.0)
    with pytest.raises(InputError, match="grid_index"):
        LaplaceSolver(A, gi[:-1])
    with pytest.raises(InputError, match="sparse"):
        LaplaceSolver(A[:10, :10].toarray(), gi[:10])
    S = LaplaceSolver(A, gi)
    with pytest.raises(InputError, match="shape"):
        S.solve(b[:-1])
    bad = A.tolil()
    bad[0, 1] = -7.0
    with pytest.raises(InputError, match="symmetric"):
        LaplaceSolver(bad.tocsr(), gi)


def test_tiny_crossing_fractions_huge_diagonals():
    # outer radius placed 1e-6 h beyond a node: theta ~ 1e-6, diagonal ~ 1e6 / h^2
    h = 1.5
    node = h * np.array([19.5, 0.5, 0.5])
    r_out = np.linalg.norm(node) + 1e-6 * h
    A, b, gi, pts = gibou_system(h, ((0, 0, 0), (r_out,) * 3, -1.0), [((0, 0, 0), (R_IN,) * 3, 1.0)])
    assert A.diagonal().max() * h ** 2 > 1e5
    x, info = solve_laplace(A, b, gi)
    assert info.iterations < 40
    assert relres(A, x, b) <= 1e-10
    e = x - sphere_exact(pts, r_out=r_out)
    assert np.abs(e).max() < 0.05


def test_scaling_and_solver_agree_with_direct():
    # small case: the multigrid-CG result equals a sparse direct solve, whatever the scaling of A
    A, b, gi, _ = sphere_system(3.0)
    ref = sp.linalg.spsolve(A.tocsc(), b)
    for scale in (1.0, 9.0, 1e-4):
        S = LaplaceSolver(A * scale, gi, rtol=1e-11, coarse_size=100)
        assert len(S.levels) >= 3
        x, info = S.solve(b * scale)
        assert relres(A, x, b) <= 1e-10
        assert np.abs(x - ref).max() < 1e-8


def test_singular_matrix_raises():
    # a pure-Neumann block (no Dirichlet row): singular; the coarse factorisation or CG fails
    A, b, gi, _ = sphere_system(3.0)
    n = 600
    L = sp.diags([np.r_[1.0, 2 * np.ones(n - 2), 1.0], -np.ones(n - 1), -np.ones(n - 1)],
                 [0, 1, -1]).tocsr()
    gl = np.stack([np.arange(n), np.zeros(n, int), np.zeros(n, int)], axis=1) + 10_000
    M = sp.block_diag([A, L]).tocsr()
    with pytest.raises(ComputationError) as err:
        S = LaplaceSolver(M, np.vstack([gi, gl]), coarse_size=50)
        S.solve(np.r_[b, np.zeros(n)] + 1.0)
    assert "singular" in str(err.value)


def test_grid_index_on_a_coarser_lattice_still_coarsens():
    # voxel indices given on a stride-2 lattice: 2x2x2 blocks would hold one node each
    A, b, gi, _ = sphere_system(3.0)
    S = LaplaceSolver(A, 2 * gi, coarse_size=200)
    assert len(S.levels) >= 3 and S.levels[-1] <= 200
    x, info = S.solve(b)
    assert relres(A, x, b) <= 1e-10 and info.iterations < 40
