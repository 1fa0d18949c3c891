"""Flattening and landmark alignment: invariants the issue requires of every flat map."""

import numpy as np
import pytest

from core import synthetic
from core.common.geometry import signed_areas_2d
from core.constants import RV_APEX_UV, RV_CENTER_UV, RV_LEFT_UV, RV_RIGHT_UV
from core.errors import InputError
from core.frame.align import align_flat_map, radial_unwarp, radial_warp, resolve_landmarks
from core.frame.flatten import flatten_surface, harmonic_map, mean_value_weights, split_straight_edge_chords
from core.mesh.surface import boundary_loops, require_bounding_surface


@pytest.fixture(scope="module")
def hemi():
    V, F = synthetic.hemisphere(30.0, 1.5)
    V, F, loop = require_bounding_surface(V, F)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    return V, F, loop, il, ir, ap


def _orientation_consistent(uv, F):
    a = signed_areas_2d(uv, F)
    return np.all(a > 0) or np.all(a < 0)


def test_lv_disk_invariants(hemi):
    V, F, loop, il, ir, ap = hemi
    am = align_flat_map(V, F, loop, "LV", resolve_landmarks(V, loop, (il, ir), ap))
    uv = am.uv
    assert am.flat.n_flipped == 0 and am.flat.n_degenerate == 0
    assert _orientation_consistent(uv, am.flat.F)
    assert np.abs(np.linalg.norm(uv[loop], axis=1) - 1).max() <= 1e-9
    assert np.abs(uv[ap]).max() <= 1e-9
    assert uv[il, 1] < 0 < uv[ir, 1]
    assert abs(uv[il, 0] - uv[ir, 0]) < 1e-9            # symmetric about +x (bisector on +x)
    assert uv[il, 0] + uv[ir, 0] > 0


def test_lv_disk_matches_stereographic_projection(hemi):
    """A harmonic map of the hemisphere is conformal: tan(theta/2) (cos phi, sin phi) up to a rotation."""
    V, F, loop, il, ir, ap = hemi
    uv = align_flat_map(V, F, loop, "LV", resolve_landmarks(V, loop, (il, ir), ap)).uv
    r = np.linalg.norm(V, axis=1)
    th = np.arccos(np.clip(-V[:, 2] / r, -1, 1))
    ph = np.arctan2(V[:, 1], V[:, 0])
    ex = np.tan(th / 2)[:, None] * np.stack([np.cos(ph), np.sin(ph)], 1)
    errs = []
    for refl in (1, -1):
        e = ex * [1, refl]
        U, _, Vt = np.linalg.svd(uv.T @ e)
        errs.append(np.linalg.norm(e @ (U @ Vt).T - uv, axis=1).max())
    assert min(errs) < 2e-4


def test_swapped_landmarks_reflect_the_map(hemi):
    V, F, loop, il, ir, ap = hemi
    a = align_flat_map(V, F, loop, "LV", resolve_landmarks(V, loop, (il, ir), ap))
    b = align_flat_map(V, F, loop, "LV", resolve_landmarks(V, loop, (ir, il), ap))
    assert b.uv[ir, 1] < 0 < b.uv[il, 1]
    assert a.reflected != b.reflected
    np.testing.assert_allclose(b.uv * [1, -1], a.uv, atol=1e-9)


def test_rv_half_disk_invariants():
    V, F = synthetic.rv_crescent()
    V, F, loop = require_bounding_surface(V, F)
    il, ir, ap = synthetic.rv_crescent_landmarks(V, F)
    am = align_flat_map(V, F, loop, "RV", resolve_landmarks(V, loop, (il, ir), ap))
    uv = am.uv
    assert am.flat.n_flipped == 0 and am.flat.n_degenerate == 0
    assert _orientation_consistent(uv, am.flat.F)
    np.testing.assert_allclose(uv[il], RV_LEFT_UV, atol=1e-9)
    np.testing.assert_allclose(uv[ir], RV_RIGHT_UV, atol=1e-9)
    np.testing.assert_allclose(uv[ap], RV_APEX_UV, atol=1e-9)
    b = uv[loop]
    on_line = np.abs(b[:, 0] - 1.25) <= 1e-9
    on_arc = np.abs(np.linalg.norm(b - RV_CENTER_UV, axis=1) - 1) <= 1e-9
    assert np.all(on_line | on_arc)
    assert np.all(b[:, 0] >= 1.25 - 1e-9)
    assert on_line.sum() >= 3 and on_arc.sum() >= 3
    assert np.all(uv[:, 0] >= 1.25 - 1e-9) and np.all(np.linalg.norm(uv - RV_CENTER_UV, axis=1) <= 1 + 1e-9)


