"""Point maps in chunks, so that a long forward / inverse / transfer reports progress and cancels.

Every point's streamline is traced independently of the others, and every operation on a
point's numbers (the rim warp's thin plate spline included) rounds the same whatever batch the
point is in, so mapping a point set in pieces gives the result of one call, bit for bit (tested
with a warped rim).  The first chunk has
``MAP_CHUNK_POINTS`` points; each later one is sized from the measured speed to take about
``MAP_CHUNK_SECONDS``, so the caller's ``progress`` runs several times a second and raising from
it stops the work within one chunk.

The speed is measured with the shorter of the chunk's wall time and the process's CPU time.
On an idle machine that is the wall time (the CPU time is as long, or longer with the trace's
threads).  On a machine with more runnable processes than cores the wall time of every chunk
stretches by that ratio while its work does not: sized by wall time, the chunks would shrink
toward ``MAP_CHUNK_MIN_POINTS``, where each trace step's fixed cost is most of the work (a
256-point chunk costs 4 times the CPU per point of a 4096-point one), so a crowded machine
would do several times the work for the same map.  Sized by the CPU time, a chunk holds what
takes ``MAP_CHUNK_SECONDS`` on an idle machine, and progress comes as often as the machine's
share of the cores allows.
"""

import time

import numpy as np

from .. import constants as C
from ..errors import InputError

__all__ = ["map_in_chunks"]


def _next_size(size, n_done, seconds):
    """Points for the next chunk: ~MAP_CHUNK_SECONDS at the speed just measured (``seconds``:
    the last chunk's, the shorter of its wall and CPU time; any size: a point's numbers do not
    depend on the chunk it is in)."""
    if seconds <= 0:
        want = 2 * size
    else:
        want = int(n_done * C.MAP_CHUNK_SECONDS / seconds)
    return int(np.clip(want, C.MAP_CHUNK_MIN_POINTS, min(2 * size, C.MAP_CHUNK_MAX_POINTS)))


def map_in_chunks(fn, A, report, what, lo=0.0, hi=1.0):
    """``fn(chunk) -> (out (k, 3), flags (k,))`` over consecutive chunks of ``A`` (n, 3).

    Parameters
    ----------
    fn : callable
        The unchunked map of one chunk, returning its output and flags.
    A : (n, 3) float
        Points (or reference coordinates).
    report : callable(fraction, message)
        A :func:`core.common.progress.reporter` (raising from it stops with ``Cancelled``).
    what : str
        Verb for the messages ("mapping to the reference frame", ...).
    lo, hi : float
        Fractions of the caller's progress this map spans.

    Returns
    -------
    out : (n, 3) float64
    flags : (n,) int32
    """
    A = np.asarray(A, float)
    if A.ndim != 2 or A.shape[1] != 3:
        raise InputError(f"{what}: expected an (n, 3) array, got shape {A.shape}")
    n = len(A)
    out = np.empty((n, 3))
    flags = np.zeros(n, np.int32)
    start, size = 0, C.MAP_CHUNK_POINTS
    report(lo, f"{what}: 0 of {n} points")
    while start < n:
        stop = min(start + size, n)
        t0, c0 = time.perf_counter(), time.process_time()
        out[start:stop], flags[start:stop] = fn(A[start:stop])
        seconds = min(time.perf_counter() - t0, time.process_time() - c0)
        size = _next_size(size, stop - start, seconds)
        start = stop
        report(lo + (hi - lo) * start / max(n, 1), f"{what}: {start} of {n} points")
    return out, flags
