"""Automatic correspondence refinement between two hearts' frames (issue 20).

The plain transfer (source forward map, target inverse map) pairs the two hearts through their
harmonic disks; that pairing is patient independent only up to a shape-dependent distortion of
the flat domain (0.01-0.04 disk units between people, millimetres on the surface).
:func:`core.refine_warp` (in :mod:`.transfer`, which checks the pairs and caches the result;
this module fits) computes a warp W of the flat domain that removes it: with W between the
two maps, the source's surface point at flat position u lands on the target's surface point at
W(u), and W is chosen so that the two surfaces coincide as well as possible.

How (all deterministic, no manual alignment):

1. Common pose.  The plain map already pairs every source vertex p_i with a target surface
   point T(u_i) (T: the target's flat position -> its surface point, barycentric in its flat
   map); the frames' apex, septal landmarks and long axis fix that pairing.  The affine map A
   minimising sum_i a_i |A p_i - T(u_i)|^2 (a_i: vertex areas) puts the source in the target's
   pose, size and proportions, whatever pose either heart was given in.  It is re-fitted once
   from the refined pairing.  Landmark pairs are known correspondences: each weighs
   ``constants.REFINE_POSE_LANDMARK_WEIGHT`` x the whole surface in that fit (with 4 pairs,
   refined + 4 on the population went from 1.43 / 1.15 / 1.00 / 1.20 x the nearest point's
   error to 1.22 / 0.82 / 0.88 / 1.05 x on the four pairs tried).
2. Non-rigid fit in the flat domain (an ICP in the parameter domain, Amberg et al. 2007 style).
   The unknowns are the warped flat positions Y_i of the source's flat-mesh vertices.  Each
   round pairs every source vertex with the closest point of the target surface to A p_i (flat
   position z_i) and every target vertex t_j with the closest point of the source surface to
   A^-1 t_j (a barycentric combination of source vertices), and solves the sparse linear
   least-squares problem

       sum_i a_i |Y_i - z_i|^2_M + sum_j b_j |sum_k beta_jk Y_k - uv_j|^2_M
       + lambda |L (Y - X)|^2

   where |.|_M measures flat displacements in mm on the target (the 2x2 metric J^T J of its
   triangle), L is the cotangent Laplacian of the source surface (a thin-plate bending energy
   of the displacement from the plain map X) and lambda decreases over the rounds
   (``constants.REFINE_STIFFNESS``, scaled by the data term's trace).  Landmark pairs (the
   frame's septal pair and the user's) are pinned: hard constraints of the same problem,
   started from the fold-free landmark warp that already puts them in place.  Rim vertices
   slide along the rim (one tangential unknown each, projected back onto the rim).  The apex
   vertex is free (unless a pair names it): the automatic apex of two hearts need not be
   corresponding points (cap0929's is 5.3 mm from its counterpart on cap1273), and holding it
   at the centre kept that error (full bench, medians: refined + 8 people 0.86 -> 0.83 x,
   ED -> ES 0.56 -> 0.54 x, + 16 0.45 -> 0.42 x; without pairs within 0.02 x either way).
3. Fold check.  After each round every flat triangle must keep its orientation (and a
   minimum share of its area); otherwise the step is halved back towards the previous
   fold-free positions until it does.  The result is a :class:`FlatWarp`: piecewise linear on
   the source's flat mesh, exactly invertible, fold-free, landmarks exactly on their targets.

Why piecewise linear on the flat mesh: it is the representation in which the data term is
linear per vertex, the landmark constraints are exact vertex pins, the fold check is a sign
test per triangle and the inverse is exact (the :class:`FlatWarp` machinery the landmark
warps already use).  A smooth global basis (B-spline or thin-plate on the disk) cannot pin
landmarks at vertices exactly without extra interpolation and gives no cheap fold guarantee;
the mesh has as many degrees of freedom as the surfaces have detail, and the bending term
gives the smoothness a spline basis would.

With ``heights`` (``transfer(..., refine="heights")``, LV) the fit starts from the
*consistent radial coordinate* (:func:`height_remap`): the radius remapped so that the ring of
the source at normalized height h (0 at the apex, 1 at the base's centroid, along the axis
between them) goes to the target's ring at height h; the pose is then fitted to that pairing.
From end-diastole to end-systole the plain map's radius of corresponding points moves by
0.06-0.08 (the wall shortens towards the apex).  On the full bench (bench/README), refined,
ED -> ES of 4 people went from 1.47-1.69 x the nearest point's error to 1.08-1.21 x (median
1.57 -> 1.13 x), biv-me LV (one person over the cycle) median 0.76 -> 0.65 x.  Between
different people heights do not correspond (population people: median 1.26 -> 1.76 x), so it
is an option, the rule for one heart over the cycle; the paper's radius (rho -> rho^n per
heart) stays the default.  Per-sector profiles (8 sectors of the disk) did no better (ED -> ES
1.10 x median); 8 / 32 rings instead of 16 worse (1.25 / 1.27 x); the profile keeps a 0.1
share of the plain radius so that no ring collapses.

Depth d is left unchanged (the frames' own transmural coordinate).

Measured on 9 of the population pairs of bench/bench_correspondence.py (ratio of the mean error to the
nearest point's) and kept out: affine ICP of the pose (symmetric closest points, 5-30 rounds,
also with rim matches rejected) -- it recovers an exactly affine pair (0.14 mm from 5.2) but
slides real hearts of different shape along each other (median 1.28x -> 1.46-1.66x); a
point-to-plane data term with the source's normals (worse on both); a weak bending term
(lambda 0.3: median 1.44x, and it spoils a pair the plain map already gets right); membrane
instead of bending energy (no better).  Where the plain map is already good the stiff schedule
keeps the warp near it.  Measured again on the whole population bench (issue 20, second pass)
and kept out, ratio median of population people / ED -> ES / biv-me LV, nearest point after
the pose alone: similarity ICP 1.47 / 1.44 / 0.75, rigid ICP 1.67 / 1.82 / 1.96, affine ICP
1.76 / 1.30 / 0.79 against 1.19 / 1.61 / 0.73 for the pose of the plain pairing; a pose
matching the surfaces' area moments 1.77 / 1.22 / 0.78; re-fitting the pose every round
(8-10 rounds, alternating with the warp): refined 1.04 / 1.60 / 0.50 on the quick subset
against 1.01 / 1.47 / 0.62; the landmark weight in the pose split over the pairs (total 1 x
the surface): no more monotone.

What limits it (measured): in the population's own aligned pose (identity) the same fit
reaches 0.97 x the nearest point's error on the quick subset's people pairs, and the affine residual of the
refined pairing is already as low as the true pairing's or lower (cap0929 -> cap1273: 1.62
against 1.57 mm; cap0052 -> cap2260: 0.68 against 0.98), so closest-point distances cannot
tell the true pairing from the refined one; the rest is tangential (an angle about the long
axis of 0.01-0.15 rad between people, up to 1 rad along the end-systolic rims, whose arc-length
parametrization differs from the template's), which the surfaces do not fix.  With the
affine pose of the true pairing (not available to the method) the same fit reaches 0.50-0.84 x
(people, ED -> ES) and 0.23 x (biv-me LV) on the quick subset.

Use (``src``, ``tgt``: two frames of one ventricle type, ``P``: points inside the source's S)::

    W = core.refine_warp(src, tgt)         # cached with the pair of frames
    P2 = core.transfer(P, src, tgt, refine=True)
    P3 = core.transfer(P, src, es_frame, refine="heights")   # the same heart at end-systole
"""

