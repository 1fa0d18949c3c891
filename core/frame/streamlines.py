"""Gradient streamlines of the Laplace field, traced for many points at once (paper eqs. 6-10).

The field's gradient is sampled at the grid nodes (derivative of the cubic B-spline of f) and
interpolated with quadratic B-splines: a C1 vector field (27 coefficients a point instead of
64; measured as accurate as cubic interpolation on the analytic case and 25 % faster).
Streamlines are parametrised by arc length (unit speed), so the ODE's "time" is the arc length
d needs.  Dormand-Prince 5(4) with per-point step control in voxel
units; every point advances in one vectorized batch, finished points leave the batch.

Stops (exact, on the interpolating cubic Hermite of the accepted step):
- S: the step crosses a triangle of S (candidates from a k-d tree, Moller-Trumbore, then
  Newton on the Hermite cubic against the triangle's plane) -> triangle + barycentrics;
- H: the step enters the sphere of radius r_H (the hemisphere's curved face);
- a prescribed arc length (the inverse map stops exactly at d * L).
"""

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..constants import TRACE_RTOL, TRACE_MAX_STEP, TRACE_MIN_STEP, TRACE_MAX_STEPS
from ..common.geometry import TriangleIndex3D, segment_triangle_intersections

__all__ = ["GradientField", "TraceResult", "trace", "STOP_S", "STOP_H", "STOP_LENGTH", "STOP_STALLED",
           "STOP_PASSED"]

STOP_S, STOP_H, STOP_LENGTH, STOP_STALLED, STOP_PASSED = 0, 1, 2, 3, 4

# Dormand-Prince 5(4)
_C = np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1])
_A = [[], [1 / 5], [3 / 40, 9 / 40], [44 / 45, -56 / 15, 32 / 9],
      [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
      [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
      [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]]
_E = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


GRADIENT_ORDER = 2          # B-spline order of the gradient interpolant (f itself: cubic)


class GradientField:
    """C1 interpolant of grad f in the base frame (quadratic B-splines of its node samples).

    Parameters
    ----------
    f : (nx, ny, nz) float, extended field (NaN where undefined)
    lo : (3,) float, position of node (0,0,0), mm; h : float voxel size, mm
    """

    def __init__(self, f, lo, h):
        self.lo, self.h = np.asarray(lo, float), float(h)
        f = np.array(f, float)
        bad = ~np.isfinite(f)
        if bad.any():            # fill far nodes by the nearest defined value (never reached by a trace)
            _, ind = ndimage.distance_transform_edt(bad, return_indices=True)
            f = f[tuple(ind)]
        c = ndimage.spline_filter(f, order=3, mode="nearest")
        self.fcoef = c
        smooth = np.array([1 / 6, 2 / 3, 1 / 6])
        diff = np.array([-0.5, 0.0, 0.5]) / self.h
        self.gcoef = []
        for a in range(3):
            g = c
            for b in range(3):
                g = ndimage.correlate1d(g, diff if a == b else smooth, axis=b, mode="nearest")
            self.gcoef.append(ndimage.spline_filter(g, order=GRADIENT_ORDER, mode="nearest"))

    def _idx(self, X):
        return ((X - self.lo) / self.h).T

    def gradient(self, X):
        """grad f at local points X (k, 3) -> (k, 3)."""
        idx = self._idx(X)
        return np.stack([ndimage.map_coordinates(c, idx, order=GRADIENT_ORDER, prefilter=False,
                                                 mode="nearest") for c in self.gcoef], axis=1)

    def value(self, X):
        """f at local points X (k, 3) -> (k,)."""
        return ndimage.map_coordinates(self.fcoef, self._idx(X), order=3, prefilter=False, mode="nearest")


@dataclass
class TraceResult:
    """End of each streamline: ``point`` (k,3) local mm, ``length`` (k,) arc length mm,
    ``stop`` (k,) STOP_* code, ``tri`` (k,) triangle of S hit (-1), ``bary`` (k,3)."""
    point: np.ndarray
    length: np.ndarray
    stop: np.ndarray
    tri: np.ndarray
    bary: np.ndarray
    steps: int


def _hermite(x0, x1, v0, v1, ds, tau):
    t = tau[:, None]
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1) * x0 + (t3 - 2 * t2 + t) * ds[:, None] * v0
            + (-2 * t3 + 3 * t2) * x1 + (t3 - t2) * ds[:, None] * v1)