def _square_grid(n=6):
    x, y = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float), indexing="ij")
    V = np.stack([x.ravel(), y.ravel(), -0.05 * (x.ravel() - 2.5) ** 2 - 0.05 * (y.ravel() - 2.5) ** 2], 1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return V, F


def test_ears_on_the_straight_edge_are_split():
    """A grid corner is an 'ear' (three boundary vertices): on the septal edge it would collapse."""
    V, F = _square_grid()
    V, F, loop = require_bounding_surface(V, F)
    on_b = np.isin(F, loop).all(axis=1)
    assert on_b.any(), "the grid has a corner ear"
    ear = F[np.flatnonzero(on_b)[0]]
    pos = [int(np.flatnonzero(loop == v)[0]) for v in ear]
    k = sorted(pos)[1] if max(pos) - min(pos) == 2 else max(pos)     # the ear's middle boundary vertex
    il, ir = int(loop[(k - 2) % len(loop)]), int(loop[(k + 2) % len(loop)])
    fm = flatten_surface(V, F, loop, "RV", il, ir)
    assert len(fm.V) > len(V), "a chord of the septal arc must have been split"
    assert any("split" in n for n in fm.notes)
    assert fm.n_degenerate == 0 and fm.n_flipped == 0
    np.testing.assert_array_equal(fm.V[: len(V)], V)


def test_split_keeps_geometry():
    V, F = _square_grid(4)
    on = np.zeros(len(V), bool)
    on[[0, 1, 4, 5]] = True                            # edge 0-5 (diagonal) is interior with both ends marked
    V2, F2, k = split_straight_edge_chords(V, F, on)
    assert k >= 1
    def area(V, F):
        return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()
    assert area(V2, F2) == pytest.approx(area(V, F), rel=1e-12)


def test_mean_value_weights_are_positive_and_embed():
    rng = np.random.default_rng(3)
    V, F = _square_grid(7)
    V = V + rng.normal(scale=0.25, size=V.shape) * [1, 1, 0]
    W = mean_value_weights(V, F)
    assert W.data.min() > 0
    loop = boundary_loops(F)[0]
    t = np.linspace(0, 2 * np.pi, len(loop), endpoint=False)
    uv = harmonic_map(W, loop, np.stack([np.cos(t), np.sin(t)], 1))
    assert _orientation_consistent(uv, F)


def test_radial_warp_round_trip():
    rng = np.random.default_rng(0)
    p = rng.uniform(-0.7, 0.7, (100, 2))
    w = radial_warp(p, 1 / 3, np.zeros(2))
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), np.linalg.norm(p, axis=1) ** (1 / 3))
    np.testing.assert_allclose(radial_unwarp(w, 1 / 3, np.zeros(2)), p, atol=1e-12)


def test_landmark_errors(hemi):
    V, F, loop, il, ir, ap = hemi
    with pytest.raises(InputError, match="same boundary vertex"):
        resolve_landmarks(V, loop, (il, il))
    with pytest.raises(InputError, match="not a vertex"):
        resolve_landmarks(V, loop, (il, len(V) + 5))
    with pytest.raises(InputError, match="apex"):
        resolve_landmarks(V, loop, (il, ir), apex=int(loop[3]))
    with pytest.raises(InputError, match=r"left septal landmark \(vertex \d+\) is \d+\.\d mm from the base"):
        resolve_landmarks(V, loop, (ap, ir))           # the apex is far from the base: refused
    near = np.setdiff1d(np.unique(F[np.isin(F, [il]).any(axis=1)]), loop)[0]
    lm = resolve_landmarks(V, loop, (near, ir))        # one ring in from the base: snapped to it
    assert lm.left in set(loop.tolist()) and lm.snap_distances[0] > 0
