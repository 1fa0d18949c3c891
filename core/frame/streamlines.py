"""Gradient streamlines of the Laplace field, traced for many points at once (paper eqs. 6-10).

f's node values serve directly as the coefficients of its cubic B-spline, and its gradient's
node samples (that spline's derivative at the nodes) as the coefficients of quadratic
B-splines: a C1 vector field (27 coefficients a point instead of 64; as accurate as cubic
interpolation on the analytic case and 25 % faster).  These splines approximate the samples
rather than interpolate them: an interpolating prefilter sharpens the voxel-scale noise of the
boundary discretisation near S (steps there were rejected 5x as often), spreads the kinks of
the extension beyond S into the domain, and costs a full-grid filter per spline.  Without it
the real LV's trace needs 14 % fewer gradient evaluations at a 30 % tighter tolerance (with a
smaller round-trip error), the analytic case's errors are slightly smaller, and the nodes
beyond the extension are out of reach (bench/README).  The
coefficients are kept in float32 (rounding 6e-8 relative, far below the interpolation error):
half the memory and a quarter less time per evaluation, which is most of a trace's cost.
Streamlines are parametrised by arc length (unit speed), so the ODE's "time" is the arc length
d needs.  Dormand-Prince 5(4) with per-point step control in voxel units; every point advances
in one vectorized batch, finished points leave the batch.  (Integrating f along with the ODE
instead of interpolating it at each step end saves ~5 % but moved one round-trip outlier of
the bench from 1.50 to 1.62 um: not kept.)

One step of :func:`trace` is: :func:`_proposed_steps` (controller + caps near S and H),
:func:`_dormand_prince` (with numba importable, one compiled pass per streamline,
:func:`core.common.accel.step_kernel`, with the same numbers), :func:`_mirror` (the base plane
is a mirror), :func:`_record_events` (the stops below), :func:`_record_stalls`, :func:`_advance`.

Stops (exact, on the interpolating cubic Hermite of the accepted step):
- S: the step crosses a triangle of S (tested only within a few voxels of S; candidates from
  a bucket grid of S's triangles, rejected cheaply unless the chord reaches their plane, then
  Moller-Trumbore and Newton on the Hermite cubic against the plane) -> triangle + barycentrics;
- H: the step enters the sphere of radius r_H (the hemisphere's curved face);
- a prescribed arc length (the inverse map stops exactly at d * L) or normalised depth.
"""
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..common.accel import cubic_kernel, gradient_kernel, step_kernel
from ..common.geometry import TriangleIndex3D, segment_triangle_intersections
from ..common.parallel import thread_chunks, thread_count, thread_limit, thread_map
from ..constants import (
    DEPTH_STOP_GTOL,
    TRACE_FIRST_STEP,
    TRACE_MAX_STEP,
    TRACE_MAX_STEPS,
    TRACE_MIN_POINTS_PER_THREAD,
    TRACE_MIN_STEP,
    TRACE_PREFETCH_AHEAD,
    TRACE_RESORT_EVERY,
    TRACE_RTOL,
)

