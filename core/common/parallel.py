"""Mapping large point sets in several processes (plain Python on Linux).

Streamline tracing is bound by ``scipy.ndimage.map_coordinates``, which holds the GIL, so
threads do not help; forked processes do (each point's trace is independent, so the result is
bit-identical to a single process).  Used only where ``fork`` is safe: Linux, outside Blender
(Blender's own threads make forking its process unsafe); elsewhere the caller runs serially.
"""

import multiprocessing as mp
import sys

import numpy as np

__all__ = ["can_fork", "map_in_processes"]

MIN_POINTS_PER_WORKER = 5000
PROGRESS_PIECES_PER_WORKER = 16   # with a progress callback: pieces per worker (a few per second)
_FRAME = None            # the frame the forked workers inherit


def can_fork():
    """True where process-parallel mapping is available (Linux, not inside Blender)."""
    return (sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods()
            and "bpy" not in sys.modules)


def _run(job):
    method, chunk = job
    return getattr(_FRAME, method)(chunk, return_flags=True, workers=1)


def map_in_processes(frame, method, A, workers, progress=None):
    """``frame.<method>(A, return_flags=True)`` computed by ``workers`` forked processes.

    Parameters
    ----------
    frame : core.Frame; method : "forward" or "inverse"; A : (n, 3) float; workers : int
    progress : callable(fraction, message) or None
        With a callback the points go out in ``PROGRESS_PIECES_PER_WORKER`` pieces per worker
        and ``progress`` runs as each comes back; raising from it terminates the workers.

    Returns
    -------
    (out (n, 3), flags (n,)), or None when it would not pay off or cannot run here.
    """
    workers = min(int(workers), len(A) // MIN_POINTS_PER_WORKER)
    if workers <= 1 or not can_fork():
        return None
    global _FRAME
    _FRAME = frame
    # contiguous pieces of a spatial order: each worker's batch stays coherent in memory
    key = np.nan_to_num(np.asarray(A, float), nan=0.0)
    order = np.lexsort((key[:, 2], key[:, 1], key[:, 0]))
    parts = np.array_split(order, workers if progress is None else
                           min(workers * PROGRESS_PIECES_PER_WORKER, len(A)))
    try:
        with mp.get_context("fork").Pool(workers) as pool:     # leaving it terminates the workers
            if progress is None:
                results = pool.map(_run, [(method, A[p]) for p in parts])
            else:
                results = []
                for res in pool.imap(_run, [(method, A[p]) for p in parts]):
                    results.append(res)
                    progress(len(results) / len(parts),
                             f"{method} map: {len(results)} of {len(parts)} pieces")
    finally:
        _FRAME = None
    out = np.empty((len(A), 3))
    flags = np.empty(len(A), np.int32)
    for p, (o, f) in zip(parts, results):
        out[p], flags[p] = o, f
    return out, flags
