"""Optional numba accelerator: the streamlines' interpolation and steps, compiled.

:class:`core.frame.streamlines.GradientField` evaluates grad f as three quadratic B-splines
(``scipy.ndimage.map_coordinates(order=2, prefilter=False, mode="nearest")``, one call per
component) and f as a cubic one (order 3), most of a trace's cost; their coefficients are one
interleaved (nx, ny, nz, 4) float32 array (grad f, f).  Three kernels:

- :func:`gradient_kernel`: the three gradient splines in one pass over the points (the 27
  weights and node offsets computed once for all three);
- :func:`step_kernel`: a whole Dormand-Prince step of ``streamlines._dormand_prince`` one
  streamline at a time -- six gradients, the error estimate and the next step's proposal, and f
  at the step's end for a trace towards S.  A streamline's six stages lie within a step of each
  other, so after the first the coefficients are in cache; the stage-by-stage numpy path reads
  them from memory six times a step when the points are sparse (a 10 k-point batch), and makes
  ~60 numpy calls a step besides.  It also prefetches the nodes of the streamline
  ``TRACE_PREFETCH_AHEAD`` places ahead (a hint, no effect on any number);
- :func:`cubic_kernel`: a cubic spline (f, the arc-length field) at points.

Each repeats map_coordinates' arithmetic: the weights of ``ni_splines.c`` (orders 2 and 3), the
node indices clamped to the grid ("nearest"), each term ``((c * wx) * wy) * wz`` summed in C
order of the support, in float64 from the float32 (or float64) coefficients, no fast-math; the
step repeats numpy's operations in numpy's order (NaN through maximum, minimum and clip as
numpy's).  The results are the scipy/numpy path's bit for bit (tested, tests/core/test_accel.py).

numba is optional: never bundled with the extension, never imported at ``import core`` -- only
at the first gradient evaluation, guarded by ``ImportError`` (any failure to import or compile
falls back to scipy).  ``CARDIOMAP_NUMBA=0`` forces the scipy path.  The kernels are compiled
once per machine and cached on disk (numba's ``cache=True``): in ``NUMBA_CACHE_DIR`` if set,
else next to this module, else numba's user-wide cache folder; :func:`set_cache_dir` sets
``NUMBA_CACHE_DIR`` (only if unset, and only before the first evaluation) -- the Blender add-on
passes its extension user folder.  See docs/dependencies.md.
"""

import os
import threading

__all__ = ["cubic_kernel", "gradient_kernel", "step_kernel", "numba_enabled", "set_cache_dir"]

_KERNEL = None       # None: not tried yet; False: unavailable (scipy path); else the kernels
_LOCK = threading.Lock()


def numba_enabled():
    """False when ``CARDIOMAP_NUMBA`` is ``0`` (or ``false``/``no``/``off``): use the scipy path."""
    return os.environ.get("CARDIOMAP_NUMBA", "1").strip().lower() not in ("0", "false", "no", "off")


