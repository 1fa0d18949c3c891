"""Panels draw, the .blend keeps landmarks and results, jobs cancel cleanly."""

import bpy
import numpy as np
import pytest

from conftest import Event, FakeWindowManager, Hearts, activate, draw, world_mm

PANELS = ["CARDIOMAP_PT_main", "CARDIOMAP_PT_landmarks", "CARDIOMAP_PT_frame", "CARDIOMAP_PT_map",
          "CARDIOMAP_PT_prepare"]


def test_panels_draw_for_each_kind_of_object(core):
    hearts = Hearts(core)
    bpy.ops.object.empty_add()
    logs = {}
    for ob in (hearts.S, hearts.M, bpy.context.active_object):
        activate(ob)
        logs[ob.name] = {p: draw(p, bpy.context) for p in PANELS}
    assert ("label", "Select a mesh object") in logs["Empty"]["CARDIOMAP_PT_main"]
    assert logs["S"]["CARDIOMAP_PT_map"] is None and logs["M"]["CARDIOMAP_PT_frame"] is None
    assert ("operator", "cardiomap.build_frame") in logs["S"]["CARDIOMAP_PT_frame"]
    assert ("operator", "cardiomap.transfer") in logs["M"]["CARDIOMAP_PT_map"]
    assert ("operator", "cardiomap.extract_surface") in logs["M"]["CARDIOMAP_PT_prepare"]
    assert ("operator", "cardiomap.validate_surface") in logs["S"]["CARDIOMAP_PT_prepare"]
    left = hearts.landmarks_S[0]
    assert ("label", f"Septal left (inferior insertion): vertex {left}") in \
        logs["S"]["CARDIOMAP_PT_landmarks"]
    activate(hearts.S)                          # Edit Mode shows the landmark buttons
    bpy.ops.object.mode_set(mode='EDIT')
    try:
        log = draw("CARDIOMAP_PT_landmarks", bpy.context)
    finally:
        bpy.ops.object.mode_set(mode='OBJECT')
    assert log.count(("operator", "cardiomap.set_landmark")) == 3


def test_landmark_overlay_points(addon, core):
    hearts = Hearts(core)
    overlay = addon.cardiomap_addon.ui.overlay
    points = overlay.landmark_points(bpy.context.scene)
    assert sum(len(p) for p in points.values()) == 6          # 2 surfaces x (2 septal + auto apex)
    v = hearts.S.matrix_world @ hearts.S.data.vertices[hearts.landmarks_S[0]].co
    assert tuple(v) in points[overlay.COLORS["septal_left"]]
    assert not overlay._handles                              # no draw handler in background


def _blue_yellow(c):
    """Where a colour lies on the blue-yellow axis, which red/green colour blindness keeps."""
    return c[2] - (c[0] + c[1]) / 2


def test_overlay_labels_every_landmark_the_automatic_apex_and_keeps_its_state(addon, core, monkeypatch):
    hearts = Hearts(core)
    overlay = addon.cardiomap_addon.ui.overlay
    S = hearts.S
    for name, i in (("pm anterior", 40), ("pm posterior", 80)):
        item = S.cardiomap.named_landmarks.add()
        item.name, item.vertex = name, i
    T = hearts.T
    T.cardiomap.apex_auto = False
    T.cardiomap.apex = int(hearts.landmarks_T[2])
    calls = []
    real = core.apex_auto
    monkeypatch.setattr(core, "apex_auto", lambda *a, **k: calls.append(1) or real(*a, **k))
    marks = overlay.landmark_marks(bpy.context.scene)
    by_label = {}
    for label, color, pos in marks:
        by_label.setdefault(label, []).append((color, pos))
    assert {k: len(v) for k, v in by_label.items()} == {
        "septal left": 2, "septal right": 2, "apex": 1, "apex (automatic)": 1, "pm anterior": 1,
        "pm posterior": 1}
    apex = real(*_world_mm_and_faces(S))                     # the engine's pick, on S as the frame
    assert by_label["apex (automatic)"][0][1] == tuple(S.matrix_world @ S.data.vertices[apex].co)
    assert by_label["apex"][0][1] == tuple(T.matrix_world @ T.data.vertices[T.cardiomap.apex].co)
    assert by_label["pm anterior"][0][1] == tuple(S.matrix_world @ S.data.vertices[40].co)
    colors = {c for v in by_label.values() for c, _p in v}
    assert len(colors) == 5                                  # each named landmark its own colour
    left, right = by_label["septal left"][0][0], by_label["septal right"][0][0]
    assert abs(_blue_yellow(left) - _blue_yellow(right)) > 0.5          # not a red/green pair
    assert len(calls) == 1                                   # the state is computed once ...
    for _ in range(5):
        assert overlay.landmark_marks(bpy.context.scene) == marks
    assert len(calls) == 1
    S.location.x += 1.0                                      # a move: drawn moved, no new pick
    bpy.context.view_layer.update()
    moved = dict((label, pos) for label, _c, pos in overlay.landmark_marks(bpy.context.scene))
    assert len(calls) == 1
    assert moved["apex (automatic)"] == tuple(S.matrix_world @ S.data.vertices[apex].co)
    S.scale = (1.0, 1.0, 3.0)                                # a stretch: the engine picks again
    bpy.context.view_layer.update()
    stretched = dict((label, pos) for label, _c, pos in overlay.landmark_marks(bpy.context.scene))
    apex = real(*_world_mm_and_faces(S))
    assert len(calls) == 2
    assert stretched["apex (automatic)"] == tuple(S.matrix_world @ S.data.vertices[apex].co)
    S.data.vertices[apex].co.z += 0.01                       # an edit: picked again
    S.data.update()
    bpy.context.view_layer.update()
    overlay.landmark_marks(bpy.context.scene)
    assert len(calls) == 3


def _world_mm_and_faces(ob):
    F = np.array([tuple(p.vertices) for p in ob.data.polygons], np.int64)
    return world_mm(ob), F


def test_blend_round_trip_keeps_landmarks_and_results(addon, core, tmp_path):
    hearts = Hearts(core)
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    read = addon.cardiomap_addon.blender.bridge.read_point_attribute
    result = next(ob for ob in bpy.data.objects if ob.cardiomap.result == 'TRANSFER')
    depth, result_name = read(result.data, "cardiomap_depth"), result.name
    landmarks = (hearts.S.cardiomap.septal_left, hearts.S.cardiomap.septal_right)
    path = str(tmp_path / "hearts.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    assert "S" not in bpy.data.objects
    bpy.ops.wm.open_mainfile(filepath=path)
    S, M = bpy.data.objects["S"], bpy.data.objects["M"]
    assert (S.cardiomap.septal_left, S.cardiomap.septal_right) == landmarks
    assert S.cardiomap.role == 'SURFACE' and M.cardiomap.surface == S
    assert bpy.context.scene.cardiomap.target.name == "T"
    result = bpy.data.objects[result_name]
    assert result.name in bpy.data.collections["CardioMap"].objects
    np.testing.assert_array_equal(read(result.data, "cardiomap_depth"), depth)
    activate(M)                                 # the frames come from the cache now
    assert bpy.ops.cardiomap.map_to_reference() == {'FINISHED'}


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
