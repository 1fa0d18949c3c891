"""Tests of core.frame.solver on the kind of matrix the field stage builds.

:func:`core.synthetic.gibou_system` makes the 7-point Laplacian on a voxel grid for a domain
bounded by axis-aligned ellipsoids (Dirichlet, sub-voxel crossing fractions after Gibou et al.
2002, computed exactly) and optionally a plane ``z = plane_z`` above which links are dropped
(zero flux, Neumann); bench/bench_solver.py uses the same problems.
"""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg  # noqa: F401  (sp.linalg)

from core.errors import ComputationError, InputError
from core.frame.solver import LaplaceSolver, SolveInfo, solve_laplace
from core.synthetic import gibou_system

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
