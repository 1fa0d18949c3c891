"""Thin plate splines in the plane (kernel r^2 log r): fit, evaluate, warp.

Used by the landmark alignment of the flat map (:mod:`.align`) and by the rim warp of the
base frame (:mod:`.base`).
"""

import numpy as np

from ..common.parallel import thread_map


def _tps_kernel(r2):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(r2 > 0, 0.5 * r2 * np.log(r2), 0.0)


def thin_plate_spline_fit(controls, values):
    """Coefficients of the 2-D thin plate spline (kernel r^2 log r) through ``values`` at ``controls``.

    Parameters
    ----------
    controls : (c, 2) float; values : (c, k) float

    Returns
    -------
    (c + 3, k) float: kernel weights, then the affine part (1, x, y).
    """
    controls = np.asarray(controls, float)
    values = np.asarray(values, float).reshape(len(controls), -1)
    c = len(controls)
    P = np.hstack([np.ones((c, 1)), controls])
    A = np.zeros((c + 3, c + 3))
    A[:c, :c] = _tps_kernel(((controls[:, None, :] - controls[None, :, :]) ** 2).sum(-1))
    A[:c, c:], A[c:, :c] = P, P.T
    rhs = np.zeros((c + 3, values.shape[1]))
    rhs[:c] = values
    return np.linalg.solve(A, rhs)


def thin_plate_spline_eval(controls, coef, q, chunk=8192):
    """Evaluate a thin plate spline (see :func:`thin_plate_spline_fit`) at q (n, 2) -> (n, k).

    The kernel block of each chunk is built in place (two coordinate differences, one log) and
    contracted by row sums: bounded memory, about 3 ns per point and control point.
    """
    controls = np.asarray(controls, float)
    c = len(controls)
    q = np.asarray(q, float).reshape(-1, 2)
    out = np.empty((len(q), coef.shape[1]))
    cx, cy, w = controls[:, 0], controls[:, 1], coef[:c]

    def block(s):
        qq = q[s:s + chunk]
        r2 = qq[:, 0:1] - cx
        r2 *= r2
        dy = qq[:, 1:2] - cy
        dy *= dy
        r2 += dy
        K = np.log(np.maximum(r2, 1e-300, out=dy), out=dy)     # r2 = 0 (a control point): 0 * log(tiny) = 0
        K *= r2
        for j in range(w.shape[1]):   # row sums, not BLAS: a matrix-vector product rounds the
            o = (K * w[:, j]).sum(axis=1)          # rows of a short batch's tail differently
            o *= 0.5
            o += coef[c, j] + qq[:, 0] * coef[c + 1, j] + qq[:, 1] * coef[c + 2, j]
            out[s:s + chunk, j] = o
    # the chunks on the cores (numpy releases the GIL); every point's numbers depend on its own
    # coordinates only, not on the chunks, the batch or the thread count
    thread_map(block, range(0, len(q), chunk))
    return out


def thin_plate_spline(controls, values):
    """Thin plate spline through ``values`` (c, k) at ``controls`` (c, 2) -> callable (n, 2) -> (n, k)."""
    controls = np.asarray(controls, float)
    coef = thin_plate_spline_fit(controls, values)
    return lambda q: thin_plate_spline_eval(controls, coef, q)


def thin_plate_spline_warp(uv, controls, targets):
    """Thin plate spline moving ``controls`` (c, 2) onto ``targets`` (c, 2), applied to ``uv`` (n, 2)."""
    return uv + thin_plate_spline(controls, targets - controls)(uv)
