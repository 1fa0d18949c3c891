"""Landmark-steered transfer, named landmarks on frames, consistent base cuts (issue 13).

Frames of the biv-me patient (frames 000 and 010 share one template mesh: vertex i corresponds)
at 1 mm voxels.
"""

import os

import numpy as np
import pytest

import core
from core.errors import InputError

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "data", "bivme_patient1")
REPAIR = ("merge_duplicate_vertices", "make_winding_consistent")


def _surface(ventricle, frame, **rule):
    """Repaired, cut surface and the template index of each of its vertices (-1: new on the cut)."""
    V, F = core.read_mesh(os.path.join(DATA, f"patient1_{ventricle}_ENDOCARDIAL_{frame}.obj"))
    V1, F1, log = core.repair_surface(V, F, steps=REPAIR)
    t1 = np.full(len(V1), -1)
    order = np.arange(len(V))[::-1]
    t1[log.vertex_map[order]] = order
    V2, F2, info = core.cut_by_plane(V1, F1, *core.propose_base_plane(V1, F1, **rule))
    t2 = np.full(len(V2), -1)
    kept = info.vertex_map >= 0
    t2[info.vertex_map[kept]] = t1[kept]
    t2[info.new_vertices] = -1
    return V2, F2, t2


@pytest.fixture(scope="module")
def hearts():
    out = {}
    for fr in ("000", "010"):
        lv = _surface("LV", fr, rule="fraction", fraction=0.75)
        rv = _surface("RV", fr, rule="fraction", fraction=0.7)
        i, j, _ = core.propose_rv_insertions(lv[0], lv[1], rv[0], rv[1])
        left, right, _ = core.lv_septal_from_rv(lv[0], lv[1], rv[0][[i, j]])
        out[fr, "LV"] = (core.build_frame(lv[0], lv[1], "LV", septal=(left, right), voxel_size=1.0), lv[2])
        out[fr, "RV"] = (core.build_frame(rv[0], rv[1], "RV", septal=(i, j), voxel_size=1.0), rv[2])
    return out


def _pairs(src, ts, tgt, tt, k, rim=False):
    """k pairs of corresponding vertices spread over S (interior to both, or on both rims)."""
    pos = {int(t): i for i, t in enumerate(tt) if t >= 0}
    bs, bt = set(src.boundary.tolist()), set(tgt.boundary.tolist())
    cand = [i for i, t in enumerate(ts) if t >= 0 and t in pos and ((i in bs) == rim == (pos[t] in bt))]
    cand = np.array(cand)
    d = np.linalg.norm(src.vertices[cand] - src.vertices[src.landmarks.apex], axis=1)
    pick = []
    for _ in range(k):
        j = int(np.argmax(d))
        pick.append(cand[j])
        d = np.minimum(d, np.linalg.norm(src.vertices[cand] - src.vertices[cand[j]], axis=1))
    return np.array([[i, pos[ts[i]]] for i in pick])


def _errors(src, ts, tgt, tt, landmarks, skip=()):
    pos = {int(t): i for i, t in enumerate(tt) if t >= 0}
    meas = [i for i, t in enumerate(ts) if t >= 0 and t in pos and i not in set(skip)]
    moved = core.transfer(src.vertices[meas], src, tgt, landmarks=landmarks, return_flags=True)[0]
    return np.linalg.norm(moved - tgt.vertices[[pos[ts[i]] for i in meas]], axis=1)


