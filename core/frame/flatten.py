"""Harmonic flattening of the bounding surface S onto its planar domain (paper §2.3, §3.2).

LV: the unit disk centred at (0, 0).  RV: the half of the unit circle centred at (1.25, 0)
with x >= 1.25, the septal arc of the boundary on the straight edge.  The boundary is placed
by arc length and the interior solves the discrete Laplace equation with cotangent weights;
if any flat triangle flips or collapses (cotangent weights can be negative on obtuse meshes)
the map is recomputed with mean value weights (Floater 2003), which guarantee an embedding
for a convex boundary, and the report says so.
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..common.geometry import signed_areas_2d
from ..constants import MIN_FLAT_AREA_REL, RV_CENTER_UV, RV_LEFT_UV, RV_RIGHT_UV
from ..errors import InputError

__all__ = ["FlatMap", "cotangent_weights", "mean_value_weights", "harmonic_map",
           "split_straight_edge_chords", "disk_boundary", "half_disk_boundary", "flatten_surface"]


@dataclass
class FlatMap:
    """Result of flattening S.

    Attributes
    ----------
    V, F : (n', 3) float mm, (m', 3) int -- the surface actually flattened: S itself, or S with
        chords of the straight RV edge split (extra vertices appended after the originals,
        geometrically the same surface).
    uv : (n', 2) float -- flat positions.
    weights : "cotangent" or "mean value".
    n_flipped, n_degenerate : flat triangles with the wrong orientation / ~zero area.
    notes : list of str for the frame's report.
    """
    V: np.ndarray
    F: np.ndarray
    uv: np.ndarray
    boundary: np.ndarray
    weights: str
    n_flipped: int
    n_degenerate: int
    notes: list = field(default_factory=list)


def _corner_cotangents(V, F):
    """Cotangent of the angle at each corner of each face -> (m, 3)."""
    cots = np.empty((len(F), 3))
    for c in range(3):
        a, b, o = V[F[:, c]], V[F[:, (c + 1) % 3]], V[F[:, (c + 2) % 3]]
        u, w = b - a, o - a
        cross = np.linalg.norm(np.cross(u, w), axis=1)
        cots[:, c] = np.einsum("ij,ij->i", u, w) / np.maximum(cross, 1e-300)
    return cots


def cotangent_weights(V, F):
    """Symmetric cotangent weight matrix W, w_ij = (cot a_ij + cot b_ij) / 2 -> (n, n) csr."""
    n = len(V)
    cots = _corner_cotangents(V, F)
    # the corner at c is opposite the edge (c+1, c+2)
    i = np.concatenate([F[:, (c + 1) % 3] for c in range(3)])
    j = np.concatenate([F[:, (c + 2) % 3] for c in range(3)])
    w = 0.5 * np.concatenate([cots[:, c] for c in range(3)])
    W = sp.coo_matrix((np.concatenate([w, w]), (np.concatenate([i, j]), np.concatenate([j, i]))),
                      shape=(n, n))
    return W.tocsr()


def mean_value_weights(V, F):
    """Mean value weights (Floater 2003), w_ij = (tan(a/2) + tan(b/2)) / |v_i - v_j| -> (n, n) csr.

    a, b are the angles at v_i of the two triangles sharing edge ij; positive for every mesh.
    """
    n = len(V)
    rows, cols, vals = [], [], []
    for c in range(3):
        i, j, k = F[:, c], F[:, (c + 1) % 3], F[:, (c + 2) % 3]
        u, w = V[j] - V[i], V[k] - V[i]
        lu, lw = np.linalg.norm(u, axis=1), np.linalg.norm(w, axis=1)
        cosang = np.clip(np.einsum("ij,ij->i", u, w) / np.maximum(lu * lw, 1e-300), -1, 1)
        t = np.tan(0.5 * np.arccos(cosang))          # tan of half the angle at i
        rows += [i, i]
        cols += [j, k]
        vals += [t / np.maximum(lu, 1e-300), t / np.maximum(lw, 1e-300)]
    ij = (np.concatenate(rows), np.concatenate(cols))
    return sp.coo_matrix((np.concatenate(vals), ij), shape=(n, n)).tocsr()


def harmonic_map(W, fixed, fixed_uv):
    """Solve the weighted Laplace equation sum_j w_ij (u_j - u_i) = 0 with ``fixed`` vertices pinned.

    Parameters
    ----------
    W : (n, n) sparse weights (symmetric or not)
    fixed : (b,) int, pinned vertices; fixed_uv : (b, 2) float their positions.

    Returns
    -------
    (n, 2) float
    """
    n = W.shape[0]
    L = sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W
    free = np.ones(n, bool)
    free[fixed] = False
    idx_free = np.flatnonzero(free)
    L = L.tocsr()
    A = L[idx_free][:, idx_free].tocsc()
    rhs = -(L[idx_free][:, fixed] @ fixed_uv)
    uv = np.empty((n, 2))
    uv[fixed] = fixed_uv
    if len(idx_free):
        lu = spla.splu(A)
        uv[idx_free] = lu.solve(np.ascontiguousarray(rhs))
    return uv


def _arc_params(V, path, closed):
    """Normalised cumulative arc length along a vertex path -> (len(path),) in [0, 1)."""
    P = V[path]
    seg = np.linalg.norm(np.diff(np.vstack([P, P[:1]]) if closed else P, axis=0), axis=1)
    total = seg.sum()
    s = np.concatenate([[0.0], np.cumsum(seg)])[: len(path)]
    return s / total


def disk_boundary(V, loop):
    """Unit-circle positions of the loop vertices, counter-clockwise by arc length -> (b, 2)."""
    t = 2 * np.pi * _arc_params(V, loop, closed=True)
    return np.stack([np.cos(t), np.sin(t)], axis=1)


def half_disk_boundary(V, loop, i_left, i_right, septal_arc):
    """Half-disk positions of the loop vertices -> (b, 2).

    The loop is cut at P_L and P_R into two arcs; ``septal_arc`` ("forward": the arc from P_L to
    P_R in loop order, or "backward") goes on the straight edge from (1.25,-1) (P_L) to (1.25,1)
    (P_R), the other on the semicircle x >= 1.25, both by arc length.
    """
    b = len(loop)
    pos = {int(v): k for k, v in enumerate(loop)}
    kl, kr = pos[i_left], pos[i_right]
    fwd = loop[(kl + np.arange((kr - kl) % b + 1)) % b]            # P_L ... P_R in loop order
    bwd = loop[(kr + np.arange((kl - kr) % b + 1)) % b]            # P_R ... P_L in loop order
    uv = np.empty((len(V), 2))
    if septal_arc == "forward":
        septal, lateral = fwd, bwd                                 # P_L -> P_R, P_R -> P_L
    else:
        septal, lateral = bwd[::-1], fwd[::-1]                     # re-ordered the same way

    def seg_len(path):
        return np.linalg.norm(np.diff(V[path], axis=0), axis=1)

    s_sep = np.concatenate([[0.0], np.cumsum(seg_len(septal))]) / seg_len(septal).sum()
    s_lat = np.concatenate([[0.0], np.cumsum(seg_len(lateral))]) / seg_len(lateral).sum()
    uv[septal] = RV_LEFT_UV + s_sep[:, None] * (RV_RIGHT_UV - RV_LEFT_UV)
    ang = np.pi / 2 - np.pi * s_lat                                # P_R (+90 deg) -> P_L (-90 deg)
    uv[lateral] = RV_CENTER_UV + np.stack([np.cos(ang), np.sin(ang)], axis=1)
    uv[i_left], uv[i_right] = RV_LEFT_UV, RV_RIGHT_UV
    return uv[loop], septal


def split_straight_edge_chords(V, F, on_line):
    """Split every interior edge whose two ends lie on the straight edge of the half disk.

    Such an edge (a "chord" of the straight boundary, e.g. the inner edge of an ear triangle)
    would be mapped onto the line and collapse its triangles to zero area.  Each is split at its
    midpoint, which lies on the surface, so the geometry is unchanged; new vertices are appended.

    Parameters
    ----------
    V : (n, 3) float, F : (m, 3) int, on_line : (n,) bool -- vertices placed on the straight edge.

    Returns
    -------
    V2 (n + k, 3), F2 (m + 2k, 3), k
    """
    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    added = 0
    while True:
        e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
        key = np.sort(e, axis=1)
        uniq, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        inv = inv.ravel()
        bad = (cnt == 2) & on_line[uniq[:, 0]] & on_line[uniq[:, 1]]
        if not np.any(bad):
            return V, F, added
        # split a set of bad edges no two of which share a face (the rest in the next round)
        fid = np.tile(np.arange(len(F)), 3)
        corner = np.repeat(np.arange(3), len(F))
        cand = np.flatnonzero(bad[inv])
        used = np.zeros(len(F), bool)
        chosen_edges, split_rows = set(), []
        for r in cand[np.argsort(inv[cand], kind="stable")]:        # few edges: a short loop
            ed = inv[r]
            if ed in chosen_edges:
                continue
            rows = np.flatnonzero(inv == ed)
            if used[fid[rows]].any():
                continue
            used[fid[rows]] = True
            chosen_edges.add(ed)
            split_rows.append(rows)
        newF = [F[~used]]
        newV = [V]
        on_new = []
        for _k, rows in enumerate(split_rows):
            a, b = uniq[inv[rows[0]]]
            m = len(V) + sum(len(x) for x in newV[1:])
            newV.append(0.5 * (V[a] + V[b])[None])
            on_new.append(False)
            for r in rows:
                f, c = fid[r], corner[r]
                p, q, o = F[f, c], F[f, (c + 1) % 3], F[f, (c + 2) % 3]    # edge p->q, opposite o
                newF.append(np.array([[p, m, o], [m, q, o]]))
        V = np.vstack(newV)
        F = np.vstack(newF)
        on_line = np.concatenate([on_line, np.array(on_new, bool)])
        added += len(split_rows)


def _flat_quality(uv, F, domain_area):
    area = signed_areas_2d(uv, F)
    sign = 1.0 if np.sum(area > 0) >= np.sum(area < 0) else -1.0
    tiny = MIN_FLAT_AREA_REL * domain_area
    n_deg = int(np.count_nonzero(np.abs(area) <= tiny))
    n_flip = int(np.count_nonzero(sign * area < -tiny))
    return n_flip, n_deg


def flatten_surface(V, F, loop, ventricle, i_left, i_right, septal_vertex=None):
    """Flatten S onto the disk (LV) or half disk (RV) with the boundary placed by arc length.

    Parameters
    ----------
    V : (n, 3) float, mm; F : (m, 3) int; loop : (b,) int, the ordered boundary loop of S
    ventricle : "LV" or "RV"
    i_left, i_right : int, boundary vertices P_L, P_R (used by the RV to split the boundary)
    septal_vertex : int or None, RV only: a boundary vertex on the septal arc (default: the
        shorter of the two arcs between P_L and P_R).

    Returns
    -------
    FlatMap (for the LV not yet rotated: see :mod:`core.frame.align`).
    """
    notes = []
    if ventricle == "LV":
        buv = disk_boundary(V, loop)
        domain_area = np.pi
        Vf, Ff = V, F
    else:
        b = len(loop)
        pos = {int(v): k for k, v in enumerate(loop)}
        kl, kr = pos[i_left], pos[i_right]
        fwd = loop[(kl + np.arange((kr - kl) % b + 1)) % b]
        bwd = loop[(kr + np.arange((kl - kr) % b + 1)) % b]
        if septal_vertex is not None:
            if septal_vertex not in pos:
                raise InputError(f"the septal-arc vertex {septal_vertex} is not on the boundary of S; "
                                 "name a boundary vertex between the two septal landmarks")
            arc = "forward" if septal_vertex in set(fwd.tolist()) else "backward"
        else:
            def length(path):
                return np.linalg.norm(np.diff(V[path], axis=0), axis=1).sum()

            arc = "forward" if length(fwd) <= length(bwd) else "backward"
        buv, septal = half_disk_boundary(V, loop, i_left, i_right, arc)
        on_line = np.zeros(len(V), bool)
        on_line[septal] = True
        Vf, Ff, k = split_straight_edge_chords(V, F, on_line)
        if k:
            notes.append(f"split {k} interior edge(s) joining two vertices of the septal arc "
                         "(they would collapse on the straight edge); geometry unchanged")
        domain_area = np.pi / 2
    weights = "cotangent"
    uv = harmonic_map(cotangent_weights(Vf, Ff), loop, buv)
    n_flip, n_deg = _flat_quality(uv, Ff, domain_area)
    if n_flip or n_deg:
        notes.append(f"cotangent weights gave {n_flip} flipped and {n_deg} degenerate triangles "
                     "(obtuse mesh); used mean value weights, which guarantee an embedding")
        weights = "mean value"
        uv = harmonic_map(mean_value_weights(Vf, Ff), loop, buv)
        n_flip, n_deg = _flat_quality(uv, Ff, domain_area)
    return FlatMap(V=Vf, F=Ff, uv=uv, boundary=np.asarray(loop), weights=weights,
                   n_flipped=n_flip, n_degenerate=n_deg, notes=notes)
