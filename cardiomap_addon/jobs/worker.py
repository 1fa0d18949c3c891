"""Long computations off Blender's main thread, with progress and ESC to cancel.

An operator using :class:`JobOperator` splits its work in three:

- ``prepare(context)`` (main thread): read Blender data into arrays, check them; returns a
  :class:`Job` whose ``compute(progress)`` needs no Blender data at all;
- ``compute(progress)`` (worker thread in the UI, inline in background mode): calls the engine;
  ``progress(fraction, message)`` raises :class:`~core.errors.Cancelled` once ESC was pressed;
- ``finish(context, result)`` (main thread): creates the new objects and reports.

Nothing is created before ``finish``, so a cancelled or failed job leaves nothing half-made.
In background mode (``blender -b``, the headless pipeline) a job runs inline and prints a
progress line every ``PRINT_SECONDS`` instead of the status bar.
The busy state never outlives its job: the modal operator's ``cancel()`` (Blender dropped the
handler: window closed, File > New / Open), the ``load_pre`` handler and ``unregister`` all end a
running job with :func:`end_all`.
"""

import threading
import time

import bpy
from bpy.app.handlers import persistent

from ...core import Cancelled, CardioMapError
from ..blender.messages import for_ui
from . import cache

__all__ = ["Job", "JobOperator", "busy", "current", "begin", "end", "end_all", "span",
           "register_handlers", "unregister_handlers", "STATUS_SECONDS", "BUSY_MESSAGE"]

STATUS_SECONDS = 0.2      # how often the modal operator refreshes progress (status bar, panel)
PRINT_SECONDS = 2.0       # background mode (no status bar): a progress line at most this often
JOIN_SECONDS = 1.0        # how long end_all waits for a cancelled job's thread to stop
BUSY_MESSAGE = "A CardioMap job is running: wait for it or press ESC to cancel it"

_running = []   # the job in flight (at most one)


def busy():
    """True while a CardioMap job runs in the background."""
    return bool(_running)


def current():
    """The job in flight, or None."""
    return _running[0] if _running else None


def span(progress, lo, hi):
    """``progress`` seen through a sub-range: fraction f of a step -> lo + (hi - lo) * f."""
    return lambda fraction, message="": progress(lo + (hi - lo) * fraction, message)


class Job:
    """A computation on plain arrays, runnable inline or in a thread, cancellable."""

    def __init__(self, compute, finish, label):
        self._compute = compute
        self.finish = finish
        self.label = label
        self.fraction = 0.0
        self.message = label
        self.result = None
        self.error = None
        self._cancel = threading.Event()
        self._thread = None
        self.echo = None          # callable(text) printing progress lines (background mode)
        self._printed = None

    def progress(self, fraction, message=""):
        """Engine callback: record progress; raise Cancelled after :meth:`cancel`."""
        if self._cancel.is_set():
            raise Cancelled(f"{self.label}: cancelled")
        self.fraction = float(fraction)
        self.message = message or self.label
        if self.echo is not None:
            now = time.perf_counter()
            if self._printed is None:
                self._printed = now
            elif now - self._printed >= PRINT_SECONDS:
                self._printed = now
                self.echo(f"CardioMap: {self.label}: {100 * self.fraction:.0f} % ({self.message})")

    def cancel(self):
        self._cancel.set()

    @property
    def cancelled(self):
        return self._cancel.is_set()

    def run(self):
        """Run ``compute`` now, keeping its result or CardioMapError (others propagate)."""
        try:
            self.result = self._compute(self.progress)
            if self._cancel.is_set():
                raise Cancelled(f"{self.label}: cancelled")
        except CardioMapError as exc:
            self.error = exc

    def _run_catching_all(self):
        try:
            self.run()
        except BaseException as exc:   # re-raised on the main thread in JobOperator.modal
            self.error = exc

    def start(self):
        self._thread = threading.Thread(target=self._run_catching_all, daemon=True,
                                        name=f"cardiomap: {self.label}")
        self._thread.start()

    @property
    def done(self):
        return self._thread is not None and not self._thread.is_alive()

    def join(self, timeout=None):
        if self._thread is not None:
            self._thread.join(timeout)


def begin(job):
    """Start ``job`` in its thread as the one job in flight (what the modal operator does)."""
    if busy():
        raise RuntimeError(BUSY_MESSAGE)
    _running.append(job)
    job.start()


