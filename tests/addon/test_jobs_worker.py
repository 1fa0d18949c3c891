"""The add-on as a well-made Blender tool: progress and ESC on long jobs, no stuck busy state,
results selected and beside their source, warnings only when they mean something, landmarks
that survive edits, clean headless errors, preferences."""

import os
import subprocess
import sys
import time
import types

import bpy
import numpy as np
import pytest

from conftest import (
    FRAME,
    MM_PER_UNIT,
    REFERENCE_SIZE,
    ROOT,
    Event,
    FakeWindowManager,
    Hearts,
    activate,
    delete_vertex,
    draw,
    mesh_object,
    scene_state,
)

N_BIG = 55_000                  # vertices of the large detailed mesh (the issue: >= 50 k)
CANCEL_SECONDS = 0.5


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
    assert len(times) >= 8 and np.median(gaps) < 0.5 and np.mean(gaps > 1.0) < 0.05, gaps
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
    assert time.perf_counter() - t_esc < CANCEL_SECONDS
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


# --- results where the user looks ---------------------------------------------------------
def _bounds(ob):
    co = np.array([tuple(ob.matrix_world @ v.co) for v in ob.data.vertices])
    co = co[np.all(np.isfinite(co), axis=1)]          # the engine's NaN for unmappable points
    return co.min(0), co.max(0)


def test_new_results_are_selected_active_and_beside_their_source(addon, core):
    hearts = Hearts(core)
    for op, source, kind in ((bpy.ops.cardiomap.map_to_reference, hearts.M, 'REFERENCE'),
                             (bpy.ops.cardiomap.map_to_hemisphere, hearts.M, 'HEMISPHERE'),
                             (bpy.ops.cardiomap.flatten_surface, hearts.S, 'FLAT')):
        activate(source)
        hearts.T.select_set(True)                   # an earlier selection: cleared
        assert op() == {'FINISHED'}
        ob = bpy.context.view_layer.objects.active
        assert ob.cardiomap.result == kind and ob.cardiomap.source == source.name
        assert list(bpy.context.selected_objects) == [ob]
        lo, hi = _bounds(ob)
        slo, shi = _bounds(source)
        assert lo[0] > shi[0]                       # to the +x side, not overlapping
        gap = lo[0] - shi[0]
        assert gap < 0.5 * np.max(shi - slo)        # near it, not ~300 mm away
        assert abs((lo[2] + hi[2]) / 2 - (slo[2] + shi[2]) / 2) < 1e-3
        assert tuple(ob.rotation_euler) == (0, 0, 0) and tuple(ob.scale) == (1, 1, 1)
        assert np.linalg.norm(ob.location) > 0      # the offset is in the transform ...
    ref = next(o for o in bpy.data.objects if o.cardiomap.result == 'REFERENCE')
    read = addon.cardiomap_addon.blender.bridge.read_point_attribute
    xyd = np.column_stack([read(ref.data, n) for n in ("cardiomap_x", "cardiomap_y",
                                                        "cardiomap_depth")])
    local = np.array([tuple(v.co) for v in ref.data.vertices])
    size = REFERENCE_SIZE
    np.testing.assert_allclose(local, xyd * size / MM_PER_UNIT, atol=1e-4)   # ... not the data
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    moved = bpy.context.view_layer.objects.active
    assert moved.cardiomap.result == 'TRANSFER' and list(bpy.context.selected_objects) == [moved]
    assert moved.matrix_world == moved.matrix_world.Identity(4)    # inside the target
    lo, hi = _bounds(moved)
    tlo, thi = _bounds(hearts.T)
    assert np.all(lo >= tlo - 0.2) and np.all(hi <= thi + 0.2), (lo, hi, tlo, thi)


# --- warnings that mean something -----------------------------------------------------------
DATA = ROOT / "data" / "cobiveco_geo2"


def test_clean_cobiveco_build_reports_no_warning(core, capfd):
    V, F = core.read_mesh(str(DATA / "heart_endo_lv.ply"))[:2]
    VR, FR = core.read_mesh(str(DATA / "heart_endo_rv.ply"))[:2]
    i, j, _ = core.propose_rv_insertions(V, F, VR, FR)
    left, right, _ = core.lv_septal_from_rv(V, F, VR[[i, j]])
    bpy.context.scene.unit_settings.scale_length = 0.001
    S = mesh_object("Cobiveco LV", V, F)
    S.cardiomap.role, S.cardiomap.voxel_size = 'SURFACE', 1.5
    S.cardiomap.septal_left, S.cardiomap.septal_right = int(left), int(right)
    activate(S)
    capfd.readouterr()
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    out = capfd.readouterr().out
    assert "frame built in" in out and "Warning" not in out, out
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}      # reused: said so, as INFO
    out = capfd.readouterr().out
    assert "Info" in out and "reused" in out and "Warning" not in out, out