def _hermite_d(x0, x1, v0, v1, ds, tau):
    t = tau[:, None]
    t2 = t * t
    return ((6 * t2 - 6 * t) * x0 + (3 * t2 - 4 * t + 1) * ds[:, None] * v0
            + (-6 * t2 + 6 * t) * x1 + (3 * t2 - 2 * t) * ds[:, None] * v1)


def trace(field, X0, direction, surface=None, radius=None, max_length=None, depth_stop=None,
          rtol=TRACE_RTOL, progress=None):
    """Trace unit-speed streamlines of ``direction * grad f`` from X0 until a stop.

    Parameters
    ----------
    field : GradientField
    X0 : (k, 3) float, start points (local mm)
    direction : +1 (towards H, increasing f) or -1 (towards S)
    surface : :class:`core.common.geometry.TriangleIndex3D` of S (local mm), or (V_local (n,3), F (m,3)),
        to stop on S; None: S is no stop
    radius : float r_H to stop on H's sphere, or None
    max_length : (k,) float arc length at which to stop exactly, or None
    depth_stop : (d (k,) float, L1 :class:`core.frame.depth.ArcLengthField`) or None: stop exactly where
        s / (s + L1(x)) = d, s the arc length travelled (the inverse map's stop)
    rtol : local error per step relative to the voxel size

    Returns
    -------
    TraceResult
    """
    X0 = np.asarray(X0, float)
    k = len(X0)
    h = field.h
    tol = rtol * h
    hmax, hmin = TRACE_MAX_STEP * h, TRACE_MIN_STEP * h
    out = TraceResult(point=X0.copy(), length=np.zeros(k), stop=np.full(k, STOP_STALLED, np.int8),
                      tri=np.full(k, -1, np.int64), bary=np.full((k, 3), np.nan), steps=0)
    if k == 0:
        return out
    index = surface if isinstance(surface, TriangleIndex3D) or surface is None else TriangleIndex3D(*surface)
    limit = np.full(k, np.inf) if max_length is None else np.asarray(max_length, float).copy()

    def vel(X):
        g = field.gradient(X) * direction
        n = np.linalg.norm(g, axis=1)
        return g / np.maximum(n, 1e-300)[:, None], n

    act = np.arange(k)
    x = X0.copy()
    s = np.zeros(k)
    # first step: the inverse starts on S, where the extrapolated field is rough; others start inside
    step = np.full(k, (2.0 if surface is not None else 0.5) * h)
    v, gn = vel(x)
    fval = field.value(x)
    out.stop[gn <= 1e-12] = STOP_STALLED
    alive = gn > 1e-12
    done_len = limit <= 0
    out.stop[done_len & alive] = STOP_LENGTH
    alive &= ~done_len
    act = act[alive]
    # spatial order (by grid cell): neighbouring points share cache lines in every interpolation
    cell = np.floor((x[act] - field.lo) / h).astype(np.int64)
    act = act[np.lexsort((cell[:, 2], cell[:, 1], cell[:, 0]))]
    xa, sa, va, ha, fa, na = x[act], s[act], v[act], step[act], fval[act], gn[act]
    ha = np.minimum(ha, limit[act] - sa).clip(hmin, None)
    n_steps = 0
    max_arc = 4.0 * h * np.linalg.norm(field.fcoef.shape)       # no streamline is longer
    while len(act) and n_steps < TRACE_MAX_STEPS:
        n_steps += 1
        hs = np.minimum(np.minimum(ha, hmax), limit[act] - sa)
        # never step far beyond S or into H, where the field is only an extrapolation
        if surface is not None:
            # the field roughens towards S (boundary discretisation, extrapolation beyond it):
            # steps that grow as they approach it are mostly rejected (40-50 % within 8 voxels),
            # so propose at most 0.4 x the distance (+ a quarter voxel, so S is crossed): 20 %
            # fewer evaluations and an 8x smaller round-trip maximum than a plain overshoot cap
            dist = (fa + 1.0) / np.maximum(na, 1e-12)            # distance to S, to first order
            hs = np.minimum(hs, np.maximum(0.25 * h, 0.4 * dist + 0.25 * h))
        if radius is not None:
            hs = np.minimum(hs, np.maximum(h, np.linalg.norm(xa, axis=1) - radius + h))
        hs = np.maximum(hs, 1e-300)
        ks = [va]
        kn = []
        for st in range(1, 7):
            y = xa + hs[:, None] * sum(_A[st][j] * ks[j] for j in range(st) if _A[st][j] != 0)
            kv, kgn = vel(y)
            ks.append(kv)
            kn.append(kgn)
        x_new = xa + hs[:, None] * sum(_A[6][j] * ks[j] for j in range(6) if _A[6][j] != 0)
        err = np.linalg.norm(hs[:, None] * sum(_E[j] * ks[j] for j in range(7) if _E[j] != 0), axis=1)
        v_new, g_new = ks[6], kn[5]
        ok = (err <= tol) | (hs <= hmin)
        fac = np.clip(0.85 * (tol / np.maximum(err, 1e-300)) ** 0.2, 0.2, 2.5)
        # a step forced through at the minimum size means the field is not smooth there (beyond its
        # extension): the streamline stalls rather than crawl
        stalled = ((g_new <= 1e-12) | (np.min(np.stack(kn), axis=0) <= 1e-12)
                   | ((err > tol) & (hs <= 10 * hmin)))
        # the field is mirror-symmetric about the base plane, so a step that strays across it
        # follows the image of a true streamline: events are tested on the reflected step
        xr0, xr1 = _reflect(xa, va), _reflect(x_new, v_new)
        vr0 = np.where((xa[:, 2] > 0)[:, None], va * [1, 1, -1], va)
        vr1 = np.where((x_new[:, 2] > 0)[:, None], v_new * [1, 1, -1], v_new)
        f_new = field.value(x_new) if surface is not None else None
        finished = np.zeros(len(act), bool)
        tau_hit = np.full(len(act), np.inf)
        tri_hit = np.full(len(act), -1, np.int64)
        bary_hit = np.full((len(act), 3), np.nan)
        stop_code = np.full(len(act), -1)
        # --- H: entering the sphere
        if radius is not None:
            r1 = np.linalg.norm(x_new, axis=1)
            cand = np.flatnonzero(ok & (r1 <= radius))
            if len(cand):
                tau = _sphere_tau(xr0[cand], xr1[cand], vr0[cand], vr1[cand], hs[cand], radius)
                tau_hit[cand] = tau
                stop_code[cand] = STOP_H
        # --- S: crossing a triangle
        if surface is not None:
            near = ok & (np.minimum(fa, f_new) < -1.0 + 3.0 * h * np.maximum(g_new, 1e-3))
            cand = np.flatnonzero(near)
            if len(cand):
                tau, tri, bary = _surface_hits(index, xr0[cand], xr1[cand], vr0[cand], vr1[cand], hs[cand])
                better = tau < tau_hit[cand]
                c2 = cand[better]
                tau_hit[c2], tri_hit[c2], bary_hit[c2] = tau[better], tri[better], bary[better]
                stop_code[c2] = STOP_S
            # clearly beyond S without a crossing (e.g. slipped past the rim edge): stop there;
            # the caller takes the nearest point of S
            past = ok & (stop_code < 0) & (f_new < -1.0 - 2.0 * h * np.maximum(g_new, 1e-3))
            tau_hit[past] = 0.0
            stop_code[past] = STOP_PASSED
        # --- prescribed normalised depth
        if depth_stop is not None:
            dd, l1 = depth_stop[0][act], depth_stop[1]
            g1 = (1 - dd) * (sa + hs) - dd * l1.value(xr1)
            cand = np.flatnonzero(ok & (g1 >= 0))          # may come before an H crossing in this step
            if len(cand):
                g0 = (1 - dd[cand]) * sa[cand] - dd[cand] * l1.value(xr0[cand])
                tau = _depth_tau(xr0[cand], xr1[cand], vr0[cand], vr1[cand], hs[cand], sa[cand],
                                 dd[cand], g0, g1[cand], l1)
                better = tau < tau_hit[cand]
                tau_hit[cand[better]] = tau[better]
                stop_code[cand[better]] = STOP_LENGTH
        # --- prescribed arc length
        reach = ok & (sa + hs >= limit[act] * (1 - 1e-15)) & (stop_code < 0)
        tau_hit[reach] = 1.0
        stop_code[reach] = STOP_LENGTH
        ev = np.flatnonzero(stop_code >= 0)
        if len(ev):
            tau = tau_hit[ev]
            p = _hermite(xr0[ev], xr1[ev], vr0[ev], vr1[ev], hs[ev], tau)
            gi = act[ev]
            out.point[gi] = np.where((tau == 1.0)[:, None], xr1[ev], p)
            out.length[gi] = sa[ev] + tau * hs[ev]
            out.stop[gi] = stop_code[ev]
            out.tri[gi] = tri_hit[ev]
            out.bary[gi] = bary_hit[ev]
            finished[ev] = True
        st_idx = np.flatnonzero((stalled | (sa > max_arc)) & ~finished)
        if len(st_idx):
            gi = act[st_idx]
            out.point[gi], out.length[gi], out.stop[gi] = xa[st_idx], sa[st_idx], STOP_STALLED
            finished[st_idx] = True
        adv = ok & ~finished
        xa = np.where(adv[:, None], x_new, xa)
        va = np.where(adv[:, None], v_new, va)
        na = np.where(adv, g_new, na)
        sa = np.where(adv, sa + hs, sa)
        if f_new is not None:
            fa = np.where(adv, f_new, fa)
        ha = np.where(ok, hs * fac, hs * np.minimum(fac, 0.9)).clip(hmin, hmax)
        keep = ~finished
        act, xa, va, sa, ha, fa, na = act[keep], xa[keep], va[keep], sa[keep], ha[keep], fa[keep], na[keep]
        if progress is not None and n_steps % 20 == 0:
            progress(1.0 - len(act) / k, f"tracing: {k - len(act)}/{k} streamlines done")
    if len(act):
        out.point[act], out.length[act], out.stop[act] = _reflect(xa, va), sa, STOP_STALLED
    out.point[:, 2] = -np.abs(out.point[:, 2])
    out.steps = n_steps
    return out


