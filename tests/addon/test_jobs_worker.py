"""The modal worker (jobs/worker.py): progress and ESC on long jobs, cancel callbacks, no stuck
busy state (File > New during a job), progress lines in background mode, nothing half made."""

import os
import time
import types

import bpy
import numpy as np
import pytest

from conftest import MM_PER_UNIT, Event, FakeWindowManager, Hearts, activate, scene_state

N_BIG = 55_000                  # vertices of the large detailed mesh (the issue: >= 50 k)
CANCEL_SECONDS = 0.5


def _crowding():
    """How much a crowded machine stretches wall times: runnable processes per core (>= 1).

    A map's chunks hold what takes MAP_CHUNK_SECONDS of CPU (core/frame/chunked.py): with more
    runnable processes than cores, each chunk's wall time, so the gap between two progress
    updates and the time ESC waits for the chunk in flight, grows by about this ratio (as in
    tests/core/test_progress.py).  On an idle machine it is 1: the limits as they are."""
    return max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))


# --- a large detailed mesh inside S, and a modal job driven as Blender would ----------------
def _big_detailed(hearts, n=N_BIG, seed=0):
    """A vertex cloud of n points inside S (the M ellipsoid of the test scene), as a mesh."""
    rng = np.random.default_rng(seed)
    P = rng.uniform((-9, -8, -24), (9, 8, -0.5), size=(4 * n, 3))
    P = P[(P[:, 0] / 9) ** 2 + (P[:, 1] / 8) ** 2 + ((P[:, 2] + 4) / 20) ** 2 <= 1][:n]
    assert len(P) == n
    me = bpy.data.meshes.new("Big")
    me.vertices.add(n)
    me.attributes["position"].data.foreach_set("vector", (P / MM_PER_UNIT).astype(np.float32)
                                               .ravel())
    ob = bpy.data.objects.new("Big", me)
    bpy.context.scene.collection.objects.link(ob)
    ob.matrix_world = hearts.M.matrix_world
    bpy.context.view_layer.update()
    ob.cardiomap.role = 'DETAILED'
    ob.cardiomap.surface = hearts.S
    return ob


def _transfer_operator(addon):
    """A modal job operator whose job is the real Transfer to Target job of the add-on."""
    worker, ops_map = addon.cardiomap_addon.jobs.worker, addon.cardiomap_addon.ops.mapping

    class Op(worker.JobOperator):
        def __init__(self):
            self.reports = []

        def report(self, kind, text):
            self.reports.append((set(kind), text))

        def prepare(self, context):
            return ops_map.map_job(bpy.context, "TRANSFER", self.report)
    return Op()


def _modal_context():
    """What a modal operator sees: a window (faked: background mode has none) and the scene."""
    c = bpy.context
    return types.SimpleNamespace(window=object(), window_manager=FakeWindowManager(),
                                 workspace=None, scene=c.scene, view_layer=c.view_layer,
                                 preferences=c.preferences)


def _build_frames(hearts):
    for ob in (hearts.S, hearts.T):
        activate(ob)
        assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}


