"""Tests of core.synthetic: exactness of the analytic shapes, validity, tubes, networks."""

import numpy as np
import pytest

from core.errors import InputError
from core.surface import validate_surface, boundary_loops
from core.synthetic import hemisphere, hemisphere_landmarks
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
