"""Vectorized surface smoothing and isotropic remeshing for :mod:`core.mesh.extract` (private).

Taubin lambda|mu smoothing with a sparse umbrella operator, and a remeshing loop in the style
of Botsch & Kobbelt (2004) without splits: short-edge collapses (an independent set of edges
per pass, link condition checked), Delaunay edge flips (one flip per face per pass) and
tangential relaxation toward area-weighted centroids.  Every pass works on whole arrays;
boundary vertices (``pinned``) never move off the boundary: boundary edges never flip and only
collapse to their midpoints (exact for the planar base loop of a cut surface).
"""

import numpy as np
import scipy.sparse as sp

from ..common.geometry import corner_angles, cross_rows, face_normals, vertex_normals
from ..constants import REMESH_FLIP_MAX_DIHEDRAL_COS
from .surface import edge_topology as _edges

__all__ = ["flip_pass", "flip_to_delaunay", "remesh_uniform", "taubin_smooth", "boundary_mask"]


def _adjacency(E, n):
    A = sp.coo_matrix((np.ones(2 * len(E), bool), (E.reshape(-1), E[:, ::-1].reshape(-1))),
                      shape=(n, n)).tocsr()
    A.sum_duplicates()
    return A


def _scatter_add(F, values, n):
    """Sum per-face values (m,) or (m, d) onto the three corners' vertices -> (n,) or (n, d)."""
    idx = F.reshape(-1)
    if values.ndim == 1:
        return np.bincount(idx, np.repeat(values, 3), minlength=n)
    rep = np.repeat(values, 3, axis=0)
    return np.stack([np.bincount(idx, rep[:, j], minlength=n) for j in range(values.shape[1])], axis=1)


def boundary_mask(F, n):
    """(n,) bool: vertices on a boundary edge."""
    E, cnt, _ = _edges(F)
    mask = np.zeros(n, bool)
    mask[E[cnt == 1].reshape(-1)] = True
    return mask


def taubin_smooth(V, F, iterations=10, lam=0.5, mu=-0.53, pinned=None):
    """Taubin lambda|mu smoothing (uniform umbrella operator); ``pinned`` vertices stay put.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    iterations : int
        Number of lambda|mu pairs.
    pinned : (n,) bool, optional

    Returns
    -------
    (n, 3) float64
    """
    V = np.array(V, float)
    if iterations <= 0 or len(F) == 0:
        return V
    E, _, _ = _edges(F)
    A = _adjacency(E, len(V)).astype(float)
    deg = np.asarray(A.sum(axis=1)).ravel()
    W = sp.diags(1.0 / np.maximum(deg, 1)) @ A
    free = np.ones(len(V), bool) if pinned is None else ~pinned
    free &= deg > 0
    for _ in range(int(iterations)):
        for f in (lam, mu):
            V[free] += f * (W @ V - V)[free]
    return V


