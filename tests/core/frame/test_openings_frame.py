"""Frames of uncut real ventricles with all their openings (paper §5.5.3): biv-me LV and RV,
frames 000/005/010 -> prepare_surface -> build_frame with inner openings (data/ only)."""

from pathlib import Path

import numpy as np
import pytest

import core
from core import constants as C
from core.common.geometry import signed_areas_2d
from core.frame.align import radial_warp

DATA = Path(__file__).resolve().parents[3] / "data" / "bivme_patient1"
VOXEL = 1.5


def _prepared(v, k):
    V, F = core.read_mesh(DATA / f"patient1_{v}_ENDOCARDIAL_{k}.obj")[:2]
    return core.prepare_surface(V, F)


def _septal(F):
    """An LV pair on the base loop in the convention's order: these LV loops run clockwise about
    the long axis, so Left (inferior) is the later vertex (build_frame refuses the other order)."""
    loop = core.boundary_loops(F)[0]
    return int(loop[len(loop) // 4]), int(loop[0])


def _rv_septal(k, V, F):
    """The RV insertions of frame ``k`` (next to the prepared LV of the same frame)."""
    VL, FL, _ = _prepared("LV", k)
    return core.propose_rv_insertions(VL, FL, V, F)[:2]


_FRAMES = {}


def frame_of(v, k):
    if (v, k) not in _FRAMES:
        V, F, rep = _prepared(v, k)
        septal = _septal(F) if v == "LV" else _rv_septal(k, V, F)
        _FRAMES[v, k] = (V, F, core.build_frame(V, F, v, septal, voxel_size=VOXEL))
    return _FRAMES[v, k]


def _inner_points(V, fr, n=1500, seed=0):
    """Points towards the centroid from random vertices that map unflagged (outside S within the
    on-S tolerance counts as unflagged, d = 0: a concave RV catches a few)."""
    rng = np.random.default_rng(seed)
    c = V.mean(axis=0)
    P = c + (V[rng.integers(0, len(V), n)] - c) * rng.uniform(0.3, 0.9, (n, 1))
    coords, flags = fr.forward(P, return_flags=True)
    return P[flags == 0], coords[flags == 0]


@pytest.mark.parametrize("v", ["LV", "RV"])
@pytest.mark.parametrize("k", ["000", "005", "010"])
def test_uncut_frame_with_inner_opening(v, k):
    V, F, fr = frame_of(v, k)
    assert len(fr.openings) == 1 and len(core.boundary_loops(F)) == 2
    # the flat map is a bijection onto the disk minus the hole
    a = signed_areas_2d(fr.flat_uv, fr.flat_faces)
    assert np.all(a > 0) or np.all(a < 0)
    assert fr.report.flattening["flipped"] == 0
    # the hole is inside the domain, away from the rim
    hole = fr.flat_uv[fr.openings[0]]
    if v == "LV":
        assert np.linalg.norm(hole, axis=1).max() < 1.0 - 1e-6
    # S's own vertices map unflagged onto their flat positions, d = 0
    c, flags = fr.forward(V, return_flags=True)
    assert np.count_nonzero(flags) == 0, C.describe_flags(flags)
    assert np.all(c[:, 2] == 0.0)
    np.testing.assert_allclose(c[:, :2], fr.surface_uv, atol=1e-6)
    # forward / inverse round trip of interior points
    P, coords = _inner_points(V, fr)
    assert len(P) > 1000
    assert np.all((coords[:, 2] >= 0) & (coords[:, 2] <= 1)) and np.mean(coords[:, 2] > 0) > 0.95
    back, fl = fr.inverse(coords, return_flags=True)
    err = np.linalg.norm(back - P, axis=1)
    assert np.count_nonzero(fl) == 0 and np.median(err) < 1e-3 and np.percentile(err, 95) < 1e-2


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_inverse_inside_a_hole_is_flagged_and_moved_to_its_edge(v):
    V, F, fr = frame_of(v, "000")
    lp = fr.openings[0]
    centre = fr.flat_uv[lp].mean(axis=0)
    xy = radial_warp(np.stack([centre, 0.5 * (centre + fr.flat_uv[lp[0]])]), fr.radial_exponent, fr.centre)
    pts, flags = fr.inverse(np.c_[xy, [0.0, 0.4]], return_flags=True)
    assert np.all(flags & C.FLAG_IN_OPENING)
    # d = 0: the point lands on the opening's rim of S
    rim = V[lp]
    edge = np.linalg.norm(rim - np.roll(rim, 1, 0), axis=1).max()
    assert np.linalg.norm(rim - pts[0], axis=1).min() < 2 * edge


def test_points_beyond_an_inner_opening_have_their_own_flag():
    V, F, fr = frame_of("LV", "000")
    lp = fr.openings[0]
    c = V[lp].mean(axis=0)
    # out through the aortic opening: away from the ventricle along the opening's normal
    _, _, vt = np.linalg.svd(V[lp] - c)
    n = vt[2] if np.mean((V - c) @ vt[2] < 0) > 0.5 else -vt[2]
    coords, flags = fr.forward(c + 3.0 * n[None], return_flags=True)
    assert flags[0] & C.FLAG_BEYOND_OPENING and not flags[0] & C.FLAG_OUTSIDE_S
    assert coords[0, 2] == 0.0
    assert "beyond an inner opening" in C.describe_flags(flags)


def test_transfer_between_frames_with_the_same_openings():
    """biv-me frames share one template: vertex i of frame 000 should land near vertex i of 005."""
    V0, F0, f0 = frame_of("LV", "000")
    V5, F5, f5 = frame_of("LV", "005")
    moved, flags = core.transfer(V0, f0, f5, return_flags=True)
    assert np.count_nonzero(flags) <= 0.02 * len(V0)
    err = np.linalg.norm(moved - V5, axis=1)
    size = np.ptp(V5, axis=0).max()
    assert np.median(err) < 0.06 * size
    P, _ = _inner_points(V0, f0)
    moved, flags = core.transfer(P, f0, f5, return_flags=True)
    assert np.mean(flags == 0) > 0.95


def test_transfer_with_different_openings_says_so():
    V0, F0, f0 = frame_of("LV", "000")
    Vc, Fc, _ = core.cut_by_plane(V0, F0, *core.propose_base_plane(V0, F0))
    fc = core.build_frame(Vc, Fc, "LV", _septal(Fc), voxel_size=VOXEL)
    P, _ = _inner_points(V0, f0, 200)
    with pytest.warns(core.MappingWarning, match="1 inner opening.*target 0: mapping through the base alone"):
        core.transfer(P, f0, fc, return_flags=True)


def test_base_loop_choice_and_save_load(tmp_path):
    V, F, rep = _prepared("LV", "000")
    loops = core.boundary_loops(F)
    sep = (int(loops[1][len(loops[1]) // 4]), int(loops[1][0]))       # the convention's order
    fr = core.build_frame(V, F, "LV", sep, voxel_size=VOXEL)           # landmarks on the aortic loop
    assert len(fr.boundary) == len(loops[1]) and len(fr.openings[0]) == len(loops[0])
    with pytest.raises(core.InputError, match="base_loop must be the index"):
        core.build_frame(V, F, "LV", sep, voxel_size=VOXEL, base_loop=5)
    fr.save(tmp_path / "f.npz")
    g = core.load_frame(tmp_path / "f.npz")
    assert [len(o) for o in g.openings] == [len(o) for o in fr.openings]
    P, coords = _inner_points(V, fr, 300)
    np.testing.assert_array_equal(g.forward(P), coords)


def test_streamlines_past_an_opening_are_flagged_not_given_the_nearest_point():
    """Near the RV's inner opening, streamlines towards S that leave S past the opening's edge or
    through its cap (no crossing) used to get the nearest point of S without a flag (round trips
    up to 30 mm): now FLAG_BEYOND_OPENING; every unflagged point still maps back."""
    V, F, fr = frame_of("RV", "000")
    lp = fr.openings[0]
    rng = np.random.default_rng(0)
    P = V[lp][rng.integers(0, len(lp), 6000)] + rng.normal(0, 3.0, (6000, 3))
    coords, flags = fr.forward(P, return_flags=True)
    ok = flags == 0
    assert ok.sum() > 1000 and np.count_nonzero(flags & C.FLAG_BEYOND_OPENING) > 0
    back, fl = fr.inverse(coords[ok], return_flags=True)
    err = np.linalg.norm(back - P[ok], axis=1)
    assert np.count_nonzero(fl) <= 0.01 * len(fl)           # (a few stall on the way back: flagged)
    err = err[fl == 0]
    assert err.max() < 0.5, (np.count_nonzero(err > 0.5), err.max())
