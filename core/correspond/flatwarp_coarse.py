"""The coarse landmark warp: piecewise linear on a triangulation of the landmarks, the apex and
samples of the domain's edge (see :mod:`.flatwarp`, which is the public entry).
"""

import numpy as np
from scipy.spatial import Delaunay, cKDTree

from .. import constants as C
from ..common.geometry import TriangleLocator2D, signed_areas_2d
from ..errors import InputError

__all__ = ["FlatWarp", "coarse_warp", "on_rim", "rim_parameter", "rim_point"]


# --- the edge of the planar domain ("rim"), parametrised by s in [0, 1) ------------------------
# LV: s = polar angle / 2 pi about (0, 0).  RV: s in [0, 1/2] runs up the straight (septal) edge
# from P_L (1.25, -1) to P_R (1.25, 1), s in [1/2, 1] along the semicircle from P_R back to P_L.

def _centre(ventricle):
    return C.LV_APEX_UV if ventricle == "LV" else C.RV_CENTER_UV


def on_rim(ventricle, xy, tol=C.WARP_RIM_TOL):
    """Which flat points (k, 2) lie on the edge of the planar domain (within ``tol``) -> (k,) bool."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    r = np.linalg.norm(xy - _centre(ventricle), axis=1)
    rim = np.abs(r - 1.0) <= tol
    if ventricle == "RV":
        rim |= (np.abs(xy[:, 0] - C.RV_CENTER_UV[0]) <= tol) & (np.abs(xy[:, 1]) <= 1.0 + tol)
    return rim


def rim_parameter(ventricle, xy):
    """Arc parameter s in [0, 1) of points (k, 2) on (or near) the domain's edge -> (k,)."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    d = xy - _centre(ventricle)
    ang = np.arctan2(d[:, 1], d[:, 0])
    if ventricle == "LV":
        return np.mod(ang / (2 * np.pi), 1.0)
    straight = np.abs(d[:, 0]) <= C.WARP_RIM_TOL
    s_arc = 0.5 + (np.pi / 2 - np.clip(ang, -np.pi / 2, np.pi / 2)) / (2 * np.pi)
    return np.where(straight, (np.clip(d[:, 1], -1.0, 1.0) + 1.0) / 4.0, s_arc)


def _arc_parameter(ventricle, xy):
    """Arc parameter of points near the curved part of the edge (RV: always the semicircle's)."""
    if ventricle == "LV":
        return rim_parameter(ventricle, xy)
    d = np.asarray(xy, float).reshape(-1, 2) - C.RV_CENTER_UV
    ang = np.clip(np.arctan2(d[:, 1], d[:, 0]), -np.pi / 2, np.pi / 2)
    return 0.5 + (np.pi / 2 - ang) / (2 * np.pi)


def rim_point(ventricle, s):
    """Points (k, 2) of the domain's edge at arc parameters s (k,) (inverse of :func:`rim_parameter`)."""
    s = np.asarray(s, float).reshape(-1)
    c = _centre(ventricle)
    if ventricle == "LV":
        ang = 2 * np.pi * s
        return np.stack([np.cos(ang), np.sin(ang)], axis=1)
    ang = np.pi / 2 - 2 * np.pi * (s - 0.5)
    arc = c + np.stack([np.cos(ang), np.sin(ang)], axis=1)
    straight = np.stack([np.full(len(s), c[0]), 4.0 * s - 1.0], axis=1)
    return np.where((s <= 0.5)[:, None], straight, arc)


