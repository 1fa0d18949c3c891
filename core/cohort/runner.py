"""The batch: map every heart of a manifest, resumably, in a process pool or on a Dask cluster.

Layout of ``DIR``: ``hearts/<id>/`` (``frame.npz``, ``reference.ply``, ``summary.json``; a
failed heart has only its ``summary.json``), ``summary.csv`` (one row per heart, manifest
order) and ``failures.csv`` (``id,reason``).  Both CSV files are removed when a run starts and
written (temporary name, then rename) when it ends, so they exist only for a finished run.

A heart whose stored ``summary.json`` carries the same content hash (:func:`heart_key`) is
skipped; a kill loses only the hearts in flight (their temporary folders are swept at the
next start).  Executors: a process pool of spawned, single-threaded workers (also for
``workers=1``; in-process only inside Blender) sized by the CPUs and by each frame's estimated
memory, or Dask distributed (``scheduler="tcp://..."`` or ``"local:N"``, a
:class:`distributed.LocalCluster`).  Every executor gives bit-identical outputs.  Dask and tqdm
are optional and imported only when used.
"""

import concurrent.futures as cf
import contextlib
import csv
import json
import multiprocessing as mp
import os
import shutil
import signal
import sys
import time
from dataclasses import dataclass, field

from ..constants import MAX_GRID_BYTES_FRACTION
from ..errors import InputError
from ..frame.field import available_memory
from ..frame.settings import FrameSettings
from ._regions import segment_labels_of
from .heart import estimate_bytes, heart_key, map_heart, record_failure
from .manifest import read_manifest

__all__ = ["run_cohort", "CohortRun", "SUMMARY_COLUMNS"]

SUMMARY_COLUMNS = ("id", "status", "reason", "ventricle", "surface_vertices", "detailed_vertices",
                   "flagged", "septal", "apex", "landmark_rule", "voxel_size",
                   "apical_density", "time_total", "time_frame", "time_forward")
"""Fixed columns of ``summary.csv``; then the manifest's extra columns and ``seg<k>_density``."""


@dataclass
class CohortRun:
    """What :func:`run_cohort` did: summaries (manifest order) and how each heart was handled."""
    summaries: list
    mapped: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    failed: list = field(default_factory=list)
    executor: str = ""
    wall_s: float = 0.0


def _load_summary(path):
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def _sweep(hearts_dir):
    """Remove the temporary folders of hearts that were in flight when a run was killed."""
    for name in os.listdir(hearts_dir):
        if name.startswith(".tmp-"):
            shutil.rmtree(os.path.join(hearts_dir, name), ignore_errors=True)


def _plan(specs, settings, hearts_dir, retry_failed):
    """-> (done {id: summary}, todo [(spec, key)])."""
    done, todo = {}, []
    for spec in specs:
        try:
            key = heart_key(spec, settings)
        except OSError:
            key = None                                  # unreadable: map_heart reports why
        old = _load_summary(os.path.join(hearts_dir, spec.id, "summary.json"))
        if key and old and old.get("key") == key and (old["status"] == "ok" or not retry_failed):
            done[spec.id] = old
        else:
            todo.append((spec, key))
    return done, todo