def end(job):
    """Forget ``job`` as the job in flight (no-op if it is not)."""
    if job in _running:
        _running.remove(job)


def end_all(why):
    """Cancel every job in flight, wait briefly for its thread, clear the busy state.

    Returns the jobs ended. Their results are dropped: nothing is created.
    """
    ended = list(_running)
    for job in ended:
        job.cancel()
    for job in ended:
        job.join(JOIN_SECONDS)
        end(job)
        job.error = job.error if isinstance(job.error, Cancelled) else Cancelled(
            f"{job.label}: cancelled because {why}")
    if ended:
        cache.take_notes()        # their operators are gone: not reported by the next job
    return ended


@persistent
def _end_jobs_before_load(*_args):
    end_all("another file is being loaded")


def register_handlers():
    if _end_jobs_before_load not in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.append(_end_jobs_before_load)


def unregister_handlers():
    while _end_jobs_before_load in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_end_jobs_before_load)
    end_all("the CardioMap extension is being disabled")


def _tag_redraw(context):
    screen = getattr(context, "screen", None)
    for area in (screen.areas if screen is not None else ()):
        if area.type == 'VIEW_3D':
            area.tag_redraw()


class JobOperator:
    """Mixin for operators whose work is a :class:`Job` (see the module docstring)."""

    def prepare(self, context):   # pragma: no cover - abstract
        raise NotImplementedError

    def _finish(self, context, job):
        for level, text in cache.take_notes():     # a cache file rebuilt, a frame not saved
            self.report({level}, text)
        if isinstance(job.error, Cancelled):
            self.report({'INFO'}, f"{job.label} cancelled; nothing was changed")
            return {'CANCELLED'}
        if isinstance(job.error, CardioMapError):
            self.report({'ERROR'}, for_ui(job.error))
            return {'CANCELLED'}
        if job.error is not None:
            raise job.error
        try:
            return job.finish(context, job.result)
        except CardioMapError as exc:
            self.report({'ERROR'}, for_ui(exc))
            return {'CANCELLED'}

    def _prepare(self, context):
        try:
            return self.prepare(context)
        except CardioMapError as exc:
            self.report({'ERROR'}, for_ui(exc))
            return None

    def execute(self, context):
        job = self._prepare(context)
        if job is None:
            return {'CANCELLED'}
        if bpy.app.background:            # no status bar: a line every PRINT_SECONDS instead
            job.echo = lambda text: print(text, flush=True)
        job.run()
        return self._finish(context, job)

    def invoke(self, context, _event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        return self.start_modal(context)

    def start_modal(self, context):
        """Prepare, start the job in a thread and keep Blender responsive until it ends."""
        if busy():
            self.report({'ERROR'}, BUSY_MESSAGE)
            return {'CANCELLED'}
        job = self._prepare(context)
        if job is None:
            return {'CANCELLED'}
        self._job = job
        wm = context.window_manager
        self._timer = wm.event_timer_add(STATUS_SECONDS, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 100)
        begin(job)
        return {'RUNNING_MODAL'}

    def _status(self, context, text):
        if context.workspace is not None:
            context.workspace.status_text_set(text)

    def _stop_ui(self, context):
        """Remove the timer, progress and status text of this operator (idempotent)."""
        timer = getattr(self, "_timer", None)
        if timer is not None:
            context.window_manager.event_timer_remove(timer)
            self._timer = None
            context.window_manager.progress_end()
            self._status(context, None)
            _tag_redraw(context)

    def cancel(self, context):
        """Blender dropped the modal handler (window closed, another file loaded): end the job."""
        job = getattr(self, "_job", None)
        if job is not None:
            job.cancel()
            job.join(JOIN_SECONDS)
            end(job)
        self._stop_ui(context)

    def modal(self, context, event):
        job = self._job
        if job not in _running:                  # ended from outside (load_pre, unregister)
            self._stop_ui(context)
            return self._finish(context, job) if job.done else {'CANCELLED'}
        if event.type == 'ESC' and event.value == 'PRESS':
            job.cancel()
            self._status(context, f"{job.label}: cancelling...")
            return {'RUNNING_MODAL'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        if not job.done:
            context.window_manager.progress_update(int(100 * job.fraction))
            self._status(context, f"CardioMap: {job.message} ({100 * job.fraction:.0f} %) "
                                  f"- ESC to cancel")
            _tag_redraw(context)
            return {'RUNNING_MODAL'}
        self._stop_ui(context)
        end(job)
        return self._finish(context, job)