def _rim_knots(ventricle, s_src, s_tgt, names):
    """Check that edge pairs keep their order along the edge; knots (xs, ys) of the edge map."""
    order = np.argsort(s_src, kind="stable")
    xs, ys = s_src[order], s_tgt[order]
    if ventricle == "LV":
        if len(xs) >= 2:
            gaps = np.mod(np.diff(np.append(ys, ys[0])), 1.0)
            wraps = gaps.sum()
            bad = np.flatnonzero(gaps <= C.WARP_RIM_TOL)
            if len(bad) or abs(wraps - 1.0) > 1e-6:
                k = bad[0] if len(bad) else int(np.argmax(gaps))
                a, b = order[k], order[(k + 1) % len(order)]
                raise InputError(f"the landmark pairs {names[a]} and {names[b]} on the base rim cross: "
                                 "their order along the rim differs between the source and the target; "
                                 "check that each pair names corresponding rim points")
            ys = ys[0] + np.concatenate([[0.0], np.cumsum(gaps[:-1])])
        return xs, ys
    # RV: the corners P_L (s = 0) and P_R (s = 1/2) are fixed knots
    xs = np.concatenate([[0.0], xs, [0.5, 1.0]])
    ys = np.concatenate([[0.0], ys, [0.5, 1.0]])
    o = np.argsort(xs, kind="stable")
    xs, ys, who = xs[o], ys[o], np.concatenate([[-1], order, [-2, -3]])[o]
    bad = np.flatnonzero(np.diff(ys) <= C.WARP_RIM_TOL)
    if len(bad):
        a, b = who[bad[0]], who[bad[0] + 1]

        def label(w):
            return names[w] if w >= 0 else ("P_L" if w in (-1, -3) else "P_R")
        raise InputError(f"the landmark pairs {label(a)} and {label(b)} on the rim of the RV cross: their "
                         "order along the rim (septal edge from P_L to P_R, then the free wall back to "
                         "P_L) differs between the source and the target; a septal-edge point must "
                         "correspond to a septal-edge point and keep its order")
    return xs, ys


def _nearest_rim(ventricle, xy):
    """Nearest point of the domain's edge: (arc parameter, distance, part: 0 straight / 1 curved)."""
    c = _centre(ventricle)
    d = xy - c
    r = np.linalg.norm(d, axis=1)
    s, dist, part = _arc_parameter(ventricle, xy), 1.0 - r, np.ones(len(xy), int)
    if ventricle == "RV":
        straight = d[:, 0] < dist
        s = np.where(straight, (np.clip(d[:, 1], -1, 1) + 1) / 4, s)
        dist = np.where(straight, d[:, 0], dist)
        part = np.where(straight, 0, 1)
    return s, dist, part


def _rim_follow(ventricle, P, Q):
    """Extra knots of the edge map: interior landmarks within ``WARP_RIM_FOLLOW`` of the edge drag
    the edge along with them (fully up to half that distance, fading to nothing at it), so that
    a landmark moving along the rim does not shear the thin strip between it and the rim."""
    if not len(P):
        return np.zeros(0), np.zeros(0)
    sp, dp, pp = _nearest_rim(ventricle, P)
    sq, dq, pq = _nearest_rim(ventricle, Q)
    w = np.clip(2.0 - 2.0 * np.maximum(dp, dq) / C.WARP_RIM_FOLLOW, 0.0, 1.0)
    ok = (w > 0) & (pp == pq)
    ds = sq - sp
    if ventricle == "LV":
        ds = np.mod(ds + 0.5, 1.0) - 0.5
    return sp[ok], np.mod(sp[ok] + w[ok] * ds[ok], 1.0) if ventricle == "LV" else sp[ok] + w[ok] * ds[ok]


def _rim_map(ventricle, xs, ys, s):
    """Piecewise-linear map of arc parameters through the knots (periodic for the LV)."""
    s = np.asarray(s, float)
    if ventricle == "LV":
        if len(xs) == 0:
            return s.copy()
        X = np.concatenate([xs - 1.0, xs, xs + 1.0])
        Y = np.concatenate([ys - 1.0, ys, ys + 1.0])
        return np.interp(np.mod(s, 1.0), X, Y)          # not wrapped: steps interpolate it
    return np.interp(s, xs, ys)


