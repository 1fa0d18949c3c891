"""Fair filling of small holes (Liepa 2003, "Filling holes in meshes").

Each hole (a boundary loop) is closed in three steps:

1. **triangulate**: the minimum-weight triangulation of the loop by dynamic programming over
   its sub-polygons, the weight of a triangulation being (largest dihedral angle with its
   neighbours, total area), compared in that order;
2. **refine**: triangles of the patch are split at their centroid until their size matches
   the edge lengths around the hole (Liepa's density rule, factor sqrt(2)), with Delaunay
   edge flips inside the patch after each round;
3. **fair**: the new vertices solve a bi-Laplacian system (uniform weights) with the rest of
   the mesh fixed, so the patch continues the surrounding surface smoothly.

The dynamic programme is vectorized over the split vertex of each sub-polygon (a Python loop
over the O(k^2) sub-polygons of a k-vertex loop; holes are small), refinement and fairing over
whole arrays.
"""

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .. import constants as C
from ..constants import HOLE_MAX_VERTICES as _MAX_HOLE_VERTICES, HOLE_REFINE_ROUNDS as _MAX_REFINE_ROUNDS
from ..errors import InputError
from .remesh import flip_to_delaunay
from .surface import _half_edges, edge_topology, face_areas

__all__ = ["fill_hole", "loop_perimeter", "loop_width", "hole_perimeter_limit", "hole_reasons",
           "classify_loops", "require_no_holes"]

_SPLIT_FACTOR = np.sqrt(2.0)      # Liepa's density factor alpha


def loop_perimeter(V, loop):
    """Length of a closed polyline ``V[loop]`` (mm)."""
    P = V[np.asarray(loop, np.int64)]
    return float(np.linalg.norm(P - np.roll(P, -1, axis=0), axis=1).sum())


def _unit_normals(a, b, c):
    n = np.cross(b - a, c - a)
    ln = np.linalg.norm(n, axis=-1, keepdims=True)
    return np.divide(n, ln, out=np.zeros_like(n), where=ln > 0), 0.5 * ln[..., 0]


def _outer_normals(V, F, loop):
    """Unit normal of the mesh face across each boundary edge ``loop[t] -> loop[t+1]``."""
    he = _half_edges(F)
    n = int(max(F.max(), loop.max())) + 1
    keys = he[:, 0] * n + he[:, 1]
    order = np.argsort(keys)
    q = loop * n + np.roll(loop, -1)
    pos = order[np.minimum(np.searchsorted(keys[order], q), len(keys) - 1)]
    found = keys[pos] == q
    if not found.all():
        raise InputError("filling a hole: the loop is not a boundary loop of the faces (an edge of it is "
                         "in no face in the loop's direction); pass a loop from boundary_loops(F)")
    f = pos // 3
    nrm, _ = _unit_normals(V[F[f, 0]], V[F[f, 1]], V[F[f, 2]])
    return nrm