def _old_transfer(P, src, tgt):
    """transfer() as it was before landmarks existed (the reference for bit-identity)."""
    coords, f1 = src.forward(P, return_flags=True)
    moved, f2 = tgt.inverse(np.nan_to_num(coords, nan=0.0), return_flags=True)
    moved[~np.all(np.isfinite(coords), axis=1)] = np.nan
    return moved, f1 | f2


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_no_landmarks_is_bit_identical_to_the_plain_transfer(hearts, v):
    (src, _), (tgt, _) = hearts["000", v], hearts["010", v]
    rng = np.random.default_rng(0)
    P = np.vstack([src.vertices, src.vertices[:200] + rng.normal(0, 1.5, (200, 3)), [[np.nan, 0, 0]]])
    ref, ref_flags = _old_transfer(P, src, tgt)
    for out, flags in (core.transfer(P, src, tgt, return_flags=True),
                       core.transfer(P, src, tgt, landmarks=None, return_flags=True)):
        assert np.array_equal(out, ref, equal_nan=True)
        assert np.array_equal(flags, ref_flags)


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_pairs_land_exactly_and_nothing_folds(hearts, v):
    (src, ts), (tgt, tt) = hearts["000", v], hearts["010", v]
    pairs = np.vstack([_pairs(src, ts, tgt, tt, 12), _pairs(src, ts, tgt, tt, 2, rim=True)])
    moved = core.transfer(src.vertices[pairs[:, 0]], src, tgt, landmarks=pairs, return_flags=True)[0]
    assert np.linalg.norm(moved - tgt.vertices[pairs[:, 1]], axis=1).max() < 1e-6
    w = core.correspondence_warp(src, tgt, pairs)
    assert len(w.folded_triangles(src.surface_uv, src.faces)) == 0
    if v == "LV":                                    # the septal landmarks are paired too
        ls, lt = src.landmarks, tgt.landmarks
        m = core.transfer(src.vertices[[ls.left, ls.right]], src, tgt, landmarks=pairs, return_flags=True)[0]
        assert np.linalg.norm(m - tgt.vertices[[lt.left, lt.right]], axis=1).max() < 1e-6


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_pairs_bring_points_closer_to_their_counterparts(hearts, v):
    (src, ts), (tgt, tt) = hearts["000", v], hearts["010", v]
    pairs = _pairs(src, ts, tgt, tt, 16)
    means = [_errors(src, ts, tgt, tt, None if k == 0 else pairs[:k], skip=pairs[:, 0]).mean()
             for k in (0, 4, 8, 16)]
    assert all(b <= a for a, b in zip(means, means[1:])), means
    assert means[3] < 0.6 * means[0]


def test_crossing_pairs_are_refused_naming_them(hearts):
    (src, ts), (tgt, tt) = hearts["000", "LV"], hearts["010", "LV"]
    p = _pairs(src, ts, tgt, tt, 4)
    bad = p.copy()
    bad[[0, 1], 1] = p[[1, 0], 1]                     # pairs 0 and 1 swap their targets
    with pytest.raises(InputError, match=r"landmark pairs .*0 \(.*1 \(.*(cross|meet)"):
        core.transfer(src.vertices[:5], src, tgt, landmarks=bad)


@pytest.mark.parametrize("pairs,msg", [
    (np.array([[0, 1, 2]]), r"\(k, 2\) array"),
    (np.array([[0.5, 1.0]]), "integers"),
    (np.array([[10 ** 7, 1]]), "not a vertex of the source"),
    (np.array([[-1, 1]]), "not a vertex of the source"),
    ("all", "or 'named'"),
])
def test_bad_landmark_arrays_are_refused(hearts, pairs, msg):
    (src, _), (tgt, _) = hearts["000", "LV"], hearts["010", "LV"]
    with pytest.raises(InputError, match=msg):
        core.transfer(src.vertices[:3], src, tgt, landmarks=pairs)


def test_shared_vertex_and_rim_mismatch_are_refused(hearts):
    (src, ts), (tgt, tt) = hearts["000", "LV"], hearts["010", "LV"]
    p = _pairs(src, ts, tgt, tt, 2)
    with pytest.raises(InputError, match="share the source vertex"):
        core.landmark_pairs(src, tgt, np.array([[p[0, 0], p[0, 1]], [p[0, 0], p[1, 1]]]))
    rim_t = int(tgt.boundary[0])
    with pytest.raises(InputError, match="rim point can only correspond to a rim point"):
        core.transfer(src.vertices[:3], src, tgt, landmarks=np.array([[p[0, 0], rim_t]]))


def test_named_landmarks_are_saved_and_used_by_transfer(hearts, tmp_path):
    (src, ts), (tgt, tt) = hearts["000", "LV"], hearts["010", "LV"]
    p = _pairs(src, ts, tgt, tt, 3)
    names = ["papillary anterior", "papillary posterior", "anterior mark"]
    src.named_landmarks = dict(zip(names, p[:, 0].tolist()))
    tgt.named_landmarks = {n: int(j) for n, j in zip(names[::-1], p[::-1, 1])}   # other order
    tgt.named_landmarks["only on the target"] = 7
    path = os.path.join(tmp_path, "src.npz")
    src.save(path)
    loaded = core.load_frame(path)
    assert loaded.named_landmarks == src.named_landmarks
    P = src.vertices[::7]
    a = core.transfer(P, loaded, tgt, landmarks="named", return_flags=True)[0]
    b = core.transfer(P, src, tgt, landmarks=p, return_flags=True)[0]
    np.testing.assert_allclose(a, b, atol=1e-12)
    tgt.named_landmarks = {"elsewhere": 3}
    with pytest.raises(InputError, match="share no landmark name"):
        core.transfer(P, src, tgt, landmarks="named")


