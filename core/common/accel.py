"""Optional numba accelerator: the streamlines' interpolation and steps, compiled.

:class:`core.frame.streamlines.GradientField` evaluates grad f as three quadratic B-splines
(``scipy.ndimage.map_coordinates(order=2, prefilter=False, mode="nearest")``, one call per
component) and f as a cubic one (order 3), most of a trace's cost; with these kernels their
coefficients are one interleaved (nx, ny, nz, 4) float32 array (grad f, f).  Three kernels:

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
numpy's).  The results are the scipy/numpy path's bit for bit (tested, tests/core/common/test_accel.py).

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

__all__ = ["cubic_kernel", "gradient_kernel", "step_kernel", "numba_enabled", "set_cache_dir",
           "OPTIONAL_MODULES"]

# modules of core that import an optional dependency at their top, and which one: imported here
# only when it is installed (module walkers, e.g. the doctest search, skip them otherwise)
OPTIONAL_MODULES = {"core.common._kernels": "numba"}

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
    # compiled (or loaded from the disk cache) here, once, in the thread that asks, for the
    # signatures the trace uses -- not lazily inside the pool's threads
    import numba  # noqa: F401  (optional: see the module docstring; ImportError -> scipy path)

    from . import _kernels

    return _kernels.kernel, _kernels.step, _kernels.cubic
