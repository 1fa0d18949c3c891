"""Ring-based triangulation of disk-like surfaces given in polar parameters (private).

A surface is given by ``point(t, phi)``: ``t`` in [0, t_base] runs from the apex (t = 0, one
point) to the base ring (t = t_base), ``phi`` in [0, 2 pi) goes once around.  Rings of
vertices are placed at equal mean meridian arc length, each ring sampled at equal arc length,
and the triangulation is the planar Delaunay triangulation of the rings drawn in a
conformal-like polar chart (radius ``rho(s)`` with ``d log(rho) = 2 pi ds / P(s)``, P the ring
perimeter), so that near-equilateral 3-D triangles stay near-equilateral in the chart, then
made intrinsically Delaunay in 3-D by edge flips (:func:`core.mesh.remesh.flip_to_delaunay`).
"""

import numpy as np
from scipy.spatial import Delaunay

from ..mesh.remesh import flip_to_delaunay

__all__ = []

_SQRT3_2 = np.sqrt(3.0) / 2.0


def _ring_mesh(point, t_base, edge_length, base_multiple=1, n_fine=(513, 512)):
    """Triangulate a disk-like surface ``point(t, phi)``.

    Parameters
    ----------
    point : callable
        ``point(t, phi) -> (..., 3)`` float, mm, broadcasting over ``t`` and ``phi``;
        ``point(0, phi)`` is the apex for every ``phi``.
    t_base : float
        Parameter of the base ring.
    edge_length : float, mm
        Target edge length.
    base_multiple : int
        The vertex count of the base ring is rounded up to a multiple of this.

    Returns
    -------
    V : (n, 3) float64, mm
        ``V[0]`` is the apex, the last ``k`` vertices are the base ring.
    F : (m, 3) int64
        Triangles, counter-clockwise in the chart (normals along d point/dt x d point/dphi).
    base : (k,) int64
        Indices of the base ring, in increasing ``phi``.
    """
    h = float(edge_length)
    tf = np.linspace(0.0, t_base, n_fine[0])
    pf = np.linspace(0.0, 2 * np.pi, n_fine[1], endpoint=False)
    P = point(tf[:, None], pf[None, :])                       # (nt, np, 3)
    seg = np.linalg.norm(np.diff(P, axis=0), axis=2).mean(1)  # mean meridian step
    s = np.concatenate([[0.0], np.cumsum(seg)])
    perim = np.linalg.norm(P - np.roll(P, -1, axis=1), axis=2).sum(1)
    # conformal-like chart radius: log rho = log s1 + int_{s1}^{s} 2 pi / P ds
    g = 2 * np.pi / np.maximum(perim[1:], 1e-300)
    logrho = np.log(s[1]) + np.concatenate(
        [[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(s[1:]))])
    n_rings = max(2, int(round(s[-1] / (h * _SQRT3_2))))
    sk = s[-1] * np.arange(1, n_rings + 1) / n_rings
    tk = np.interp(sk, s, tf)
    tk[-1] = t_base
    rhok = np.exp(np.interp(sk, s[1:], logrho))

    pts3, pts2, base = [point(np.zeros(1), np.zeros(1)).reshape(1, 3)], [np.zeros((1, 2))], None
    pfine = np.linspace(0.0, 2 * np.pi, 4 * n_fine[1] + 1)
    count = 1
    for k in range(n_rings):
        ring = point(np.full(1, tk[k]), pfine).reshape(-1, 3)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ring, axis=0), axis=1))])
        n = max(6, int(round(arc[-1] / h)))
        if k == n_rings - 1:
            n = int(np.ceil(n / base_multiple) * base_multiple)
        phase = 0.5 * ((n_rings - 1 - k) % 2)
        frac = (np.arange(n) + phase) / n
        phi = np.interp(frac * arc[-1], arc, pfine)
        pts3.append(point(np.full(n, tk[k]), phi).reshape(n, 3))
        alpha = 2 * np.pi * frac
        pts2.append(rhok[k] * np.column_stack([np.cos(alpha), np.sin(alpha)]))
        if k == n_rings - 1:
            base = np.arange(count, count + n)
        count += n
    V = np.concatenate(pts3)
    X = np.concatenate(pts2)
    F = Delaunay(X).simplices.astype(np.int64)
    a, b, c = X[F[:, 0]], X[F[:, 1]], X[F[:, 2]]
    cw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) < 0
    F[cw] = F[cw][:, ::-1]
    return V, flip_to_delaunay(V, F), base