def _reflect(x, v):
    """Image of points in the cavity half-space z <= 0."""
    return np.where((x[:, 2] > 0)[:, None], x * [1, 1, -1], x)


def _depth_tau(x0, x1, v0, v1, ds, s0, d, g0, g1, l1, iters=10):
    """Step parameter where (1-d) s - d L1(x) changes sign (modified regula falsi on the Hermite)."""
    k = len(x0)
    a, b = np.zeros(k), np.ones(k)
    ga, gb = g0.copy(), g1.copy()
    best_t, best_g = np.ones(k), np.abs(g1)
    for _ in range(iters):
        den = gb - ga
        t = np.where(np.abs(den) > 1e-300, b - gb * (b - a) / np.where(den == 0, 1, den), 0.5 * (a + b))
        t = np.clip(t, 0, 1)
        g = (1 - d) * (s0 + t * ds) - d * l1.value(_hermite(x0, x1, v0, v1, ds, t))
        better = np.abs(g) < best_g
        best_t, best_g = np.where(better, t, best_t), np.where(better, np.abs(g), best_g)
        left = g < 0
        a, ga, gb = np.where(left, t, a), np.where(left, g, 0.5 * ga), np.where(left, 0.5 * gb, gb)
        b, gb = np.where(left, b, t), np.where(left, gb, g)
    return best_t