def test_build_frame_checks_named_landmarks():
    V, F = core.synthetic.hemisphere(30.0, 3.0)
    il, ir, ap = core.synthetic.hemisphere_landmarks(V, F)
    with pytest.raises(InputError, match="'pm' is vertex"):
        core.build_frame(V, F, "LV", (il, ir), voxel_size=2.0, named_landmarks={"pm": len(V)})
    with pytest.raises(InputError, match="non-empty string"):
        core.build_frame(V, F, "LV", (il, ir), voxel_size=2.0, named_landmarks={3: 1})


# --- consistent base cuts ------------------------------------------------------------------------

def _lv(frame="000"):
    V, F = core.read_mesh(os.path.join(DATA, f"patient1_LV_ENDOCARDIAL_{frame}.obj"))
    return V, F


def _axis(V, F):
    loops = core.boundary_loops(F)
    centre = V[np.concatenate(loops)].mean(axis=0)
    used = np.unique(F)
    apex = V[used[np.argmax(np.linalg.norm(V[used] - centre, axis=1))]]
    return apex, centre


@pytest.mark.parametrize("frame", ["000", "005", "010"])
def test_fraction_rule_cuts_at_that_fraction_of_the_apex_to_annulus_distance(frame):
    V, F = _lv(frame)
    apex, centre = _axis(V, F)
    origin, normal = core.propose_base_plane(V, F, rule="fraction", fraction=0.7)
    L = np.linalg.norm(centre - apex)
    np.testing.assert_allclose(normal, (centre - apex) / L, atol=1e-12)
    np.testing.assert_allclose((origin - apex) @ normal, 0.7 * L, rtol=1e-12)
    o2, _ = core.propose_base_plane(V, F, rule="annulus", depth=25.0)
    np.testing.assert_allclose((centre - o2) @ normal, 25.0, rtol=1e-12)
    o3, _ = core.propose_base_plane(V, F)                       # default rule unchanged
    low = min(((V[lp] - apex) @ normal).min() for lp in core.boundary_loops(F))
    np.testing.assert_allclose((o3 - apex) @ normal, low - 2.0, rtol=1e-12)


def test_consistent_rules_refuse_crossing_a_valve_ring_and_say_what_fits():
    V, F = _lv("010")
    with pytest.raises(InputError, match=r"crosses a valve ring .* use fraction <= 0\.8"):
        core.propose_base_plane(V, F, rule="fraction", fraction=0.95)
    with pytest.raises(InputError, match=r"crosses a valve ring .* use depth >= "):
        core.propose_base_plane(V, F, rule="annulus", depth=1.0)
    with pytest.raises(InputError, match="rule must be"):
        core.propose_base_plane(V, F, rule="middle")
    with pytest.raises(InputError, match=r"fraction must be a number in \(0, 1\)"):
        core.propose_base_plane(V, F, rule="fraction", fraction=1.5)


def test_study_reference_puts_named_landmarks_at_the_same_place_on_every_heart(hearts):
    (a, ta), (b, tb) = hearts["000", "LV"], hearts["010", "LV"]
    p = _pairs(a, ta, b, tb, 6)
    names = [f"mark {k}" for k in range(len(p))]
    a.named_landmarks = dict(zip(names, p[:, 0].tolist()))
    b.named_landmarks = dict(zip(names, p[:, 1].tolist()))
    ref = core.landmark_reference([a, b])
    assert sorted(ref) == sorted(names)
    wa, wb = core.reference_warp(a, ref), core.reference_warp(b, ref)
    for f, w, col in ((a, wa, 0), (b, wb, 1)):
        np.testing.assert_allclose(w(f.surface_uv[p[:, col]]), np.array([ref[n] for n in names]),
                                   atol=1e-12)
        np.testing.assert_allclose(w.inverse(w(f.surface_uv)), f.surface_uv, atol=1e-10)
        assert len(w.folded_triangles(f.surface_uv, f.faces)) == 0
        sept = [f.landmarks.left, f.landmarks.right]
        np.testing.assert_allclose(w(f.surface_uv[sept]), f.surface_uv[sept], atol=1e-12)
    # through the study reference: a's landmark vertices land on b's
    c = a.forward(a.vertices[p[:, 0]], return_flags=True)[0]
    c[:, :2] = wb.inverse(wa(c[:, :2]))
    moved = b.inverse(c, return_flags=True)[0]
    assert np.linalg.norm(moved - b.vertices[p[:, 1]], axis=1).max() < 1e-6
    b.named_landmarks = {}
    with pytest.raises(InputError, match="not named on frame 1"):
        core.landmark_reference([a, b], names=names)
    with pytest.raises(InputError, match="carries none of the reference landmarks"):
        core.reference_warp(b, ref)