def test_frame_status_in_words_and_stale_after_a_setting(addon, core):
    hearts = Hearts(core)
    status = addon.cardiomap_addon.jobs.frame_requests.frame_status
    lines, ok = status(bpy.context, hearts.S)
    assert not ok and "No frame yet" in lines[0]
    activate(hearts.S)
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    lines, ok = status(bpy.context, hearts.S)
    assert ok and "LV, 1 mm voxels" in lines[0] and "built" in lines[1] and "Cached" in lines[2]
    assert lines[1].startswith(("built 20", "built earlier"))      # a date, not a hash
    log = draw("CARDIOMAP_PT_frame", bpy.context)
    assert ("label", lines[0]) in log and not any(len(t) == 8 for _, t in log if _ == "label")
    hearts.S.cardiomap.voxel_size = 1.25                        # a changed setting: stale
    lines, ok = status(bpy.context, hearts.S)
    assert not ok and "Stale" in lines[-1]
    hearts.S.cardiomap.voxel_size = FRAME["voxel_size"]
    assert status(bpy.context, hearts.S)[1]
    assert bpy.ops.cardiomap.clear_frame_cache() == {'FINISHED'}
    lines, ok = status(bpy.context, hearts.S)                   # as the cache really is
    assert not ok and "Not in the cache" in lines[-1]


def test_greyed_buttons_say_why(addon, core):
    hearts = Hearts(core)
    why = addon.cardiomap_addon.jobs.poll.why_not
    bpy.ops.object.empty_add()
    assert "Select a mesh" in why(bpy.context)
    activate(hearts.M)
    assert not bpy.ops.cardiomap.build_frame.poll()
    assert "not a Bounding Surface" in why(bpy.context, role='SURFACE')
    with pytest.raises(RuntimeError, match="not a Bounding Surface"):
        bpy.ops.cardiomap.build_frame()          # Blender shows the poll message
    bpy.context.scene.cardiomap.target = None
    with pytest.raises(RuntimeError, match="Choose a Target"):
        bpy.ops.cardiomap.transfer()
    activate(hearts.S)
    with pytest.raises(RuntimeError, match="Edit Mode"):
        bpy.ops.cardiomap.set_landmark(landmark='APEX')


# --- landmarks that survive edits -----------------------------------------------------------
def test_deleting_vertices_never_moves_a_landmark_silently(addon, core, capfd):
    hearts = Hearts(core)
    S = hearts.S
    s = S.cardiomap
    left, right = s.septal_left, s.septal_right
    pos = {a: tuple(S.data.vertices[getattr(s, a)].co) for a in ("septal_left", "septal_right")}
    loop = core.boundary_loops(np.array([tuple(p.vertices) for p in S.data.polygons]))[0]
    victim = int(min(v for v in loop if v < min(left, right) and abs(int(v) - left) > 3
                     and abs(int(v) - right) > 3))
    delete_vertex(S, victim)                   # renumbers every later vertex
    overlay = addon.cardiomap_addon.ui.overlay
    wrong = tuple(S.matrix_world @ S.data.vertices[left].co)     # another vertex now
    assert wrong not in overlay.landmark_points(bpy.context.scene)[overlay.COLORS["septal_left"]]
    activate(S)
    capfd.readouterr()
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    assert "followed its vertex" in capfd.readouterr().out
    assert (s.septal_left, s.septal_right) == (left - 1, right - 1)
    for a in ("septal_left", "septal_right"):   # the same vertices, by position
        assert tuple(S.data.vertices[getattr(s, a)].co) == pos[a]
    gone, kept = s.septal_left, s.septal_right
    delete_vertex(S, gone)                     # the landmark's own vertex is gone
    with pytest.raises(RuntimeError, match="septal left landmark.*no longer exist.*pick"):
        bpy.ops.cardiomap.build_frame()
    assert s.septal_left == -1 and s.septal_right == (kept - 1 if gone < kept else kept)
    assert tuple(S.data.vertices[s.septal_right].co) == pos["septal_right"]


# --- headless: clean errors, inputs checked first, render, no factory objects ----------------
@pytest.fixture
def headless_files(heart_files):
    paths, septal_s, septal_t, n_s, _ = heart_files
    args = dict(detailed=paths["M"], surface=paths["S"], septal=septal_s, target=paths["T"],
                target_septal=septal_t)
    return args, paths, n_s


def _argv(args, out, **changes):
    a = dict(args, **changes)
    return ["transfer", "--detailed", a["detailed"], "--surface", a["surface"],
            "--septal", a["septal"], "--target", a["target"], "--target-septal",
            a["target_septal"], "--ventricle", "LV", "--voxel-size", "1.0", "--out", str(out)]


def test_headless_bad_inputs_one_line_no_traceback(addon, headless_files, tmp_path, capsys):
    args, paths, n_s = headless_files
    t_left = args["target_septal"].split(",")[0]
    main = addon.cardiomap_addon.headless.pipeline.main
    out = tmp_path / "moved.ply"
    cases = {
        "vertices": dict(septal=f"{n_s + 5},1"),                   # index beyond the mesh
        "same boundary vertex": dict(target_septal=f"{t_left},{t_left}"),   # the same index twice
        "boundary": dict(target=paths["closed"]),                   # an uncut target
        "no such file": dict(detailed=str(tmp_path / "missing.ply")),
    }
    for words, change in cases.items():
        code = main(_argv(args, out, **change))
        captured = capsys.readouterr()
        err = captured.err.strip().splitlines()
        assert code == 1 and len(err) == 1 and words in err[0], (words, captured)
        assert "Traceback" not in captured.out + captured.err
        assert "frame of" not in captured.out          # checked before any heavy work
        assert not out.exists()


