"""Septal Left / Right: the convention's check on the embedded heart, a mirrored copy of it, and
the shared biv-me heart with its outflow openings (which tell a mirrored surface by name).
A swapped pair is reported (a warning naming Swap Septal), not refused: see orientation.py."""

import os

import numpy as np
import pytest

import core
from core.frame.orientation import outflow_side, septal_angle

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "data")
MIRROR = np.diag([-1.0, 1.0, 1.0])


def _settings(v):
    return core.FrameSettings(ventricle=v)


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
    d = os.path.join(DATA, "bivme_patient1")
    out = {}
    for v in ("LV", "RV"):
        V, F = core.read_mesh(os.path.join(d, f"patient1_{v}_ENDOCARDIAL_000.obj"))[:2]
        out[v] = core.prepare_surface(V, F)[:2]              # outflow openings kept
    i, j, _ = core.propose_rv_insertions(*out["LV"], *out["RV"])
    left, right, _ = core.lv_septal_from_rv(*out["LV"], out["RV"][0][[i, j]])
    return {"LV": (*out["LV"], (left, right)), "RV": (*out["RV"], (i, j))}


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_embedded_heart_accepted_swapped_refused(cobiveco, v):
    V, F, pair = cobiveco[v]
    fi = core.check_frame_inputs(V, F, pair, settings=_settings(v))
    assert not fi.warnings
    assert septal_angle(fi) * (1 if v == "LV" else -1) > 60          # well inside the rule
    (w,) = core.check_frame_inputs(V, F, pair[::-1], settings=_settings(v)).warnings
    assert "septal landmarks look swapped" in w and "swap them" in w
    assert w.fix == "swap_septal" and "unless the mesh is mirrored" in w


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_mirrored_embedded_heart(cobiveco, v):
    V, F, pair = cobiveco[v]
    Vm = V @ MIRROR
    # the anatomically same insertions on the mirror image turn the other way: refused, naming
    # both causes (without an outflow opening a mirror image cannot be told from a swap)
    (w,) = core.check_frame_inputs(Vm, F, pair, settings=_settings(v)).warnings
    assert "swapped" in w and "unless the mesh is mirrored" in w
    fi = core.check_frame_inputs(Vm, F, pair[::-1], settings=_settings(v))
    assert any("cannot show whether its coordinates are mirrored" in n for n in fi.notes)


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_outflow_opening_tells_a_mirrored_surface(bivme, v):
    V, F, pair = bivme[v]
    fi = core.check_frame_inputs(V, F, pair, settings=_settings(v))
    side = outflow_side(fi)
    assert abs(side) > 10 * core.constants.OUTFLOW_SIDE_MIN_REL
    assert any("septal order checked" in n for n in fi.notes) and not fi.warnings
    (w,) = core.check_frame_inputs(V, F, pair[::-1], settings=_settings(v)).warnings
    assert "swapped" in w and "unless" not in w                     # the opening rules out a mirror
    for p in (pair, pair[::-1]):
        (w,) = core.check_frame_inputs(V @ MIRROR, F, p, settings=_settings(v)).warnings
        assert "looks mirrored" in w and w.fix == "mirror"


def test_nearly_opposite_pair_is_reported_not_refused():
    V, F = core.synthetic.hemisphere(20.0, 2.0)
    loop = core.boundary_loops(F)[0]
    k = len(loop) // 2
    fi = core.check_frame_inputs(V, F, (int(loop[0]), int(loop[k])))
    assert [n.fix for n in fi.warnings] == ["septal"] and "cannot be told" in fi.warnings[0]


def test_synthetic_landmarks_follow_the_convention():
    for make, marks, v in ((core.synthetic.lv_ellipsoid, core.synthetic.lv_ellipsoid_landmarks, "LV"),
                           (core.synthetic.rv_crescent, core.synthetic.rv_crescent_landmarks, "RV")):
        V, F = make()[:2]
        core.check_frame_inputs(V, F, marks(V, F)[:2], settings=_settings(v))
    V, F = core.synthetic.hemisphere(20.0, 2.0)
    for v in ("LV", "RV"):
        core.check_frame_inputs(V, F, core.synthetic.hemisphere_landmarks(V, F, v)[:2], settings=_settings(v))
