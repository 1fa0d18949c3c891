"""Septal Left / Right: the convention's check on the embedded heart, a mirrored copy of it, and
the shared biv-me heart with its outflow openings (which tell a mirrored surface by name).

A swapped pair is refused (InputError, fix ``swap_septal``) and swapping it is accepted; a mirror
image with an outflow opening is refused as mirrored (fix ``mirror``) whatever the order; without
one the refusal names both causes; a pair nearly opposite, which the geometry cannot tell, is a
warning. The automatic landmarks always follow the convention (see orientation.py)."""

import os

import numpy as np
import pytest

import core
from core import InputError
from core.frame.orientation import outflow_side, septal_angle, septal_order

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "data")
MIRROR = np.diag([-1.0, 1.0, 1.0])


def _settings(v):
    return core.FrameSettings(ventricle=v)


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))                # proper: det +1


def _refused(V, F, pair, v, **kw):
    with pytest.raises(InputError) as e:
        core.check_frame_inputs(V, F, pair, settings=_settings(v), **kw)
    return e.value


@pytest.fixture(scope="module")
def cobiveco():
    """The embedded LV and RV with the automatic landmarks (RV insertions, LV from them)."""
    d = os.path.join(DATA, "cobiveco_geo2")
    VL, FL = core.read_mesh(os.path.join(d, "heart_endo_lv.ply"))[:2]
    VR, FR = core.read_mesh(os.path.join(d, "heart_endo_rv.ply"))[:2]
    i, j, _ = core.propose_rv_insertions(VL, FL, VR, FR)
    left, right, _ = core.lv_septal_from_rv(VL, FL, VR[[i, j]])
    return {"LV": (VL, FL, (left, right)), "RV": (VR, FR, (i, j))}


@pytest.fixture(scope="module")
def bivme():
    """The shared biv-me heart, frames 000 / 005 / 010, prepared with its outflow openings kept."""
    d = os.path.join(DATA, "bivme_patient1")
    out = {}
    for k in ("000", "005", "010"):
        S = {}
        for v in ("LV", "RV"):
            V, F = core.read_mesh(os.path.join(d, f"patient1_{v}_ENDOCARDIAL_{k}.obj"))[:2]
            S[v] = core.prepare_surface(V, F)[:2]
        i, j, _ = core.propose_rv_insertions(*S["LV"], *S["RV"])
        left, right, _ = core.lv_septal_from_rv(*S["LV"], S["RV"][0][[i, j]])
        out[k] = {"LV": (*S["LV"], (left, right)), "RV": (*S["RV"], (i, j))}
    return out


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_embedded_heart_accepted_swapped_refused(cobiveco, v):
    V, F, pair = cobiveco[v]
    fi = core.check_frame_inputs(V, F, pair, settings=_settings(v))
    assert not fi.warnings and any("septal order checked" in n for n in fi.notes)
    assert septal_angle(fi) * (1 if v == "LV" else -1) > 60          # well inside the rule
    e = _refused(V, F, pair[::-1], v)
    assert "septal landmarks are swapped" in e.text and "swap them" in e.text
    assert e.fix == "swap_septal" and "unless the mesh is mirrored" in e.text
    with pytest.raises(InputError, match="swapped"):                 # build_frame runs that check
        core.build_frame(V, F, v, pair[::-1], voxel_size=3.0)


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_mirrored_embedded_heart(cobiveco, v):
    V, F, pair = cobiveco[v]
    Vm = V @ MIRROR
    # the anatomically same insertions on the mirror image turn the other way: refused, naming
    # both causes (without an outflow opening a mirror image cannot be told from a swap)
    e = _refused(Vm, F, pair, v)
    assert e.fix == "swap_septal" and "swapped" in e.text and "unless the mesh is mirrored" in e.text
    fi = core.check_frame_inputs(Vm, F, pair[::-1], settings=_settings(v))
    assert not fi.warnings and any("cannot show whether its coordinates are mirrored" in n for n in fi.notes)