import time
import weakref

import numpy as np
import scipy.sparse as sp

from .. import constants as C
from ..common.geometry import signed_areas_2d
from ..common.nearest import nearest_on_surface
from ..errors import InputError
from ..frame.align import radial_warp
from ..frame.flatten import cotangent_weights
from ..frame.solver import conjugate_gradient
from .flatwarp_coarse import FlatWarp, _Step, rim_parameter, rim_point
from .flatwarp_mesh import _rim_order

__all__ = ["RefineReport", "fit_warp", "cached", "remember", "check_refinable", "height_remap"]

_CACHE = weakref.WeakKeyDictionary()


class RefineReport:
    """How far the two surfaces were apart before and after refinement (mm, in the common pose).

    Attributes: ``before``, ``after`` (mean distance from each source vertex, posed, to its
    partner on the target surface), ``rounds``, ``backoffs`` (halved steps), ``seconds``.
    """

    def __init__(self, before, after, rounds, backoffs, seconds):
        self.before, self.after, self.rounds = before, after, rounds
        self.backoffs, self.seconds = backoffs, seconds

    def summary(self):
        return (f"surfaces {self.before:.2f} mm apart before refinement, {self.after:.2f} mm after "
                f"({self.rounds} rounds, {self.seconds:.2f} s)")