def test_transfer_progress_advances_and_esc_cancels_fast(addon, core):
    hearts = Hearts(core)
    _build_frames(hearts)                   # the job below is the trace itself
    big = _big_detailed(hearts)
    activate(big)
    worker = addon.cardiomap_addon.jobs.worker
    # 1. to the end: the fraction advances several times a second, then the result appears
    op, context = _transfer_operator(addon), _modal_context()
    assert op.start_modal(context) == {'RUNNING_MODAL'} and worker.busy()
    samples, t0 = [], time.perf_counter()
    while True:
        result = op.modal(context, Event('TIMER'))
        samples.append((time.perf_counter(), op._job.fraction))
        if result != {'RUNNING_MODAL'}:
            break
        assert time.perf_counter() - t0 < 300
        time.sleep(0.05)
    assert result == {'FINISHED'} and not worker.busy()
    times = [t for t, f in samples if 0 < f < 1]
    fractions = [f for _, f in samples]
    assert fractions == sorted(fractions)
    changes = [samples[k][0] for k in range(1, len(samples)) if samples[k][1] != samples[k - 1][1]]
    assert len(set(f for f in fractions if 0 < f < 1)) >= 8, fractions     # not 0 % until the end
    gaps = np.diff(changes)            # chunks aim at 0.2 s; the shared test machine stalls now and then
    crowding = _crowding()
    assert len(times) >= 8 and np.median(gaps) < 0.5 * crowding, (gaps, crowding)
    assert np.mean(gaps > 1.0 * crowding) < 0.05, (gaps, crowding)
    progress_calls = [c for c in context.window_manager.calls if isinstance(c, tuple)]
    assert len({value for _, value in progress_calls}) >= 5
    made = [ob for ob in bpy.data.objects if ob.cardiomap.result == 'TRANSFER']
    assert len(made) == 1 and len(made[0].data.vertices) == N_BIG
    # 2. ESC half way through the trace: ends within CANCEL_SECONDS, nothing created
    activate(big)
    before = scene_state()
    op, context = _transfer_operator(addon), _modal_context()
    assert op.start_modal(context) == {'RUNNING_MODAL'}
    while op._job.fraction < 0.5:
        assert not op._job.done, op._job.error
        time.sleep(0.01)
    assert op.modal(context, Event('ESC', 'PRESS')) == {'RUNNING_MODAL'}
    t_esc = time.perf_counter()
    op._job.join(10)
    assert time.perf_counter() - t_esc < CANCEL_SECONDS * _crowding()
    assert op.modal(context, Event('TIMER')) == {'CANCELLED'}
    assert isinstance(op._job.error, core.Cancelled) and not worker.busy()
    assert scene_state() == before
    assert any("cancelled" in text for _, text in op.reports)


def _running_transfer(addon, core, until=0.0):
    """A modal Transfer job on a 20 k-vertex mesh, started and past fraction ``until``."""
    hearts = Hearts(core)
    _build_frames(hearts)
    activate(_big_detailed(hearts, n=20_000))
    op, context = _transfer_operator(addon), _modal_context()
    assert op.start_modal(context) == {'RUNNING_MODAL'}
    while op._job.fraction < until:
        assert not op._job.done, op._job.error
        time.sleep(0.01)
    return op, context


def test_file_new_during_a_job_clears_the_busy_state(addon, core):
    worker = addon.cardiomap_addon.jobs.worker
    op, context = _running_transfer(addon, core, until=0.3)
    assert worker.busy() and bpy.ops.cardiomap.build_frame.poll() is False
    bpy.ops.wm.read_homefile(use_empty=True)            # File > New: the load_pre handler runs
    assert not worker.busy() and op._job.cancelled and op._job.done
    assert op.modal(context, Event('TIMER')) == {'CANCELLED'}   # if Blender kept the handler
    assert "timer_remove" in context.window_manager.calls
    hearts = Hearts(core)
    activate(hearts.S)
    assert bpy.ops.cardiomap.build_frame.poll()         # the buttons work again


def test_cancel_callback_ends_the_job(addon, core):
    """Blender calls cancel() when it drops a modal handler (window closed)."""
    worker = addon.cardiomap_addon.jobs.worker
    op, context = _running_transfer(addon, core)
    t0 = time.perf_counter()
    op.cancel(context)
    assert time.perf_counter() - t0 < 1.5
    assert not worker.busy() and op._job.done
    assert context.window_manager.calls[-2:] == ["timer_remove", "progress_end"]


def test_background_jobs_print_progress_lines(addon, core, capfd, monkeypatch):
    """No status bar in background mode: a long job prints where it is every PRINT_SECONDS."""
    worker = addon.cardiomap_addon.jobs.worker
    monkeypatch.setattr(worker, "PRINT_SECONDS", 0.25)       # a line per few chunks here
    hearts = Hearts(core)
    _build_frames(hearts)
    activate(_big_detailed(hearts))
    capfd.readouterr()
    t0 = time.perf_counter()
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    seconds = time.perf_counter() - t0
    lines = [line for line in capfd.readouterr().out.splitlines()
             if line.startswith("CardioMap: Transfer to Target: Big:")]
    assert len(lines) >= min(3, int(seconds / 0.25) - 2), (seconds, lines)
    assert len(lines) <= seconds / 0.25 + 1                 # not a line per chunk
    assert all(line.endswith(")") and "%" in line for line in lines)


