"""Automatic correspondence refinement (issue 20): core.transfer(..., refine=True), core.refine_warp.

Two analytic hearts: an LV-like truncated ellipsoid and the same mesh under a known affine map
(anisotropic stretch, then a random rotation and translation: any input pose).  Vertex i of one
corresponds to vertex i of the other, so the refinement's warp is checked against the known
correspondence: in space and as the map of the flat domain it induces.  2 mm voxels.
"""

import sys

import numpy as np
import pytest

import core
from core.correspond import refine as R
from core.errors import InputError


def _rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.fixture(scope="module")
def hearts():
    V, F = core.synthetic.lv_ellipsoid(a=22.0, b=20.0, c=40.0, base_height=8.0, edge_length=2.5)
    left, right, apex = core.synthetic.lv_ellipsoid_landmarks(V, F)
    rng = np.random.default_rng(7)
    stretch = np.diag([1.15, 0.85, 1.3])                # a known smooth (affine) map ...
    Vt = (V @ stretch.T) @ _rotation(rng).T + rng.normal(scale=40.0, size=3)   # ... in any pose
    kw = dict(ventricle="LV", voxel_size=2.0, septal=(left, right), apex=apex)
    return core.build_frame(V, F, **kw), core.build_frame(Vt, F, **kw)


def _err(moved, tgt):
    return np.linalg.norm(moved - tgt.vertices, axis=1)


def test_refinement_moves_towards_the_known_map(hearts):
    src, tgt = hearts
    P = src.vertices
    plain = _err(core.transfer(P, src, tgt, return_flags=True)[0], tgt)
    refined = _err(core.transfer(P, src, tgt, return_flags=True, refine=True)[0], tgt)
    # plain 5.2 mm, refined 4.0 mm: the common pose, fitted to the plain pairing, keeps part of
    # its bias (bench/README, "Correspondence refinement")
    assert refined.mean() < 0.85 * plain.mean(), (plain.mean(), refined.mean())
    # the map of the flat domain it induces: the known one, target flat position of vertex i
    w = core.refine_warp(src, tgt)
    flat_err = np.linalg.norm(w(src.surface_uv) - tgt.surface_uv, axis=1)
    plain_flat = np.linalg.norm(src.surface_uv - tgt.surface_uv, axis=1)
    assert flat_err.mean() < 0.85 * plain_flat.mean()
    rep = w.refine_report
    assert rep.after < rep.before and "apart before refinement" in rep.summary()


def test_warp_is_fold_free_and_exactly_invertible(hearts):
    src, tgt = hearts
    w = core.refine_warp(src, tgt)
    assert len(w.folded_triangles(src.surface_uv, src.faces)) == 0
    rng = np.random.default_rng(1)
    r, a = np.sqrt(rng.uniform(0, 1, 20000)), rng.uniform(0, 2 * np.pi, 20000)
    q = np.column_stack([r * np.cos(a), r * np.sin(a)])
    q = np.vstack([q, src.surface_uv, core.correspond.flatwarp_coarse.rim_point("LV", np.linspace(0, 1, 97))])
    assert np.abs(w.inverse(w(q)) - q).max() < 1e-9
    assert np.abs(w(w.inverse(q)) - q).max() < 1e-9
    assert np.linalg.norm(w(q), axis=1).max() <= 1.0 + 1e-12       # the disk onto itself


def test_landmark_pairs_land_exactly_and_constrain_the_same_fit(hearts):
    src, tgt = hearts
    lm = src.landmarks
    cand = np.setdiff1d(np.arange(len(src.vertices)), np.concatenate([src.boundary, [lm.apex]]))
    pick = cand[np.linspace(0, len(cand) - 1, 6).astype(int)]
    pairs = np.column_stack([pick, pick])
    w = core.refine_warp(src, tgt, landmarks=pairs)
    assert np.abs(w(src.surface_uv[pick]) - tgt.surface_uv[pick]).max() < 1e-12
    moved = core.transfer(src.vertices[pick], src, tgt, landmarks=pairs, refine=True)
    assert np.abs(moved - tgt.vertices[pick]).max() < 1e-6
    sept = [lm.left, lm.right]                             # the frame's septal pair stays paired
    assert np.abs(w(src.surface_uv[sept]) - tgt.surface_uv[sept]).max() < 1e-12
    assert len(w.folded_triangles(src.surface_uv, src.faces)) == 0