def cached(source_frame, target_frame, pairs, heights=False):
    """The warp cached for these frames, landmark pairs ((k, 2) int64) and rule, or None."""
    hit = _CACHE.get(source_frame, {}).get((id(target_frame), pairs.tobytes(), bool(heights)))
    return hit[1] if hit is not None and hit[0]() is target_frame else None


def remember(source_frame, target_frame, pairs, warp, heights=False):
    """Cache ``warp`` with the pair of frames (held weakly: it goes with them), the pairs and the rule."""
    _CACHE.setdefault(source_frame, {})[id(target_frame), pairs.tobytes(), bool(heights)] = (
        weakref.ref(target_frame), warp)


def check_refinable(source_frame, target_frame, heights=False):
    """Refuse frames the refinement cannot pair (before any work)."""
    if source_frame.ventricle != target_frame.ventricle:
        raise InputError(f"cannot refine from an {source_frame.ventricle} frame to an "
                         f"{target_frame.ventricle} frame; build both with the same ventricle type")
    if heights and source_frame.ventricle != "LV":
        raise InputError("refine='heights' matches heights along the disk's radius, which needs the "
                         "apex at the centre of the flat domain (the LV's disk); for an RV use "
                         "refine=True")
    for f, who in ((source_frame, "source"), (target_frame, "target")):
        if f.openings:
            raise InputError(f"refinement needs a {who} surface with one opening (the base); this one "
                             f"has {1 + len(f.openings)}: cut it at the base first (Cut at Plane; "
                             "Python core.cut_by_plane) or transfer without refine")


# --- pieces ---------------------------------------------------------------------------------

def _vertex_areas(V, F):
    a = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    out = np.zeros(len(V))
    np.add.at(out, F.ravel(), np.repeat(a / 3.0, 3))
    return out


def _jacobian(V3, X2, F):
    """Per-triangle Jacobian J of the map flat (X2) -> surface (V3) -> (m, 3, 2)."""
    e1, e2 = V3[F[:, 1]] - V3[F[:, 0]], V3[F[:, 2]] - V3[F[:, 0]]
    d1, d2 = X2[F[:, 1]] - X2[F[:, 0]], X2[F[:, 2]] - X2[F[:, 0]]
    D = np.stack([d1, d2], axis=2)                       # (m, 2, 2): columns are flat edges
    E = np.stack([e1, e2], axis=2)                       # (m, 3, 2)
    det = D[:, 0, 0] * D[:, 1, 1] - D[:, 0, 1] * D[:, 1, 0]
    ok = np.abs(det) > 1e-300
    Dinv = np.zeros_like(D)
    Dinv[ok, 0, 0], Dinv[ok, 1, 1] = D[ok, 1, 1] / det[ok], D[ok, 0, 0] / det[ok]
    Dinv[ok, 0, 1], Dinv[ok, 1, 0] = -D[ok, 0, 1] / det[ok], -D[ok, 1, 0] / det[ok]
    return E @ Dinv                                       # (m, 3, 2)


