"""The base region of a frame, measured independently of the frame's own machinery (issue 19).

Shared by ``bench/bench_base.py`` (the table) and ``tests/core/frame/test_base_region.py`` (its
acceptance).  Public API of ``core`` only.

The *base centre* is the point above (along the base normal) the arc-length centroid of the
basal rim where the rim's harmonic surface of closure passes.  The surface of closure is the
graph, over the best-fitting base plane, of the harmonic function with the rim heights on the
rim polygon (the maximum principle keeps it within the rim's own heights).  Here it is computed
by a second-order finite-difference solve on a fine grid (``REF_STEP``), with no part of the
frame's warp, and closes S for an independent ray-parity inside test.
"""

import os
import sys as _sys

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

_sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import core  # noqa: E402

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
DATA = os.path.join(ROOT, "data")
REF_STEP = 0.25          # mm, grid of the reference harmonic closure
MARGIN = 0.5             # mm, cavity samples at least this far from S and from the closure
CENTRE_CLEAR = 6.0       # mm, and at least this far from the rim centroid and the base centre


def rim_plane(V, loop, apex):
    """(centroid (3,), axes (3, 3): rows e1, e2, e3 with e3 the base normal away from the apex)."""
    P, Q = V[loop], np.roll(V[loop], -1, axis=0)
    w = np.linalg.norm(Q - P, axis=1)
    c = ((P + Q) * 0.5 * w[:, None]).sum(axis=0) / w.sum()
    _, _, vt = np.linalg.svd(V[loop] - c, full_matrices=False)
    e1, e3 = vt[0], vt[2]
    if np.dot(V[apex] - c, e3) > 0:
        e3 = -e3
    e2 = np.cross(e3, e1)
    return c, np.stack([np.cross(e2, e3), e2, e3])


def _inside_polygon(p, poly):
    a, b = poly, np.roll(poly, -1, axis=0)
    py = p[:, 1:2]
    straddle = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (b[None, :, 0] - a[None, :, 0]) / (b[None, :, 1] - a[None, :, 1])
        xs = a[None, :, 0] + (py - a[None, :, 1]) * slope
    return (straddle & (p[:, :1] < xs)).sum(axis=1) % 2 == 1


def _nearest_rim_height(p, poly, h):
    """Height of the rim polyline (linear along each edge) at its nearest point to each p."""
    a, b = poly, np.roll(poly, -1, axis=0)
    ha, hb = h, np.roll(h, -1)
    ab = b - a
    out = np.empty(len(p))
    for s in range(0, len(p), 4096):
        q = p[s:s + 4096]
        t = (np.einsum("nkj,kj->nk", q[:, None] - a[None], ab) / (ab ** 2).sum(1)).clip(0, 1)
        d = np.linalg.norm(a[None] + t[..., None] * ab[None] - q[:, None], axis=2)
        j = np.argmin(d, axis=1)
        tj = t[np.arange(len(q)), j]
        out[s:s + 4096] = ha[j] + tj * (hb[j] - ha[j])
    return out


class HarmonicClosure:
    """The rim's harmonic surface of closure over its base plane (finite differences, ``step`` mm)."""

    def __init__(self, xy, h, step=REF_STEP):
        self.xy, self.h, self.step = xy, h, step
        lo = xy.min(axis=0) - 2 * step
        n = np.ceil((xy.max(axis=0) + 2 * step - lo) / step).astype(int) + 1
        gx, gy = np.meshgrid(lo[0] + step * np.arange(n[0]), lo[1] + step * np.arange(n[1]), indexing="ij")
        G = np.column_stack([gx.ravel(), gy.ravel()])
        inside = _inside_polygon(G, xy)
        # nodes outside the rim take the height of the nearest rim point (first order at the
        # rim, the solve is second order inside)
        val = np.zeros(len(G))
        near = ~inside & (_dist_to_polyline(G, xy) < 3 * step)
        val[near] = _nearest_rim_height(G[near], xy, h)
        uid = np.full(len(G), -1)
        uid[inside] = np.arange(inside.sum())
        idx = np.flatnonzero(inside)
        i, j = np.unravel_index(idx, n)
        rows, cols = [np.arange(len(idx))], [np.arange(len(idx))]
        data, rhs = [np.full(len(idx), 4.0)], np.zeros(len(idx))
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            q = np.ravel_multi_index((i + di, j + dj), n)
            inn = uid[q] >= 0
            rows.append(np.flatnonzero(inn))
            cols.append(uid[q[inn]])
            data.append(np.full(inn.sum(), -1.0))
            rhs[~inn] += val[q[~inn]]
        A = sp.csr_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(len(idx), len(idx)))
        val[idx] = spsolve(A, rhs)
        self.lo, self.n, self.grid = lo, n, val.reshape(n)

    def __call__(self, p):
        """Height of the closure at plane points p (k, 2) (bilinear; inside the rim)."""
        f = (np.asarray(p, float) - self.lo) / self.step
        i = np.clip(np.floor(f).astype(int), 0, self.n - 2)
        t = f - i
        g = self.grid
        i0, i1, t0, t1 = i[:, 0], i[:, 1], t[:, 0], t[:, 1]
        return ((1 - t0) * (1 - t1) * g[i0, i1] + t0 * (1 - t1) * g[i0 + 1, i1]
                + (1 - t0) * t1 * g[i0, i1 + 1] + t0 * t1 * g[i0 + 1, i1 + 1])


