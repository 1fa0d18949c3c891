"""Long computations off Blender's main thread, with progress and ESC to cancel.

An operator using :class:`JobOperator` splits its work in three:

- ``prepare(context)`` (main thread): read Blender data into arrays, check them; returns a
  :class:`Job` whose ``compute(progress)`` needs no Blender data at all;
- ``compute(progress)`` (worker thread in the UI, inline in background mode): calls the engine;
  ``progress(fraction, message)`` raises :class:`~core.errors.Cancelled` once ESC was pressed;
- ``finish(context, result)`` (main thread): creates the new objects and reports.

Nothing is created before ``finish``, so a cancelled or failed job leaves nothing half-made.
"""

import threading

import bpy

from ..core import Cancelled, CardioMapError
from .messages import for_ui

__all__ = ["Job", "JobOperator", "busy"]

_running = []   # the job in flight (at most one)


def busy():
    """True while a CardioMap job runs in the background."""
    return bool(_running)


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

    def progress(self, fraction, message=""):
        """Engine callback: record progress; raise Cancelled after :meth:`cancel`."""
        if self._cancel.is_set():
            raise Cancelled(f"{self.label}: cancelled")
        self.fraction = float(fraction)
        self.message = message or self.label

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
        self._thread.join(timeout)


class JobOperator:
    """Mixin for operators whose work is a :class:`Job` (see the module docstring)."""

    def prepare(self, context):   # pragma: no cover - abstract
        raise NotImplementedError

    def _finish(self, context, job):
        if isinstance(job.error, Cancelled):
            self.report({'WARNING'}, f"{job.label} cancelled; nothing was changed")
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
        job.run()
        return self._finish(context, job)

    def invoke(self, context, _event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        return self.start_modal(context)

    def start_modal(self, context):
        """Prepare, start the job in a thread and keep Blender responsive until it ends."""
        if busy():
            self.report({'ERROR'}, "Another CardioMap job is running: wait for it or press ESC")
            return {'CANCELLED'}
        job = self._prepare(context)
        if job is None:
            return {'CANCELLED'}
        self._job = job
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.2, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 100)
        _running.append(job)
        job.start()
        return {'RUNNING_MODAL'}

    def _status(self, context, text):
        if context.workspace is not None:
            context.workspace.status_text_set(text)

    def modal(self, context, event):
        job = self._job
        if event.type == 'ESC' and event.value == 'PRESS':
            job.cancel()
            self._status(context, f"{job.label}: cancelling...")
            return {'RUNNING_MODAL'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        wm = context.window_manager
        if not job.done:
            wm.progress_update(int(100 * job.fraction))
            self._status(context, f"CardioMap: {job.message} ({100 * job.fraction:.0f} %) "
                                  f"- ESC to cancel")
            return {'RUNNING_MODAL'}
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        self._status(context, None)
        _running.remove(job)
        return self._finish(context, job)


CLASSES = []