def test_job_cancel_stops_build_and_keeps_nothing(addon, core):
    worker = addon.cardiomap_addon.jobs.worker
    V, F = core.synthetic.lv_ellipsoid(12.0, 11.0, 25.0, 5.0, 1.5)
    left, right, _ = core.synthetic.lv_ellipsoid_landmarks(V, F)
    seen = []

    def compute(progress):
        def spy(fraction, message):
            seen.append(fraction)
            progress(fraction, message)         # raises Cancelled once ESC was pressed
            job.cancel()                        # ESC during the first step
        return core.build_frame(V, F, "LV", (left, right), voxel_size=1.0,
                                hemisphere_radius=3.0, progress=spy)

    job = worker.Job(compute, lambda *a: pytest.fail("finish must not run"), "test build")
    job.start()
    job.join(60)
    assert job.done and isinstance(job.error, core.Cancelled) and job.result is None
    assert seen == [0.0, 0.02]                   # stopped at the next progress call
    job2 = worker.Job(lambda progress: 42, None, "quick")
    job2.start()
    job2.join(10)
    assert job2.result == 42 and job2.error is None


def _modal_operator(worker, compute, finished):
    class Op(worker.JobOperator):
        reports = []

        def report(self, kind, text):
            self.reports.append((set(kind), text))

        def prepare(self, context):
            return worker.Job(compute, lambda ctx, result: finished.append(result) or {'FINISHED'},
                              "test job")
    return Op()


def _run_modal(op, context, events=()):
    assert op.start_modal(context) == {'RUNNING_MODAL'}
    for event in events:
        op.modal(context, event)
    for _ in range(600):
        result = op.modal(context, Event('TIMER'))
        if result != {'RUNNING_MODAL'}:
            return result
        op._job.join(0.05)
    raise AssertionError("job did not end")


def test_modal_job_reports_progress_and_finishes(addon):
    import threading
    import types
    worker = addon.cardiomap_addon.jobs.worker
    gate, finished = threading.Event(), []

    def compute(progress):
        progress(0.5, "half way")
        gate.wait(10)
        return 7

    wm = FakeWindowManager()
    context = types.SimpleNamespace(window=object(), window_manager=wm, workspace=None)
    op = _modal_operator(worker, compute, finished)
    assert op.start_modal(context) == {'RUNNING_MODAL'}
    assert worker.busy()
    for _ in range(100):                                  # until the job reported its progress
        if op._job.fraction == 0.5:
            break
        op._job.join(0.02)
    assert op.modal(context, Event('TIMER')) == {'RUNNING_MODAL'}
    assert ("progress", 50) in wm.calls
    assert op.modal(context, Event('MOUSEMOVE')) == {'PASS_THROUGH'}
    gate.set()
    op._job.join(10)
    assert op.modal(context, Event('TIMER')) == {'FINISHED'}
    assert finished == [7] and not worker.busy()
    assert wm.calls[-2:] == ["timer_remove", "progress_end"]


def test_modal_job_escape_cancels_and_keeps_nothing(addon, core):
    import types
    worker = addon.cardiomap_addon.jobs.worker
    V, F = core.synthetic.lv_ellipsoid(12.0, 11.0, 25.0, 5.0, 1.5)
    left, right, _ = core.synthetic.lv_ellipsoid_landmarks(V, F)
    finished = []

    def compute(progress):
        return core.build_frame(V, F, "LV", (left, right), voxel_size=1.0,
                                hemisphere_radius=3.0, progress=progress)

    context = types.SimpleNamespace(window=object(), window_manager=FakeWindowManager(),
                                    workspace=None)
    op = _modal_operator(worker, compute, finished)
    result = _run_modal(op, context, events=[Event('ESC', 'PRESS')])
    assert result == {'CANCELLED'} and finished == []
    assert any('INFO' in kind and "cancelled" in text for kind, text in op.reports)
    assert isinstance(op._job.error, core.Cancelled) and not worker.busy()
