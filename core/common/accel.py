"""Optional numba accelerator: the gradient of the streamline field in one pass.

:class:`core.frame.streamlines.GradientField` evaluates grad f as three quadratic B-splines
(``scipy.ndimage.map_coordinates(order=2, prefilter=False, mode="nearest")``, one call per
component), most of a trace's cost.  :func:`gradient_kernel` returns a numba kernel that
evaluates the same three splines in one pass over the points (the 27 weights and node offsets
computed once for all three), with the arithmetic in map_coordinates' order: the weights of
``ni_splines.c`` (order 2), the node indices clamped to the grid ("nearest"), each term
``((c * wx) * wy) * wz`` summed in C order of the 3x3x3 support, in float64 from the float32
coefficients.  The result is the scipy path's bit for bit (tested, tests/core/common/test_accel.py).

numba is optional: never bundled with the extension, never imported at ``import core`` -- only
at the first gradient evaluation, guarded by ``ImportError`` (any failure to import or compile
falls back to scipy).  ``CARDIOMAP_NUMBA=0`` forces the scipy path.  The kernel is compiled
once per machine and cached on disk (numba's ``cache=True``): in ``NUMBA_CACHE_DIR`` if set,
else next to this module, else numba's user-wide cache folder; :func:`set_cache_dir` sets
``NUMBA_CACHE_DIR`` (only if unset, and only before the first evaluation) -- the Blender add-on
passes its extension user folder.  See docs/dependencies.md.
"""

import os
import threading

__all__ = ["gradient_kernel", "numba_enabled", "set_cache_dir"]

_KERNEL = None       # None: not tried yet; False: unavailable (scipy path); else the kernel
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
    return _KERNEL or None


def _build():
    import numba  # optional: see the module docstring
    import numpy as np

    # compiled (or loaded from the cache) here, once, in the thread that asks, for the one
    # signature the gradient uses -- not lazily inside the pool's threads
    f4, f8 = numba.float32[:, :, ::1], numba.float64[:, ::1]

    @numba.njit(numba.void(f4, f4, f4, f8, f8, numba.int64, numba.int64), nogil=True, cache=True,
                fastmath=False, boundscheck=False)
    def kernel(c0, c1, c2, idx, out, s, e):
        nx, ny, nz = c0.shape
        w = np.empty((3, 3))
        ix = np.empty((3, 3), np.int64)
        dims = (nx, ny, nz)
        for i in range(s, e):
            for d in range(3):
                n = dims[d]
                cc = idx[d, i]
                fl = np.floor(cc + 0.5)
                x = cc - fl                      # ni_splines.c, order 2
                w[d, 1] = 0.75 - x * x
                y = 0.5 - x
                w[d, 0] = 0.5 * y * y
                last = 1.0
                last -= w[d, 0]
                last -= w[d, 1]
                w[d, 2] = last
                start = np.int64(fl) - 1
                for m in range(3):               # mode "nearest": the nodes clamped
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
                        t0 += ((np.float64(c0[p, q, r]) * wa) * wb) * wc
                        t1 += ((np.float64(c1[p, q, r]) * wa) * wb) * wc
                        t2 += ((np.float64(c2[p, q, r]) * wa) * wb) * wc
            out[0, i] = t0
            out[1, i] = t1
            out[2, i] = t2

    return kernel
