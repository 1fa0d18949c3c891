"""Plane sections of triangle meshes: ordered polylines (vectorised edge crossings + chaining)."""

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..common.checks import as_mesh as _as_mesh, finite_point, unit_vector
from ..errors import InputError
from .surface import edge_topology

__all__ = ["slice_mesh", "is_closed"]


def is_closed(P):
    """True if the polyline ``P`` (k, 3) is closed, i.e. repeats its first point at the end."""
    P = np.asarray(P)
    return len(P) > 2 and bool(np.array_equal(P[0], P[-1]))


def slice_mesh(V, F, origin, normal):
    """Intersection of a triangle mesh with a plane, as ordered polylines.

    Edge crossings are computed for all edges at once; the segments (one per crossed face)
    are chained with a vectorised list ranking.  Vertices exactly on the plane count as lying
    on its positive side, so every crossed face contributes exactly one segment.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
        Consistently wound triangles (the direction of each polyline follows the winding).
    origin : (3,) float, mm
        A point of the plane.
    normal : (3,) float
        Plane normal (any length).

    Returns
    -------
    polylines : list of (k, 3) float64, mm
        One per connected piece of the section, longest first.  A closed curve repeats its
        first point at the end (see :func:`is_closed`); an open one ends on the mesh boundary.

    Raises
    ------
    InputError
        Bad arrays, or faces that are not consistently wound (the segments cannot be chained).

    Examples
    --------
    >>> from core.synthetic import hemisphere
    >>> V, F = hemisphere(30.0)
    >>> (circle,) = slice_mesh(V, F, (0, 0, -15.0), (0, 0, 1))
    >>> is_closed(circle)
    True
    """
    V, F = _as_mesh(V, F, "mesh")
    o = finite_point(origin, "origin")
    nrm = unit_vector(normal, "normal")
    sd = (V - o) @ nrm
    pos = sd >= 0.0
    edges, _, fe = edge_topology(F)
    a, b = edges[:, 0], edges[:, 1]
    cross = pos[a] != pos[b]
    if not np.any(cross):
        return []
    node = np.full(len(edges), -1, dtype=np.int64)
    ce = np.flatnonzero(cross)
    node[ce] = np.arange(len(ce))
    t = sd[a[ce]] / (sd[a[ce]] - sd[b[ce]])
    X = V[a[ce]] + t[:, None] * (V[b[ce]] - V[a[ce]])
    # per face: entry half-edge (- -> +) and exit half-edge (+ -> -), in winding order
    p0, p1 = pos[F], pos[np.roll(F, -1, axis=1)]
    entry = ~p0 & p1
    exitm = p0 & ~p1
    faces = np.flatnonzero(entry.any(axis=1))
    src = node[fe[faces, np.argmax(entry[faces], axis=1)]]
    dst = node[fe[faces, np.argmax(exitm[faces], axis=1)]]
    k = len(ce)
    if len(np.unique(src)) != len(src) or len(np.unique(dst)) != len(dst):
        raise InputError("the faces are not consistently wound (or the mesh is non-manifold), "
                         "so the section cannot be chained into polylines; fix the winding "
                         "first (core.repair_surface).")
    succ = np.arange(k)
    succ[src] = dst
    pred = np.arange(k)
    pred[dst] = src
    ncomp, comp = connected_components(
        coo_matrix((np.ones(len(src)), (src, dst)), shape=(k, k)), directed=False)
    has_end = np.zeros(ncomp, bool)
    has_end[comp[succ == np.arange(k)]] = True
    # cut each cycle before its smallest node, making every component a list
    first = np.full(ncomp, k)
    np.minimum.at(first, comp, np.arange(k))
    cyc = np.flatnonzero(~has_end)
    succ[pred[first[cyc]]] = pred[first[cyc]]
    dist = (succ != np.arange(k)).astype(np.int64)
    for _ in range(int(np.ceil(np.log2(max(k, 2)))) + 1):
        dist = dist + dist[succ]
        succ = succ[succ]
    order = np.lexsort((-dist, comp))
    starts = np.searchsorted(comp[order], np.arange(ncomp))
    pieces = np.split(order, starts[1:])
    out = []
    for c, idx in enumerate(pieces):
        P = X[idx]
        keep = np.ones(len(P), bool)
        keep[1:] = np.any(P[1:] != P[:-1], axis=1)
        P = P[keep]
        closed = not has_end[c]
        if closed:
            if len(P) > 1 and np.array_equal(P[0], P[-1]):
                P = P[:-1]
            if len(P) < 3:
                continue
            P = np.vstack([P, P[:1]])
        elif len(P) < 2:
            continue
        out.append(P)
    out.sort(key=lambda P: -np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    return out
