"""Synthetic bounding surfaces S: hemisphere, LV-like ellipsoid, RV-like crescent, bumps.

Every generated S is an open triangle mesh with one boundary loop lying exactly in the base
plane z = 0, the cavity and apex at z < 0, vertex 0 the apex, faces wound so that normals
point out of the cavity.  Lengths in mm.
"""

import numpy as np

from ..errors import InputError
from ._mesh import _as_mesh, _boundary_loop, _orient_outward
from ._rings import _ring_mesh

__all__ = ["hemisphere", "hemisphere_landmarks"]


def _check_positive(**kw):
    for name, value in kw.items():
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive number of mm, got {value!r}.")


def hemisphere(radius=30.0, edge_length=1.0):
    """Open hemisphere of radius ``radius`` below the base plane z = 0.

    Every vertex lies exactly on the sphere (``|v| = radius`` to 1e-12 relative), the
    boundary loop is a ring of vertices exactly on the circle ``z = 0``, ``V[0]`` is the pole
    ``(0, 0, -radius)``.  Triangles are near-equilateral (Delaunay on the sphere), about
    ``2 pi radius^2 / (0.433 edge_length^2)`` of them.  The base ring has a multiple of 12
    vertices, starting at azimuth 0, so it holds vertices exactly at azimuths 0, +-60 and
    +-90 degrees.

    Parameters
    ----------
    radius : float, mm
    edge_length : float, mm
        Target edge length.

    Returns
    -------
    V : (n, 3) float64, mm
    F : (m, 3) int64
        Normals point away from the centre.

    Examples
    --------
    >>> V, F = hemisphere(30.0, 1.0)
    >>> V[0]
    array([  0.,   0., -30.])
    """
    _check_positive(radius=radius, edge_length=edge_length)
    if edge_length > radius:
        raise InputError(f"edge_length ({edge_length} mm) must not exceed the radius "
                         f"({radius} mm); use a smaller edge length.")
    R = float(radius)

    def point(t, phi):
        st = np.sin(t)
        return R * np.stack(np.broadcast_arrays(st * np.cos(phi), st * np.sin(phi), -np.cos(t)),
                            axis=-1)

    V, F, base = _ring_mesh(point, 0.5 * np.pi, edge_length, base_multiple=12)
    V[base, 2] = 0.0
    V *= R / np.linalg.norm(V, axis=1, keepdims=True)
    V[0] = (0.0, 0.0, -R)
    return V, _orient_outward(V, F)


def _boundary_nearest_azimuth(V, F, azimuths_deg):
    loop = _boundary_loop(F)
    c = V[loop].mean(0)
    az = np.arctan2(V[loop, 1] - c[1], V[loop, 0] - c[0])
    target = np.radians(np.asarray(azimuths_deg, dtype=float))
    d = np.abs(np.angle(np.exp(1j * (az[None, :] - target[:, None]))))
    return loop[np.argmin(d, axis=1)]


def hemisphere_landmarks(V, F):
    """Suggested landmarks of a :func:`hemisphere`: septal boundary points and apex.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int

    Returns
    -------
    i_left, i_right : int
        Boundary vertices nearest to azimuth -60 and +60 degrees (about the centroid of the
        boundary loop, in the xy plane).
    apex : int
        The lowest vertex (the pole, index 0 for :func:`hemisphere`).
    """
    V, F = _as_mesh(V, F)
    i_left, i_right = _boundary_nearest_azimuth(V, F, [-60.0, 60.0])
    return int(i_left), int(i_right), int(np.argmin(V[:, 2]))