def _rim_samples(ventricle):
    """Evenly spread arc parameters of the edge samples."""
    if ventricle == "LV":
        n = C.WARP_RIM_SAMPLES
        return np.arange(n) / n
    n = C.WARP_RIM_SAMPLES // 2
    return np.concatenate([np.arange(n // 2) / n, 0.5 + np.arange(n) / (2 * n)])


# --- one piecewise-linear step ----------------------------------------------------------------

class _Step:
    """Piecewise-linear map X -> Y on the triangles T, plus the curved slivers at the circle."""

    def __init__(self, ventricle, X, Y, T, arc):
        self.ventricle, self.X, self.Y, self.T, self.arc = ventricle, X, Y, T, arc
        self._loc = {}

    def _locator(self, inverse):
        if inverse not in self._loc:
            self._loc[inverse] = TriangleLocator2D(self.Y if inverse else self.X, self.T)
        return self._loc[inverse]

    def apply(self, xy, inverse=False):
        A, B = (self.Y, self.X) if inverse else (self.X, self.Y)
        xy = np.array(xy, float).reshape(-1, 2)
        c = _centre(self.ventricle)
        if self.ventricle == "RV":
            xy[:, 0] = np.maximum(xy[:, 0], c[0])
        tri, bary = self._locator(inverse).locate(xy, tol=1e-12)
        out = np.empty_like(xy)
        hit = tri >= 0
        bary = np.clip(bary[hit], 0.0, None)
        bary /= bary.sum(axis=1)[:, None]
        out[hit] = np.einsum("ij,ijk->ik", bary, B[self.T[tri[hit]]])
        miss = np.flatnonzero(~hit)
        if len(miss):
            out[miss] = self._sliver(xy[miss], A, B)
        return out

    def _sliver(self, p, A, B):
        """Points between the edge polygon and the circle: ray by ray from the centre."""
        c = _centre(self.ventricle)
        arc = self.arc                                # arc sample indices, in order along the edge
        sa = _arc_parameter(self.ventricle, A[arc])
        sp = _arc_parameter(self.ventricle, p)
        if self.ventricle == "RV":
            sa[-1] = 1.0                              # the arc ends at P_L
        else:                                         # cyclic order kept: start at the smallest s
            o = np.argsort(sa, kind="stable")
            arc, sa = arc[o], sa[o]
        if self.ventricle == "LV":
            k = (np.searchsorted(sa, sp, side="right") - 1) % len(arc)
            ia, ib = arc[k], arc[(k + 1) % len(arc)]
        else:
            k = np.clip(np.searchsorted(sa, sp, side="right") - 1, 0, len(arc) - 2)
            ia, ib = arc[k], arc[k + 1]
        u = p - c
        r = np.linalg.norm(u, axis=1)
        u = u / np.maximum(r, 1e-300)[:, None]
        Pa, Pb = A[ia] - c, A[ib] - c
        den = _cross(Pb - Pa, u)
        t = np.clip(np.where(np.abs(den) > 1e-300, -_cross(Pa, u) / np.where(den == 0, 1, den), 0.0), 0, 1)
        chord = Pa + t[:, None] * (Pb - Pa)
        rc = np.linalg.norm(chord, axis=1)
        lam = np.where(1.0 - rc > 1e-15, (r - rc) / np.maximum(1.0 - rc, 1e-15), 0.0)
        Qa, Qb = B[ia] - c, B[ib] - c
        chord2 = Qa + t[:, None] * (Qb - Qa)
        e2 = chord2 / np.linalg.norm(chord2, axis=1)[:, None]
        return c + chord2 + lam[:, None] * (e2 - chord2)


def _cross(a, b):
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def _triangulate(X):
    T = Delaunay(X).simplices.astype(np.int64)
    a = signed_areas_2d(X, T)
    T[a < 0] = T[a < 0][:, [0, 2, 1]]
    return T


def _folded(Y, T, X):
    """Triangles that lose their orientation (or collapse) going from X to Y -> indices."""
    a_src = signed_areas_2d(X, T)
    a = signed_areas_2d(Y, T)
    return np.flatnonzero(a <= np.maximum(C.WARP_MIN_AREA_REL * a_src, 1e-14))


def _arc(ventricle, s0):
    arc = np.arange(len(s0))
    if ventricle == "RV":
        arc = arc[s0 >= 0.5 - 1e-15]
        arc = np.append(arc, 0)                  # ... back to P_L (s = 0 == 1)
    return arc


def _make_step(ventricle, s0, s1, P0, P1):
    """Step moving edge samples s0 -> s1 and interior controls P0 -> P1; (step, folded triangles)."""
    X = np.vstack([rim_point(ventricle, s0), P0])
    Y = np.vstack([rim_point(ventricle, s1), P1])
    T = _triangulate(X)
    return _Step(ventricle, X, Y, T, _arc(ventricle, s0)), _folded(Y, T, X)


# --- the warp -----------------------------------------------------------------------------------

class FlatWarp:
    """A fold-free, exactly invertible warp of the planar domain (see :func:`landmark_warp`).

    Attributes
    ----------
    ventricle : "LV" | "RV"
    sources, targets : (k, 2) float -- the landmark positions and where they go.
    n_steps : int -- piecewise-linear steps composed (1 unless one step would fold).
    notes : list of str
    """

    def __init__(self, ventricle, sources, targets, steps, notes):
        self.ventricle, self.sources, self.targets = ventricle, sources, targets
        self._steps, self.notes = steps, notes

    @property
    def n_steps(self):
        return len(self._steps)

    def __call__(self, xy):
        """Warp flat points (n, 2) -> (n, 2)."""
        out = np.array(xy, float).reshape(-1, 2)
        for st in self._steps:
            out = st.apply(out)
        return out

    def inverse(self, xy):
        """Undo the warp: flat points (n, 2) -> (n, 2)."""
        out = np.array(xy, float).reshape(-1, 2)
        for st in reversed(self._steps):
            out = st.apply(out, inverse=True)
        return out

    def folded_triangles(self, xy, F):
        """Triangles F (m, 3) of a flat mesh at ``xy`` (n, 2) whose orientation the warp reverses -> (j,) int.

        Triangles already degenerate before the warp are not counted.
        """
        F = np.asarray(F, np.int64)
        a0 = signed_areas_2d(np.asarray(xy, float), F)
        a1 = signed_areas_2d(self(xy), F)
        sign = 1.0 if np.sum(a0 > 0) >= np.sum(a0 < 0) else -1.0
        return np.flatnonzero((sign * a0 > 0) & (sign * a1 <= 0))


def _check_xy(name, xy):
    xy = np.asarray(xy, float)
    if xy.ndim != 2 or xy.shape[1] != 2 or not np.all(np.isfinite(xy)):
        raise InputError(f"{name} must be a finite (k, 2) array of flat positions, got shape {xy.shape}")
    return xy


def _inside(ventricle, xy, tol):
    c = _centre(ventricle)
    ok = np.linalg.norm(xy - c, axis=1) <= 1.0 + tol
    if ventricle == "RV":
        ok &= xy[:, 0] >= c[0] - tol
    return ok


def coarse_warp(ventricle, sources, targets, names):
    """The warp on a triangulation of the landmarks, the apex and edge samples."""
    if ventricle not in C.VENTRICLES:
        raise InputError(f"ventricle must be 'LV' or 'RV', got {ventricle!r}")
    P, Q = _check_xy("sources", sources), _check_xy("targets", targets)
    if P.shape != Q.shape:
        raise InputError(f"sources and targets must have the same shape, got {P.shape} and {Q.shape}")
    names = [str(i) for i in range(len(P))] if names is None else [str(n) for n in names]
    tol = C.WARP_RIM_TOL
    for what, A in (("source", P), ("target", Q)):
        out = np.flatnonzero(~_inside(ventricle, A, tol))
        if len(out):
            raise InputError(f"the {what} point of landmark pair {names[out[0]]} lies outside the planar "
                             f"domain ({A[out[0]].round(4).tolist()}); pass flat positions of the frame")
    rp, rq = on_rim(ventricle, P, tol), on_rim(ventricle, Q, tol)
    mixed = np.flatnonzero(rp != rq)
    if len(mixed):
        i = mixed[0]
        raise InputError(f"landmark pair {names[i]} pairs a point on the base rim with one inside the "
                         f"domain ({'source' if rp[i] else 'target'} on the rim): a rim point can only "
                         "correspond to a rim point; pick both on the base rim or both inside it")
    apex = C.LV_APEX_UV if ventricle == "LV" else C.RV_APEX_UV
    fixed = {"the apex": apex}
    if ventricle == "RV":
        fixed.update({"P_L": C.RV_LEFT_UV, "P_R": C.RV_RIGHT_UV})
    keep = np.ones(len(P), bool)
    for label, f in fixed.items():                 # a pair on a fixed point: fine if both are on it
        at_p = np.linalg.norm(P - f, axis=1) <= C.WARP_MIN_SEPARATION
        at_q = np.linalg.norm(Q - f, axis=1) <= C.WARP_MIN_SEPARATION
        wrong = np.flatnonzero(at_p != at_q)
        if len(wrong):
            raise InputError(f"landmark pair {names[wrong[0]]} moves {label}, which the frame holds "
                             f"fixed ({'source' if at_p[wrong[0]] else 'target'} point on it); pair "
                             f"{label} with {label} or leave it out")
        keep &= ~at_p
    P_, Q_, rp_ = P[keep], Q[keep], rp[keep]
    names_ = [n for n, k in zip(names, keep) if k]
    for what, A in (("source", P_), ("target", Q_)):
        for i, j in _close_pairs(A, C.WARP_MIN_SEPARATION):
            raise InputError(f"the {what} points of landmark pairs {names_[i]} and {names_[j]} coincide "
                             f"(closer than {C.WARP_MIN_SEPARATION:g} in the flat domain); give each "
                             "point once")
    notes = []
    s_src, s_tgt = rim_parameter(ventricle, P_[rp_]), rim_parameter(ventricle, Q_[rp_])
    rim_names = [names_[i] for i in np.flatnonzero(rp_)]
    xs, ys = _rim_knots(ventricle, s_src, s_tgt, rim_names)
    fs, ft = _rim_follow(ventricle, P_[~rp_], Q_[~rp_])
    if len(fs):                                    # the rim follows landmarks close to it
        try:
            xs, ys = _rim_knots(ventricle, np.concatenate([s_src, fs]), np.concatenate([s_tgt, ft]),
                                rim_names + [f"near-rim {i}" for i in range(len(fs))])
        except InputError:
            notes.append("landmarks near the rim disagree on how it slides: the rim follows only "
                         "the landmark pairs on it")
    base = _rim_samples(ventricle)
    near = np.zeros(len(base), bool)
    for x in s_src:                                # drop samples next to a rim landmark
        near |= np.abs(((base - x + 0.5) % 1.0) - 0.5) < 0.25 / len(base)
    if ventricle == "RV":
        near[(base == 0.0) | (base == 0.5)] = False    # the corners stay
    s0 = np.sort(np.concatenate([base[~near], s_src]), kind="stable")
    s1 = _rim_map(ventricle, xs, ys, s0)
    inner = np.flatnonzero(~rp_)
    P0 = np.vstack([P_[inner], apex])
    P1 = np.vstack([Q_[inner], apex])
    inner_names = [names_[i] for i in inner] + ["the apex"]
    step, bad = _make_step(ventricle, s0, s1, P0, P1)
    if not len(bad):
        return FlatWarp(ventricle, P, Q, [step], notes)
    _refuse_mirrored(step, len(s0), bad, inner_names)
    back, bad_back = _make_step(ventricle, s1, s0, P1, P0)     # the target's triangulation
    if not len(bad_back):
        st = _Step(ventricle, back.Y, back.X, back.T, back.arc)
        return FlatWarp(ventricle, P, Q, [st], notes)
    for m in C.WARP_STEP_COUNTS:
        steps, failed = [], None
        for k in range(m):
            t0, t1 = k / m, (k + 1) / m
            st, bad = _make_step(ventricle, (1 - t0) * s0 + t0 * s1, (1 - t1) * s0 + t1 * s1,
                                 (1 - t0) * P0 + t0 * P1, (1 - t1) * P0 + t1 * P1)
            if len(bad):
                failed = (st, bad)
                break
            steps.append(st)
        if failed is None:
            notes.append(f"one piecewise-linear step would fold the domain: composed {m} steps "
                         "along the paths from each landmark to its counterpart")
            return FlatWarp(ventricle, P, Q, steps, notes)
    st, bad = failed
    who = sorted({inner_names[v - len(s0)] for v in st.T[bad].ravel() if v >= len(s0)})
    raise InputError(f"the landmark pairs {', '.join(who)} cannot be honoured without folding the flat "
                     "domain: moving each point straight to its counterpart, they meet or pass the "
                     "base rim; check that the pairs name corresponding points")


def _close_pairs(A, tol):
    return sorted(cKDTree(A).query_pairs(tol))


def _refuse_mirrored(step, n_rim, bad, names):
    """Refuse triangles of three landmarks whose arrangement is clearly mirrored on the target."""
    T = step.T[bad]
    inner = np.all(T >= n_rim, axis=1)
    for tri in T[inner]:
        X, Y = step.X[tri], step.Y[tri]
        def rel(Z):
            e = np.linalg.norm(Z - np.roll(Z, 1, axis=0), axis=1).max()
            a = 0.5 * ((Z[1, 0] - Z[0, 0]) * (Z[2, 1] - Z[0, 1]) - (Z[1, 1] - Z[0, 1]) * (Z[2, 0] - Z[0, 0]))
            return a / max(e * e, 1e-300)
        if rel(X) > C.WARP_MIRROR_REL and rel(Y) < -C.WARP_MIRROR_REL:
            a, b, c = (names[v - n_rim] for v in tri)
            raise InputError(f"the landmark pairs {a}, {b} and {c} cross: the three points run "
                             "anticlockwise on the source and clockwise on the target (mirror image); "
                             "check that each pair names corresponding points")
