"""Tests of core.synthetic: exactness of the analytic shapes, validity, tubes, networks."""

import numpy as np
import pytest

from core.errors import InputError
from core.surface import validate_surface, boundary_loops
from core.synthetic import (hemisphere, hemisphere_landmarks, lv_ellipsoid,
                            lv_ellipsoid_landmarks, rv_crescent, rv_crescent_landmarks, bumpy)
from core.synthetic._mesh import _triangle_angles


@pytest.fixture(scope="module")
def hemi():
    return hemisphere(30.0, 1.0)


def test_hemisphere_exact_radius_base_and_pole(hemi):
    V, F = hemi
    assert V.dtype == np.float64 and F.dtype == np.int64
    np.testing.assert_allclose(np.linalg.norm(V, axis=1), 30.0, rtol=0, atol=1e-12)
    assert V[:, 2].max() <= 0.0
    np.testing.assert_array_equal(V[0], [0.0, 0.0, -30.0])
    (loop,) = boundary_loops(F)
    assert np.all(V[loop, 2] == 0.0)
    np.testing.assert_allclose(np.hypot(V[loop, 0], V[loop, 1]), 30.0, atol=1e-12)
    # every vertex with z == 0 is on the boundary (the boundary is the whole equator ring)
    assert set(np.flatnonzero(V[:, 2] == 0.0)) == set(loop.tolist())


def test_hemisphere_is_valid_well_shaped_and_outward(hemi):
    V, F = hemi
    rep = validate_surface(V, F)
    assert rep.is_valid_bounding_surface, rep.summary()
    assert _triangle_angles(V, F).min() > 25.0
    E = np.linalg.norm(V[F] - V[np.roll(F, 1, axis=1)], axis=2)
    assert 0.9 < E.mean() < 1.1
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    assert np.all(np.einsum("ij,ij->i", n, V[F].mean(1)) > 0)     # normals point outward
    # area close to 2 pi R^2 (inscribed polyhedron: slightly less)
    area = 0.5 * np.linalg.norm(n, axis=1).sum()
    assert 0.995 < area / (2 * np.pi * 30.0 ** 2) < 1.0


def test_hemisphere_landmarks(hemi):
    V, F = hemi
    il, ir, apex = hemisphere_landmarks(V, F)
    assert apex == 0
    np.testing.assert_allclose(np.degrees(np.arctan2(V[[il, ir], 1], V[[il, ir], 0])),
                               [-60.0, 60.0], atol=1e-9)
    assert V[il, 2] == 0.0 and V[ir, 2] == 0.0


def test_hemisphere_rejects_bad_sizes():
    with pytest.raises(InputError, match="radius"):
        hemisphere(-1.0)
    with pytest.raises(InputError, match="edge_length"):
        hemisphere(5.0, 10.0)


@pytest.fixture(scope="module")
def lv():
    return lv_ellipsoid(25.0, 22.0, 50.0, base_height=10.0, edge_length=1.5)


@pytest.fixture(scope="module")
def rv():
    return rv_crescent(edge_length=1.5)


def _check_generated_surface(V, F, apex_z):
    rep = validate_surface(V, F)
    assert rep.is_valid_bounding_surface, rep.summary()
    (loop,) = rep.boundary_loops
    assert np.all(V[loop, 2] == 0.0)
    assert V[:, 2].max() == 0.0
    np.testing.assert_array_equal(V[0], [0.0, 0.0, apex_z])
    assert _triangle_angles(V, F).min() > 25.0
    return loop


def test_lv_ellipsoid_on_its_ellipsoid_and_valid(lv):
    V, F = lv
    _check_generated_surface(V, F, -60.0)
    q = (V[:, 0] / 25.0) ** 2 + (V[:, 1] / 22.0) ** 2 + ((V[:, 2] + 10.0) / 50.0) ** 2
    np.testing.assert_allclose(q, 1.0, atol=1e-12)
    il, ir, apex = lv_ellipsoid_landmarks(V, F)
    assert apex == 0 and V[il, 1] < 0 < V[ir, 1] and V[il, 0] > 0 and V[ir, 0] > 0


def test_lv_ellipsoid_rejects_a_plane_that_misses_it():
    with pytest.raises(InputError, match="base_height"):
        lv_ellipsoid(c=50.0, base_height=60.0)


def test_rv_crescent_is_valid_and_concave_on_the_septum(rv):
    V, F = rv
    loop = _check_generated_surface(V, F, -60.0)
    il, ir, apex = rv_crescent_landmarks(V, F)
    assert apex == 0 and V[il, 1] == V[loop, 1].min() and V[ir, 1] == V[loop, 1].max()
    # the middle of the septal side (-x side of the crescent, |y| small) is pushed past the
    # chord between the two horns: the section is concave there
    mid = loop[np.abs(V[loop, 1]) < 2.0]
    assert V[mid, 0].min() > 0.5 * (V[il, 0] + V[ir, 0]) + 1.0
    with pytest.raises(InputError, match="crescent"):
        rv_crescent(crescent=2.5)


def test_bumpy_is_deterministic_smooth_and_keeps_the_base(lv):
    V, F = lv
    V0 = V.copy()
    W = bumpy(V, F, amplitude=2.0, seed=3)
    np.testing.assert_array_equal(V, V0)                       # input untouched
    np.testing.assert_array_equal(W, bumpy(V, F, amplitude=2.0, seed=3))
    assert not np.allclose(W, bumpy(V, F, amplitude=2.0, seed=4))
    np.testing.assert_allclose(np.abs(W - V).max(), 2.0, rtol=1e-12)
    (loop,) = boundary_loops(F)
    assert np.all(W[loop, 2] == 0.0) and np.all(np.delete(W[:, 2], loop) < 0.0)
    rep = validate_surface(W, F)
    assert rep.is_valid_bounding_surface, rep.summary()
    assert _triangle_angles(W, F).min() > 20.0
    with pytest.raises(InputError, match="amplitude"):
        bumpy(V, F, amplitude=50.0)
