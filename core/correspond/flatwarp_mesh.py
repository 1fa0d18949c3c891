"""A landmark warp re-expressed on a flat mesh, so that none of the mesh's triangles folds.

:func:`mesh_warp` takes a :class:`~core.correspond.flatwarp_coarse.FlatWarp` (piecewise linear on a coarse
triangulation of the landmarks, the apex and rim samples) to a piecewise-linear map on a frame's
own flat mesh.  Where the coarse warp bends inside a mesh triangle and folds it, the free
vertices around it are repaired: moved into their kernels (a few small linear programs), else
re-placed by a local mean-value harmonic map, else the landmarks are moved in small steps with
the mesh re-placed after each; landmarks and rim vertices stay exactly where the warp puts them.
"""

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog
from scipy.spatial import cKDTree

from .. import constants as C
from ..common.geometry import signed_areas_2d
from ..errors import InputError
from ..frame.flatten import harmonic_map, mean_value_weights
from .flatwarp_coarse import FlatWarp, _arc_parameter, _folded, _Step, on_rim, rim_parameter, rim_point

__all__ = ["mesh_warp"]


def _rim_order(ventricle, X, rim):
    """Rim vertices of a flat mesh in order along the curved edge (RV: the semicircle, P_R to P_L)."""
    s = _arc_parameter(ventricle, X[rim])
    if ventricle == "LV":
        return rim[np.argsort(s, kind="stable")]
    arc = rim[(X[rim, 0] - C.RV_CENTER_UV[0] > C.WARP_RIM_TOL) | (np.abs(X[rim, 1]) >= 1.0 - C.WARP_RIM_TOL)]
    return arc[np.argsort(_arc_parameter(ventricle, X[arc]), kind="stable")]


def mesh_warp(warp, xy, F):
    """Re-express a :class:`FlatWarp` as a piecewise-linear map on a flat mesh -> FlatWarp.

    Vertices of the mesh (xy (n, 2), F (m, 3), covering the domain) go where ``warp`` takes them;
    its landmark vertices exactly onto their targets, its rim vertices onto the rim.  Triangles
    that this folds (a coarse warp bends inside a mesh triangle) are relaxed: the free vertices
    around them are re-placed by a mean-value harmonic map with everything else held, in growing
    rings until no triangle folds.  Raises InputError if none of that unfolds them.
    """
    v = warp.ventricle
    X = np.asarray(xy, float)
    F = np.array(F, np.int64)
    neg = signed_areas_2d(X, F) < 0
    F[neg] = F[neg][:, [0, 2, 1]]                      # anticlockwise, as the warp's own triangles
    Y = warp(X)
    tree = cKDTree(X)
    d, lm = tree.query(warp.sources)
    far = np.flatnonzero(d > C.WARP_MESH_SNAP)
    if len(far):
        raise InputError(f"landmark {far[0]} at {warp.sources[far[0]].round(6).tolist()} is not a vertex "
                         "of the flat mesh; pass landmarks that are vertices of S")
    Y[lm] = warp.targets
    rim = np.unique(_boundary_vertices(F))
    if not on_rim(v, X[rim]).all():                   # holes (inner openings): keep the coarse warp
        warp.notes.append("the flat map has holes (inner openings): the warp is the coarse "
                          "piecewise-linear one, which covers the whole domain")
        return warp
    Y[rim] = rim_point(v, rim_parameter(v, Y[rim]))
    pinned = np.zeros(len(X), bool)
    pinned[lm] = pinned[rim] = True
    notes = list(warp.notes)
    bad = _folded(Y, F, X)
    if len(bad):
        n0 = len(bad)
        for fix in (_untangle, _relax):
            Y2, bad2 = fix(X, Y, F, pinned, bad)
            if not len(bad2):
                notes.append(f"re-placed the flat-map vertices around {n0} triangle(s) that the coarse "
                             "warp folded")
                Y, bad = Y2, bad2
                break
        else:
            Y, bad, m = _continuation(v, X, F, pinned, Y)
            if len(bad):
                raise InputError(f"the landmark pairs fold {len(bad)} triangle(s) of the flat map however "
                                 "the rest of it is moved: pairs close together (or close to the rim) "
                                 "move far apart or past each other; check the pairs near "
                                 f"{X[F[bad[0]]].mean(axis=0).round(3).tolist()} of the flat domain")
            notes.append(f"moved the landmarks in {m} steps, re-placing the flat map harmonically "
                         f"after each, so that none of its triangles folds")
    arc = _rim_order(v, X, rim)
    step = _Step(v, X, Y, F, arc)
    return FlatWarp(v, warp.sources, warp.targets, [step], notes)