@pytest.mark.parametrize("k", ["000", "005", "010"])
@pytest.mark.parametrize("v", ["LV", "RV"])
def test_outflow_opening_tells_a_mirrored_surface(bivme, v, k):
    V, F, pair = bivme[k][v]
    fi = core.check_frame_inputs(V, F, pair, settings=_settings(v))
    side = outflow_side(fi)
    assert abs(side) > 10 * core.constants.OUTFLOW_SIDE_MIN_REL
    assert any("septal order checked" in n for n in fi.notes) and not fi.warnings
    e = _refused(V, F, pair[::-1], v)
    assert e.fix == "swap_septal" and "swapped" in e.text and "unless" not in e.text  # no mirror
    for p in (pair, pair[::-1]):
        e = _refused(V @ MIRROR, F, p, v)
        assert "looks mirrored" in e.text and e.fix == "mirror"
    with pytest.raises(InputError, match="looks mirrored"):
        core.build_frame(V @ MIRROR, F, v, pair, voxel_size=3.0)


def test_the_verdict_does_not_depend_on_position_or_rotation(bivme):
    for v in ("LV", "RV"):
        V, F, pair = bivme["000"][v]
        for seed in range(4):
            W = V @ _rotation(seed).T + [30.0 * seed, -12.0, 7.0]
            core.check_frame_inputs(W, F, pair, settings=_settings(v))
            assert _refused(W, F, pair[::-1], v).fix == "swap_septal"
            assert _refused(W @ MIRROR, F, pair, v).fix == "mirror"


def test_nearly_opposite_pair_is_reported_not_refused():
    V, F = core.synthetic.hemisphere(20.0, 2.0)
    loop = core.boundary_loops(F)[0]
    k = len(loop) // 2
    for pair in ((int(loop[0]), int(loop[k])), (int(loop[k]), int(loop[0]))):
        fi = core.check_frame_inputs(V, F, pair, apex=0)
        assert [n.fix for n in fi.warnings] == ["septal"] and "cannot be told" in fi.warnings[0]



