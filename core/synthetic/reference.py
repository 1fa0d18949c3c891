"""The exact frame of the concentric-hemispheres case, the analytic reference of the engine.

S = hemisphere of radius R, H = hemisphere of radius r, both centred at the origin with the base
in z = 0: the Laplace solution is f = a + b/|x|, streamlines are radial, a point at radius rho,
polar angle theta (from the pole) and azimuth phi has depth d = (R - rho) / (R - r) and disk
position tan(theta/2) (cos phi, sin phi) (stereographic projection, conformal hence harmonic),
up to the rotation/reflection that the landmarks impose.
"""

import numpy as np

__all__ = ["hemisphere_exact_coords"]


def _stereographic(P):
    rho = np.linalg.norm(P, axis=1)
    th = np.arccos(np.clip(-P[:, 2] / np.maximum(rho, 1e-300), -1, 1))
    ph = np.arctan2(P[:, 1], P[:, 0])
    return rho, np.tan(th / 2)[:, None] * np.stack([np.cos(ph), np.sin(ph)], axis=1)


def hemisphere_exact_coords(P, V, surface_uv, radius=30.0, inner=5.0):
    """Exact (x, y, d) of points for a frame built on a :func:`core.synthetic.hemisphere`.

    The landmark rotation/reflection is fitted (orthogonal Procrustes) between the exact disk
    positions of the vertices of S and the frame's ``surface_uv``.

    Parameters
    ----------
    P : (k, 3) float, points, mm; V : (n, 3) float, the hemisphere S the frame was built on
    surface_uv : (n, 2) float, the frame's flat positions of V (radial exponent 1)
    radius, inner : float, radii of S and H, mm

    Returns
    -------
    coords : (k, 3) float exact (x, y, d); fit : float, mean residual of the rotation fit.
    """
    _, ev = _stereographic(np.asarray(V, float))
    best = None
    for refl in (1.0, -1.0):
        e = ev * [1.0, refl]
        U, _, Vt = np.linalg.svd(surface_uv.T @ e)
        R = U @ Vt
        err = np.linalg.norm(e @ R.T - surface_uv, axis=1).mean()
        if best is None or err < best[0]:
            best = (err, refl, R)
    err, refl, R = best
    rho, ep = _stereographic(np.asarray(P, float))
    xy = (ep * [1.0, refl]) @ R.T
    return np.column_stack([xy, (radius - rho) / (radius - inner)]), float(err)