def _collapse_pass(V, F, lmin, lmax, pinned):
    """Collapse an independent set of edges shorter than ``lmin``.

    Interior edges of free vertices go to their midpoint; an interior edge with one boundary
    (``pinned``) end goes to that end; a boundary edge goes to its midpoint (the boundary stays
    on its plane when it is planar).  Edges joining two boundary vertices through the interior
    never collapse.  Returns ``(V, F, keep)``; ``keep`` (n,) bool marks the old vertices that
    remain (in order).
    """
    n = len(V)
    E, cnt, FE = _edges(F)
    L = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    pa, pb = pinned[E[:, 0]], pinned[E[:, 1]]
    cand = (L < lmin) & (((cnt == 2) & ~(pa & pb)) | ((cnt == 1) & pa & pb))
    if not np.any(cand):
        return V, F, np.ones(n, bool)
    prio = np.full(len(E), np.inf)
    ci = np.flatnonzero(cand)
    prio[ci] = np.argsort(np.argsort(L[ci], kind="stable"), kind="stable")      # unique ranks
    mv = np.full(n, np.inf)
    np.minimum.at(mv, E[ci, 0], prio[ci])
    np.minimum.at(mv, E[ci, 1], prio[ci])
    M = mv.copy()
    np.minimum.at(M, E[:, 0], mv[E[:, 1]])
    np.minimum.at(M, E[:, 1], mv[E[:, 0]])
    sel = ci[(prio[ci] == M[E[ci, 0]]) & (prio[ci] == M[E[ci, 1]])]
    a, b = E[sel, 0].copy(), E[sel, 1].copy()
    swap = pinned[b] & ~pinned[a]                  # the survivor a is the boundary end
    a[swap], b[swap] = b[swap], a[swap]
    on_bnd = cnt[sel] == 1
    A = _adjacency(E, n)
    deg = np.asarray(A.sum(axis=1)).ravel()
    common = np.asarray(A[a].multiply(A[b]).sum(axis=1)).ravel()
    ok = common == np.where(on_bnd, 1, 2)
    # the opposite vertices must keep valence >= 3
    fe_flat = FE.reshape(-1)
    order = np.argsort(fe_flat, kind="stable")
    first = np.searchsorted(fe_flat[order], sel)
    f1 = order[first] // 3
    f2 = np.where(on_bnd, f1, order[np.minimum(first + 1, len(order) - 1)] // 3)
    o1 = F[f1].sum(axis=1) - a - b
    o2 = F[f2].sum(axis=1) - a - b
    ok &= (deg[o1] > 3) & (deg[o2] > 3) & (deg[a] + deg[b] - 4 >= np.where(on_bnd, 1, 3))
    mid = np.where((pinned[a] & ~on_bnd)[:, None], V[a], 0.5 * (V[a] + V[b]))
    # no long edges from the new vertex: every neighbour of a or b within lmax of mid
    nb_rows = A[a] + A[b]
    r, c = nb_rows.nonzero()
    far = np.linalg.norm(V[c] - mid[r], axis=1) > lmax
    bad = np.zeros(len(sel), bool)
    bad[r[far]] = True
    ok &= ~bad
    # no flipped faces around a or b
    owner = np.full(n, -1, np.int64)
    owner[a], owner[b] = np.arange(len(sel)), np.arange(len(sel))
    fo = owner[F]                                   # (m, 3): collapse owning each corner
    fmask = np.any(fo >= 0, axis=1)
    fid = np.flatnonzero(fmask)
    own = fo[fid].max(axis=1)
    newV = V[F[fid]].copy()
    moved = fo[fid] >= 0
    newV[moved] = mid[fo[fid][moved]]
    n_old = face_normals(V, F[fid], unit=False)
    n_new = cross_rows(newV[:, 1] - newV[:, 0], newV[:, 2] - newV[:, 0])
    both = np.sum(moved, axis=1) == 2              # the two faces that vanish
    dot = np.einsum("ij,ij->i", n_old, n_new)
    flip = ~both & (dot <= 0.2 * np.linalg.norm(n_old, axis=1) * np.linalg.norm(n_new, axis=1))
    bad = np.zeros(len(sel), bool)
    bad[own[flip]] = True
    ok &= ~bad
    a, b, mid = a[ok], b[ok], mid[ok]
    if len(a) == 0:
        return V, F, np.ones(n, bool)
    V = V.copy()
    V[a] = mid
    remap = np.arange(n)
    remap[b] = a
    F = remap[F]
    F = F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0])]
    keep = np.ones(n, bool)
    keep[b] = False
    new_index = np.cumsum(keep) - 1
    return V[keep], new_index[F], keep


def flip_pass(V, F, max_dihedral_cos=None, min_degree=3):
    """Flip an independent set of non-Delaunay interior edges (opposite angles sum > 180 degrees).

    An edge flips only if the new edge does not exist yet, both new triangles keep the winding
    of both old ones, each end keeps at least ``min_degree`` edges and, with
    ``max_dihedral_cos``, the two old triangles are that flat (cosine of their normals above
    it). At most one flip per face, the worst edges first; vertices never move, boundary edges
    never flip. Returns ``(F, number of flips)`` (``F`` itself when nothing flips).
    """
    n = len(V)
    E, cnt, FE = _edges(F)
    order = np.argsort(FE.reshape(-1), kind="stable")
    sorted_e = FE.reshape(-1)[order]
    start = np.searchsorted(sorted_e, np.arange(len(E)))
    inner = np.flatnonzero(cnt == 2)
    h1, h2 = order[start[inner]], order[start[inner] + 1]      # half-edge ids 3 f + k
    f1, k1, f2, k2 = h1 // 3, h1 % 3, h2 // 3, h2 % 3
    a, b = F[f1, k1], F[f1, (k1 + 1) % 3]
    c, d = F[f1, (k1 + 2) % 3], F[f2, (k2 + 2) % 3]
    Va, Vb, Vc, Vd = V[a], V[b], V[c], V[d]
    s = corner_angles(Vc, Va, Vb) + corner_angles(Vd, Va, Vb)
    n1, n2 = cross_rows(Vb - Va, Vc - Va), cross_rows(Va - Vb, Vd - Vb)
    deg = np.bincount(E.reshape(-1), minlength=n)
    cand = (s > 180.0 + 1e-6) & (c != d) & (deg[a] > min_degree) & (deg[b] > min_degree)
    if max_dihedral_cos is not None:
        cosd = np.einsum("ij,ij->i", n1, n2) / np.maximum(np.linalg.norm(n1, axis=1)
                                                          * np.linalg.norm(n2, axis=1), 1e-300)
        cand &= cosd > max_dihedral_cos
    # the new edge c-d must not exist yet
    keys = E[:, 0] * n + E[:, 1]                  # sorted (np.unique order)
    lo, hi = np.minimum(c, d), np.maximum(c, d)
    q = lo * n + hi
    pos = np.minimum(np.searchsorted(keys, q), len(keys) - 1)
    cand &= keys[pos] != q
    # the new faces must keep the orientation of both old ones
    ta, tb = np.stack([a, d, c], 1), np.stack([d, b, c], 1)
    na, nb_ = cross_rows(Vd - Va, Vc - Va), cross_rows(Vb - Vd, Vc - Vd)
    for old in (n1, n2):
        cand &= (np.einsum("ij,ij->i", na, old) > 0) & (np.einsum("ij,ij->i", nb_, old) > 0)
    if not np.any(cand):
        return F, 0
    prio = np.where(cand, s + 1e-9 * np.arange(len(s)) / len(s), -np.inf)
    best = np.full(len(F), -np.inf)
    np.maximum.at(best, f1, prio)
    np.maximum.at(best, f2, prio)
    sel = cand & (prio == best[f1]) & (prio == best[f2])
    # two flips must not create the same new edge
    nk = (lo * n + hi)[sel]
    u, inv, ucnt = np.unique(nk, return_inverse=True, return_counts=True)
    sel_idx = np.flatnonzero(sel)[ucnt[inv] == 1]
    F = F.copy()
    F[f1[sel_idx]] = ta[sel_idx]
    F[f2[sel_idx]] = tb[sel_idx]
    return F, len(sel_idx)


