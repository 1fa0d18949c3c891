"""Small mesh helpers shared by the synthetic generators (private).

Boundary loop, base plane, orientation, normals, merging.  Lengths in mm.
"""

import numpy as np

from ..errors import InputError
from ..frame.align import boundary_centroid
from ..mesh.surface import boundary_loops, edge_topology

__all__ = []


def _boundary_loop(F, name="S"):
    """The single boundary loop of ``F`` (winding order), (k,) int64; InputError otherwise."""
    loops = boundary_loops(F)
    if len(loops) != 1:
        raise InputError(f"{name} has {len(loops)} boundary loops; a bounding surface needs "
                         "exactly one (the base): fill the holes or cut off the other openings "
                         "(core.repair, core.cut).")
    return loops[0]


def _cycle_order(succ, nodes, start):
    """Nodes of the cycle through ``start`` under the successor map ``succ``, in order.

    ``succ`` is a full successor array (``succ[i] == i`` for nodes not on any cycle).
    Vectorised list ranking (pointer jumping): ``O(log k)`` numpy passes, no Python loop
    over the nodes.
    """
    succ = succ.copy()
    pred = np.arange(len(succ))
    pred[succ[nodes]] = nodes
    last = pred[start]
    succ[last] = last                       # cut the cycle into a list ending at `last`
    dist = np.zeros(len(succ), dtype=np.int64)
    dist[nodes] = 1
    dist[last] = 0
    for _ in range(int(np.ceil(np.log2(max(len(nodes), 2)))) + 1):
        dist = dist + dist[succ]
        succ = succ[succ]
    sel = np.asarray(nodes)[succ[nodes] == last]
    return sel[np.argsort(-dist[sel], kind="stable")]


def _base_plane(V, loop, apex=None):
    """Centroid (arc-length weighted) and unit normal (PCA) of the boundary loop's plane.

    The normal points away from the cavity (the apex lies at negative signed distance).
    ``apex`` is a vertex index; if ``None``, the vertex farthest from the plane is used.

    Returns
    -------
    centroid : (3,) float, mm
    normal : (3,) float, unit
    apex : int
    """
    c = boundary_centroid(V, loop)
    _, _, vt = np.linalg.svd(V[loop] - c, full_matrices=False)
    n = vt[2]
    sd = (V - c) @ n
    if apex is None:
        apex = int(np.argmax(np.abs(sd)))
    if sd[apex] > 0:
        n = -n
    return c, n, int(apex)


def _face_normals(V, F):
    """Unnormalised face normals (length = twice the area), (m, 3)."""
    return np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])


def _vertex_normals(V, F):
    """Area-weighted unit vertex normals, (n, 3), following the faces' winding."""
    N = np.zeros_like(V)
    fn = _face_normals(V, F)
    for k in range(3):
        np.add.at(N, F[:, k], fn)
    L = np.linalg.norm(N, axis=1, keepdims=True)
    return N / np.where(L > 0, L, 1.0)


def _closed_volume(V, F, loop):
    """Signed volume (mm^3) of S closed by a fan over its boundary loop (positive: outward)."""
    c = V[loop].mean(0)
    a, b, d = V[F[:, 0]] - c, V[F[:, 1]] - c, V[F[:, 2]] - c
    return np.einsum("ij,ij->i", a, np.cross(b, d)).sum() / 6.0


def _orient_outward(V, F):
    """Return ``F`` wound so that its normals point out of the cavity."""
    loop = _boundary_loop(F)
    if _closed_volume(V, F, loop) < 0:
        return F[:, ::-1].copy()
    return F


def _merge(meshes):
    """Concatenate a list of (V, F) into one (V, F) (components stay separate)."""
    if not meshes:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    Vs, Fs, off = [], [], 0
    for V, F in meshes:
        Vs.append(V)
        Fs.append(np.asarray(F, dtype=np.int64) + off)
        off += len(V)
    return np.concatenate(Vs), np.concatenate(Fs)


def _triangle_angles(V, F):
    """Interior angles of every triangle in degrees, (m, 3)."""
    P = V[F]
    out = np.empty((len(F), 3))
    for k in range(3):
        u = P[:, (k + 1) % 3] - P[:, k]
        v = P[:, (k + 2) % 3] - P[:, k]
        cosang = np.einsum("ij,ij->i", u, v) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
        out[:, k] = np.degrees(np.arccos(np.clip(cosang, -1, 1)))
    return out


def _flip_to_delaunay(V, F, max_rounds=30):
    """Improve a triangulation by edge flips until it is intrinsically Delaunay.

    An interior edge is flipped when the two angles facing it sum to more than 180 degrees
    (and the flip neither creates an existing edge nor folds the surface: both new normals
    agree with the old ones).  Each round flips an independent set of edges (no face twice),
    chosen by largest excess, all at once.  Vertices never move; boundary edges never flip;
    winding is kept.

    Returns
    -------
    F : (m, 3) int64
        New faces (a new array).
    """
    F = F.copy()
    n = len(V)
    for _ in range(max_rounds):
        edges, cnt, fe = edge_topology(F)
        he = fe.ravel()                                  # edge id of half-edge 3 f + k
        order = np.argsort(he, kind="stable")
        inner = np.flatnonzero(cnt == 2)
        first = np.searchsorted(he[order], inner)
        h1, h2 = order[first], order[first + 1]          # the two half-edges of each edge
        f1, k1, f2, k2 = h1 // 3, h1 % 3, h2 // 3, h2 % 3
        a, b = F[f1, k1], F[f1, (k1 + 1) % 3]
        c, d = F[f1, (k1 + 2) % 3], F[f2, (k2 + 2) % 3]

        def angle(p, q, r):                              # angle at p in triangle p, q, r
            u, w = V[q] - V[p], V[r] - V[p]
            return np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))
        excess = angle(c, a, b) + angle(d, b, a) - np.pi
        cand = np.flatnonzero(excess > 1e-9)
        if len(cand) == 0:
            break
        key = np.minimum(c, d) * n + np.maximum(c, d)
        exists = np.isin(key[cand], edges[:, 0] * n + edges[:, 1])
        n_old1 = np.cross(V[b] - V[a], V[c] - V[a])[cand]
        n_old2 = np.cross(V[a] - V[b], V[d] - V[b])[cand]
        n_new1 = np.cross(V[d] - V[a], V[c] - V[a])[cand]
        n_new2 = np.cross(V[b] - V[d], V[c] - V[d])[cand]
        ok = ~exists
        for nn in (n_new1, n_new2):
            for no in (n_old1, n_old2):
                ok &= np.einsum("ij,ij->i", nn, no) > 0
        cand = cand[ok]
        if len(cand) == 0:
            break
        cand = cand[np.argsort(-excess[cand], kind="stable")]
        rank = np.arange(len(cand))
        best = np.full(len(F), len(cand))
        np.minimum.at(best, f1[cand], rank)
        np.minimum.at(best, f2[cand], rank)
        sel = cand[(best[f1[cand]] == rank) & (best[f2[cand]] == rank)]
        _, uniq = np.unique(key[sel], return_index=True)
        sel = sel[uniq]
        F[f1[sel]] = np.column_stack([a[sel], d[sel], c[sel]])
        F[f2[sel]] = np.column_stack([d[sel], b[sel], c[sel]])
    return F