def test_headless_script_errors_and_blend_without_factory_objects(installed, headless_files,
                                                                tmp_path):
    args, paths, _ = headless_files
    script = [sys.executable, str(ROOT / "examples" / "transfer_headless.py"), "--"]
    bad = subprocess.run(script + _argv(args, tmp_path / "x.ply", target=paths["closed"]),
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0
    assert "Traceback" not in bad.stdout + bad.stderr
    errors = [line for line in bad.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and "--target" in errors[0], bad.stderr
    blend, png = tmp_path / "scene.blend", tmp_path / "scene.png"
    good = subprocess.run(script + _argv(args, tmp_path / "moved.ply") +
                          ["--blend", str(blend), "--render", str(png), "--samples", "1",
                           "--resolution", "64x48"], capture_output=True, text=True, timeout=600)
    assert good.returncode == 0, good.stdout + good.stderr
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    names = set(bpy.data.objects.keys())
    assert not names & {"Cube", "Light", "Camera"}, names
    moved = next(ob for ob in bpy.data.objects if ob.cardiomap.result == 'TRANSFER')
    target = bpy.data.objects["T"]
    assert moved.name in bpy.data.objects and png.is_file()
    slot = target.material_slots[0]                        # the target drawn translucent
    assert slot.link == 'OBJECT' and slot.material.diffuse_color[3] < 0.5
    assert not target.hide_render and not moved.hide_render


# --- preferences ----------------------------------------------------------------------------
def test_preferences_voxel_size_and_cache_eviction(addon, core, tmp_path):
    """Default voxel size of surfaces that set none, eviction, another cache folder."""
    pkg = addon.cardiomap_addon
    prefs = pkg.blender.settings.preferences(bpy.context)
    assert isinstance(prefs, bpy.types.AddonPreferences)
    assert prefs.default_voxel_size == core.constants.DEFAULT_VOXEL_SIZE
    prefs.default_voxel_size = 0.8
    try:
        bpy.ops.mesh.primitive_plane_add()
        ob = bpy.context.active_object
        ob.cardiomap.role = 'SURFACE'
        settings = pkg.jobs.frame_requests.frame_settings(ob)
        assert abs(settings.voxel_size - 0.8) < 1e-6          # not set on the surface: the default
        ob.cardiomap.voxel_size = 1.5        # a 2 m plane (the scene's unit): lengths are mm
        assert pkg.jobs.frame_requests.frame_settings(ob).voxel_size == 1.5
    finally:
        prefs.default_voxel_size = core.constants.DEFAULT_VOXEL_SIZE
    folder = tmp_path / "frames"
    folder.mkdir()
    for k in range(4):                                  # 4 files of 1000 bytes, oldest first
        path = folder / f"{k}.npz"
        path.write_bytes(b"x" * 1000)
        os.utime(path, (1000 + k, 1000 + k))
    assert pkg.jobs.cache.evict(str(folder), 2500, keep=str(folder / "0.npz")) == 2
    assert sorted(p.name for p in folder.iterdir()) == ["0.npz", "3.npz"]
    prefs.cache_folder = str(tmp_path / "elsewhere")
    try:
        assert pkg.jobs.cache.frames_dir(bpy.context) == str(tmp_path / "elsewhere")
        hearts = Hearts(core)
        pkg.jobs.cache.clear_memory()
        activate(hearts.S)
        assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
        assert os.listdir(tmp_path / "elsewhere") == [hearts.S.cardiomap.frame_key + ".npz"]
    finally:
        prefs.cache_folder = ""


# --- extraction: the engine decides, its notes are reported ------------------------------------
def test_extract_lets_the_engine_refuse_a_small_dilation_and_reports_notes(core, capfd):
    V, F = core.synthetic.lv_ellipsoid(a=15, b=13, c=30, edge_length=1.5)
    M = mesh_object("cup", core.synthetic.bumpy(V, F, amplitude=1.5), F)
    bpy.context.scene.unit_settings.scale_length = 0.001
    activate(M)
    with pytest.raises(RuntimeError, match="dilation .* must be at least voxel_size"):
        bpy.ops.cardiomap.extract_surface(voxel_size=1.0, dilation=0.5)
    assert "cup surface" not in bpy.data.objects            # not silently raised to 1.0 mm
    M2 = mesh_object("open cup", core.synthetic.bumpy(V, F, amplitude=1.5) + (0, 0, 8.0), F)
    activate(M2)
    capfd.readouterr()
    assert bpy.ops.cardiomap.extract_surface(voxel_size=1.0, dilation=2.0) == {'FINISHED'}
    new = bpy.context.view_layer.objects.active
    assert new.name == "open cup surface" and list(bpy.context.selected_objects) == [new]
    out = capfd.readouterr().out
    assert "Info: Added open cup surface" in out