def _boundary_vertices(F):
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    u, c = np.unique(e, axis=0, return_counts=True)
    return u[c == 1].ravel()


def _mv(X, F):
    return mean_value_weights(np.column_stack([X, np.zeros(len(X))]), F)


def _continuation(ventricle, X, F, pinned, Y_end):
    """Move the pinned vertices from X to Y_end in m small steps; after each, re-place the free ones
    by the mean-value harmonic map of the previous positions (which reproduces them exactly, so
    small steps keep the map embedded) -> (Y, folded triangles, m)."""
    fixed = np.flatnonzero(pinned)
    rim_s0 = rim_parameter(ventricle, X[fixed])
    rim_s1 = rim_parameter(ventricle, Y_end[fixed])
    if ventricle == "LV":                               # the shorter way round
        rim_s1 = rim_s0 + (np.mod(rim_s1 - rim_s0 + 0.5, 1.0) - 0.5)
    on = on_rim(ventricle, X[fixed])
    for m in C.WARP_STEP_COUNTS[2:]:
        Y = X.copy()
        for k in range(1, m + 1):
            t = k / m
            pos = (1 - t) * X[fixed] + t * Y_end[fixed]
            pos[on] = rim_point(ventricle, (1 - t) * rim_s0[on] + t * rim_s1[on])
            if k == m:
                pos = Y_end[fixed]
            Y = harmonic_map(_mv(Y, F), fixed, pos)
            bad = _folded(Y, F, X)
            if len(bad):
                break
        if not len(bad):
            return Y, bad, m
    return Y, bad, m


def _untangle(X, Y, F, pinned, bad):
    """Move free vertices of folded triangles into their kernels (where all their triangles are
    anticlockwise: the Chebyshev centre of a few half-planes), in growing rings -> (Y, folded)."""
    Y = Y.copy()
    n = len(X)
    corner_v = F.ravel()
    order = np.argsort(corner_v, kind="stable")
    starts = np.searchsorted(corner_v[order], np.arange(n + 1))
    A = _adjacency(F, n)
    region = np.zeros(n, bool)
    region[F[bad].ravel()] = True
    for _ in range(C.WARP_UNTANGLE_ROUNDS):
        for vtx in np.flatnonzero(region & ~pinned):
            rows = order[starts[vtx]:starts[vtx + 1]]
            f, c = rows // 3, rows % 3
            a, b = Y[F[f, (c + 1) % 3]], Y[F[f, (c + 2) % 3]]      # vtx must lie left of a -> b
            nrm = np.column_stack([a[:, 1] - b[:, 1], b[:, 0] - a[:, 0]])
            ln = np.linalg.norm(nrm, axis=1)
            ok = ln > 0
            # maximise t: nrm . x - t |nrm| >= nrm . a   (x = (x, y), t free above 0)
            res = linprog([0.0, 0.0, -1.0], A_ub=np.column_stack([-nrm[ok], ln[ok]]),
                          b_ub=-(nrm[ok] * a[ok]).sum(axis=1), bounds=[(None, None), (None, None), (0, 1)],
                          method="highs")
            if res.status == 0 and res.x[2] > 0:
                Y[vtx] = res.x[:2]
        bad = _folded(Y, F, X)
        if not len(bad):
            return Y, bad
        region = region | (A @ region.astype(np.int8) > 0)
    return Y, bad


def _adjacency(F, n):
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    A = sp.coo_matrix((np.ones(len(i), np.int8), (i, j)), shape=(n, n)).tocsr()
    return ((A + A.T) > 0).astype(np.int8)


def _relax(X, Y, F, pinned, bad):
    """Re-place free vertices around folded triangles harmonically, in growing rings."""
    n = len(X)
    W = _mv(X, F)
    A = _adjacency(F, n)
    region = np.zeros(n, bool)
    region[F[bad].ravel()] = True
    for _ in range(C.WARP_RELAX_RINGS):
        region = region | (A @ region.astype(np.int8) > 0)
        free = region & ~pinned
        fixed = np.flatnonzero(~free)
        Y2 = harmonic_map(W, fixed, Y[fixed])
        bad2 = _folded(Y2, F, X)
        if not len(bad2):
            return Y2, bad2
    return Y, bad