def _affine_fit(P, Q, w):
    """Weighted least-squares affine map A (3x4) with A [p; 1] ~ q."""
    H = np.column_stack([P, np.ones(len(P))])
    sw = np.sqrt(w)[:, None]
    A, *_ = np.linalg.lstsq(H * sw, Q * sw, rcond=None)
    return A.T


def _apply(A, P):
    return P @ A[:, :3].T + A[:, 3]


def _inverse_affine(A):
    Ri = np.linalg.inv(A[:, :3])
    return np.column_stack([Ri, -Ri @ A[:, 3]])


def _blocks(rows, cols, M, shape_n, shape_m):
    """Sparse (2n x 2m) matrix from 2x2 blocks M (k, 2, 2) at (rows, cols), stacked [x; y] order."""
    r = np.concatenate([rows, rows, rows + shape_n, rows + shape_n])
    c = np.concatenate([cols, cols + shape_m, cols, cols + shape_m])
    v = np.concatenate([M[:, 0, 0], M[:, 0, 1], M[:, 1, 0], M[:, 1, 1]])
    return sp.coo_matrix((v, (r, c)), shape=(2 * shape_n, 2 * shape_m)).tocsr()


class _Target:
    """What the refinement needs of the target: surface lookup from flat positions, metric."""

    def __init__(self, frame):
        self.frame = frame
        self.V = np.asarray(frame.flat_vertices, float)
        self.F = np.asarray(frame.flat_faces, np.int64)
        self.uv = radial_warp(frame.flat_uv, frame.radial_exponent, frame.centre)
        self.J = _jacobian(self.V, self.uv, self.F)
        self.M = np.einsum("mki,mkj->mij", self.J, self.J)
        self.area = _vertex_areas(self.V, self.F)
        self.n = len(self.V)

    def lift(self, Y):
        """Surface points (k, 3) of the target at warped flat positions Y (k, 2), and triangles."""
        tri, bary, _ = self.frame.locate(Y)
        return np.einsum("ij,ijk->ik", bary, self.V[self.F[tri]]), tri

    def nearest_flat(self, Q):
        """Closest target surface points of Q (k, 3) -> (flat positions (k, 2), triangles, distance)."""
        near, tri, bary = nearest_on_surface(self.V, self.F, Q)
        uv = np.einsum("ij,ijk->ik", bary, self.frame.flat_uv[self.F[tri]])
        return (radial_warp(uv, self.frame.radial_exponent, self.frame.centre), tri,
                np.linalg.norm(near - Q, axis=1))


def _rim_tangents(v, Y):
    """Unit tangents of the domain's edge at rim points Y (k, 2)."""
    c = np.asarray(C.LV_APEX_UV if v == "LV" else C.RV_CENTER_UV, float)
    d = Y - c
    t = np.column_stack([-d[:, 1], d[:, 0]])
    if v == "RV":
        straight = np.abs(d[:, 0]) <= C.WARP_RIM_TOL
        t[straight] = (0.0, 1.0)
    return t / np.maximum(np.linalg.norm(t, axis=1), 1e-300)[:, None]


def _onto_rim(v, Y, straight):
    """Rim points back onto the edge, each on its own part (RV: straight edge / semicircle)."""
    if v == "LV":
        return Y / np.linalg.norm(Y, axis=1)[:, None]
    out = Y.copy()
    c = np.asarray(C.RV_CENTER_UV, float)
    out[straight, 0] = c[0]
    out[straight, 1] = np.clip(Y[straight, 1], -1.0, 1.0)
    arc = ~straight
    d = Y[arc] - c
    d[:, 0] = np.maximum(d[:, 0], 0.0)
    out[arc] = c + d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    return out