__all__ = ["GradientField", "TraceResult", "trace", "spline_values", "STOP_S", "STOP_H", "STOP_LENGTH",
           "STOP_STALLED", "STOP_PASSED"]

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
    """f and a C1 approximation of grad f in the base frame: B-splines whose coefficients are
    the node samples (cubic for f, quadratic for its gradient; see the module docstring).

    Parameters
    ----------
    f : (nx, ny, nz) float, extended field (NaN where undefined)
    lo : (3,) float, position of node (0,0,0), mm; h : float voxel size, mm
    """

    def __init__(self, f, lo, h):
        self.lo, self.h = np.asarray(lo, float), float(h)
        f = np.array(f, float)
        _fill_far(f)
        # the node values are the coefficients of f's cubic B-spline, in float32 (relative
        # rounding 6e-8, far below the discretisation error): half the memory and a quarter less
        # time per evaluation.  With the numba kernels, one interleaved (nx, ny, nz, 4) array
        # ``coef`` holds the three gradient components and f per node (the kernels read a
        # point's support in a third of the cache lines) and ``gcoef``, ``fcoef`` are its views;
        # without, four C arrays (map_coordinates on the strided views is 1.4-2.5x slower) and
        # ``coef`` is None.  The same memory and the same numbers either way.
        shape = f.shape
        if gradient_kernel() is not None:
            self.coef = np.empty(shape + (4,), np.float32)
            comps = [self.coef[..., a] for a in range(4)]
        else:
            self.coef = None
            comps = [np.empty(shape, np.float32) for _ in range(4)]
        comps[3][...] = f
        self.fcoef = comps[3]
        smooth = np.array([1 / 6, 2 / 3, 1 / 6])
        diff = np.array([-0.5, 0.0, 0.5]) / self.h

        def component(a):              # d f / d x_a of that spline at the nodes
            g = f
            for b in range(3):          # the last pass rounds its (float64) sums to float32
                g = ndimage.correlate1d(g, diff if a == b else smooth, axis=b, mode="nearest",
                                        output=comps[a] if b == 2 else None)
            return comps[a]
        # the three components on the cores (ndimage's filters release the GIL; each component is
        # computed exactly as serially, so the numbers are the same)
        self.gcoef = thread_map(component, range(3))

    def _idx(self, X):
        """Grid coordinates (3, k), C-contiguous (as map_coordinates reads them), of points X (k, 3)."""
        idx = np.empty((3, len(X)))
        np.subtract(X.T, self.lo[:, None], out=idx)
        idx /= self.h
        return idx

    def gradient(self, X):
        """grad f at local points X (k, 3) -> (k, 3) (a view of a (3, k) array), the points
        split over the cores (map_coordinates releases the GIL; same numbers as serially); with
        numba importable, one fused pass instead of three calls, bit for bit the same
        (:mod:`core.common.accel`)."""
        idx, bad = finite_coordinates(self._idx(X))
        out = np.empty((3, idx.shape[1]))
        kernel = gradient_kernel() if (GRADIENT_ORDER == 2 and self.coef is not None) else None
        if kernel is not None:          # numba, when importable: the same numbers in one pass
            thread_chunks(lambda s, e: kernel(self.coef, idx, out, s, e), idx.shape[1])
        else:
            def part(s, e):
                for a, c in enumerate(self.gcoef):
                    ndimage.map_coordinates(c, idx[:, s:e], output=out[a, s:e], order=GRADIENT_ORDER,
                                            prefilter=False, mode="nearest")
            thread_chunks(part, idx.shape[1])
        if bad is not None:
            out[:, bad] = np.nan
        return out.T

    def value(self, X):
        """f at local points X (k, 3) -> (k,)."""
        return _spline_values(self.coef, 3, self.fcoef, self._idx(X), 3)


def _fill_far(f, slab=16):
    """Give the undefined (NaN) nodes of f (nx, ny, nz), in place, the value of the nearest
    defined node on their z line, or f's lowest value where the line has none.

    The splines have local support (no prefilter), so these nodes, beyond the extension, reach
    only points more than ~2 voxels beyond S or inside H, where no trace goes; a streamline that
    slips past S still reads a value below S's there.  A slab of x planes at a time, so the
    index arrays are the slab's, not the grid's (a distance transform's are 12 bytes a node)."""
    fmin = np.nanmin(f)
    nz = f.shape[2]
    k = np.arange(nz, dtype=np.int32)
    for i in range(0, f.shape[0], slab):
        b = f[i:i + slab]
        good = np.isfinite(b)
        if good.all():
            continue
        prev = np.where(good, k, -1).astype(np.int32)           # last defined node at or below
        np.maximum.accumulate(prev, axis=2, out=prev)
        nxt = np.where(good, k, nz).astype(np.int32)[..., ::-1]  # first one at or above
        nxt = np.minimum.accumulate(nxt, axis=2)[..., ::-1]
        src = np.where((prev >= 0) & ((k - prev <= nxt - k) | (nxt >= nz)), prev, nxt)
        vals = np.take_along_axis(b, np.minimum(src, nz - 1), axis=2)
        vals[src >= nz] = fmin
        b[~good] = vals[~good]