def test_the_rv_septal_arc_named_by_septal_vertex(cobiveco):
    """For the RV the check measures the arc build_frame flattens as the septum: the shorter one
    (by length), or the one holding septal_vertex."""
    V, F, (i, j) = cobiveco["RV"]
    loop = core.check_frame_inputs(V, F, (i, j), settings=_settings("RV")).loop
    b = len(loop)
    ki, kj = (int(np.flatnonzero(loop == x)[0]) for x in (i, j))
    arcs = [loop[(ki + np.arange((kj - ki) % b + 1)) % b], loop[(kj + np.arange((ki - kj) % b + 1)) % b]]
    lengths = [np.linalg.norm(np.diff(V[a], axis=0), axis=1).sum() for a in arcs]
    short, long_ = (arcs[0], arcs[1]) if lengths[0] <= lengths[1] else (arcs[1], arcs[0])
    assert min(lengths) < 0.4 * sum(lengths)
    fi = core.check_frame_inputs(V, F, (i, j), settings=_settings("RV"), septal_vertex=int(short[3]))
    assert not fi.warnings
    e = _refused(V, F, (i, j), "RV", septal_vertex=int(long_[len(long_) // 2]))
    assert e.fix == "swap_septal"
    fi = core.check_frame_inputs(V, F, (j, i), settings=_settings("RV"), septal_vertex=int(long_[5]))
    assert not fi.warnings
    with pytest.raises(InputError, match="septal-arc vertex .* is not on the base loop"):
        core.check_frame_inputs(V, F, (i, j), settings=_settings("RV"), septal_vertex=int(fi.apex))
    with pytest.raises(InputError, match="septal_vertex must be a vertex index"):
        core.check_frame_inputs(V, F, (i, j), settings=_settings("RV"), septal_vertex=1.5)


def test_synthetic_landmarks_follow_the_convention():
    V, F = core.synthetic.lv_ellipsoid()[:2]
    l, r, ap = core.synthetic.lv_ellipsoid_landmarks(V, F)
    assert not core.check_frame_inputs(V, F, (l, r), ap, settings=_settings("LV")).warnings
    assert _refused(V, F, (r, l), "LV").fix == "swap_septal"
    V, F = core.synthetic.hemisphere(20.0, 2.0)
    for v in ("LV", "RV"):
        l, r, ap = core.synthetic.hemisphere_landmarks(V, F, v)
        assert not core.check_frame_inputs(V, F, (l, r), ap, settings=_settings(v)).warnings
        assert _refused(V, F, (r, l), v).fix == "swap_septal"
    # the synthetic crescent's insertions sit at its two tips: its two arcs are within 15 degrees
    # of equal, so which one is the septum (and the order) is reported, whichever way round
    V, F = core.synthetic.rv_crescent()[:2]
    l, r, ap = core.synthetic.rv_crescent_landmarks(V, F)
    for pair in ((l, r), (r, l)):
        fi = core.check_frame_inputs(V, F, pair, ap, settings=_settings("RV"))
        assert [n.fix for n in fi.warnings] == ["septal"]


# ------------------------------------------------------------------ where the RV is known ---
def _pair_check(LV, RV):
    """propose_rv_insertions and lv_septal_from_rv on one heart -> both pairs, each checked as
    build_frame checks it (no warning)."""
    i, j, info = core.propose_rv_insertions(*LV, *RV)
    left, right, info2 = core.lv_septal_from_rv(*LV, RV[0][[i, j]])
    for (V, F), pair, v in ((RV, (i, j), "RV"), (LV, (left, right), "LV")):
        fi = core.check_frame_inputs(V, F, pair, settings=_settings(v))
        assert not fi.warnings, fi.warnings
        assert septal_order(fi, v).verdict == "ok"
    assert not [n for n in info.notes + info2.notes if n.warning]
    return (i, j), (left, right)


def test_automatic_landmarks_follow_the_convention(cobiveco, bivme):
    hearts = [(cobiveco["LV"][:2], cobiveco["RV"][:2])]
    hearts += [(bivme[k]["LV"][:2], bivme[k]["RV"][:2]) for k in bivme]
    for LV, RV in hearts:
        ij, lr = _pair_check(LV, RV)
        for seed in range(3):                           # wherever the heart lies in the scanner
            R, t = _rotation(seed), np.array([-40.0, 25.0 * seed, 11.0])
            assert _pair_check((LV[0] @ R.T + t, LV[1]), (RV[0] @ R.T + t, RV[1])) == (ij, lr)


def test_automatic_landmarks_on_a_mirrored_heart(cobiveco, bivme):
    # without an outflow opening the mirror image cannot be told: the proposal follows the
    # mirrored handedness (accepted, with the note that says it cannot tell)
    LV, RV = cobiveco["LV"][:2], cobiveco["RV"][:2]
    (i, j), (left, right) = _pair_check((LV[0] @ MIRROR, LV[1]), (RV[0] @ MIRROR, RV[1]))
    assert (i, j) == cobiveco["RV"][2][::-1] and (left, right) == cobiveco["LV"][2][::-1]
    # with one, the proposal is refused as mirrored, naming the surface
    LV, RV = bivme["000"]["LV"][:2], bivme["000"]["RV"][:2]
    with pytest.raises(InputError, match="the RV surface looks mirrored") as e:
        core.propose_rv_insertions(LV[0] @ MIRROR, LV[1], RV[0] @ MIRROR, RV[1])
    assert e.value.fix == "mirror"
    i, j = bivme["000"]["RV"][2]
    with pytest.raises(InputError, match="the LV surface looks mirrored") as e:
        core.lv_septal_from_rv(LV[0] @ MIRROR, LV[1], RV[0][[j, i]] @ MIRROR)
    assert e.value.fix == "mirror"


def test_lv_septal_from_swapped_rv_landmarks_is_refused(cobiveco):
    VL, FL, _ = cobiveco["LV"]
    VR, _, (i, j) = cobiveco["RV"]
    with pytest.raises(InputError, match="RV landmarks are given right-then-left.*swap the RV's") as e:
        core.lv_septal_from_rv(VL, FL, VR[[j, i]])
    assert e.value.fix == "swap_septal"