def test_a_pair_on_the_apex_is_honoured_or_refused_before_any_work(hearts, monkeypatch):
    src, tgt = hearts
    a_s, a_t = src.landmarks.apex, tgt.landmarks.apex
    w = core.refine_warp(src, tgt, landmarks=[[a_s, a_t]])
    assert np.abs(w(src.surface_uv[[a_s]]) - tgt.surface_uv[[a_t]]).max() < 1e-12

    def no_work(*a, **k):
        raise AssertionError("the refinement ran before the bad pair was refused")
    monkeypatch.setattr(sys.modules["core.correspond.transfer"], "fit_warp", no_work)
    other = int(np.setdiff1d(np.arange(len(tgt.vertices)), np.append(tgt.boundary, a_t))[0])
    with pytest.raises(InputError, match="apex"):
        core.refine_warp(src, tgt, landmarks=[[a_s, other]])


def test_plain_transfer_is_unchanged(hearts):
    src, tgt = hearts
    P = src.vertices[::3] * 0.97 + 0.03 * src.vertices[src.landmarks.apex]      # inside S
    c = src.forward(P, return_flags=True)[0]
    expected = tgt.inverse(c, return_flags=True)[0]
    for kw in ({}, dict(refine=False)):
        got = core.transfer(P, src, tgt, return_flags=True, **kw)[0]
        assert np.array_equal(got, expected)


def test_deterministic_and_cached(hearts):
    src, tgt = hearts
    R._CACHE.clear()
    w1 = core.refine_warp(src, tgt)
    assert core.refine_warp(src, tgt) is w1                  # the second call is a cache hit
    R._CACHE.clear()
    w2 = core.refine_warp(src, tgt)
    assert w2 is not w1
    q = src.surface_uv
    assert np.array_equal(w1(q), w2(q))
    pairs = np.array([[5, 5]])
    assert core.refine_warp(src, tgt, landmarks=pairs) is not w2   # other pairs: another warp


def test_refusals(hearts):
    src, tgt = hearts
    rv_like = type("F", (), {"ventricle": "RV", "openings": []})()
    with pytest.raises(InputError, match="ventricle"):
        core.refine_warp(src, rv_like)
    with pytest.raises(InputError, match="not a vertex"):
        core.refine_warp(src, tgt, landmarks=[[10 ** 6, 3]])


def test_rv_half_disk_refinement_is_fold_free_invertible_and_keeps_pairs():
    V, F = core.synthetic.rv_crescent(a=16.0, b=26.0, c=40.0, edge_length=2.5)
    left, right, apex = core.synthetic.rv_crescent_landmarks(V, F)
    rng = np.random.default_rng(3)
    Vt = (V @ np.diag([1.1, 0.9, 1.2]).T) @ _rotation(rng).T + rng.normal(scale=30.0, size=3)
    kw = dict(ventricle="RV", voxel_size=2.0, septal=(left, right), apex=apex)
    src, tgt = core.build_frame(V, F, **kw), core.build_frame(Vt, F, **kw)
    cand = np.setdiff1d(np.arange(len(V)), np.concatenate([src.boundary, [apex]]))
    pick = cand[np.linspace(0, len(cand) - 1, 4).astype(int)]
    for pairs in (None, np.column_stack([pick, pick])):
        w = core.refine_warp(src, tgt, landmarks=pairs)
        assert len(w.folded_triangles(src.surface_uv, src.faces)) == 0
        q = src.surface_uv
        assert np.abs(w.inverse(w(q)) - q).max() < 1e-9
        corners = src.surface_uv[[left, right]]                 # the half disk's corners stay
        assert np.abs(w(corners) - corners).max() < 1e-12
        if pairs is not None:
            assert np.abs(w(q[pick]) - tgt.surface_uv[pick]).max() < 1e-12
    plain = _err(core.transfer(V, src, tgt, return_flags=True)[0], tgt).mean()
    refined = _err(core.transfer(V, src, tgt, return_flags=True, refine=True)[0], tgt).mean()
    assert refined < plain


def test_a_misplaced_apex_is_not_held_at_the_centre():
    # the target's apex picked 6 mm from the true one (as apex_auto does on some population
    # hearts): the plain map pins the error there; the refinement moves the apex region
    V, F = core.synthetic.lv_ellipsoid(a=22.0, b=20.0, c=40.0, base_height=8.0, edge_length=2.5)
    left, right, apex = core.synthetic.lv_ellipsoid_landmarks(V, F)
    d = np.linalg.norm(V - V[apex], axis=1)
    off = int(np.argmin(np.abs(d - 6.0)))
    kw = dict(ventricle="LV", voxel_size=2.0, septal=(left, right))
    src = core.build_frame(V, F, apex=apex, **kw)
    tgt = core.build_frame(V * [1.1, 0.9, 1.0], F, apex=off, **kw)
    near = d < 10.0
    plain = _err(core.transfer(V, src, tgt, return_flags=True)[0], tgt)
    refined = _err(core.transfer(V, src, tgt, return_flags=True, refine=True)[0], tgt)
    # plain 5.3 mm around the apex, refined 3.3 (4.5 with the apex pinned at the centre)
    assert refined[near].mean() < 0.7 * plain[near].mean(), (plain[near].mean(), refined[near].mean())


