"""The numba kernels of :mod:`core.common.accel` (see there), compiled on first use and cached.

Imported only by ``accel._build``, never at ``import core``: numba is optional.  Module-level
functions, so that numba's disk cache finds them again in the next process (closures made at
run time are compiled anew every time).
"""
import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.extending import intrinsic

_OPTS = dict(nogil=True, cache=True, fastmath=False, boundscheck=False)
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


@intrinsic
def prefetch(typingctx, arr, i):
    """``prefetch(a, i)``: hint the CPU to fetch element ``i`` of the flat C array ``a`` into its
    caches (LLVM's prefetch: no effect on any result, never faults)."""
    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        i8p, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]), "llvm.prefetch.p0i8")
        builder.call(fn, [builder.bitcast(builder.gep(ary.data, [args[1]]), i8p), i32(0), i32(3), i32(1)])
        return context.get_dummy_value()
    return numba.types.void(arr, i), codegen


# --- the fused step (numpy's semantics spelled out: NaN propagates through maximum, minimum,
# clip and min as in numpy) ---

@numba.njit(inline="always", **_OPTS)
def fetch(G, x0, x1, x2, lo, h):
    """Prefetch the nodes about point (x0, x1, x2) (local mm) of the flat G."""
    nx, ny, nz, m = G.shape
    flat = G.reshape(-1)
    gx = (x0 - lo[0]) / h
    gy = (x1 - lo[1]) / h
    gz = (x2 - lo[2]) / h
    if not (np.isfinite(gx) and np.isfinite(gy) and np.isfinite(gz)):
        return
    i0 = np.int64(min(max(gx - 1.0, 0.0), nx - 1.0))      # clamped before the cast
    j0 = np.int64(min(max(gy - 1.0, 0.0), ny - 1.0))
    k0 = np.int64(min(max(gz - 1.0, 0.0), nz - 1.0))
    k1 = min(k0 + 3, nz - 1)
    for a in range(3):
        p = min(i0 + a, nx - 1)
        for b in range(3):
            q = min(j0 + b, ny - 1)
            base = (p * ny + q) * nz
            prefetch(flat, (base + k0) * m)
            prefetch(flat, (base + k1) * m)


@numba.njit(inline="always", **_OPTS)
def vmax(a, b):                              # np.maximum
    return a if (a >= b or a != a) else b


@numba.njit(inline="always", **_OPTS)
def vmin(a, b):                              # np.minimum
    return a if (a <= b or a != a) else b

_f8v, _b1, _r8 = numba.float64[::1], numba.boolean[::1], numba.float64
_STEP = numba.void(f4, _f8v, _r8, _r8, f8, _f8v, f8, f8, _f8v, _r8, _r8, _r8, numba.boolean, f8, f8, _f8v,
                   _f8v, _b1, _b1, _f8v, numba.int64, numba.int64, numba.int64)


@numba.njit(_STEP, **_OPTS)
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