def fit_warp(src, tgt, pairs, start, heights=False):
    """The refinement itself (see the module docstring) -> FlatWarp with ``.refine_report``.

    ``pairs``: checked landmark pairs (k, 2); ``start``: the fold-free landmark warp that puts
    them (and the LV's septal pair) in place, the starting point; ``heights``: first remap the
    radius so that corresponding heights match (LV only, see :func:`height_remap`).
    """
    t0 = time.perf_counter()
    v = src.ventricle
    Vs = np.asarray(src.flat_vertices, float)
    F = np.array(src.flat_faces, np.int64)
    X = radial_warp(src.flat_uv, src.radial_exponent, src.centre)
    neg = signed_areas_2d(X, F) < 0
    F[neg] = F[neg][:, [0, 2, 1]]
    n = len(X)
    T = _Target(tgt)
    area_s = _vertex_areas(Vs, F)
    a_src0 = signed_areas_2d(X, F)

    rim = np.asarray(src.boundary, np.int64)
    Y, pinned = _pinned_start(src, tgt, pairs, start(X), rim)
    is_rim = np.zeros(n, bool)
    is_rim[rim] = True
    straight = is_rim & (np.abs(X[:, 0] - C.RV_CENTER_UV[0]) <= C.WARP_RIM_TOL) if v == "RV" else \
        np.zeros(n, bool)

    # smoothness: bending energy of the displacement on the source surface (cotangent Laplacian)
    W = cotangent_weights(Vs, F)
    Lc = sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W
    mass = np.maximum(area_s, 1e-12)
    K1 = (Lc.T @ sp.diags(1.0 / mass) @ Lc).tocsr()
    K = sp.block_diag([K1, K1]).tocsr()

    # reduced unknowns: free interior vertices (x, y), free rim vertices (tangential)
    free_in = np.flatnonzero(~pinned & ~is_rim)
    free_rim = np.flatnonzero(~pinned & is_rim)

    def basis(Yc):
        tan = _rim_tangents(v, Yc[free_rim])
        k_in = len(free_in)
        r = np.concatenate([free_in, free_in + n, free_rim, free_rim + n])
        c = np.concatenate([np.arange(k_in), k_in + np.arange(k_in),
                            2 * k_in + np.arange(len(free_rim)), 2 * k_in + np.arange(len(free_rim))])
        val = np.concatenate([np.ones(2 * k_in), tan[:, 0], tan[:, 1]])
        return sp.coo_matrix((val, (r, c)), shape=(2 * n, 2 * k_in + len(free_rim))).tocsr()

    if heights:                             # the consistent radial coordinate: start from it
        Y = _remapped_start(Y, height_remap(src, tgt, X), pinned, F,
                            lambda Yc: signed_areas_2d(Yc, F) <= C.WARP_MIN_AREA_REL * a_src0)

    # fold margin: a triangle keeps REFINE_MIN_AREA_REL of its flat area, or half of what the
    # start (landmark warp, height remap) left it, whichever is less
    floor = np.minimum(C.REFINE_MIN_AREA_REL * a_src0, 0.5 * signed_areas_2d(Y, F))

    def folded(Yc):
        return signed_areas_2d(Yc, F) <= floor

    w_pose = area_s.copy()                  # the landmark pairs are known: they steer the pose
    if len(pairs):
        w_pose[pairs[:, 0]] += C.REFINE_POSE_LANDMARK_WEIGHT * area_s.sum()
    lifted, _ = T.lift(Y)
    A = _affine_fit(Vs, lifted, w_pose)
    before = float(np.average(np.linalg.norm(_apply(A, Vs) - lifted, axis=1), weights=area_s))
    if np.any(floor <= 0):
        raise InputError("refinement could not start: the landmark warp folds the flat map")
    backoffs = rounds = 0
    Xv = np.concatenate([X[:, 0], X[:, 1]])
    for rnd, lam in enumerate(C.REFINE_STIFFNESS):
        if rnd in C.REFINE_POSE_REFIT:
            lifted, _ = T.lift(Y)
            A = _affine_fit(Vs, lifted, w_pose)
        Hd, bd = _data_system(T, Vs, F, A, area_s)
        scale = Hd.diagonal().sum() / max(K.diagonal().sum(), 1e-300)
        Hs = Hd + (lam * scale) * K
        bs = bd + (lam * scale) * (K @ Xv)
        Yv = np.concatenate([Y[:, 0], Y[:, 1]])
        B = basis(Y)
        lhs = (B.T @ Hs @ B).tocsr()
        rhs = B.T @ (bs - Hs @ Yv)
        if not np.any(rhs):
            break
        inv_d = 1.0 / lhs.diagonal()
        step, _, _ = conjugate_gradient(lhs, rhs, precondition=lambda r, inv_d=inv_d: inv_d * r,
                                        rtol=C.REFINE_RTOL, maxiter=C.REFINE_MAXITER)
        dY = (B @ step).reshape(2, n).T
        alpha = 1.0
        for _ in range(C.REFINE_BACKOFF):
            Yn = Y + alpha * dY
            Yn[free_rim] = _onto_rim(v, Yn[free_rim], straight[free_rim])
            if not folded(Yn).any():
                Y = Yn
                break
            alpha *= 0.5
            backoffs += 1
        rounds = rnd + 1
    lifted, _ = T.lift(Y)
    after = float(np.average(np.linalg.norm(_apply(A, Vs) - lifted, axis=1), weights=area_s))
    arc = _rim_order(v, X, rim)
    report = RefineReport(before, after, rounds, backoffs, time.perf_counter() - t0)
    notes = list(start.notes) + [report.summary()]
    warp = FlatWarp(v, start.sources, start.targets, [_Step(v, X, Y, F, arc)], notes)
    warp.refine_report = report
    return warp


