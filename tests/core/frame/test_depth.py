"""core.frame.depth: the arc length L1 from every point to H (public behaviour).

On the exact case the streamlines are rays, so L1 = r - 5 and d = (30 - r) / 25.
"""

import numpy as np
import pytest

from core.frame import SolvedField
from core.frame.depth import ArcLengthField, arc_length_to_h
from core.frame.field import solve_field

from exact_case import R_H, R_S, cavity_points


@pytest.fixture(scope="module")
def hemi(hemi_fields):
    return hemi_fields[:4]           # hemisphere(R_S, 1.5): V, F, loop, base frame (conftest)


def _l1(hemi, h, progress=None, fld=None):
    V, F, loop, base = hemi
    fld = solve_field(V, F, loop, base, h, R_H) if fld is None else fld
    return arc_length_to_h(SolvedField(fld.f, fld.lo, h), R_H, progress=progress)


@pytest.fixture(scope="module")
def l1s(hemi, hemi_fields):
    return {h: _l1(hemi, h, fld=fld) for h, fld in hemi_fields[4].items()}   # h = 1.5, 1.0


def test_zero_excess_is_the_distance_to_the_sphere():
    """L1 = |x| - r_H + R(x); with R = 0 that is exact everywhere, inside H too (negative)."""
    L1 = ArcLengthField(np.zeros((5, 5, 5)), np.full(3, -2.0), 1.0, {}, radius=3.0)
    X = np.random.default_rng(0).uniform(-10, 10, (50, 3))
    np.testing.assert_allclose(L1.value(X), np.linalg.norm(X, axis=1) - 3.0, rtol=0, atol=1e-14)


def test_arc_length_matches_the_exact_case(l1s):
    P, r, _ = cavity_points(300, 7.0, 28.0, seed=4)
    for h, L1 in l1s.items():
        assert isinstance(L1, ArcLengthField) and L1.radius == R_H
        assert L1.info["stalled"] == 0 and L1.info["iterations"] >= 1 and L1.info["nodes"] > 0
        err = np.abs(L1.value(P) - (r - R_H))
        assert err.max() < 0.005 * h and err.mean() < 0.002 * h
        d = (R_S - r) / ((R_S - r) + L1.value(P))            # d = L0 / (L0 + L1), L0 exact here
        assert np.abs(d - (R_S - r) / (R_S - R_H)).max() < 1e-3


def test_arc_length_error_falls_with_the_voxel_size(l1s):
    P, r, _ = cavity_points(300, 7.0, 28.0, seed=4)
    e15 = np.abs(l1s[1.5].value(P) - (r - R_H)).mean()
    e10 = np.abs(l1s[1.0].value(P) - (r - R_H)).mean()
    assert e10 < 0.8 * e15


def test_arc_length_vanishes_on_h(l1s):
    _, _, d = cavity_points(100, 7.0, 28.0, seed=5)
    np.testing.assert_allclose(l1s[1.0].value(d * R_H), 0.0, rtol=0, atol=2e-3)


def test_progress_reports_the_iterations(hemi):
    seen = []
    _l1(hemi, 2.0, progress=lambda f, m: seen.append((f, m)))
    assert seen and all(0 <= f < 1 for f, _ in seen) and [f for f, _ in seen] == sorted(f for f, _ in seen)
    assert "iteration" in seen[-1][1]