def finite_coordinates(idx):
    """``(idx, bad)``: grid coordinates (3, k) safe to interpolate at, and the mask of points with a
    NaN or infinite coordinate (None when there is none), whose columns are set to 0 in a copy.

    ``map_coordinates(mode="nearest")`` clamps coordinates with comparisons that NaN fails, then
    reads memory at the index cast from NaN: garbage or a segmentation fault (scipy 1.11-1.16);
    the numba kernel's cast is undefined as well.  Every interpolation of the frame goes through
    here, and the callers set the ``bad`` points' results to NaN."""
    finite = np.isfinite(idx).all(axis=0)
    if finite.all():
        return idx, None
    idx = np.array(idx, order="C")
    idx[:, ~finite] = 0.0
    return idx, ~finite


def spline_values(coef, idx, order):
    """B-spline of coefficients ``coef`` at grid coordinates idx (3, k) -> (k,) float64, the
    points split over threads (same numbers as one map_coordinates call; with numba and order 3,
    :func:`core.common.accel.cubic_kernel`, bit for bit the same); NaN at points with a
    non-finite coordinate (:func:`finite_coordinates`)."""
    coef = np.asarray(coef)
    c4 = coef[..., None] if (coef.ndim == 3 and coef.flags.c_contiguous) else None
    return _spline_values(c4, 0, coef, idx, order)


def _spline_values(c4, comp, coef, idx, order):
    """:func:`spline_values` of ``coef`` = ``c4[..., comp]`` (c4 (nx, ny, nz, m) C-contiguous, or
    None: map_coordinates on ``coef``)."""
    idx, bad = finite_coordinates(np.ascontiguousarray(idx, float))
    out = np.empty(idx.shape[1])
    kernel = cubic_kernel() if (order == 3 and c4 is not None and c4.dtype in (np.float32, np.float64)
                                and c4.flags.c_contiguous and c4.flags.writeable) else None
    if kernel is not None:          # numba, when importable: the same numbers, ~2x faster
        if not idx.flags.writeable:
            idx = idx.copy()
        def part(s, e):
            kernel(c4, comp, idx, out, s, e)
    else:
        def part(s, e):
            ndimage.map_coordinates(coef, idx[:, s:e], output=out[s:e], order=order, prefilter=False,
                                    mode="nearest")
    thread_chunks(part, idx.shape[1])
    if bad is not None:
        out[bad] = np.nan
    return out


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


@dataclass
class _Stops:
    """What ends the streamlines of one :func:`trace` call (see its parameters)."""
    index: TriangleIndex3D = None          # S, or None
    radius: float = None                   # H's sphere, or None
    limit: np.ndarray = None               # (k,) prescribed arc lengths (inf: none)
    depth: tuple = None                    # (d (k,), L1 ArcLengthField), or None


class _Active:
    """The streamlines still being traced, as arrays: global index, position, unit velocity,
    arc length travelled, proposed step, f and |grad f| at the position."""
    __slots__ = ("idx", "x", "v", "s", "step", "f", "g")

    def __init__(self, idx, x, v, s, step, f, g):
        self.idx, self.x, self.v, self.s, self.step, self.f, self.g = idx, x, v, s, step, f, g

    def __len__(self):
        return len(self.idx)

    def take(self, sel):
        return _Active(*(getattr(self, k)[sel] for k in self.__slots__))


@dataclass
class _Step:
    """One Dormand-Prince step of the active streamlines: end point, velocity and |grad f| there,
    the step length, whether it is accepted, the next proposal, and the step mirrored into the
    cavity half-space (x0, x1, v0, v1: where the events are tested)."""
    x_new: np.ndarray
    v_new: np.ndarray
    g_new: np.ndarray
    hs: np.ndarray
    ok: np.ndarray
    stalled: np.ndarray
    next_step: np.ndarray
    x0: np.ndarray = None
    x1: np.ndarray = None
    v0: np.ndarray = None
    v1: np.ndarray = None
    f_new: np.ndarray = None


