"""Nearest point of a triangle surface (what Blender's Shrinkwrap "nearest surface point" does).

>>> from core.synthetic import hemisphere
>>> V, F = hemisphere(30.0, 3.0)                   # the cup's apex is vertex 0, (0, 0, -30)
>>> P = np.array([[0.0, 0.0, -40.0], [10.0, 0.0, -5.0]])
>>> Q, tri, bary = nearest_on_surface(V, F, P)     # points, triangles, barycentrics
>>> Q[0].tolist(), bool(np.allclose((bary[:, :, None] * V[F[tri]]).sum(axis=1), Q))
([0.0, 0.0, -30.0], True)
"""

import numpy as np

from .geometry import TriangleIndex3D, closest_points_on_triangles

__all__ = ["nearest_on_surface"]


def nearest_on_surface(V, F, P, index=None):
    """Closest point of the surface (V, F) to each point P.

    Parameters
    ----------
    V : (n, 3) float, mm; F : (m, 3) int; P : (k, 3) float, mm
    index : a :class:`TriangleIndex3D` of (V, F) to reuse, or None

    Returns
    -------
    Q : (k, 3) float, mm, the closest points; tri : (k,) int, their triangles;
    bary : (k, 3) float, their barycentric coordinates in ``tri``.
    """
    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    P = np.asarray(P, float).reshape(-1, 3)
    index = TriangleIndex3D(V, F) if index is None else index
    reach, _ = index.tree.query(P)                  # the nearest centroid bounds the distance
    q, t = index.candidates(P, reach + 1e-9, k=32)
    Q, bc = closest_points_on_triangles(P[q], V[F[t]])
    dist = np.linalg.norm(Q - P[q], axis=1)
    best = np.full(len(P), np.inf)
    np.minimum.at(best, q, dist)
    win = np.flatnonzero(dist == best[q])
    win = win[np.unique(q[win], return_index=True)[1]]   # one winner per point
    out_q, out_t, out_b = np.empty((len(P), 3)), np.full(len(P), -1, np.int64), np.empty((len(P), 3))
    out_q[q[win]], out_t[q[win]], out_b[q[win]] = Q[win], t[win], bc[win]
    return out_q, out_t, out_b
