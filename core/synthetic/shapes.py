"""Synthetic bounding surfaces S: hemisphere, LV-like ellipsoid, RV-like crescent, bumps.

Every generated S is an open triangle mesh with one boundary loop lying exactly in the base
plane z = 0, the cavity and apex at z < 0, vertex 0 the apex, faces wound so that normals
point out of the cavity.  Lengths in mm.
"""

import numpy as np

from ..common.checks import as_mesh as _as_mesh, positive_mm
from ..errors import InputError
from ._mesh import _base_plane, _boundary_loop, _orient_outward
from ._rings import _ring_mesh

__all__ = ["hemisphere", "hemisphere_landmarks", "lv_ellipsoid", "lv_ellipsoid_landmarks",
           "rv_crescent", "rv_crescent_landmarks", "bumpy"]


def _check_positive(**kw):
    for name, value in kw.items():
        positive_mm(name, value)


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


def hemisphere_landmarks(V, F, ventricle="LV"):
    """Suggested landmarks of a :func:`hemisphere`: septal boundary points and apex.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    ventricle : "LV" or "RV": the order follows the septal convention of that ventricle
        (:mod:`core.frame.orientation`; the RV's septum faces the other way)

    Returns
    -------
    i_left, i_right : int
        Boundary vertices nearest to azimuth -60 and +60 degrees (about the centroid of the
        boundary loop, in the xy plane); for the RV, +60 and -60.
    apex : int
        The lowest vertex (the pole, index 0 for :func:`hemisphere`).
    """
    V, F = _as_mesh(V, F)
    i_left, i_right = _boundary_nearest_azimuth(V, F, [-60.0, 60.0] if ventricle == "LV" else [60.0, -60.0])
    return int(i_left), int(i_right), int(np.argmin(V[:, 2]))