def _unit_velocity(field, direction):
    """X (k, 3) -> (unit velocity (k, 3) C-ordered, |grad f| (k,)), from elementwise operations
    only: a streamline's numbers then do not depend on which others share its batch (einsum on
    the gradient's transposed layout runs SIMD with fused multiply-adds except in the loop
    tail, so the last few rows of each batch would round differently).  The callable also
    carries ``field`` and ``direction`` (the fused step of :func:`_dormand_prince` reads them)."""
    def vel(X):
        g = field.gradient(X).T                    # (3, k) rows
        n = np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
        v = np.empty((g.shape[1], 3))
        np.divide(g.T, np.maximum(n, 1e-300)[:, None], out=v)
        if direction < 0:
            np.negative(v, out=v)
        return v, n
    vel.field, vel.direction = field, direction
    return vel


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
    index = surface if isinstance(surface, TriangleIndex3D) or surface is None else TriangleIndex3D(*surface)
    limit = np.full(len(X0), np.inf) if max_length is None else np.asarray(max_length, float)
    pieces = _pieces(len(X0))
    if pieces <= 1 or progress is not None:
        return _trace(field, X0, direction, index, radius, limit, depth_stop, rtol, progress)
    if index is not None:            # its lazily built tables, before the threads share it
        index.prepare()
    parts = np.array_split(_cell_order(X0, field, 8), pieces)

    def one(p):
        ds = None if depth_stop is None else (np.asarray(depth_stop[0], float)[p], depth_stop[1])
        with thread_limit(1):
            return _trace(field, X0[p], direction, index, radius, limit[p], ds, rtol, None)
    res = thread_map(one, parts)
    k = len(X0)
    out = TraceResult(point=np.empty((k, 3)), length=np.empty(k), stop=np.empty(k, np.int8),
                      tri=np.empty(k, np.int64), bary=np.empty((k, 3)), steps=max(r.steps for r in res))
    for p, r in zip(parts, res):
        for name in ("point", "length", "stop", "tri", "bary"):
            getattr(out, name)[p] = getattr(r, name)
    return out