def _sphere_tau(x0, x1, v0, v1, ds, r):
    """Parameter in [0,1] where the step's Hermite cubic reaches |x| = r (Newton from the chord)."""
    d = x1 - x0
    a = (d * d).sum(1)
    b = 2 * (x0 * d).sum(1)
    c = (x0 * x0).sum(1) - r * r
    disc = np.maximum(b * b - 4 * a * c, 0)
    tau = np.clip((-b - np.sqrt(disc)) / np.maximum(2 * a, 1e-300), 0, 1)
    for _ in range(4):
        p = _hermite(x0, x1, v0, v1, ds, tau)
        dp = _hermite_d(x0, x1, v0, v1, ds, tau)
        g = (p * p).sum(1) - r * r
        dg = 2 * (p * dp).sum(1)
        tau = np.clip(tau - g / np.where(np.abs(dg) > 1e-300, dg, 1e-300), 0, 1)
    return tau


def _surface_hits(index, x0, x1, v0, v1, ds):
    """First crossing of each step with S -> (tau (k,), tri (k,), bary (k,3)); tau = inf: none."""
    k = len(x0)
    mid = 0.5 * (x0 + x1)
    half = 0.5 * np.linalg.norm(x1 - x0, axis=1) + 1e-9
    q, t = index.candidates(mid, half)
    tau = np.full(k, np.inf)
    tri = np.full(k, -1, np.int64)
    bary = np.full((k, 3), np.nan)
    if not len(q):
        return tau, tri, bary
    T = index.V[index.F[t]]
    hit, tt, bc = segment_triangle_intersections(x0[q], x1[q], T, eps=1e-7)
    q, t, tt, bc, T = q[hit], t[hit], tt[hit], bc[hit], T[hit]
    if not len(q):
        return tau, tri, bary
    # refine on the Hermite cubic against each candidate's plane
    nrm = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    off = (nrm * T[:, 0]).sum(1)
    tau_c = tt.clip(0, 1)
    for _ in range(4):
        p = _hermite(x0[q], x1[q], v0[q], v1[q], ds[q], tau_c)
        dp = _hermite_d(x0[q], x1[q], v0[q], v1[q], ds[q], tau_c)
        g = (nrm * p).sum(1) - off
        dg = (nrm * dp).sum(1)
        tau_c = np.clip(tau_c - g / np.where(np.abs(dg) > 1e-300, dg, 1e-300), 0, 1)
    p = _hermite(x0[q], x1[q], v0[q], v1[q], ds[q], tau_c)
    e1, e2, w = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0], p - T[:, 0]
    d11, d12, d22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    w1, w2 = (w * e1).sum(1), (w * e2).sum(1)
    den = d11 * d22 - d12 * d12
    u = (d22 * w1 - d12 * w2) / den
    vv = (d11 * w2 - d12 * w1) / den
    bc2 = np.stack([1 - u - vv, u, vv], axis=1)
    inside = bc2.min(axis=1) >= -1e-6
    tau_c = np.where(inside, tau_c, tt.clip(0, 1))
    bc = np.where(inside[:, None], bc2, bc)
    bc = np.clip(bc, 0, None)
    bc /= bc.sum(1)[:, None]
    # earliest hit per step
    order = np.lexsort((tau_c, q))
    first = np.ones(len(order), bool)
    first[1:] = q[order][1:] != q[order][:-1]
    sel = order[first]
    tau[q[sel]], tri[q[sel]], bary[q[sel]] = tau_c[sel], t[sel], bc[sel]
    return tau, tri, bary