def _smoothstep(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _spheroid_point(a, b, c, base_height, crescent=0.0, t_base=None):
    """``point(t, phi)`` of a (crescent-deformed) spheroid cap with its base at z = 0."""

    def point(t, phi):
        st = np.sin(t)
        cp = np.cos(phi)
        aa, bb, g = a, b, cp
        if crescent:
            u = t / t_base
            w = _smoothstep(u)                     # 0 at the apex, 1 at the base, smooth
            kappa = crescent * _smoothstep(u / 0.6) * (1.0 - 0.5 * _smoothstep((u - 0.6) / 0.4))
            g = cp + 0.5 * kappa * (1.0 - cp) * cp * cp
            m = np.sqrt(a * b)                     # round section at the apex
            aa, bb = m + (a - m) * w, m + (b - m) * w
        return np.stack(np.broadcast_arrays(aa * st * g, bb * st * np.sin(phi),
                                            -base_height - c * np.cos(t)), axis=-1)
    return point


def _cap(a, b, c, base_height, edge_length, crescent=0.0):
    _check_positive(a=a, b=b, c=c, edge_length=edge_length)
    if not abs(base_height) < c:
        raise InputError(f"base_height ({base_height} mm) must lie strictly between -c and c "
                         f"(c = {c} mm): the base plane has to cut the spheroid.")
    if edge_length > 0.5 * min(a, b):
        raise InputError(f"edge_length ({edge_length} mm) is too coarse for semi-axes {a}, {b} "
                         "mm; use at most half the smaller semi-axis.")
    t_base = float(np.arccos(-base_height / c))
    point = _spheroid_point(a, b, c, base_height, crescent, t_base)
    V, F, base = _ring_mesh(point, t_base, edge_length)
    V[base, 2] = 0.0
    V[0] = (0.0, 0.0, -base_height - c)
    return V, _orient_outward(V, F)


def lv_ellipsoid(a=25.0, b=22.0, c=50.0, base_height=10.0, edge_length=1.0):
    """LV-like truncated ellipsoid: a spheroid cut by the base plane z = 0.

    The ellipsoid ``(x/a)^2 + (y/b)^2 + ((z + base_height)/c)^2 = 1`` has its centre
    ``base_height`` below the base plane, so the cut lies slightly above its equator (the
    opening is a little narrower than the widest section, as in a real LV); the part with
    ``z <= 0`` is kept.  The septum is taken to face +x (see :func:`lv_ellipsoid_landmarks`).

    Parameters
    ----------
    a, b : float, mm
        Semi-axes along x and y.
    c : float, mm
        Semi-axis along the long axis z.
    base_height : float, mm
        Height of the base plane above the centre, in (-c, c); 0 cuts at the equator.
    edge_length : float, mm
        Target edge length.

    Returns
    -------
    V : (n, 3) float64, mm
        ``V[0]`` is the apex ``(0, 0, -base_height - c)``; the boundary loop lies exactly
        in z = 0.
    F : (m, 3) int64
        Normals point out of the cavity.
    """
    return _cap(a, b, c, base_height, edge_length)


def lv_ellipsoid_landmarks(V, F):
    """Suggested landmarks of an :func:`lv_ellipsoid`: boundary at azimuth -60/+60 deg, apex.

    Same rule as :func:`hemisphere_landmarks` (septum centred on azimuth 0, i.e. +x).

    Returns
    -------
    i_left, i_right, apex : int
    """
    return hemisphere_landmarks(V, F)


def rv_crescent(a=20.0, b=32.0, c=55.0, base_height=5.0, crescent=1.1, edge_length=1.0):
    """RV-like crescent surface: a spheroid cap whose septal side is pushed inward.

    Each horizontal section is the crescent ``x = a s (cos p + k/2 (1 - cos p) cos^2 p),
    y = b s sin p`` (``s`` the spheroid's section scale): the septal side (-x) is pushed
    towards the free wall (+x) and turns concave, the way the interventricular septum bulges
    into the RV; the two horns at ``p = +-90 deg`` are where the RV free wall meets the
    septum.  ``k`` grows smoothly from 0 at the apex to ``crescent`` at 60 % of the way to the
    base (a marked crescent in the mid-ventricle) and eases to ``crescent / 2`` at the base,
    leaving room for the hemisphere H at the centroid of the base (about 10 mm from S with
    the defaults); the semi-axes grow from ``sqrt(a b)`` (a round, smooth apex) to ``a``
    and ``b``.  Each section is a simple curve, so the surface never self-intersects
    (``crescent < 2``).  The LV would sit on the -x side.

    Parameters
    ----------
    a : float, mm
        Semi-axis along x (free wall to septum) before the crescent deformation.
    b : float, mm
        Semi-axis along y (horn to horn).
    c : float, mm
        Long semi-axis (z).
    base_height : float, mm
        Height of the base plane above the spheroid centre, in (-c, c).
    crescent : float
        Septal indentation, in [0, 2): 0 is an ellipse; with 1.1 the mid-ventricle section
        is a crescent (the septum bulges about 2 mm past the line joining its horns);
        larger values deepen it.
    edge_length : float, mm

    Returns
    -------
    V : (n, 3) float64, mm
        ``V[0]`` is the apex ``(0, 0, -base_height - c)``; boundary loop exactly in z = 0.
    F : (m, 3) int64
        Normals point out of the cavity.
    """
    if not (np.isfinite(crescent) and 0.0 <= crescent < 2.0):
        raise InputError(f"crescent must lie in [0, 2) (at 2 the septum touches the free "
                         f"wall), got {crescent!r}.")
    return _cap(a, b, c, base_height, edge_length, crescent=float(crescent))


def rv_crescent_landmarks(V, F):
    """Suggested landmarks of an :func:`rv_crescent`: the two horns of the base and the apex.

    Returns
    -------
    i_left, i_right : int
        Boundary vertices with the smallest and the largest y (the ends of the septal
        stretch).
    apex : int
        The lowest vertex (index 0 for :func:`rv_crescent`).
    """
    V, F = _as_mesh(V, F)
    loop = _boundary_loop(F)
    return (int(loop[np.argmin(V[loop, 1])]), int(loop[np.argmax(V[loop, 1])]),
            int(np.argmin(V[:, 2])))


def bumpy(V, F, amplitude=1.5, seed=0, n_modes=6, wavelength=None):
    """Smooth random low-frequency deformation of S: "another heart" with the same mesh.

    A sum of ``n_modes`` random plane waves (random direction, phase and displacement
    vector), scaled so that the largest displacement is ``amplitude``.  The component along
    the base-plane normal fades to zero at the base plane (``1 - exp(sd / L)``), so the
    boundary loop stays in its plane (exactly, for a plane z = const) and the cavity stays on
    its side.  Connectivity and vertex indices are unchanged, so landmarks carry over.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
        A bounding surface S (one boundary loop).
    amplitude : float, mm
        Largest displacement.
    seed : int
        Random seed (same seed, same deformation).
    n_modes : int
        Number of plane waves.
    wavelength : float, mm, optional
        Wavelength of the waves; default the diameter of S's bounding box.

    Returns
    -------
    V2 : (n, 3) float64, mm
        A new array (the input is not modified).

    Raises
    ------
    InputError
        ``amplitude`` so large that the deformation could fold the surface.
    """
    V, F = _as_mesh(V, F)
    if not (np.isfinite(amplitude) and amplitude >= 0):
        raise InputError(f"amplitude must be a non-negative number of mm, got {amplitude!r}.")
    D, slope, size, lam, loop, c, n = _waves(V, F, seed, n_modes, wavelength)
    scale = amplitude / max(np.abs(D).max(), 1e-300)
    if amplitude * slope > 0.5:
        raise InputError(f"amplitude {amplitude} mm is too large for a surface of size "
                         f"{size:.1f} mm with wavelength {lam:.1f} mm (the deformation could "
                         f"fold it); use at most {0.5 / slope:.2f} mm or a longer "
                         "wavelength.")
    D *= scale
    sd = (V - c) @ n
    depth = max(-sd.min(), 1e-9)
    L = max(4.0 * amplitude, 0.1 * depth)
    w = 1.0 - np.exp(np.minimum(sd, 0.0) / L)
    w[loop] = 0.0
    dn = D @ n
    return V + D + ((w - 1.0) * dn)[:, None] * n


def bumpy_limit(V, F, seed=0, n_modes=6, wavelength=None):
    """Largest ``amplitude`` (mm) that :func:`bumpy` accepts for these waves (same arguments):
    the deformation's slope stays at most 0.5, so the surface cannot fold."""
    V, F = _as_mesh(V, F)
    return 0.5 / _waves(V, F, seed, n_modes, wavelength)[1]


def _waves(V, F, seed, n_modes, wavelength):
    """:func:`bumpy`'s plane waves -> (D (n, 3) unscaled displacements, slope per mm of
    amplitude, size, wavelength, boundary loop, base-plane centre and normal)."""
    loop = _boundary_loop(F)
    c, n, _ = _base_plane(V, loop)
    if abs(abs(n[2]) - 1.0) < 1e-12:
        n = np.array([0.0, 0.0, np.sign(n[2])])
    size = float(np.linalg.norm(V.max(0) - V.min(0)))
    lam = size if wavelength is None else float(wavelength)
    _check_positive(wavelength=lam)
    rng = np.random.default_rng(seed)
    k = rng.normal(size=(n_modes, 3))
    k /= np.linalg.norm(k, axis=1, keepdims=True)
    omega = 2 * np.pi / (lam * rng.uniform(0.7, 1.3, n_modes))
    phase = rng.uniform(0, 2 * np.pi, n_modes)
    amp = rng.normal(size=(n_modes, 3))
    D = np.sin((V @ k.T) * omega + phase) @ amp                         # (n, 3)
    slope = (np.linalg.norm(amp, axis=1) * omega).sum() / max(np.abs(D).max(), 1e-300)
    return D, slope, size, lam, loop, c, n
