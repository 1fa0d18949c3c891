"""core.frame.field: Laplace's equation between S and H on the voxel grid (public behaviour).

Checked on the exact case (exact_case.py): the solved f against -1.4 + 12 / r, its order of
convergence, the zero flux through the base plane, the solver's report, the memory guard.
"""

import numpy as np
import pytest

from core import InputError, constants as C
from core.frame.field import LaplaceField, solve_field
from core.frame.streamlines import GradientField

from exact_case import R_H, cavity_points, exact_f, exact_grad


@pytest.fixture(scope="module")
def hemi(hemi_fields):
    return hemi_fields[:4]           # hemisphere(30, 1.5): V, F, loop, base frame (conftest)


@pytest.fixture(scope="module")
def fields(hemi_fields):
    return hemi_fields[4]            # {h: solve_field(V, F, loop, base, h, R_H)} for h = 1.5, 1.0


def _node_errors(fld):
    idx = np.argwhere(fld.domain)
    X = fld.lo + idx * fld.h
    return np.abs(fld.f[tuple(idx.T)] - exact_f(np.linalg.norm(X, axis=1)))


def test_result_describes_its_grid(fields):
    fld = fields[1.0]
    assert isinstance(fld, LaplaceField)
    assert fld.f.shape == fld.domain.shape and fld.h == 1.0 and fld.radius == R_H
    assert fld.info["unknowns"] == int(fld.domain.sum()) > 0
    assert fld.info["iterations"] > 0 and fld.info["relative_residual"] <= C.SOLVER_RTOL
    # node layers straddle the base plane: z = -(k + 1/2) h below it
    z = fld.lo[2] + fld.h * np.arange(fld.f.shape[2])
    assert np.isclose(z[fld.nzd - 1], -0.5 * fld.h) and not fld.domain[:, :, fld.nzd:].any()


def test_field_matches_the_exact_solution(fields):
    for h, fld in fields.items():
        vals = fld.f[fld.domain]
        assert vals.min() >= -1.0 - 1e-9 and vals.max() <= 1.0 + 1e-9     # maximum principle
        err = _node_errors(fld)
        assert err.max() < 0.03 * h and err.mean() < 1.5e-3 * h


def test_second_order_convergence(fields):
    """Sub-voxel (Gibou) boundaries: the error falls like h^2, not like h (a staircase)."""
    e15, e10 = _node_errors(fields[1.5]), _node_errors(fields[1.0])
    ideal = (1.0 / 1.5) ** 2                                     # 0.44
    assert e10.max() / e15.max() < 0.6 and e10.mean() / e15.mean() < 0.65
    assert e10.max() / e15.max() > 0.5 * ideal                   # and not suspiciously better


def test_gradient_of_the_solved_field(fields):
    fld = fields[1.0]
    g = GradientField(fld.f, fld.lo, fld.h)
    P, r, _ = cavity_points(200, 8.0, 26.0)
    ge = exact_grad(P)
    rel = np.linalg.norm(g.gradient(P) - ge, axis=1) / np.linalg.norm(ge, axis=1)
    assert rel.max() < 0.02 and np.median(rel) < 6e-3
    assert np.abs(g.value(P) - exact_f(r)).max() < 0.01


def test_zero_flux_through_the_base_plane(fields):
    """f is mirror-symmetric about z = 0: no gradient component through the basal opening."""
    fld = fields[1.0]
    g = GradientField(fld.f, fld.lo, fld.h)
    rng = np.random.default_rng(3)
    a, rho = rng.uniform(0, 2 * np.pi, 100), rng.uniform(7.0, 25.0, 100)
    P = np.stack([rho * np.cos(a), rho * np.sin(a), np.zeros(100)], axis=1)
    G = g.gradient(P)
    assert np.max(np.abs(G[:, 2]) / np.linalg.norm(G, axis=1)) < 1e-6


def test_progress_is_reported_in_order(hemi):
    V, F, loop, base = hemi
    seen = []
    solve_field(V, F, loop, base, 2.0, R_H, progress=lambda f, m: seen.append((f, m)))
    fr = [f for f, _ in seen]
    assert len(seen) >= 3 and fr == sorted(fr) and 0.0 <= fr[0] and fr[-1] <= 1.0
    assert all(isinstance(m, str) and m for _, m in seen)


def test_too_fine_a_grid_is_refused_before_allocating(hemi):
    V, F, loop, base = hemi
    with pytest.raises(InputError, match=r"GiB.*use voxel_size=[0-9.]+ or larger"):
        solve_field(V, F, loop, base, 0.005, R_H)
