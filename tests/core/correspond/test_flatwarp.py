"""Landmark warps of the flat domain (core.correspond.flatwarp): exact, invertible, fold-free, refusals."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

import core
from core import constants as C
from core.correspond.flatwarp import on_rim, rim_parameter, rim_point
from core.errors import InputError

CENTRE = {"LV": C.LV_APEX_UV, "RV": C.RV_CENTER_UV}


def _inside(v, n, seed=0, rmax=0.9):
    rng = np.random.default_rng(seed)
    c = CENTRE[v]
    out = []
    while len(out) < n:
        p = c + rng.uniform(-1, 1, 2)
        d = p - c
        if np.linalg.norm(d) < rmax and (v == "LV" or d[0] > 0.1):
            apex = C.RV_APEX_UV if v == "RV" else C.LV_APEX_UV
            if all(np.linalg.norm(p - q) > 0.15 for q in out) and np.linalg.norm(p - apex) > 0.1:
                out.append(p)
    return np.array(out)


def _domain_mesh(v, h=0.03):
    """A fine triangulation of the domain: a lattice plus rim points on the exact edge."""
    c = CENTRE[v]
    g = np.stack(np.meshgrid(np.arange(-1, 1 + h, h), np.arange(-1, 1 + h, h)), -1).reshape(-1, 2) + c
    r = np.linalg.norm(g - c, axis=1)
    keep = r < 1 - h / 2
    if v == "RV":
        keep &= g[:, 0] > c[0] + h / 2
    s = np.linspace(0, 1, 400, endpoint=False)
    X = np.vstack([rim_point(v, s), g[keep]])
    return X, Delaunay(X).simplices


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_pairs_land_exactly_and_inverse_undoes(v):
    P = _inside(v, 8)
    Q = P + np.random.default_rng(1).normal(0, 0.03, P.shape)
    w = core.landmark_warp(v, P, Q)
    np.testing.assert_allclose(w(P), Q, atol=1e-12)
    X, _ = _domain_mesh(v)
    np.testing.assert_allclose(w.inverse(w(X)), X, atol=1e-12)
    np.testing.assert_allclose(w.inverse(Q), P, atol=1e-12)


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_rim_maps_onto_rim_and_domain_onto_itself(v):
    w = core.landmark_warp(v, _inside(v, 6), _inside(v, 6) + 0.02)
    s = np.linspace(0, 1, 997, endpoint=False)
    B = rim_point(v, s)
    assert on_rim(v, w(B), tol=1e-12).all()
    X, _ = _domain_mesh(v)
    Y = w(X)
    assert np.linalg.norm(Y - CENTRE[v], axis=1).max() <= 1 + 1e-12
    if v == "RV":
        assert Y[:, 0].min() >= C.RV_CENTER_UV[0] - 1e-12


def test_rim_pairs_slide_along_the_rim():
    a = np.array([0.3, 2.0, 4.0])
    b = a + np.array([0.05, -0.08, 0.02])
    P = np.vstack([np.c_[np.cos(a), np.sin(a)], [[0.3, 0.2]]])
    Q = np.vstack([np.c_[np.cos(b), np.sin(b)], [[0.35, 0.15]]])
    w = core.landmark_warp("LV", P, Q)
    np.testing.assert_allclose(w(P), Q, atol=1e-12)
    s = np.linspace(0, 1, 500, endpoint=False)
    t = rim_parameter("LV", w(rim_point("LV", s)))
    gaps = np.mod(np.diff(np.append(t, t[0])), 1.0)
    assert np.all(gaps > 0) and abs(gaps.sum() - 1) < 1e-9          # monotone, once round


@pytest.mark.parametrize("v", ["LV", "RV"])
def test_mesh_warp_folds_no_triangle(v):
    X, T = _domain_mesh(v)
    rng = np.random.default_rng(3)
    idx = rng.choice(np.flatnonzero(~on_rim(v, X)), 10, replace=False)
    P = X[idx]
    Q = P + rng.normal(0, 0.04, P.shape)
    Q = CENTRE[v] + (Q - CENTRE[v]) * np.minimum(1, 0.9 / np.linalg.norm(Q - CENTRE[v], axis=1))[:, None]
    if v == "RV":
        Q[:, 0] = np.maximum(Q[:, 0], C.RV_CENTER_UV[0] + 0.05)
    try:
        w = core.landmark_warp(v, P, Q, mesh=(X, T))
    except InputError as exc:                       # random pairs may cross: then it says so
        assert "cross" in str(exc)
        pytest.skip("random pairs crossed")
    assert len(w.folded_triangles(X, T)) == 0
    np.testing.assert_allclose(w(P), Q, atol=1e-12)
    np.testing.assert_allclose(w.inverse(w(X)), X, atol=1e-10)


def test_landmark_moving_along_the_rim_close_to_it_keeps_the_mesh_unfolded():
    """A landmark near the rim sliding far along it: the rim follows, nothing folds."""
    X, T = _domain_mesh("LV")
    i = int(np.argmin(np.linalg.norm(X - [-0.95, 0.1], axis=1)))
    P = X[[i]]
    Q = np.array([[-0.985, -0.06]])
    w = core.landmark_warp("LV", P, Q, mesh=(X, T))
    assert len(w.folded_triangles(X, T)) == 0
    np.testing.assert_allclose(w(P), Q, atol=1e-12)


def test_no_pairs_is_the_identity():
    X, _ = _domain_mesh("LV")
    w = core.landmark_warp("LV", np.zeros((0, 2)), np.zeros((0, 2)))
    np.testing.assert_allclose(w(X), X, atol=1e-14)


def test_mirrored_pairs_are_refused_naming_them():
    P = np.array([[0.3, 0.0], [0.6, 0.1], [0.45, 0.4]])
    Q = P[[1, 0, 2]]                                  # first two swapped: a mirror image
    with pytest.raises(InputError, match=r"landmark pairs .*a.*b.*cross"):
        core.landmark_warp("LV", P, Q, names=["a", "b", "c"])


def test_two_swapped_pairs_are_refused():
    P = np.array([[0.3, 0.3], [-0.3, -0.3]])
    with pytest.raises(InputError, match=r"(cross|meet)"):
        core.landmark_warp("LV", P, P[::-1].copy(), names=["p", "q"])


def test_rim_pairs_out_of_order_are_refused_naming_them():
    a = np.array([0.5, 1.0, 2.0])
    b = np.array([1.0, 0.5, 2.0])                     # the first two swap along the rim
    with pytest.raises(InputError, match=r"pairs x and y on the base rim cross"):
        core.landmark_warp("LV", np.c_[np.cos(a), np.sin(a)], np.c_[np.cos(b), np.sin(b)],
                           names=["x", "y", "z"])


def test_rv_septal_edge_point_cannot_go_to_the_free_wall():
    P = np.array([[1.25, 0.2]])                       # on the straight (septal) edge
    Q = np.array([[1.25 + np.cos(0.3), np.sin(0.3)]])  # on the semicircle
    with pytest.raises(InputError, match="septal-edge"):
        core.landmark_warp("RV", P, Q)


@pytest.mark.parametrize("P,Q,msg", [
    ([[1.0, 0.0]], [[0.5, 0.0]], "rim point can only correspond to a rim point"),
    ([[0.2, 0.2], [0.2, 0.2]], [[0.1, 0.1], [0.3, 0.3]], "coincide"),
    ([[0.0, 0.0]], [[0.1, 0.0]], "moves the apex"),
    ([[1.5, 0.0]], [[0.5, 0.0]], "outside the planar"),
    ([[0.1, np.nan]], [[0.1, 0.0]], "finite"),
])
def test_bad_pairs_are_refused(P, Q, msg):
    with pytest.raises(InputError, match=msg):
        core.landmark_warp("LV", np.array(P, float), np.array(Q, float))


def test_mesh_without_the_landmark_vertex_is_refused():
    X, T = _domain_mesh("LV")
    with pytest.raises(InputError, match="not a vertex of the flat mesh"):
        core.landmark_warp("LV", np.array([[0.1234567, 0.2]]), np.array([[0.12, 0.21]]), mesh=(X, T))


def test_mesh_with_a_hole_keeps_the_coarse_warp():
    X, T = _domain_mesh("LV")
    hole = np.linalg.norm(X[T].mean(axis=1) - [0.4, 0.0], axis=1) < 0.08
    P, Q = np.array([[-0.3, 0.2]]), np.array([[-0.25, 0.22]])
    i = int(np.argmin(np.linalg.norm(X - P, axis=1)))
    w = core.landmark_warp("LV", X[[i]], Q, mesh=(X, T[~hole]))
    assert "holes" in " ".join(w.notes)
    np.testing.assert_allclose(w(X[[i]]), Q, atol=1e-12)
    np.testing.assert_allclose(w.inverse(w(X)), X, atol=1e-12)