def set_cache_dir(path):
    """Cache the compiled kernel in folder ``path`` unless ``NUMBA_CACHE_DIR`` is already set
    (``core.set_accel_cache_dir``); call it before the first gradient evaluation (numba reads the
    variable when it is imported).  Imports nothing and creates nothing: numba creates the folder
    when it first writes there (and falls back to its own user-wide cache folder if it cannot).
    Returns the folder in use, or None when numba was already imported without one."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    if _KERNEL is not None:
        return None
    os.environ["NUMBA_CACHE_DIR"] = str(path)
    return str(path)


def gradient_kernel():
    """The fused kernel ``kernel(c0, c1, c2, idx, out, s, e)``, or None (numba missing, disabled
    or failing): ``out[a, i] = map_coordinates(ca, idx[:, i], order=2, prefilter=False,
    mode="nearest")`` for ``s <= i < e``, ca (nx, ny, nz) float32, idx (3, k) and out (3, k)
    float64, all C-contiguous; releases the GIL.  Imports numba (and compiles the kernel or
    loads it from the cache) on first use."""
    global _KERNEL
    if not numba_enabled():
        return None
    if _KERNEL is None:
        with _LOCK:
            if _KERNEL is None:
                try:
                    _KERNEL = _build()
                except Exception:       # ImportError, or a numba/llvmlite that cannot compile
                    _KERNEL = False
    return _KERNEL[0] if _KERNEL else None


def step_kernel():
    """The fused Dormand-Prince step ``kernel(c0, c1, c2, lo, h, sign, A, E, x, v, hs, tol, hmin,
    hmax, xn, vn, gn, ok, stalled, nxt, s, e)``, or None (as :func:`gradient_kernel`): for the
    streamlines ``s <= i < e``, the six stages of :func:`core.frame.streamlines._dormand_prince`
    one point at a time (its stages lie within a step of each other, so the coefficients the
    first stage reads are still in cache for the next five: at small batches the three-pass path
    reads them from memory six times a step), each gradient evaluated as :func:`gradient_kernel`
    does and every other operation in the numpy path's order, so the results are that path's
    bit for bit (tested)."""
    if not numba_enabled():
        return None
    gradient_kernel()
    return _KERNEL[1] if _KERNEL else None


def cubic_kernel():
    """``kernel(coef, idx, out, s, e)``: ``out[i] = map_coordinates(coef, idx[:, i], order=3,
    prefilter=False, mode="nearest")`` for ``s <= i < e`` (coef float32 or float64 (nx, ny, nz), idx (3, k)
    finite, out (k,) float64, C-contiguous), bit for bit (``ni_splines.c``'s order-3 weights, the
    64 terms in map_coordinates' order), or None as :func:`gradient_kernel`.  For f and the
    arc-length field (:func:`core.frame.streamlines.spline_values`)."""
    if not numba_enabled():
        return None
    gradient_kernel()
    return _KERNEL[2] if _KERNEL else None


def _build():
    import numba  # optional: see the module docstring
    import numpy as np

    # compiled (or loaded from the cache) here, once, in the thread that asks, for the one
    # signature the gradient uses -- not lazily inside the pool's threads
    f4, f8 = numba.float32[:, :, :, ::1], numba.float64[:, ::1]

    @numba.njit(nogil=True, cache=True, fastmath=False, boundscheck=False, inline="always")
    def gradient_at(G, x, y, z, w, ix, g):
        """g[:] = the three splines G[..., 0:3] at grid coordinates (x, y, z), all finite."""
        nx, ny, nz, _ = G.shape
        dims = (nx, ny, nz)
        for d in range(3):
            n = dims[d]
            cc = x if d == 0 else (y if d == 1 else z)
            fl = np.floor(cc + 0.5)
            u = cc - fl                          # ni_splines.c, order 2
            w[d, 1] = 0.75 - u * u
            t = 0.5 - u
            w[d, 0] = 0.5 * t * t
            last = 1.0
            last -= w[d, 0]
            last -= w[d, 1]
            w[d, 2] = last
            start = np.int64(fl) - 1
            for m in range(3):                   # mode "nearest": the nodes clamped
                j = start + m
                if j < 0:
                    j = 0
                elif j > n - 1:
                    j = n - 1
                ix[d, m] = j
        t0 = 0.0
        t1 = 0.0
        t2 = 0.0
        for a in range(3):
            p = ix[0, a]
            wa = w[0, a]
            for b in range(3):
                q = ix[1, b]
                wb = w[1, b]
                for c in range(3):
                    r = ix[2, c]
                    wc = w[2, c]
                    t0 += ((np.float64(G[p, q, r, 0]) * wa) * wb) * wc
                    t1 += ((np.float64(G[p, q, r, 1]) * wa) * wb) * wc
                    t2 += ((np.float64(G[p, q, r, 2]) * wa) * wb) * wc
        g[0] = t0
        g[1] = t1
        g[2] = t2

    @numba.njit(numba.void(f4, f8, f8, numba.int64, numba.int64), nogil=True, cache=True,
                fastmath=False, boundscheck=False)
    def kernel(G, idx, out, s, e):
        w = np.empty((3, 3))
        ix = np.empty((3, 3), np.int64)
        g = np.empty(3)
        for i in range(s, e):
            gradient_at(G, idx[0, i], idx[1, i], idx[2, i], w, ix, g)
            out[0, i] = g[0]
            out[1, i] = g[1]
            out[2, i] = g[2]

    @numba.njit(inline="always", nogil=True, cache=True, fastmath=False, boundscheck=False)
    def cubic_at(C, comp, x, y, z, w, ix):
        """C[..., comp]'s cubic spline at grid coordinates (x, y, z), all finite."""
        nx, ny, nz, _ = C.shape
        dims = (nx, ny, nz)
        for d in range(3):
            n = dims[d]
            cc = x if d == 0 else (y if d == 1 else z)
            fl = np.floor(cc)
            u = cc - fl                          # ni_splines.c, order 3
            v = 1.0 - u
            w[d, 1] = (u * u * (u - 2.0) * 3.0 + 4.0) / 6.0
            w[d, 2] = (v * v * (v - 2.0) * 3.0 + 4.0) / 6.0
            w[d, 0] = v * v * v / 6.0
            last = 1.0
            last -= w[d, 0]
            last -= w[d, 1]
            last -= w[d, 2]
            w[d, 3] = last
            start = np.int64(fl) - 1
            for m in range(4):
                j = start + m
                if j < 0:
                    j = 0
                elif j > n - 1:
                    j = n - 1
                ix[d, m] = j
        t = 0.0
        for a in range(4):
            p = ix[0, a]
            wa = w[0, a]
            for b in range(4):
                q = ix[1, b]
                wb = w[1, b]
                for c in range(4):
                    t += ((np.float64(C[p, q, ix[2, c], comp]) * wa) * wb) * w[2, c]
        return t

    @numba.njit([numba.void(c, numba.int64, f8, numba.float64[::1], numba.int64, numba.int64)
                 for c in (f4, numba.float64[:, :, :, ::1])], nogil=True, cache=True, fastmath=False,
                boundscheck=False)
    def cubic(C, comp, idx, out, s, e):
        w = np.empty((3, 4))
        ix = np.empty((3, 4), np.int64)
        for i in range(s, e):
            out[i] = cubic_at(C, comp, idx[0, i], idx[1, i], idx[2, i], w, ix)

    return kernel, _build_step(numba, np, gradient_at, cubic_at), cubic


def _prefetch_intrinsic(numba):
    """``prefetch(a, i)``: hint the CPU to fetch element ``i`` of the flat C array ``a`` into its
    caches (LLVM's prefetch: no effect on any result, never faults)."""
    from llvmlite import ir
    from numba.core import cgutils
    from numba.extending import intrinsic

    @intrinsic
    def prefetch(typingctx, arr, i):
        def codegen(context, builder, signature, args):
            ary = context.make_array(signature.args[0])(context, builder, args[0])
            i8p, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
            fn = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]), "llvm.prefetch.p0i8")
            builder.call(fn, [builder.bitcast(builder.gep(ary.data, [args[1]]), i8p), i32(0), i32(3), i32(1)])
            return context.get_dummy_value()
        return numba.types.void(arr, i), codegen
    return prefetch