def flip_to_delaunay(V, F, max_rounds=30, max_dihedral_cos=None, min_degree=2):
    """Edge flips (:func:`flip_pass`) until none applies or ``max_rounds`` passes -> new F (m, 3)."""
    F = np.array(F, dtype=np.int64)
    for _ in range(int(max_rounds)):
        F, nf = flip_pass(V, F, max_dihedral_cos, min_degree)
        if nf == 0:
            break
    return F


def _relax_pass(V, F, pinned, step=0.5):
    """Move free vertices toward the area-weighted centroid of their faces, in the tangent plane."""
    P = V[F]
    area = 0.5 * np.linalg.norm(face_normals(V, F, unit=False), axis=1)
    acc = _scatter_add(F, P.mean(axis=1) * area[:, None], len(V))
    wsum = _scatter_add(F, area, len(V))
    free = ~pinned & (wsum > 0)
    target = acc[free] / wsum[free, None]
    nrm = vertex_normals(V, F)[free]
    delta = target - V[free]
    delta -= np.einsum("ij,ij->i", delta, nrm)[:, None] * nrm
    V = V.copy()
    V[free] += step * delta
    return V


def remesh_uniform(V, F, target_edge, iterations=4, pinned=None, max_collapse_passes=8,
                   progress=None):
    """Near-uniform remeshing: collapses of edges < 0.8 target, Delaunay flips, relaxation.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int, a manifold triangle mesh
    target_edge : float, mm
    iterations : int
    pinned : (n,) bool, optional
        Vertices that must not move or disappear (default: the boundary vertices).
    max_collapse_passes : int
        Collapse passes per round at most (each collapses an independent set of short edges;
        coarsening far below the input resolution needs several).
    progress : callable(fraction, message), optional
        Called after every pass (collapse, flip, relaxation); raising from it stops here.

    Returns
    -------
    V : (n', 3) float64
    F : (m', 3) int64
    """
    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    if pinned is None:
        pinned = boundary_mask(F, len(V))
    tell = progress or (lambda fraction, message: None)
    rounds = int(iterations)
    for it in range(rounds):
        for _ in range(max_collapse_passes):            # until (nearly) no short edge is left
            V, F, keep = _collapse_pass(V, F, 0.8 * target_edge, 4.0 / 3.0 * target_edge, pinned)
            pinned = pinned[keep]
            tell((it + 0.3) / (rounds + 1), f"remeshing: round {it + 1}, {len(V)} vertices")
            if np.count_nonzero(~keep) <= 0.02 * len(keep):
                break
        F, _ = flip_pass(V, F, REMESH_FLIP_MAX_DIHEDRAL_COS)
        tell((it + 0.6) / (rounds + 1), f"remeshing: round {it + 1}, edge flips")
        for _ in range(2):
            V = _relax_pass(V, F, pinned)
        tell((it + 1) / (rounds + 1), f"remeshing: round {it + 1}, relaxation")
    F = flip_to_delaunay(V, F, max_rounds=2, max_dihedral_cos=REMESH_FLIP_MAX_DIHEDRAL_COS, min_degree=3)
    return V, F
