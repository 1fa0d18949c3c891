"""Parallel work: threads inside one process, and forked processes for large point sets.

Streamline tracing is bound by ``scipy.ndimage.map_coordinates``, which releases the GIL
(scipy >= 1.15 measured), as numpy's loops do: a large trace is split into pieces of
streamlines, each traced whole in a thread (:func:`core.frame.streamlines.trace`), and a smaller
one spreads each interpolation over the cores (:func:`thread_chunks`) -- in this process, also
inside Blender, with bit-identical results for any thread count (tested).
Forked processes (:func:`map_in_processes`) parallelise the rest of the map too; each worker
maps a different batch of points, and as a point's numbers depend on its own coordinates only
(no BLAS product or einsum whose rounding depends on a row's place in its batch), the result is
the single process's, bit for bit (tested).  Only where ``fork`` is
safe: Linux, outside Blender (Blender's own threads make forking its process unsafe);
elsewhere the caller runs serially.
"""

import contextlib
import multiprocessing as mp
import os
import sys
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..constants import MIN_ITEMS_PER_THREAD, MIN_POINTS_PER_WORKER, PROGRESS_PIECES_PER_WORKER

__all__ = ["can_fork", "map_in_processes", "thread_count", "thread_limit", "thread_map", "thread_chunks"]

_FRAME = None            # the frame the forked workers inherit


_POOL = None             # (pid, executor): rebuilt in a forked child, whose threads are gone
_POOL_LOCK = threading.Lock()


_PREFIX = "cardiomap-pool"
_LIMIT = threading.local()   # per calling thread: the limit of :func:`thread_limit`, if any


def thread_count():
    """Threads for in-process parallel work: the innermost :func:`thread_limit` of the calling
    thread, else 1 in a thread of the pool itself, else ``CARDIOMAP_THREADS``, else the number
    of cores."""
    limit = getattr(_LIMIT, "n", None)
    if limit:
        return limit
    if threading.current_thread().name.startswith(_PREFIX):
        return 1            # already one of the pool's threads: work queued to the pool would wait on itself
    try:
        n = int(os.environ.get("CARDIOMAP_THREADS", "0"))
    except ValueError:
        n = 0
    return max(1, n if n > 0 else (os.cpu_count() or 1))


@contextlib.contextmanager
def thread_limit(n):
    """Work started from this thread uses ``n`` threads inside the block (the innermost limit
    wins; None leaves the current one).

    For jobs that already run one task per core (a cohort's worker processes): their traces then
    do not compete for the cores with each other's threads.  Results do not depend on it."""
    if n is None:
        yield
        return
    old = getattr(_LIMIT, "n", None)
    _LIMIT.n = max(1, int(n))
    try:
        yield
    finally:
        _LIMIT.n = old


def _pool(n):
    global _POOL
    with _POOL_LOCK:
        if _POOL is None or _POOL[0] != os.getpid() or _POOL[1]._max_workers != n:
            _POOL = (os.getpid(), ThreadPoolExecutor(max_workers=n, thread_name_prefix=_PREFIX))
        return _POOL[1]


def thread_map(fn, items):
    """``[fn(item) for item in items]``, the calls spread over the threads of one pool."""
    items = list(items)
    n = min(thread_count(), len(items))
    if n <= 1:
        return [fn(it) for it in items]
    futures = [_pool(n).submit(fn, it) for it in items]
    return [f.result() for f in futures]


def thread_chunks(fn, k):
    """Call ``fn(start, stop)`` on contiguous chunks covering range(k), one per thread (serially
    for small k or one thread).  ``fn`` must write its own output slice; exceptions propagate."""
    n = min(thread_count(), max(1, k // MIN_ITEMS_PER_THREAD))
    if n <= 1:
        fn(0, k)
        return
    edges = np.linspace(0, k, n + 1).astype(int)
    thread_map(lambda ab: fn(*ab), [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])])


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