def _pinned_start(src, tgt, pairs, Y, rim):
    """Start positions (the landmark warp's, rim exactly on the rim) and the pinned vertices:
    the septal pair (on the target's septal pair) and the landmark pairs.  The apex is free
    (unless a pair names it): the automatic apex of two hearts need not be corresponding
    points (population bench: cap0929's is 5.3 mm from its counterpart on cap1273, 9.5 mm at
    its own end-systole), and pinning it at the centre kept that error."""
    v = src.ventricle
    Y[rim] = rim_point(v, rim_parameter(v, Y[rim]))
    pinned = np.zeros(len(Y), bool)
    ls, lt = src.landmarks, tgt.landmarks
    sept = [ls.left, ls.right]
    pinned[sept] = True
    if len(pairs):
        pinned[pairs[:, 0]] = True
        tuv = tgt.surface_uv[pairs[:, 1]]
        Y[pairs[:, 0]] = tuv
        on = np.isin(pairs[:, 0], rim)
        Y[pairs[on, 0]] = rim_point(v, rim_parameter(v, tuv[on]))
    Y[ls.left], Y[ls.right] = tgt.surface_uv[lt.left], tgt.surface_uv[lt.right]
    Y[sept] = rim_point(v, rim_parameter(v, Y[sept]))
    return Y, pinned


def _height_profile(frame, uv):
    """Area-weighted mean normalized height (0 at the apex, 1 at the base's centroid, along the
    axis between them) over ``REFINE_HEIGHT_BINS`` rings of the disk's radius -> (radii, heights),
    both rising from (0, 0) to (1, 1)."""
    V = np.asarray(frame.flat_vertices, float)
    apex = V[frame.landmarks.apex]
    axis = V[frame.boundary].mean(axis=0) - apex
    length = np.linalg.norm(axis)
    h = ((V - apex) @ axis) / (length * length)
    w = _vertex_areas(V, np.asarray(frame.flat_faces, np.int64))
    r = np.linalg.norm(uv - frame.centre, axis=1)
    nb = C.REFINE_HEIGHT_BINS
    k = np.minimum((r * nb).astype(np.int64), nb - 1)
    ws = np.bincount(k, w, nb)
    ok = ws > 0
    rm = np.bincount(k, w * r, nb)[ok] / ws[ok]
    hm = np.bincount(k, w * h, nb)[ok] / ws[ok]
    rr = np.concatenate([[0.0], rm, [1.0]])
    hh = np.maximum.accumulate(np.clip(np.concatenate([[0.0], hm, [1.0]]), 0.0, 1.0))
    s = C.REFINE_HEIGHT_MIN_SLOPE       # strictly rising, so that no ring of the disk collapses
    return rr, (1.0 - s) * hh + s * rr