def _dist_to_polyline(p, poly):
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    out = np.empty(len(p))
    for s in range(0, len(p), 4096):
        q = p[s:s + 4096]
        t = (np.einsum("nkj,kj->nk", q[:, None] - a[None], ab) / (ab ** 2).sum(1)).clip(0, 1)
        out[s:s + 4096] = np.linalg.norm(a[None] + t[..., None] * ab[None] - q[:, None], axis=2).min(axis=1)
    return out


def closure_cap(xy, h, closure, c, axes, rings=24):
    """Triangles (t, 3, 3), world mm, of the closure over the rim: rings towards the centroid."""
    b = len(xy)
    s = np.linspace(0.0, 1.0, rings + 1)[1:]                 # s = 1: the rim itself
    P = xy[None] * s[:, None, None]                          # (rings, b, 2), the centroid at (0, 0)
    z = closure(P.reshape(-1, 2)).reshape(rings, b)
    z[-1] = h
    L = np.concatenate([P, z[..., None]], axis=2).reshape(-1, 3)
    L = np.vstack([[0.0, 0.0, float(closure(np.zeros((1, 2)))[0])], L])
    W = L @ axes + c
    k = np.arange(b)
    tris = [np.stack([np.zeros(b, int), 1 + k, 1 + (k + 1) % b], 1)]
    for r in range(rings - 1):
        a0, a1 = 1 + r * b + k, 1 + r * b + (k + 1) % b
        b0, b1 = a0 + b, a1 + b
        tris += [np.stack([a0, b0, b1], 1), np.stack([a0, b1, a1], 1)]
    return W[np.concatenate(tris)]


def measure(frame, step=1.0):
    """The base-region numbers of a frame -> dict.

    Cavity points: a ``step`` mm lattice inside S closed by the reference closure (ray parity),
    at least ``MARGIN`` from S and from the closure, ``CENTRE_CLEAR`` from the rim centroid and
    the base centre.  Counts flagged points (any flag) among them, by flag, and their heights
    relative to the rim plane; H's world centre against the base centre.
    """
    V, F = frame.vertices, frame.faces
    loop = frame.boundary
    c, axes = rim_plane(V, loop, frame.landmarks.apex)
    X = (V - c) @ axes.T
    xy, h = X[loop, :2], X[loop, 2]
    closure = HarmonicClosure(xy, h)
    centre = c + axes[2] * float(closure(np.zeros((1, 2)))[0])
    h_world = frame.base.to_world(np.zeros((1, 3)))[0]
    T = np.concatenate([V[F], closure_cap(xy, h, closure, c, axes)])
    # fan caps of the inner openings (the frame's own zero-flux caps)
    for lp in frame.openings:
        lp = np.asarray(lp)
        m = np.broadcast_to(V[lp].mean(axis=0), (len(lp), 3))
        T = np.concatenate([T, np.stack([m, V[lp], V[np.roll(lp, -1)]], axis=1)])
    lo, hi = X.min(axis=0), X.max(axis=0)
    g = [np.arange(lo[a] + 0.5 * step * 0.37, hi[a], step) for a in range(3)]
    L = np.stack(np.meshgrid(*g, indexing="ij"), axis=-1).reshape(-1, 3)
    L = L[_inside_polygon(L[:, :2], xy) | (L[:, 2] < h.min() - 1.0)]
    zc = np.full(len(L), np.inf)
    inpoly = _inside_polygon(L[:, :2], xy)
    zc[inpoly] = closure(L[inpoly, :2])
    L = L[(L[:, 2] < zc - MARGIN)]
    P = L @ axes + c
    clear = np.minimum(np.linalg.norm(P - c, axis=1), np.linalg.norm(P - centre, axis=1)) > CENTRE_CLEAR
    P = P[clear]
    P = P[core.points_inside_closed(T, P)]
    Q = core.nearest_on_surface(V, F, P)[0]
    P = P[np.linalg.norm(Q - P, axis=1) > MARGIN]
    _, flags = frame.forward(P, return_flags=True)
    bad = flags != 0
    zb = ((P[bad] - c) @ axes[2]) if bad.any() else np.zeros(0)
    return dict(points=len(P), flagged=int(bad.sum()), share=float(bad.mean()) if len(P) else 0.0,
                by_flag=core.constants.describe_flags(flags[bad]) if bad.any() else "",
                depth=(float(-zb.max()), float(-zb.min())) if bad.any() else None,
                rim=(float(h.min()), float(h.max())), centre_offset=float(np.linalg.norm(h_world - centre)),
                centre_signed=float((h_world - centre) @ axes[2]),
                centre_from_centroid=float(np.linalg.norm(h_world - c)), flags=flags, P=P)