def _pieces(k):
    """Pieces the streamlines of one trace are split into, each traced whole in one thread
    (numpy and scipy release the GIL in their loops): two per thread, for balance, and none
    smaller than ``TRACE_MIN_POINTS_PER_THREAD``."""
    n = thread_count()
    if n <= 1:
        return 1
    return int(min(2 * n, k // TRACE_MIN_POINTS_PER_THREAD))


def _trace(field, X0, direction, index, radius, limit, depth_stop, rtol, progress):
    """:func:`trace` of one batch of streamlines (``limit``: (k,) arc lengths, inf: none)."""
    k = len(X0)
    out = TraceResult(point=X0.copy(), length=np.zeros(k), stop=np.full(k, STOP_STALLED, np.int8),
                      tri=np.full(k, -1, np.int64), bary=np.full((k, 3), np.nan), steps=0)
    if k == 0:
        return out
    stops = _Stops(index=index, radius=radius, limit=limit, depth=depth_stop)
    vel = _unit_velocity(field, direction)
    act = _start(field, X0, vel, stops, out)
    tol = rtol * field.h
    max_arc = 4.0 * field.h * np.linalg.norm(field.fcoef.shape)       # no streamline is longer
    n_steps = 0
    while len(act) and n_steps < TRACE_MAX_STEPS:
        n_steps += 1
        hs = _proposed_steps(act, stops, field.h)
        st = _dormand_prince(vel, act, hs, tol, field.h, want_f=index is not None)
        _mirror(st, act)
        finished = _record_events(out, act, st, stops, field.h)
        finished |= _record_stalls(out, act, st, finished, max_arc)
        act = _advance(act, st, finished)
        if n_steps % TRACE_RESORT_EVERY == 0:
            act = _by_cell(act, field)
        if progress is not None and n_steps % 20 == 0:
            progress(1.0 - len(act) / k, f"tracing: {k - len(act)}/{k} streamlines done")
    if len(act):
        i = act.idx
        out.point[i], out.length[i], out.stop[i] = _reflect(act.x, act.v), act.s, STOP_STALLED
    out.point[:, 2] = -np.abs(out.point[:, 2])
    out.steps = n_steps
    return out


def _start(field, X0, vel, stops, out):
    """The streamlines that start: a non-vanishing gradient and a positive length to go, sorted
    by grid cell (neighbouring points then share cache lines in every interpolation)."""
    h = field.h
    v, gn = vel(X0)
    alive = gn > 1e-12
    out.stop[~alive] = STOP_STALLED
    done_len = stops.limit <= 0
    out.stop[done_len & alive] = STOP_LENGTH
    act = np.flatnonzero(alive & ~done_len)
    act = act[_cell_order(X0[act], field, 1)]
    # first step: a trace towards S starts inside (its cap near S still applies); the others
    # start on S (the inverse) or take short steps anyway (the arc-length field's)
    first = (TRACE_FIRST_STEP if stops.index is not None else 0.5) * h
    step = np.minimum(np.full(len(act), first), stops.limit[act]).clip(TRACE_MIN_STEP * h, None)
    f0 = field.value(X0[act]) if stops.index is not None else np.zeros(len(act))
    return _Active(act, X0[act], v[act], np.zeros(len(act)), step, f0, gn[act])


def _cell_order(X, field, voxels):
    """Order of points X (k, 3) by grid cell of ``voxels`` voxels (x, then y, then z; stable)."""
    cell = np.floor((X - field.lo) / (voxels * field.h)).astype(np.int64)
    return np.lexsort((cell[:, 2], cell[:, 1], cell[:, 0]))


def _by_cell(act, field):
    """The live streamlines reordered by grid cell (2 voxels): they drift apart as they go, and
    neighbours in memory keep sharing the interpolant's cache lines (forward -6 % on the 100 k
    bench; its coordinates bit-identical with and without)."""
    if len(act) < 4096:
        return act
    return act.take(_cell_order(act.x, field, 2))


def _proposed_steps(act, stops, h):
    """Step lengths to try: the controller's proposal, capped by the stops ahead."""
    hs = np.minimum(np.minimum(act.step, TRACE_MAX_STEP * h), stops.limit[act.idx] - act.s)
    if stops.index is not None:
        # the field roughens towards S (boundary discretisation, extrapolation beyond it):
        # steps that grow as they approach it are mostly rejected (40-50 % within 8 voxels),
        # so propose at most 0.4 x the distance (+ a quarter voxel, so S is crossed): 20 %
        # fewer evaluations and an 8x smaller round-trip maximum than a plain overshoot cap
        dist = (act.f + 1.0) / np.maximum(act.g, 1e-12)            # distance to S, to first order
        hs = np.minimum(hs, np.maximum(0.25 * h, 0.4 * dist + 0.25 * h))
    if stops.radius is not None:
        # never step far into H, where the field is only an extrapolation
        hs = np.minimum(hs, np.maximum(h, np.sqrt(np.einsum("ij,ij->i", act.x, act.x)) - stops.radius + h))
    return np.maximum(hs, 1e-300)


_A_TABLE = np.zeros((7, 7))
for _i, _row in enumerate(_A):
    _A_TABLE[_i, :len(_row)] = _row


def _dormand_prince(vel, act, hs, tol, h, want_f=False):
    """One Dormand-Prince 5(4) step (FSAL: six new gradient evaluations) -> :class:`_Step`, with
    f at its end (``f_new``) if ``want_f``; with numba, the fused kernel of
    :func:`core.common.accel.step_kernel` (the same numbers)."""
    kernel = step_kernel() if (GRADIENT_ORDER == 2 and isinstance(vel.field, GradientField)
                               and vel.field.coef is not None) else None
    if kernel is not None:
        return _dormand_prince_fused(kernel, vel, act, hs, tol, h, want_f)
    ks, kn = [act.v], []
    hcol = hs[:, None]
    for st in range(1, 7):
        y = act.x + hcol * sum(_A[st][j] * ks[j] for j in range(st) if _A[st][j] != 0)
        kv, kgn = vel(y)
        ks.append(kv)
        kn.append(kgn)
    x_new = y                                      # stage 7 sits at the 5th-order solution
    e = hcol * sum(_E[j] * ks[j] for j in range(7) if _E[j] != 0)
    err = np.sqrt(e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1] + e[:, 2] * e[:, 2])     # as the kernel's
    hmin = TRACE_MIN_STEP * h
    ok = (err <= tol) | (hs <= hmin)
    fac = np.clip(0.85 * _fifth_root(np.clip(tol / np.maximum(err, 1e-300), 5e-4, 300.0)), 0.2, 2.5)
    # a step forced through at the minimum size means the field is not smooth there (beyond its
    # extension): the streamline stalls rather than crawl
    stalled = (kn[5] <= 1e-12) | (np.min(np.stack(kn), axis=0) <= 1e-12) | ((err > tol) & (hs <= 10 * hmin))
    nxt = np.where(ok, hs * fac, hs * np.minimum(fac, 0.9)).clip(hmin, TRACE_MAX_STEP * h)
    return _Step(x_new=x_new, v_new=ks[6], g_new=kn[5], hs=hs, ok=ok, stalled=stalled, next_step=nxt,
                 f_new=vel.field.value(x_new) if want_f else None)


def _dormand_prince_fused(kernel, vel, act, hs, tol, h, want_f):
    """:func:`_dormand_prince` by the numba kernel, one streamline at a time over the cores; with
    ``want_f``, f at the step's end too (``field.value``'s numbers: its cubic support overlaps
    the last stage's, which is still in cache)."""
    f = vel.field
    k = len(act)
    x, v = np.ascontiguousarray(act.x), np.ascontiguousarray(act.v)
    hs = np.ascontiguousarray(hs, float)
    xn, vn, gn = np.empty((k, 3)), np.empty((k, 3)), np.empty(k)
    ok, stalled, nxt = np.empty(k, bool), np.empty(k, bool), np.empty(k)
    fn = np.empty(k if want_f else 0)
    hmin, hmax = TRACE_MIN_STEP * h, TRACE_MAX_STEP * h
    sign = -1.0 if vel.direction < 0 else 1.0
    lo = np.array(f.lo, float)                  # a writable copy (the kernel's signature)
    thread_chunks(lambda s, e: kernel(f.coef, lo, f.h, sign, _A_TABLE, _E, x, v, hs, tol, hmin, hmax,
                                      want_f, xn, vn, gn, fn, ok, stalled, nxt, s, e,
                                      TRACE_PREFETCH_AHEAD), k)
    return _Step(x_new=xn, v_new=vn, g_new=gn, hs=hs, ok=ok, stalled=stalled, next_step=nxt,
                 f_new=fn if want_f else None)


def _fifth_root(r):
    """r ** 0.2 for r in [5e-4, 300] (beyond, the step factor is clipped anyway), from +, *, /
    and sqrt only: these round the same in every SIMD lane and loop tail, so a streamline's
    steps do not depend on which others share its batch (numpy's vectorised power may differ by
    an ulp between lanes and tail).  Newton on y^5 = r from y = r^(1/4): within 5e-16 after 7
    iterations over that range."""
    y = np.sqrt(np.sqrt(r))
    for _ in range(7):
        y2 = y * y
        y = 0.8 * y + 0.2 * r / (y2 * y2)
    return y


def _mirror(st, act):
    """The field is mirror-symmetric about the base plane, so a step that strays across it
    follows the image of a true streamline: events are tested on the reflected step."""
    st.x0, st.x1 = _reflect(act.x, act.v), _reflect(st.x_new, st.v_new)
    st.v0 = np.where((act.x[:, 2] > 0)[:, None], act.v * [1, 1, -1], act.v)
    st.v1 = np.where((st.x_new[:, 2] > 0)[:, None], st.v_new * [1, 1, -1], st.v_new)


def _record_events(out, act, st, stops, h):
    """Find the first stop within each accepted step (H, S, prescribed depth or arc length),
    write its exact point into ``out``; returns the mask of streamlines that ended."""
    m = len(act)
    ok = st.ok
    tau_hit = np.full(m, np.inf)
    tri_hit = np.full(m, -1, np.int64)
    bary_hit = np.full((m, 3), np.nan)
    stop_code = np.full(m, -1)

    def take(cand, tau, code, tri=None, bary=None):
        better = tau < tau_hit[cand]
        c2 = cand[better]
        tau_hit[c2] = tau[better]
        stop_code[c2] = code
        if tri is not None:
            tri_hit[c2], bary_hit[c2] = tri[better], bary[better]

    if stops.radius is not None:                   # H: entering the sphere
        r1 = np.sqrt(np.einsum("ij,ij->i", st.x_new, st.x_new))
        cand = np.flatnonzero(ok & (r1 <= stops.radius))
        if len(cand):
            take(cand, _sphere_tau(st.x0[cand], st.x1[cand], st.v0[cand], st.v1[cand], st.hs[cand],
                                   stops.radius), STOP_H)
    if stops.index is not None:                    # S: crossing a triangle
        gmin = h * np.maximum(st.g_new, 1e-3)
        cand = np.flatnonzero(ok & (np.minimum(act.f, st.f_new) < -1.0 + 3.0 * gmin))
        if len(cand):
            tau, tri, bary = _surface_hits(stops.index, st.x0[cand], st.x1[cand], st.v0[cand],
                                           st.v1[cand], st.hs[cand])
            take(cand, tau, STOP_S, tri, bary)
        # clearly beyond S without a crossing (e.g. slipped past the rim edge): stop there;
        # the caller takes the nearest point of S
        past = ok & (stop_code < 0) & (st.f_new < -1.0 - 2.0 * gmin)
        tau_hit[past] = 0.0
        stop_code[past] = STOP_PASSED
    if stops.depth is not None:                    # prescribed normalised depth
        dd, l1 = stops.depth[0][act.idx], stops.depth[1]
        g1 = (1 - dd) * (act.s + st.hs) - dd * l1.value(st.x1)
        cand = np.flatnonzero(ok & (g1 >= 0))      # may come before an H crossing in this step
        if len(cand):
            g0 = (1 - dd[cand]) * act.s[cand] - dd[cand] * l1.value(st.x0[cand])
            take(cand, _depth_tau(st.x0[cand], st.x1[cand], st.v0[cand], st.v1[cand], st.hs[cand],
                                  act.s[cand], dd[cand], g0, g1[cand], l1), STOP_LENGTH)
    # prescribed arc length
    reach = ok & (act.s + st.hs >= stops.limit[act.idx] * (1 - 1e-15)) & (stop_code < 0)
    tau_hit[reach] = 1.0
    stop_code[reach] = STOP_LENGTH
    finished = stop_code >= 0
    ev = np.flatnonzero(finished)
    if len(ev):
        tau = tau_hit[ev]
        p = _hermite(st.x0[ev], st.x1[ev], st.v0[ev], st.v1[ev], st.hs[ev], tau)
        gi = act.idx[ev]
        out.point[gi] = np.where((tau == 1.0)[:, None], st.x1[ev], p)
        out.length[gi] = act.s[ev] + tau * st.hs[ev]
        out.stop[gi] = stop_code[ev]
        out.tri[gi] = tri_hit[ev]
        out.bary[gi] = bary_hit[ev]
    return finished


def _record_stalls(out, act, st, finished, max_arc):
    """Streamlines that stalled (or ran longer than any can) end where they are."""
    bad = (st.stalled | (act.s > max_arc)) & ~finished
    i = np.flatnonzero(bad)
    if len(i):
        gi = act.idx[i]
        out.point[gi], out.length[gi], out.stop[gi] = act.x[i], act.s[i], STOP_STALLED
    return bad


def _advance(act, st, finished):
    """Accepted steps move on; every streamline gets its next proposal; finished ones leave."""
    adv = (st.ok & ~finished)
    a3 = adv[:, None]
    nxt = _Active(act.idx, np.where(a3, st.x_new, act.x), np.where(a3, st.v_new, act.v),
                  np.where(adv, act.s + st.hs, act.s), st.next_step,
                  act.f if st.f_new is None else np.where(adv, st.f_new, act.f),
                  np.where(adv, st.g_new, act.g))
    return nxt.take(~finished)


def _reflect(x, v):
    """Image of points in the cavity half-space z <= 0."""
    return np.where((x[:, 2] > 0)[:, None], x * [1, 1, -1], x)


def _depth_tau(x0, x1, v0, v1, ds, s0, d, g0, g1, l1, iters=10, gtol=DEPTH_STOP_GTOL):
    """Step parameter where (1-d) s - d L1(x) changes sign (modified regula falsi on the Hermite);
    a step leaves the iteration once |g| <= gtol mm (most converge in a few iterations)."""
    k = len(x0)
    a, b = np.zeros(k), np.ones(k)
    ga, gb = g0.copy(), g1.copy()
    best_t, best_g = np.ones(k), np.abs(g1)
    w = np.flatnonzero(best_g > gtol)               # the steps still iterating
    x0, x1, v0, v1, ds, s0, d = x0[w], x1[w], v0[w], v1[w], ds[w], s0[w], d[w]
    a, b, ga, gb = a[w], b[w], ga[w], gb[w]
    for _ in range(iters):
        if not len(w):
            break
        den = gb - ga
        t = np.where(np.abs(den) > 1e-300, b - gb * (b - a) / np.where(den == 0, 1, den), 0.5 * (a + b))
        t = np.clip(t, 0, 1)
        g = (1 - d) * (s0 + t * ds) - d * l1.value(_hermite(x0, x1, v0, v1, ds, t))
        better = np.abs(g) < best_g[w]
        bw = w[better]
        best_t[bw], best_g[bw] = t[better], np.abs(g[better])
        left = g < 0
        a, ga, gb = np.where(left, t, a), np.where(left, g, 0.5 * ga), np.where(left, 0.5 * gb, gb)
        b, gb = np.where(left, b, t), np.where(left, gb, g)
        go = best_g[w] > gtol
        if not go.all():
            w = w[go]
            x0, x1, v0, v1, ds, s0, d = x0[go], x1[go], v0[go], v1[go], ds[go], s0[go], d[go]
            a, b, ga, gb = a[go], b[go], ga[go], gb[go]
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
    # the Hermite arc stays within a few percent of the chord's box for these short steps
    pad = (0.05 * np.linalg.norm(x1 - x0, axis=1) + 1e-9)[:, None]
    q, t = index.box_candidates(np.minimum(x0, x1) - pad, np.maximum(x0, x1) + pad)
    tau = np.full(k, np.inf)
    tri = np.full(k, -1, np.int64)
    bary = np.full((k, 3), np.nan)
    if not len(q):
        return tau, tri, bary
    # cheap rejection first: the chord must reach the candidate's plane (within the tolerance
    # of the exact test below); most tested steps end before S and fail here
    normals, offsets = index.planes
    nrm, off = normals[t], offsets[t]
    s0 = np.einsum("ij,ij->i", nrm, x0[q]) - off
    s1 = np.einsum("ij,ij->i", nrm, x1[q]) - off
    reach = (s0 * s1 <= 0) | (np.minimum(np.abs(s0), np.abs(s1)) <= 2e-7 * np.abs(s0 - s1)) | ~np.isfinite(s0)
    q, t, nrm, off = q[reach], t[reach], nrm[reach], off[reach]
    T = index.V[index.F[t]]
    hit, tt, bc = segment_triangle_intersections(x0[q], x1[q], T, eps=1e-7)
    q, t, tt, bc, T, nrm, off = q[hit], t[hit], tt[hit], bc[hit], T[hit], nrm[hit], off[hit]
    if not len(q):
        return tau, tri, bary
    # refine on the Hermite cubic against each candidate's plane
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