def _triangulate(V, F, loop):
    """Minimum-weight triangulation of the hole; returns (t, 3) faces wound like the mesh."""
    R = loop[::-1]                                 # fill faces run against the mesh's boundary
    k = len(R)
    P = V[R]
    outer = _outer_normals(V, F, loop)[::-1]       # face across edge R[t+1] -> R[t] (t = 0..k-2)
    # normal across edge (R[i], R[i+1]) of the reversed loop: the mesh face on loop edge
    # loop[k-2-i] -> loop[k-1-i], which is outer[i+1] after the reversal above
    edge_nrm = np.roll(outer, -1, axis=0)           # [i]: across (R[i], R[i+1]); [k-1]: (R[k-1], R[0])
    ang = np.full((k, k), np.inf)
    area = np.full((k, k), np.inf)
    best = np.full((k, k), -1, np.int64)
    nrm_of = np.zeros((k, k, 3))                   # normal of the triangle chosen on (i, j)
    for i in range(k - 1):
        ang[i, i + 1] = 0.0
        area[i, i + 1] = 0.0
        nrm_of[i, i + 1] = edge_nrm[i]
    for span in range(2, k):
        for i in range(k - span):
            j = i + span
            m = np.arange(i + 1, j)
            n_t, a_t = _unit_normals(P[i], P[m], P[j])
            cos_l = np.einsum("ij,ij->i", n_t, nrm_of[i, m])
            cos_r = np.einsum("ij,ij->i", n_t, nrm_of[m, j])
            worst = np.degrees(np.arccos(np.clip(np.minimum(cos_l, cos_r), -1.0, 1.0)))
            if span == k - 1:                      # the last triangle also meets edge (R[k-1], R[0])
                c_o = n_t @ edge_nrm[k - 1]
                worst = np.maximum(worst, np.degrees(np.arccos(np.clip(c_o, -1.0, 1.0))))
            w_ang = np.maximum(worst, np.maximum(ang[i, m], ang[m, j]))
            w_area = a_t + area[i, m] + area[m, j]
            # lexicographic (angle, area), angles equal within 1e-6 degrees
            pick = np.lexsort((w_area, np.round(w_ang, 6)))[0]
            best[i, j] = m[pick]
            ang[i, j], area[i, j] = w_ang[pick], w_area[pick]
            nrm_of[i, j] = n_t[pick]
    tris = []
    stack = [(0, k - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        m = best[i, j]
        tris.append((R[i], R[m], R[j]))
        stack += [(i, m), (m, j)]
    return np.asarray(tris, np.int64).reshape(-1, 3)


def _vertex_scale(V, F, loop):
    """Mean length of the mesh edges at each loop vertex (Liepa's sigma)."""
    E, _, _ = edge_topology(F)
    ln = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    n = len(V)
    s = np.bincount(E.reshape(-1), np.repeat(ln, 2), minlength=n)
    c = np.bincount(E.reshape(-1), minlength=n)
    return s[loop] / np.maximum(c[loop], 1)


def _refine(V, patch, sigma):
    """Centroid splits (Liepa's rule) and Delaunay flips inside the patch.

    ``sigma``: (len(V),) scale of every vertex (only those of the patch are read).
    Returns (V, patch, sigma) with the new vertices appended.
    """
    for _ in range(_MAX_REFINE_ROUNDS):
        P = V[patch]
        c = P.mean(axis=1)
        sc = sigma[patch].mean(axis=1)
        dist = np.linalg.norm(P - c[:, None], axis=2)
        split = np.all(_SPLIT_FACTOR * dist > np.maximum(sc[:, None], sigma[patch]), axis=1)
        if not split.any():
            break
        s = np.flatnonzero(split)
        new = len(V) + np.arange(len(s))
        V = np.concatenate([V, c[s]])
        sigma = np.concatenate([sigma, sc[s]])
        a, b, cc = patch[s, 0], patch[s, 1], patch[s, 2]
        patch = np.concatenate([patch[~split], np.stack([a, b, new], 1), np.stack([b, cc, new], 1),
                                np.stack([cc, a, new], 1)])
        patch = flip_to_delaunay(V, patch, max_rounds=4, max_dihedral_cos=0.0)
    return V, patch, sigma


def _fair(V, F_all, free):
    """Bi-Laplacian (uniform) fairing of the vertices ``free`` with all others fixed."""
    n = len(V)
    E, _, _ = edge_topology(F_all)
    A = sp.coo_matrix((np.ones(2 * len(E)), (E.reshape(-1), E[:, ::-1].reshape(-1))),
                      shape=(n, n)).tocsr()
    deg = np.asarray(A.sum(axis=1)).ravel()
    L = sp.diags(1.0 / np.maximum(deg, 1)) @ A - sp.identity(n)
    L2 = (L @ L).tocsr()
    fixed = np.ones(n, bool)
    fixed[free] = False
    Auu = L2[free][:, free].tocsc()
    rhs = -(L2[free][:, np.flatnonzero(fixed)] @ V[fixed])
    X = spla.splu(Auu).solve(rhs)
    V = V.copy()
    if np.all(np.isfinite(X)):
        V[free] = X
    return V


def fill_hole(V, F, loop, fair=True):
    """Close one boundary loop with a fair patch (Liepa's method).

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
        A manifold, consistently wound mesh.
    loop : (k,) int
        A boundary loop as returned by :func:`core.mesh.surface.boundary_loops` (oriented like the
        faces' winding), ``3 <= k <= 400``.
    fair : bool
        Refine and fair the patch (default); ``False`` keeps the bare triangulation.

    Returns
    -------
    V2 : (n + j, 3) float64, mm
        ``V`` followed by the ``j`` new interior vertices of the patch.
    F2 : (m + t, 3) int64
        ``F`` followed by the ``t`` patch faces, wound like the mesh.
    n_new_faces : int
        ``t``.

    Raises
    ------
    InputError
        A loop of fewer than 3 or more than 400 vertices, or one that is not a boundary loop
        of ``F``.
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    loop = np.asarray(loop, np.int64)
    k = len(loop)
    if not 3 <= k <= _MAX_HOLE_VERTICES:
        raise InputError(f"filling a hole: a hole of {k} boundary vertices cannot be filled (3 to "
                         f"{_MAX_HOLE_VERTICES}); larger loops are openings: keep them or cut them")
    patch = _triangulate(V, F, loop)
    if fair and k > 3:
        sigma = np.zeros(len(V))
        sigma[loop] = _vertex_scale(V, F, loop)
        V2, patch, _ = _refine(V, patch, sigma)
        if len(V2) > len(V):
            V2 = _fair(V2, np.concatenate([F, patch]), np.arange(len(V), len(V2)))
        V = V2
    return V, np.concatenate([F, patch]), len(patch)


def hole_perimeter_limit(V, F):
    """Perimeter (mm) below which a boundary loop of (V, F) is a hole, not an opening.

    ``core.constants.HOLE_MAX_PERIMETER_REL`` x sqrt(area of the mesh): a valve annulus or an
    outflow tract is a large share of the ventricle's size, a hole in the wall is a few edges.
    It is one of the criteria of :func:`classify_loops`.
    """
    return C.HOLE_MAX_PERIMETER_REL * float(np.sqrt(face_areas(V, F).sum()))


def loop_width(V, loop, with_edge=False):
    """Mean width of a closed loop (mm): 2 x the area it encloses in its best-fit plane / its
    perimeter in that plane.

    A round loop of radius r has width r; a slit one triangle wide has about one edge length.
    Both are measured in the plane, so a rim that zigzags out of its plane (a ragged base cut)
    keeps the width of its outline.  ``with_edge``: also return the loop's mean edge length in
    the plane (mm), what the width is compared with.
    """
    P = V[np.asarray(loop, np.int64)]
    if len(P) < 3 or not loop_perimeter(V, loop) > 0:
        return (0.0, 0.0) if with_edge else 0.0
    c = P.mean(axis=0)
    _, _, vt = np.linalg.svd(P - c, full_matrices=False)
    Q = (P - c) @ vt[:2].T
    area = 0.5 * abs(float(np.sum(Q[:, 0] * np.roll(Q[:, 1], -1) - np.roll(Q[:, 0], -1) * Q[:, 1])))
    per = float(np.linalg.norm(Q - np.roll(Q, -1, axis=0), axis=1).sum())
    width = 2.0 * area / per if per > 0 else 0.0
    return (width, per / len(P)) if with_edge else width


def hole_reasons(V, F, loops, max_hole_perimeter=None):
    """Why each boundary loop is a hole rather than an opening ('' for an opening).

    The rule (thresholds in :mod:`core.constants`): a loop is a **hole** when any of

    - its perimeter is below ``HOLE_MAX_PERIMETER_REL`` x sqrt(area of the mesh)
      (:func:`hole_perimeter_limit`);
    - it is not the longest loop and its perimeter is below ``HOLE_MAX_PERIMETER_LOOP_REL`` x the
      longest loop's (a hole next to the base or a valve annulus);
    - it has fewer than ``OPENING_MIN_VERTICES`` vertices (a few missing triangles);
    - its mean width (:func:`loop_width`) is below ``OPENING_MIN_WIDTH_EDGES`` x its own mean
      edge length, both in its best-fit plane (a slit or a crack; a round loop of k vertices
      has about k / (2 pi) of them);

    else it is an **opening** (a valve annulus, an outflow tract, the base).  With
    ``max_hole_perimeter`` (mm) given, only the perimeter counts: shorter is a hole.

    Returns
    -------
    reasons : list of str, one per loop
    perimeters : (len(loops),) float64, mm
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    per = np.array([loop_perimeter(V, lp) for lp in loops], float)
    if max_hole_perimeter is not None:
        lim = float(max_hole_perimeter)
        return [f"perimeter {p:.1f} mm < {lim:g} mm" if p < lim else "" for p in per], per
    if not loops:
        return [], per
    limit = hole_perimeter_limit(V, F)
    longest = int(np.argmax(per))
    out = []
    for k, lp in enumerate(loops):
        why = []
        if len(lp) < C.OPENING_MIN_VERTICES:
            why.append(f"fewer than {C.OPENING_MIN_VERTICES} vertices")
        if per[k] < limit:
            why.append(f"perimeter < {C.HOLE_MAX_PERIMETER_REL:g} x sqrt(area of S) = {limit:.1f} mm")
        if k != longest and per[k] < C.HOLE_MAX_PERIMETER_LOOP_REL * per[longest]:
            why.append(f"perimeter < {C.HOLE_MAX_PERIMETER_LOOP_REL:g} x the longest loop's "
                       f"{per[longest]:.1f} mm")
        width, edge = loop_width(V, lp, with_edge=True)
        if width < C.OPENING_MIN_WIDTH_EDGES * edge:
            why.append(f"width {width:.2f} mm < {C.OPENING_MIN_WIDTH_EDGES:g} x its mean edge length "
                       f"{edge:.2f} mm")
        out.append(", ".join(why))
    return out, per


def classify_loops(V, F, loops, max_hole_perimeter=None):
    """Tell openings from holes among boundary loops (the rule of :func:`hole_reasons`).

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    loops : list of (k_i,) int
        Boundary loops, e.g. ``boundary_loops(F)``.
    max_hole_perimeter : float, mm, optional
        Only the perimeter counts: shorter loops are holes.

    Returns
    -------
    is_opening : (len(loops),) bool
    perimeters : (len(loops),) float64, mm
    """
    why, per = hole_reasons(V, F, loops, max_hole_perimeter)
    return np.array([not w for w in why], bool), per


def require_no_holes(V, F, loops):
    """Raise InputError if any boundary loop of S is a hole, not an opening (:func:`hole_reasons`).

    A hole (a missing triangle, a tear) taken for an opening would become a hole in the flat
    disk and a zero-flux cap of the field: the frame would be wrong there without a word.
    """
    why, per = hole_reasons(V, F, loops)
    bad = [k for k, w in enumerate(why) if w]
    if not bad:
        return
    listed = "; ".join(f"loop {k} of {len(loops[k])} vertices, {per[k]:.1f} mm: {why[k]}" for k in bad[:5])
    more = f"; ... ({len(bad)} in all)" if len(bad) > 5 else ""
    closed = len(bad) == len(loops)
    err = InputError(
        f"S has {len(bad)} hole(s) that are not openings ({listed}{more}): a hole in the wall would be "
        f"taken for a valve opening; fill the holes with core.prepare_surface"
        + (", then cut S at the base with core.cut_by_plane (with the holes filled S is closed)"
           if closed else "")
        + ", or delete the faces around a hole until it is as large as an opening")
    err.indices = np.concatenate([np.asarray(loops[k], np.int64) for k in bad])
    err.element = "vertex"
    raise err