def _build_step(numba, np, gradient_at, cubic_at):
    """The fused step kernel of :func:`step_kernel` (numpy's semantics spelled out: NaN
    propagates through maximum, minimum, clip and min as in numpy)."""
    opts = dict(nogil=True, cache=True, fastmath=False, boundscheck=False)
    prefetch = _prefetch_intrinsic(numba)

    @numba.njit(inline="always", **opts)
    def fetch(G, x0, x1, x2, lo, h):
        """Prefetch the nodes about point (x0, x1, x2) (local mm) of the flat G."""
        nx, ny, nz, m = G.shape
        flat = G.reshape(-1)
        gx = (x0 - lo[0]) / h
        gy = (x1 - lo[1]) / h
        gz = (x2 - lo[2]) / h
        if not (np.isfinite(gx) and np.isfinite(gy) and np.isfinite(gz)):
            return
        i0 = min(max(np.int64(gx) - 1, 0), nx - 1)
        j0 = min(max(np.int64(gy) - 1, 0), ny - 1)
        k0 = min(max(np.int64(gz) - 1, 0), nz - 1)
        k1 = min(k0 + 3, nz - 1)
        for a in range(3):
            p = min(i0 + a, nx - 1)
            for b in range(3):
                q = min(j0 + b, ny - 1)
                base = (p * ny + q) * nz
                prefetch(flat, (base + k0) * m)
                prefetch(flat, (base + k1) * m)

    @numba.njit(inline="always", **opts)
    def vmax(a, b):                              # np.maximum
        return a if (a >= b or a != a) else b

    @numba.njit(inline="always", **opts)
    def vmin(a, b):                              # np.minimum
        return a if (a <= b or a != a) else b

    f4, f8, f8v = numba.float32[:, :, :, ::1], numba.float64[:, ::1], numba.float64[::1]
    b1, r8 = numba.boolean[::1], numba.float64
    sig = numba.void(f4, f8v, r8, r8, f8, f8v, f8, f8, f8v, r8, r8, r8, numba.boolean, f8, f8, f8v,
                     f8v, b1, b1, f8v, numba.int64, numba.int64, numba.int64)

    @numba.njit(sig, **opts)
    def step(G, lo, h, sign, A, E, x, v, hs, tol, hmin, hmax, want_f, xn, vn, gn, fn, ok, stalled,
             nxt, s, e, ahead):
        w = np.empty((3, 3))
        ix = np.empty((3, 3), np.int64)
        w4 = np.empty((3, 4))
        ix4 = np.empty((3, 4), np.int64)
        g = np.empty(3)
        ks = np.empty((7, 3))
        kn = np.empty(6)
        y = np.empty(3)
        for i in range(s, e):
            hi = hs[i]
            if ahead > 0 and i + ahead < e:     # the start and end of a later point's step
                ja = i + ahead
                fetch(G, x[ja, 0], x[ja, 1], x[ja, 2], lo, h)
                ha = hs[ja]
                fetch(G, x[ja, 0] + ha * v[ja, 0], x[ja, 1] + ha * v[ja, 1], x[ja, 2] + ha * v[ja, 2], lo, h)
            for c in range(3):
                ks[0, c] = v[i, c]
            for st in range(1, 7):
                for c in range(3):
                    acc = 0.0
                    for j in range(st):
                        if A[st, j] != 0:
                            acc = acc + A[st, j] * ks[j, c]
                    y[c] = x[i, c] + hi * acc
                gx = (y[0] - lo[0]) / h          # GradientField._idx
                gy = (y[1] - lo[1]) / h
                gz = (y[2] - lo[2]) / h
                if np.isfinite(gx) and np.isfinite(gy) and np.isfinite(gz):
                    gradient_at(G, gx, gy, gz, w, ix, g)
                else:                            # finite_coordinates: NaN, no read
                    g[0] = np.nan
                    g[1] = np.nan
                    g[2] = np.nan
                n = np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])     # _unit_velocity
                m = vmax(n, 1e-300)
                for c in range(3):
                    u = g[c] / m
                    ks[st, c] = -u if sign < 0 else u
                kn[st - 1] = n
            e0 = 0.0
            e1 = 0.0
            e2 = 0.0
            for j in range(7):
                if E[j] != 0:
                    e0 = e0 + E[j] * ks[j, 0]
                    e1 = e1 + E[j] * ks[j, 1]
                    e2 = e2 + E[j] * ks[j, 2]
            e0 = hi * e0
            e1 = hi * e1
            e2 = hi * e2
            err = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
            ok[i] = (err <= tol) or (hi <= hmin)
            r = vmin(vmax(tol / vmax(err, 1e-300), 5e-4), 300.0)
            q = np.sqrt(np.sqrt(r))              # streamlines._fifth_root
            for _ in range(7):
                q2 = q * q
                q = 0.8 * q + 0.2 * r / (q2 * q2)
            fac = vmin(vmax(0.85 * q, 0.2), 2.5)
            kmin = kn[0]                         # np.min: NaN propagates
            for j in range(1, 6):
                kmin = vmin(kmin, kn[j])
            stalled[i] = (kn[5] <= 1e-12) or (kmin <= 1e-12) or ((err > tol) and (hi <= 10 * hmin))
            p = hi * fac if ok[i] else hi * vmin(fac, 0.9)
            nxt[i] = vmin(vmax(p, hmin), hmax)
            for c in range(3):
                xn[i, c] = y[c]
                vn[i, c] = ks[6, c]
            gn[i] = kn[5]
            if want_f:                           # f at the end (GradientField.value)
                if np.isfinite(gx) and np.isfinite(gy) and np.isfinite(gz):
                    fn[i] = cubic_at(G, 3, gx, gy, gz, w4, ix4)
                else:
                    fn[i] = np.nan

    return step
