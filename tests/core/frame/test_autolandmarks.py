"""Tests of core.frame.autolandmarks on synthetic surfaces and the real Cobiveco LV/RV (one heart)."""

import os

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core import synthetic as syn
from core.errors import InputError
from core.frame.align import boundary_centroid
from core.frame.autolandmarks import apex_auto, landmark_sensitivity, lv_septal_from_rv, propose_rv_insertions
from core.io.meshio import read_mesh
from core.mesh.surface import boundary_loops

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "data", "cobiveco_geo2")


@pytest.fixture(scope="module")
def heart():
    LV = read_mesh(os.path.join(DATA, "heart_endo_lv.ply"))
    RV = read_mesh(os.path.join(DATA, "heart_endo_rv.ply"))
    return LV, RV


def _lateral(LVV, LVF, towards):
    loop = boundary_loops(LVF)[0]
    c = boundary_centroid(LVV, loop)
    a = c - LVV[apex_auto(LVV, LVF)]
    s = towards - c
    s -= (s @ a) / (a @ a) * a
    return np.cross(a, s)


def _azimuth(p):
    return np.degrees(np.arctan2(p[1], p[0]))


# ---------------------------------------------------------------------------- synthetic ---
def test_apex_auto_ellipsoid():
    V, F = syn.lv_ellipsoid(edge_length=3.0)
    assert apex_auto(V, F) == 0            # V[0] is the tip of the long axis


def test_lv_septal_from_rv_hits_and_misses():
    V, F = syn.hemisphere(20.0, 1.5)
    loop = set(boundary_loops(F)[0].tolist())
    rv = np.array([[40 * np.cos(np.radians(-60)), 40 * np.sin(np.radians(-60)), -2.0],
                   [40 * np.cos(np.radians(60)), 40 * np.sin(np.radians(60)), -2.0]])
    il, ir, info = lv_septal_from_rv(V, F, rv)
    assert il in loop and ir in loop and il != ir
    assert info.hit.all() and np.all(info.distances < 3.0)
    assert abs(_azimuth(V[il]) + 60) < 5 and abs(_azimuth(V[ir]) - 60) < 5
    assert not info.notes                      # order left-then-right: no note
    # rays that leave through the base opening
    il2, ir2, info2 = lv_septal_from_rv(V, F, rv + [0, 0, 10.0])
    assert not info2.hit.any() and len(info2.notes) == 2
    assert abs(_azimuth(V[il2]) + 60) < 5 and abs(_azimuth(V[ir2]) - 60) < 5
    # RV landmarks given the wrong way round are refused (build_frame would refuse the LV pair)
    with pytest.raises(InputError, match="right-then-left.*swap the RV's septal landmarks") as e:
        lv_septal_from_rv(V, F, rv[::-1])
    assert e.value.fix == "swap_septal"


def test_bad_inputs():
    V, F = syn.hemisphere(20.0, 3.0)
    with pytest.raises(InputError, match="one boundary loop"):
        apex_auto(V, F[~np.any(F == 0, axis=1)])          # a hole at the pole: two loops
    with pytest.raises(InputError, match=r"\(2, 3\)"):
        lv_septal_from_rv(V, F, np.zeros((3, 3)))
    with pytest.raises(InputError, match="same LV boundary vertex"):
        lv_septal_from_rv(V, F, np.array([[40.0, 0, -2], [41.0, 0, -2]]))
    with pytest.raises(InputError, match="from the base edge, farther than"):   # as build_frame
        landmark_sensitivity(V, F, "LV", (0, 1))
    with pytest.raises(InputError, match="ventricle"):
        loop = boundary_loops(F)[0]
        landmark_sensitivity(V, F, "XV", (loop[0], loop[5]))


def test_landmark_sensitivity_hemisphere():
    V, F = syn.hemisphere(15.0, 2.5)
    il, ir, ap = syn.hemisphere_landmarks(V, F)
    loose = landmark_sensitivity(V, F, "LV", (il, ir), ap, tol=10.0, max_steps=2)
    assert [s.name for s in loose] == ["left", "right", "apex"]
    assert all(s.steps == 2 for s in loose) and all(s.distance_mm > 0 for s in loose)
    strict = landmark_sensitivity(V, F, "LV", (il, ir), ap, tol=1e-6, max_steps=2)
    assert all(s.steps == 0 and s.distance_mm == 0 for s in strict)
    # a septal landmark moves the map; changes are reported for every step tried
    assert loose[0].changes[1] > 1e-4 and set(loose[0].changes) == {1, 2}
    assert loose[0].changes[2] >= loose[0].changes[1] * 0.5


# ---------------------------------------------------------------------------- real heart ---
def test_rv_insertions_on_cobiveco(heart):
    (LVV, LVF), (RVV, RVF) = heart
    il, ir, info = propose_rv_insertions(LVV, LVF, RVV, RVF)
    loop = boundary_loops(RVF)[0]
    assert il != ir and il in set(loop.tolist()) and ir in set(loop.tolist())
    d_loop, _ = cKDTree(LVV).query(RVV[loop])
    # both ends lie on the septal stretch: much closer to the LV than the free wall
    assert np.all(info.distances <= info.threshold) and info.threshold < np.median(d_loop)
    assert 0.1 * len(loop) < len(info.stretch) < 0.6 * len(loop)
    assert {il, ir} == {int(info.stretch[0]), int(info.stretch[-1])}
    # left / right by the documented convention
    lat = _lateral(LVV, LVF, boundary_centroid(RVV, loop))
    assert (RVV[il] - RVV[ir]) @ lat < 0


def test_lv_landmarks_from_rv_on_cobiveco(heart):
    (LVV, LVF), (RVV, RVF) = heart
    il, ir, _ = propose_rv_insertions(LVV, LVF, RVV, RVF)
    jl, jr, info = lv_septal_from_rv(LVV, LVF, RVV[[il, ir]])
    loop = boundary_loops(LVF)[0]
    assert jl != jr and jl in set(loop.tolist()) and jr in set(loop.tolist())
    # on the septal side: closer to the RV than most of the LV base
    d_loop, _ = cKDTree(RVV).query(LVV[loop])
    d_l, _ = cKDTree(RVV).query(LVV[[jl, jr]])
    assert np.all(d_l < np.percentile(d_loop, 40))
    assert np.all(info.distances < 5.0)
    lat = _lateral(LVV, LVF, RVV[[il, ir]].mean(0))
    assert (LVV[jl] - LVV[jr]) @ lat < 0


def test_sensitivity_measures_the_frames_surface_uv():
    """The map whose change is measured is exactly Frame.surface_uv (flat map + radial warp)."""
    from core.frame.align import Landmarks, align_flat_map, domain_centre, radial_warp
    from core.frame.build import build_frame
    V, F = syn.hemisphere(15.0, 2.5)
    il, ir, ap = syn.hemisphere_landmarks(V, F)
    frame = build_frame(V, F, "LV", septal=(il, ir), apex=ap, voxel_size=1.5, hemisphere_radius=3.0)
    loop = boundary_loops(F)[0]
    uv = radial_warp(align_flat_map(V, F, loop, "LV", Landmarks(il, ir, ap, False)).uv[:len(V)],
                     1.0 / 3.0, domain_centre("LV"))
    assert np.allclose(uv, frame.surface_uv, atol=1e-12)
