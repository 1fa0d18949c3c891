"""core.frame.streamlines: the gradient interpolant and the streamline tracer (public behaviour).

Fields sampled from closed forms on a grid: a linear field (straight streamlines), the exact
radial field of the hemisphere case (streamlines are rays, arc length to H is r - 5), and a
linear field whose level f = -1 is a plane S (the exact hit point is known).
"""

import numpy as np
import pytest

from core.frame.depth import ArcLengthField
from core.frame.streamlines import (
    STOP_H,
    STOP_LENGTH,
    STOP_S,
    STOP_STALLED,
    GradientField,
    TraceResult,
    trace,
)

from exact_case import R_H, cavity_points, exact_f, exact_grad, grid

G_LIN = np.array([0.1, 0.2, -0.3])


@pytest.fixture(scope="module")
def linear():
    X, lo = grid(1.0, 24.0)
    return GradientField(X @ G_LIN, lo, 1.0)


@pytest.fixture(scope="module", params=[1.0, 0.5], ids=["h1", "h0.5"])
def radial(request):
    h = request.param
    X, lo = grid(h, 32.0)
    r = np.linalg.norm(X, axis=-1)
    f = np.where(r > 2.0, exact_f(np.maximum(r, 1e-9)), np.nan)    # undefined at the centre
    return h, GradientField(f, lo, h)


def _lin_points(n=60, seed=1):
    P = np.random.default_rng(seed).uniform(-4.0, 4.0, (n, 3))
    P[:, 2] -= 6.0                                           # the cavity side, z < 0
    return P


def test_linear_field_is_reproduced(linear):
    P = _lin_points()
    # the spline coefficients are float32 (relative rounding 6e-8): exact to that precision
    assert np.abs(linear.gradient(P) - G_LIN).max() < 1e-7 * np.abs(G_LIN).max()
    assert np.abs(linear.value(P) - P @ G_LIN).max() < 1e-7 * np.abs(P @ G_LIN).max() + 1e-9


def test_straight_streamline_stops_exactly_at_the_prescribed_length(linear):
    P = _lin_points()
    L = np.linspace(0.5, 3.0, len(P))
    res = trace(linear, P, +1, max_length=L)
    assert isinstance(res, TraceResult) and np.all(res.stop == STOP_LENGTH)
    np.testing.assert_allclose(res.length, L, rtol=0, atol=1e-12)
    u = G_LIN / np.linalg.norm(G_LIN)
    np.testing.assert_allclose(res.point, P + L[:, None] * u, rtol=0, atol=1e-7)
    back = trace(linear, res.point, -1, max_length=L)       # -1: down the gradient
    np.testing.assert_allclose(back.point, P, rtol=0, atol=1e-7)


def test_stop_on_s_gives_the_exact_hit_and_its_triangle():
    """f = -1 + 0.1 (z + 6): S is the plane z = -6, streamlines towards it are vertical."""
    X, lo = grid(1.0, 16.0)
    g = GradientField(-1.0 + 0.1 * (X[..., 2] + 6.0), lo, 1.0)
    VS = np.array([[-20.0, -20, -6], [20, -20, -6], [20, 20, -6], [-20, 20, -6]])
    FS = np.array([[0, 1, 2], [0, 2, 3]])
    P = np.random.default_rng(2).uniform(-3.0, 3.0, (50, 3))
    P[:, 2] = np.linspace(-5.5, -0.5, 50)
    res = trace(g, P, -1, surface=(VS, FS))
    assert np.all(res.stop == STOP_S)
    np.testing.assert_allclose(res.point, np.c_[P[:, :2], np.full(50, -6.0)], rtol=0, atol=1e-7)
    np.testing.assert_allclose(res.length, P[:, 2] + 6.0, rtol=0, atol=1e-7)
    hit = np.einsum("ij,ijk->ik", res.bary, VS[FS[res.tri]])
    np.testing.assert_allclose(hit, res.point, rtol=0, atol=1e-7)
    assert np.all(res.tri == np.where(P[:, 1] > P[:, 0], 1, 0))   # the diagonal splits the square


def test_radial_field_gradient_converges(radial):
    h, g = radial
    P, r, _ = cavity_points(100, 10.0, 25.0)
    ge = exact_grad(P)
    rel = np.linalg.norm(g.gradient(P) - ge, axis=1) / np.linalg.norm(ge, axis=1)
    assert rel.max() < 3e-4 * h ** 2
    assert np.abs(g.value(P) - exact_f(r)).max() < 1e-5 * h ** 2


def test_streamlines_to_h_are_rays(radial):
    h, g = radial
    P, r, d = cavity_points(100, 10.0, 25.0)
    res = trace(g, P, +1, radius=R_H)
    assert np.all(res.stop == STOP_H)
    np.testing.assert_allclose(np.linalg.norm(res.point, axis=1), R_H, rtol=0, atol=1e-12)
    assert np.abs(res.length - (r - R_H)).max() < 2e-4 * h ** 2
    assert np.linalg.norm(res.point / R_H - d, axis=1).max() < 3e-3 * h ** 2


def test_depth_stop_and_its_inverse(radial):
    """Stop where s / (s + L1) = d (the inverse map's rule), then trace back to the start."""
    h, g = radial
    P, r, d = cavity_points(100, 10.0, 25.0)
    L1 = ArcLengthField(np.zeros((4, 4, 4)), np.zeros(3), 1.0, {}, radius=R_H)   # L1 = |x| - r_H
    depth = np.linspace(0.05, 0.95, len(P))
    res = trace(g, P, +1, radius=R_H, depth_stop=(depth, L1))
    assert np.all(res.stop == STOP_LENGTH)
    want = r - depth * (r - R_H)
    assert np.abs(np.linalg.norm(res.point, axis=1) - want).max() < 1e-6 * h ** 2
    back = trace(g, res.point, -1, max_length=res.length)
    assert np.abs(back.point - P).max() < 4e-4 * h ** 2


def test_vanishing_gradient_stalls_in_place():
    _, lo = grid(1.0, 5.0)
    g = GradientField(np.zeros((11, 11, 11)), lo, 1.0)
    P = np.array([[0.5, 0.5, -1.0], [-1.0, 2.0, -2.0]])
    res = trace(g, P, +1, radius=1.0)
    assert np.all(res.stop == STOP_STALLED)
    np.testing.assert_array_equal(res.point, P)
    np.testing.assert_array_equal(res.length, 0.0)


def test_no_points_no_work(linear):
    res = trace(linear, np.zeros((0, 3)), +1, radius=1.0)
    assert res.point.shape == (0, 3) and res.length.shape == (0,) and res.stop.shape == (0,)
