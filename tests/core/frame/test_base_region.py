"""The base region (issue 19): the rim's surface of closure cannot overshoot, H sits at the base
centre, and only points beyond the closure are flagged "beyond the base".

The analytic case: a hemisphere whose rim is bent by b sin(k phi) and then tilted and moved
rigidly; its surface of closure is the harmonic extension b (r / R)^k sin(k phi) (exact for a
circular rim) and its base centre is the rim's centroid.  The real meshes are measured with
``bench/base_region.py`` (an independent finite-difference harmonic closure and ray-parity
inside test, no part of the frame's warp).
"""

import json
import os
import sys

import numpy as np
import pytest

import core
from core import constants as C, synthetic
from core.frame.base import base_frame, rim_interpolant
from core.mesh import boundary_loops

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "..", "bench"))
import base_region  # noqa: E402

R, B, K = 30.0, 3.0, 3


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


Q, T = _rotation(5), np.array([14.0, -9.0, 33.0])


def _closure(xy):
    """The exact surface of closure of the bent rim (canonical coordinates)."""
    r, phi = np.linalg.norm(xy, axis=1), np.arctan2(xy[:, 1], xy[:, 0])
    return B * (r / R) ** K * np.sin(K * phi)


@pytest.fixture(scope="module")
def wavy():
    """The bent hemisphere (canonical V0) and the same tilted and moved (world V)."""
    V0, F = synthetic.hemisphere(R, 2.0)
    phi = np.arctan2(V0[:, 1], V0[:, 0])
    V0 = V0.copy()
    V0[:, 2] += B * np.sin(K * phi) * np.exp(-(V0[:, 2] / 6.0) ** 2)
    return V0, V0 @ Q.T + T, F, boundary_loops(F)[0], 0


def test_interpolant_is_exact_on_the_rim_and_bounded_everywhere():
    rng = np.random.default_rng(0)
    th = np.sort(rng.uniform(0, 2 * np.pi, 60))
    P = np.c_[(20 + 4 * np.cos(3 * th)) * np.cos(th), (20 + 4 * np.cos(3 * th)) * np.sin(th)]
    h = rng.normal(0, 3, len(P))
    coef = np.c_[h, np.zeros(len(P))]
    np.testing.assert_allclose(rim_interpolant(P, coef, P), h, atol=1e-12)
    t = rng.uniform(0, 1, (len(P), 1))
    on_edges = P + t * (np.roll(P, -1, axis=0) - P)            # linear along each rim edge
    np.testing.assert_allclose(rim_interpolant(P, coef, on_edges), h + t[:, 0] * (np.roll(h, -1) - h),
                               atol=1e-9)
    q = rng.uniform(-300, 300, (20000, 2))
    v = rim_interpolant(P, coef, np.vstack([q, q / 20]))
    assert v.min() >= h.min() and v.max() <= h.max()          # no overshoot, inside or outside
    # isolated points are exact too, and stay within all the values
    coef2 = np.vstack([coef, [[9.0, 1.0], [-7.0, 1.0]]])
    P2 = np.vstack([P, [[3.0, 2.0], [-5.0, 1.0]]])
    np.testing.assert_allclose(rim_interpolant(P2, coef2, P2[-2:]), [9.0, -7.0], atol=1e-12)
    v = rim_interpolant(P2, coef2, q / 20)
    assert v.min() >= -7.0 and v.max() <= 9.0