def _pool_size(todo, settings, workers):
    """Workers allowed by the CPUs and the largest estimated frame (the field grid's guard)."""
    need = 0
    for spec, _ in todo:
        try:
            need = max(need, estimate_bytes(spec, settings))
        except Exception:                               # a bad heart fails later, with its reason
            continue
    budget = available_memory() * MAX_GRID_BYTES_FRACTION
    by_memory = max(1, int(budget // need)) if need else workers
    return max(1, min(workers, by_memory, len(todo))), need


def _serial(todo, settings, hearts_dir, tick):
    for spec, key in todo:
        tick(running=1)
        yield map_heart(spec, settings, hearts_dir, key)


_IN_BLENDER = ("inside Blender the cohort tool maps one heart at a time (--workers 1, the default "
               "there); for a process pool or Dask run `python -m core.cohort` with a Python that has "
               "numpy and scipy")


WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
"""Environment of pool workers: single-threaded BLAS, as Dask's nannies start their workers, so that
a heart gives bit-identical results in a pool of any size and on a LocalCluster."""


@contextlib.contextmanager
def _worker_env():
    old = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _pool(todo, settings, hearts_dir, tick, n):
    """Process pool (spawned workers, :data:`WORKER_ENV`); after a worker death the unfinished
    hearts run one per fresh pool."""
    with _worker_env():
        yield from _pool_runs(todo, settings, hearts_dir, tick, n)


def _die_with_parent():
    """Pool worker initializer: on Linux, end this worker when the batch process is killed."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)   # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


def _threads_each(workers):
    """Threads per heart when ``workers`` hearts run at once on this machine: the cores shared out
    (two workers of two threads each on two cores spent 50 % more CPU per heart, measured)."""
    return max(1, (os.cpu_count() or 1) // max(1, workers))


def _pool_runs(todo, settings, hearts_dir, tick, n):
    ctx = mp.get_context("spawn")
    left = []
    with cf.ProcessPoolExecutor(n, mp_context=ctx, initializer=_die_with_parent) as ex:
        futs = {ex.submit(map_heart, s, settings, hearts_dir, k, _threads_each(n)): (s, k) for s, k in todo}
        pending = set(futs)
        try:
            for fut in cf.as_completed(futs):
                result = fut.result()
                pending.discard(fut)
                tick(running=min(n, len(pending)))
                yield result
        except cf.process.BrokenProcessPool:
            left = [futs[f] for f in futs if f in pending]
    for spec, key in left:                              # isolate the heart that kills its worker
        tick(running=1)
        with cf.ProcessPoolExecutor(1, mp_context=ctx, initializer=_die_with_parent) as ex:
            try:
                result = ex.submit(map_heart, spec, settings, hearts_dir, key, _threads_each(1)).result()
            except cf.process.BrokenProcessPool:
                result = record_failure(spec, settings, hearts_dir, key,
                                        "the worker process died (killed by the system, most likely "
                                        "out of memory); use a larger --voxel-size or fewer --workers")
        yield result


def _dask_client(scheduler, cap):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--scheduler needs Dask distributed, an optional dependency of the cohort "
                         "tool: pip install 'dask[distributed]'") from None
    if scheduler.startswith("local:"):
        try:
            n = int(scheduler[6:])
        except ValueError:
            n = 0
        if n < 1:
            raise InputError(f"--scheduler {scheduler!r}: write local:N with N >= 1 workers")
        import dask
        # Dask starts its workers with MALLOC_TRIM_THRESHOLD_=65536, which makes glibc map and
        # unmap every large numpy temporary: measured 40 hearts, 112 s of system CPU against
        # 9 s in the process pool; without it the two spend the same CPU per heart
        with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
            cluster = LocalCluster(n_workers=min(n, cap), threads_per_worker=1, processes=True,
                                   dashboard_address=None)
        return Client(cluster), cluster, f"Dask LocalCluster of {min(n, cap)} workers"
    if "://" not in scheduler:
        raise InputError(f"--scheduler {scheduler!r} is neither an address (tcp://host:port) nor local:N")
    try:
        return Client(scheduler, timeout="20s"), None, f"Dask scheduler {scheduler}"
    except OSError as exc:
        raise InputError(f"cannot reach the Dask scheduler {scheduler}: {exc}; check the address") from None


def _dask(todo, settings, hearts_dir, tick, client):
    """Every heart a task with one thread for its traces (a Dask worker runs one task per thread)."""
    from dask.distributed import as_completed
    futs = {client.submit(map_heart, s, settings, hearts_dir, k, 1, pure=False,
                          key=f"cardiomap-heart-{s.id}-{(k or 'x')[:12]}"): (s, k) for s, k in todo}
    left = len(futs)
    for fut in as_completed(list(futs)):
        left -= 1
        tick(running=min(left, sum(client.nthreads().values())))
        try:
            yield fut.result()
        except Exception as exc:                        # KilledWorker and the like
            s, k = futs[fut]
            yield record_failure(s, settings, hearts_dir, k, f"Dask: {type(exc).__name__}: {exc}")


class _Lines:
    """Plain progress lines (tqdm's update / set_postfix / close) when tqdm is missing."""

    def __init__(self, total, n):
        self.total, self.n, self.t0, self.n0, self.post = total, n, time.perf_counter(), n, {}

    def set_postfix(self, refresh=True, **post):
        self.post = post

    def update(self, k):
        self.n += k
        dt = time.perf_counter() - self.t0
        rate = (self.n - self.n0) / dt * 60 if dt > 0 else 0.0
        left = (self.total - self.n) / rate if rate > 0 else float("nan")
        print(f"{self.n}/{self.total} hearts, failed {self.post.get('failed', 0)}, running "
              f"{self.post.get('running', 0)}, {rate:.1f} hearts/min, {left:.1f} min left", file=sys.stderr)

    def close(self):
        pass


class _Progress:
    """Terminal progress (tqdm): hearts done / failed / running, rate, time left."""

    def __init__(self, total, skipped, show):
        self.bar, self.failed, self.running = None, 0, 0
        if not show:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            print("note: tqdm (an optional dependency of the cohort tool) is not installed, so progress "
                  "is one line per heart; pip install tqdm for a progress bar", file=sys.stderr)
            self.bar = _Lines(total, skipped)
            return
        self.bar = tqdm(total=total, initial=skipped, unit="heart", dynamic_ncols=True,
                        file=sys.stderr)
        self._post()

    def _post(self):
        if self.bar is not None:
            self.bar.set_postfix(failed=self.failed, running=self.running, refresh=True)

    def tick(self, running):
        self.running = running
        self._post()

    def done(self, summary):
        self.failed += summary["status"] != "ok"
        if self.bar is not None:
            self.bar.update(1)
            self._post()

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _row(s, extra_cols, seg_labels):
    t = s.get("timings", {})
    lm = s.get("landmarks", {})
    row = dict(id=s["id"], status=s["status"], reason=s.get("reason", ""), ventricle=s.get("ventricle", ""),
               surface_vertices=s.get("counts", {}).get("surface_vertices", ""),
               detailed_vertices=s.get("counts", {}).get("detailed_vertices", ""),
               flagged=s.get("counts", {}).get("flagged", ""),
               septal=";".join(str(i) for i in lm.get("septal", [])), apex=lm.get("apex", ""),
               landmark_rule=lm.get("rule", ""), voxel_size=s.get("settings", {}).get("voxel_size", ""),
               apical_density=s.get("apical_density", ""),
               time_total=t.get("total", ""), time_frame=t.get("frame", ""),
               time_forward=t.get("forward", ""))
    row.update({c: s.get("extra", {}).get(c, "") for c in extra_cols})
    segs = s.get("segments", {})
    row.update({f"seg{k}_density": segs.get(str(k), {}).get("density", "") for k in seg_labels})
    return row


def _write_csv(path, columns, rows):
    tmp = f"{path}.tmp-{os.getpid()}"
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _write_tables(out, specs, by_id):
    extra_cols = sorted({c for s in specs for c in s.extra})
    seg_labels = sorted({int(k) for s in specs for k in segment_labels_of(s.ventricle)})
    summaries = [by_id[s.id] for s in specs]
    _write_csv(os.path.join(out, "failures.csv"), ["id", "reason"],
               [dict(id=s["id"], reason=s["reason"]) for s in summaries if s["status"] != "ok"])
    _write_csv(os.path.join(out, "summary.csv"),
               list(SUMMARY_COLUMNS) + extra_cols + [f"seg{k}_density" for k in seg_labels],
               [_row(s, extra_cols, seg_labels) for s in summaries])
    return summaries


def _executor(todo, settings, hearts_dir, tick, workers, scheduler, log):
    """-> (generator of summaries, description, cleanup callable)."""
    cap, need = _pool_size(todo, settings, workers) if todo else (1, 0)
    if need:
        log(f"largest frame: about {need / 2**20:.0f} MiB (the field grid's estimate)")
    if scheduler:
        client, cluster, what = _dask_client(scheduler, cap if scheduler.startswith("local:") else 10**9)

        def close():
            client.close()
            if cluster is not None:
                cluster.close()
        return _dask(todo, settings, hearts_dir, tick, client), what, close
    if "bpy" in sys.modules:
        return _serial(todo, settings, hearts_dir, tick), "in this process", lambda: None
    note = "" if cap >= min(workers, max(len(todo), 1)) else f" (memory allows {cap} of {workers})"
    return _pool(todo, settings, hearts_dir, tick, cap), f"process pool of {cap}{note}", lambda: None


def _make_run_folder(out, hearts_dir):
    """Create the run's folder; InputError when ``out`` (or a folder above it) is a file or the
    folder cannot be made."""
    out = os.fspath(out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise InputError(f"the run's output {out} is a file, not a folder: give a folder for the "
                         "run (it is created if missing)")
    try:
        os.makedirs(hearts_dir, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the run's folder {hearts_dir} ({exc.strerror}); give a "
                         "folder you can write to") from None


def run_cohort(manifest, out, workers=None, scheduler=None, settings=None, progress=True,
               retry_failed=False, log=None):
    """Map every heart of ``manifest`` into ``out`` (see the module docstring) -> :class:`CohortRun`.

    Parameters
    ----------
    manifest : str, path of the manifest CSV (:func:`core.cohort.read_manifest`)
    out : str, the run's folder (created)
    workers : int, optional, processes on this machine (default: the CPU count; 1 inside Blender)
    scheduler : str, optional, ``"tcp://host:port"`` or ``"local:N"`` (Dask)
    settings : FrameSettings, optional (the ventricle is each heart's own)
    progress : bool, show the tqdm progress bar on stderr
    retry_failed : bool, map again the hearts that failed with unchanged inputs
    log : callable(str), optional, where notes go (default: stderr)
    """
    t0 = time.perf_counter()
    settings = settings or FrameSettings()
    log = log or (lambda msg: print(msg, file=sys.stderr))
    if workers is None:
        workers = 1 if "bpy" in sys.modules else (os.cpu_count() or 1)
    workers = int(workers)
    if workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    if "bpy" in sys.modules and (workers > 1 or scheduler):
        raise InputError(_IN_BLENDER)
    specs = read_manifest(manifest)
    hearts_dir = os.path.join(os.fspath(out), "hearts")
    _make_run_folder(out, hearts_dir)
    _sweep(hearts_dir)
    for name in ("summary.csv", "failures.csv"):
        if os.path.exists(os.path.join(out, name)):
            os.remove(os.path.join(out, name))
    done, todo = _plan(specs, settings, hearts_dir, retry_failed)
    run = CohortRun(summaries=[], skipped=sorted(done))
    bar = None
    gen, what, close = _executor(todo, settings, hearts_dir, lambda running: bar.tick(running),
                                 workers, scheduler, log)
    run.executor = what
    log(f"{len(specs)} hearts: {len(done)} up to date, {len(todo)} to map ({what})")
    bar = _Progress(len(specs), len(done), progress)
    try:
        for s in gen:
            done[s["id"]] = s
            (run.mapped if s["status"] == "ok" else run.failed).append(s["id"])
            bar.done(s)
    finally:
        bar.close()
        close()
    run.summaries = _write_tables(out, specs, done)
    run.failed = [s["id"] for s in run.summaries if s["status"] != "ok"]
    run.wall_s = time.perf_counter() - t0
    return run