def height_remap(src, tgt, X):
    """The consistent radial coordinate: g(Y) moves flat points along the disk's radius from the
    source's radius of a height to the target's radius of the same height (``heights`` of the
    profiles of :func:`_height_profile`, piecewise linear, monotone) -> callable (k, 2) -> (k, 2).

    The rim (radius 1) and the centre stay; between, a ring of the source at mean height h goes
    to the ring of the target at mean height h.  From end-diastole to end-systole the plain
    map's radius of corresponding points moves by 0.06-0.08 (the wall shortens towards the
    apex); this rule takes that out.
    """
    uv_t = radial_warp(tgt.flat_uv, tgt.radial_exponent, tgt.centre)
    rs, hs = _height_profile(src, X)
    rt, ht = _height_profile(tgt, uv_t)
    c = np.asarray(src.centre, float)

    def g(Y):
        d = Y - c
        r = np.linalg.norm(d, axis=1)
        r2 = np.clip(np.interp(np.interp(r, rs, hs), ht, rt), 0.0, 1.0)
        r2 = np.where(r >= 1.0 - 1e-12, r, r2)              # the rim stays exactly on the rim
        return c + d * (r2 / np.maximum(r, 1e-300))[:, None]
    return g


def _remapped_start(Y, g, pinned, F, folded):
    """The start Y with its free vertices moved by g; where that would fold a triangle (a free
    vertex next to the rim pushed across its chord), the vertices of the folding triangles keep
    their start positions, ring by ring until none folds (at worst: Y itself)."""
    Yt = Y.copy()
    Yt[~pinned] = g(Y[~pinned])
    for _ in range(C.REFINE_HEIGHT_REVERT_RINGS):
        bad = np.flatnonzero(folded(Yt))
        if not len(bad):
            return Yt
        back = F[bad].ravel()
        Yt[back] = Y[back]
    return Y


def _data_system(T, Vs, F, A, area_s):
    """Normal equations (H, b) of both closest-point terms for the flat positions [x; y] (2n)."""
    n = len(Vs)
    idx = np.arange(n)
    z, tri_t, _ = T.nearest_flat(_apply(A, Vs))          # source -> target
    H_f = _blocks(idx, idx, T.M[tri_t] * (area_s / area_s.sum())[:, None, None], n, n)
    b_f = H_f @ np.concatenate([z[:, 0], z[:, 1]])
    _, tri_s, bary = nearest_on_surface(Vs, F, _apply(_inverse_affine(A), T.V))   # target -> source
    Mr = T.M[_vertex_tri(T.F, T.n)] * (T.area / T.area.sum())[:, None, None]
    S = sp.coo_matrix((bary.ravel(), (np.repeat(np.arange(T.n), 3), F[tri_s].ravel())),
                      shape=(T.n, n)).tocsr()
    Sb = sp.block_diag([S, S]).tocsr()
    Wr = _blocks(np.arange(T.n), np.arange(T.n), Mr, T.n, T.n)
    uvt = np.concatenate([T.uv[:, 0], T.uv[:, 1]])
    return H_f + Sb.T @ Wr @ Sb, b_f + Sb.T @ (Wr @ uvt)


def _vertex_tri(F, n):
    """One triangle of each vertex (the last one listing it)."""
    out = np.zeros(n, np.int64)
    out[F.ravel()] = np.repeat(np.arange(len(F)), 3)
    return out
