"""core.frame.base: the base plane of S, its local frame and the exactly invertible rim warp."""

import numpy as np
import pytest

from core import synthetic
from core.frame.base import BaseFrame, base_frame
from core.mesh import boundary_loops


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.fixture(scope="module")
def hemi():
    V, F = synthetic.hemisphere(30.0, 2.0)
    return V, F, boundary_loops(F)[0], int(np.argmin(V[:, 2]))


def _wavy(V, loop, amp):
    """The hemisphere with its rim bent by amp * cos(2 phi), fading towards the apex."""
    W = V.copy()
    phi = np.arctan2(V[:, 1], V[:, 0])
    W[:, 2] += amp * np.cos(2 * phi) * np.exp(-(V[:, 2] / 6.0) ** 2)
    return W


def test_planar_rim_gives_a_rigid_frame(hemi):
    V, F, loop, apex = hemi
    Q, t = _rotation(0), np.array([12.0, -7.0, 40.0])
    W = V @ Q.T + t
    b = base_frame(W, loop, apex)
    assert isinstance(b, BaseFrame) and not b.warped and b.rim_deviation < 1e-9
    np.testing.assert_allclose(b.axes @ b.axes.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(b.axes), 1.0)
    np.testing.assert_allclose(b.origin, t, atol=1e-9)                 # centre of the rim
    X = b.to_local(W)
    np.testing.assert_allclose(X[loop, 2], 0.0, atol=1e-9)
    assert X[apex, 2] < -29.0                                           # the cavity is z < 0
    np.testing.assert_allclose(np.linalg.norm(X, axis=1), np.linalg.norm(V, axis=1), atol=1e-9)
    P = np.random.default_rng(1).uniform(-40, 40, (100, 3)) + t
    np.testing.assert_allclose(b.to_world(b.to_local(P)), P, atol=1e-10)


def test_normal_points_away_from_the_apex(hemi):
    V, F, loop, apex = hemi
    up = base_frame(V * [1, 1, -1], loop, apex)                         # apex on top now
    assert up.axes[2] @ [0, 0, 1] < -0.999999
    assert base_frame(V, loop, apex).axes[2] @ [0, 0, 1] > 0.999999


def test_bent_rim_is_warped_onto_the_plane_and_back(hemi):
    V, F, loop, apex = hemi
    W = _wavy(V, loop, 2.0)
    b = base_frame(W, loop, apex)
    assert b.warped and 1.9 < b.rim_deviation < 2.1 and b.warp_L >= 15.0
    X = b.to_local(W)
    np.testing.assert_allclose(X[loop, 2], 0.0, atol=1e-9)             # every rim vertex on z' = 0
    assert np.all(X[np.setdiff1d(np.arange(len(W)), loop), 2] < 0)     # the rest below it
    P = np.random.default_rng(2).uniform([-30, -30, -45], [30, 30, 10], (500, 3))
    np.testing.assert_allclose(b.to_world(b.to_local(P)), P, atol=1e-9)


def test_warp_keeps_the_order_along_the_axis_and_fades_with_depth(hemi):
    V, F, loop, apex = hemi
    b = base_frame(_wavy(V, loop, 3.0), loop, apex)
    rigid = BaseFrame(b.origin, b.axes, b.rim_deviation)
    z = np.linspace(-120.0, 20.0, 400)
    for x, y in [(0.0, 0.0), (20.0, 5.0), (-10.0, -25.0)]:
        P = rigid.to_world(np.c_[np.full_like(z, x), np.full_like(z, y), z])  # a straight column
        zl = b.to_local(P)[:, 2]
        assert np.all(np.diff(zl) > 0)                                  # strictly increasing
        deep = z < -6 * b.warp_L
        np.testing.assert_allclose(zl[deep], z[deep], atol=1e-9)       # identity far from the rim