@pytest.fixture(scope="module")
def tapered():
    # the same mesh, its short axes scaled from 0.7 at the apex to 1.3 at the base: heights are
    # unchanged (vertex i at the same normalized height), the flat radius of vertex i is not
    V, F = core.synthetic.lv_ellipsoid(a=22.0, b=20.0, c=40.0, base_height=8.0, edge_length=2.5)
    left, right, apex = core.synthetic.lv_ellipsoid_landmarks(V, F)
    t = (V[:, 2] - V[:, 2].min()) / np.ptp(V[:, 2])
    Vt = V.copy()
    Vt[:, :2] *= (0.7 + 0.6 * t)[:, None]
    kw = dict(ventricle="LV", voxel_size=2.0, septal=(left, right), apex=apex)
    return core.build_frame(V, F, **kw), core.build_frame(Vt, F, **kw)


def test_height_remap_gives_corresponding_heights_the_same_radius(tapered):
    src, tgt = tapered
    X = core.frame.align.radial_warp(src.flat_uv, src.radial_exponent, src.centre)
    g = R.height_remap(src, tgt, X)
    n = len(src.vertices)
    r_t = np.linalg.norm(tgt.surface_uv, axis=1)
    r_plain = np.linalg.norm(X[:n], axis=1)
    r_remap = np.linalg.norm(g(X[:n]), axis=1)
    # radius of vertex i against its counterpart's: 0.018 plain, 0.0019 remapped
    assert np.abs(r_remap - r_t).mean() < 0.2 * np.abs(r_plain - r_t).mean()
    rim = core.correspond.flatwarp_coarse.rim_point("LV", np.linspace(0, 1, 33))
    assert np.array_equal(g(rim), rim)                               # the rim stays on the rim
    assert np.array_equal(g(np.zeros((1, 2))), np.zeros((1, 2)))     # and the centre at the centre
    r = np.linspace(0, 1, 2001)[:, None] * [1.0, 0.0]
    assert np.all(np.diff(g(r)[:, 0]) > 0)                           # monotone: no ring collapses


def test_refine_heights_is_fold_free_invertible_exact_and_cached_apart(tapered):
    src, tgt = tapered
    P = src.vertices
    plain = _err(core.transfer(P, src, tgt, return_flags=True)[0], tgt).mean()
    surf = _err(core.transfer(P, src, tgt, return_flags=True, refine=True)[0], tgt).mean()
    heights = _err(core.transfer(P, src, tgt, return_flags=True, refine="heights")[0], tgt).mean()
    assert heights < surf < plain, (plain, surf, heights)           # 1.40, 1.33, 1.29 mm
    w = core.refine_warp(src, tgt, heights=True)
    assert w is not core.refine_warp(src, tgt) and w is core.refine_warp(src, tgt, heights=True)
    assert len(w.folded_triangles(src.surface_uv, src.faces)) == 0
    q = np.vstack([src.surface_uv, np.random.default_rng(2).uniform(-0.7, 0.7, (5000, 2))])
    assert np.abs(w.inverse(w(q)) - q).max() < 1e-9
    lm = src.landmarks
    cand = np.setdiff1d(np.arange(len(P)), np.concatenate([src.boundary, [lm.apex]]))
    pick = cand[np.linspace(0, len(cand) - 1, 5).astype(int)]
    wp = core.refine_warp(src, tgt, landmarks=np.column_stack([pick, pick]), heights=True)
    assert np.abs(wp(src.surface_uv[pick]) - tgt.surface_uv[pick]).max() < 1e-12
    assert len(wp.folded_triangles(src.surface_uv, src.faces)) == 0
    seq = core.transfer_sequence(P[:50], src, [tgt], refine="heights")     # passed on unchanged
    assert np.array_equal(seq.positions[0], core.transfer(P[:50], src, tgt, refine="heights"))


def test_refine_heights_refusals(hearts):
    src, tgt = hearts
    with pytest.raises(InputError, match="refine must be"):
        core.transfer(src.vertices[:3], src, tgt, refine="height")
    P = src.vertices[:20]
    same = core.transfer(P, src, tgt, refine=True)
    assert np.array_equal(core.transfer(P, src, tgt, refine=np.True_), same)   # numpy's bool too
    rv_like = type("F", (), {"ventricle": "RV", "openings": []})()
    with pytest.raises(InputError, match="LV"):
        core.refine_warp(rv_like, rv_like, heights=True)