def test_wavy_tilted_rim_closes_with_its_harmonic_extension(wavy):
    V0, V, F, loop, apex = wavy
    b = base_frame(V, loop, apex)
    assert b.warped and abs(b.rim_deviation - B) < 0.05
    np.testing.assert_allclose(b.origin, T, atol=1e-9)                 # the rim's centroid
    np.testing.assert_allclose(np.abs(b.axes[2] @ Q[:, 2]), 1.0, atol=1e-9)
    np.testing.assert_allclose(b.to_local(V)[loop, 2], 0.0, atol=1e-12)
    # the closure over the base disk is b (r/R)^k sin(k phi): compare in the canonical frame
    rng = np.random.default_rng(1)
    xy = rng.uniform(-R, R, (4000, 2))
    xy = xy[np.linalg.norm(xy, axis=1) < 0.98 * R]
    world = np.c_[xy, _closure(xy)] @ Q.T + T                       # exact closure points
    z = b.to_local(world)[:, 2]
    assert np.abs(z).max() < 0.01 * B                                 # on z' = 0 (polygon rim: 1 %)
    # the base centre is the rim's centroid here (u(0) = 0): H's centre, to rounding
    np.testing.assert_allclose(b.centre, T, atol=1e-9)
    # z -> z' strictly increasing along the normal, and exactly invertible
    col = T + np.linspace(-60, 20, 300)[:, None] * b.axes[2] + 7.0 * b.axes[0] - 4.0 * b.axes[1]
    assert np.all(np.diff(b.to_local(col)[:, 2]) > 0)
    P = rng.uniform(-50, 50, (2000, 3)) + T
    np.testing.assert_allclose(b.to_world(b.to_local(P)), P, atol=1e-9)


@pytest.fixture(scope="module")
def wavy_frame(wavy):
    V0, V, F, loop, apex = wavy
    il, ir, _ = synthetic.hemisphere_landmarks(V0, F)
    return core.build_frame(V, F, "LV", (il, ir), apex=apex, voxel_size=2.0)


def test_wavy_rim_flags_exactly_the_points_beyond_its_closure(wavy_frame):
    fr = wavy_frame
    rng = np.random.default_rng(2)
    r = np.sqrt(rng.uniform((8.0 / R) ** 2, 0.85 ** 2, 400)) * R
    phi = rng.uniform(0, 2 * np.pi, 400)
    xy = np.c_[r * np.cos(phi), r * np.sin(phi)]
    u = _closure(xy)
    for dz, beyond in ((0.08, True), (-0.08, False), (2.0, True), (-2.0, False)):
        P = np.c_[xy, u + dz] @ Q.T + T
        _, flags = fr.forward(P, return_flags=True)
        above = (flags & C.FLAG_ABOVE_BASE) > 0
        assert np.all(above == beyond), (dz, np.count_nonzero(above))
        if not beyond:
            assert not flags.any(), C.describe_flags(flags)
    np.testing.assert_allclose(fr.base.centre, T, atol=1e-9)           # H at the base centre


def test_warped_frames_of_older_formats_are_refused(wavy_frame, tmp_path):
    fr = wavy_frame
    fr.save(tmp_path / "f.npz")
    np.testing.assert_array_equal(core.load_frame(tmp_path / "f.npz").forward(fr.vertices[:50]),
                                  fr.forward(fr.vertices[:50]))
    z = dict(np.load(tmp_path / "f.npz"))
    meta = json.loads(str(z["meta"]))
    meta["format_version"] = 3
    z["meta"] = np.array(json.dumps(meta))
    np.savez_compressed(tmp_path / "old.npz", **z)
    with pytest.raises(core.InputError, match="older CardioMap.*rebuild the frame"):
        core.load_frame(tmp_path / "old.npz")


_CASES = base_region.cases()


@pytest.mark.parametrize("name", list(_CASES))
def test_real_base_region_is_clean(name):
    V, F, ventricle, septal = _CASES[name]()
    fr = core.build_frame(V, F, ventricle, septal, voxel_size=1.0)
    m = base_region.measure(fr, step=1.8)    # a 1.8 mm lattice: 23-41 k cavity points (the bench: 1 mm)
    assert m["points"] > 15000
    assert m["share"] <= 0.002, (m["flagged"], m["by_flag"], m["depth"])
    assert m["centre_offset"] <= 0.5, m["centre_offset"]
    # S's own vertices map unflagged onto S (d = 0)
    c, flags = fr.forward(fr.vertices, return_flags=True)
    assert np.count_nonzero(flags) == 0, C.describe_flags(flags)
    assert np.all(c[:, 2] == 0.0)