# --- the hearts ---------------------------------------------------------------------------------

LV_SEPTAL = (717, 4468)


def _read(*parts):
    V, F = core.read_mesh(os.path.join(DATA, *parts))[:2]
    return np.asarray(V, float), np.asarray(F, np.int64)


def _ring(F, v, rings=1):
    vs = np.array([v])
    for _ in range(rings):
        faces = np.flatnonzero(np.isin(F, vs).any(axis=1))
        vs = np.unique(F[faces])
    return faces


def corrupt(V, F, rng):
    """The Cobiveco LV as a segmentation export: duplicate faces, a non-manifold fan and fin,
    two small holes, a flipped patch and a duplicated seam."""
    n = len(V)
    # two small holes (1-ring of two vertices far apart)
    far = [1000, 4000]
    F = np.delete(F, np.concatenate([_ring(F, v) for v in far]), axis=0)
    # a flipped patch (2-ring of a vertex)
    flip = _ring(F, 2500, 2)
    F[flip] = F[flip][:, ::-1]
    # a non-manifold fan at vertex 3000 (two triangles sticking out, joined only there)
    p = V[3000]
    V = np.concatenate([V, p + [[3.0, 0, 0], [3.0, 3.0, 0], [0, 3.0, 0]]])
    F = np.concatenate([F, [[3000, n, n + 1], [3000, n + 1, n + 2]]])
    # a fin: a third face on an interior edge
    a, b = F[_ring(F, 2000)[0], :2]
    V = np.concatenate([V, [(V[a] + V[b]) / 2 + [0, 0, 2.0]]])
    F = np.concatenate([F, [[a, b, len(V) - 1]]])
    # duplicate faces (some reversed)
    dup = rng.choice(len(F), 40, replace=False)
    F = np.concatenate([F, F[dup[:20]], F[dup[20:]][:, ::-1]])
    # a duplicated seam: faces above a plane use copies of their vertices
    c = np.median(V[:, 1])
    top = V[F].mean(axis=1)[:, 1] > c
    V = np.concatenate([V, V])
    F[top] += len(V) // 2
    used = np.zeros(len(V), bool)
    used[F] = True
    new = np.cumsum(used) - 1
    return V[used], new[F]


def dirty_lv():
    """The Cobiveco LV as a segmentation export (:func:`corrupt`), prepared."""
    V, F = _read("cobiveco_geo2", "heart_endo_lv.ply")
    V, F = corrupt(V, F, np.random.default_rng(0))
    V2, F2, rep = core.prepare_surface(V, F)
    loop = core.boundary_loops(F2)[0]
    # the septal landmarks: the rim vertices nearest the clean LV's
    V0, _ = _read("cobiveco_geo2", "heart_endo_lv.ply")
    sep = tuple(int(loop[np.argmin(np.linalg.norm(V2[loop] - V0[i], axis=1))]) for i in LV_SEPTAL)
    return V2, F2, sep


def cases():
    """{name: (V, F, ventricle, septal)} of the issue's table (lazily built)."""
    def cob_lv():
        V, F = _read("cobiveco_geo2", "heart_endo_lv.ply")
        return V, F, "LV", LV_SEPTAL

    def cob_rv():
        lv = _read("cobiveco_geo2", "heart_endo_lv.ply")
        V, F = _read("cobiveco_geo2", "heart_endo_rv.ply")
        i, j, _ = core.propose_rv_insertions(*lv, V, F)
        return V, F, "RV", (int(i), int(j))

    def bivme(v, k):
        def make():
            # openings kept; the septal landmarks from the heart's other ventricle (automatic)
            lv, rv = (core.prepare_surface(*_read("bivme_patient1", f"patient1_{w}_ENDOCARDIAL_{k}.obj"))[:2]
                      for w in ("LV", "RV"))
            i, j, _ = core.propose_rv_insertions(*lv, *rv)
            if v == "RV":
                return *rv, v, (int(i), int(j))
            left, right, _ = core.lv_septal_from_rv(*lv, rv[0][[i, j]])
            return *lv, v, (int(left), int(right))
        return make

    def dirty():
        V, F, sep = dirty_lv()
        return V, F, "LV", sep

    return {"Cobiveco LV": cob_lv, "Cobiveco RV": cob_rv,
            "biv-me RV 000, openings kept": bivme("RV", "000"),
            "biv-me LV 000, openings kept": bivme("LV", "000"),
            "prepared dirty LV": dirty}
