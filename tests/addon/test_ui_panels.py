"""The sidebar panels (ui/panels.py): they draw for each kind of object, the Frame panel says
its frame's status in words, and it is cheap to draw (the surface hashed once per change)."""

import statistics
import time

import bpy

from conftest import (
    FRAME,
    Hearts,
    activate,
    draw,
    mesh_object,
)


def _verdict(log):
    return [t for kind, t in log if kind == "label" and t.startswith(("Stale", "Cached", "Not in"))]


def _draw_ms(n=9):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        log = draw("CARDIOMAP_PT_frame", bpy.context)
        times.append(1000.0 * (time.perf_counter() - t0))
    return statistics.median(times), log


def test_frame_panel_draw_under_2_ms_at_150k_vertices_and_sees_an_edit(addon, core):
    pkg = addon.cardiomap_addon
    V, F = core.synthetic.lv_ellipsoid(edge_length=0.24)
    assert len(V) >= 150_000
    left, right, _ = core.synthetic.lv_ellipsoid_landmarks(V, F)
    S = mesh_object("S 150k", V, F)
    s = S.cardiomap
    s.role, s.length_unit, s.voxel_size = 'SURFACE', 'MILLIMETRE', 1.0
    s.septal_left, s.septal_right = int(left), int(right)
    activate(S)
    bpy.context.view_layer.update()
    req = pkg.jobs.frame_requests.frame_request(bpy.context, S)       # what Build Frame records
    pkg.jobs.frame_requests.record_frame(S, req, "built", 1.0)
    t0 = time.perf_counter()
    first = draw("CARDIOMAP_PT_frame", bpy.context)            # the one look at the mesh
    first_ms = 1000.0 * (time.perf_counter() - t0)
    assert _verdict(first) == ["Not in the cache (deleted): Build Frame rebuilds it"]
    ms, log = _draw_ms()
    print(f"\nFrame panel draw at {len(V)} vertices: first {first_ms:.1f} ms, "
          f"then median {ms:.3f} ms")
    assert ms < 2.0, ms
    assert log == first
    z = S.data.vertices[10].co.z
    S.data.vertices[10].co.z += 0.5                            # an edit of one vertex
    S.data.update()
    bpy.context.view_layer.update()                            # as Blender does after an edit
    assert _verdict(draw("CARDIOMAP_PT_frame", bpy.context)) == [
        "Stale: the mesh, landmarks or settings changed; press Build Frame"]
    ms, log = _draw_ms()
    assert ms < 2.0 and _verdict(log)[0].startswith("Stale"), ms
    S.data.vertices[10].co.z = z                               # undone by hand: current again
    S.data.update()
    bpy.context.view_layer.update()
    assert _verdict(draw("CARDIOMAP_PT_frame", bpy.context))[0].startswith("Not in the cache")
    # the viewport overlay (dots, names, the automatic apex) looks at the mesh once per change too
    marks = pkg.ui.overlay.landmark_marks
    t0 = time.perf_counter()
    first = marks(bpy.context.scene)
    first_ms = 1000.0 * (time.perf_counter() - t0)
    times = []
    for _ in range(9):
        t0 = time.perf_counter()
        assert marks(bpy.context.scene) == first
        times.append(1000.0 * (time.perf_counter() - t0))
    ms = statistics.median(times)
    print(f"overlay state at {len(V)} vertices: first {first_ms:.1f} ms, then median {ms:.3f} ms")
    assert [m[0] for m in first] == ["septal left", "septal right", "apex (automatic)"]
    assert ms < 2.0, ms


def test_frame_panel_follows_builds_settings_edits_and_the_cache(addon, core):
    hearts = Hearts(core)
    S = hearts.S
    activate(S)
    assert _verdict(draw("CARDIOMAP_PT_frame", bpy.context)) == []    # no frame yet
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    assert _verdict(draw("CARDIOMAP_PT_frame", bpy.context)) == ["Cached: mapping reuses it"]
    S.cardiomap.voxel_size = 1.25                               # a setting
    assert _verdict(draw("CARDIOMAP_PT_frame", bpy.context))[0].startswith("Stale")
    S.cardiomap.voxel_size = FRAME["voxel_size"]
    assert _verdict(draw("CARDIOMAP_PT_frame", bpy.context)) == ["Cached: mapping reuses it"]
    x = S.location.x
    S.location.x += 0.1                                         # the transform
    bpy.context.view_layer.update()
    assert _verdict(draw("CARDIOMAP_PT_frame", bpy.context))[0].startswith("Stale")
    S.location.x = x
    bpy.context.view_layer.update()
    assert _verdict(draw("CARDIOMAP_PT_frame", bpy.context)) == ["Cached: mapping reuses it"]
    x = S.data.vertices[5].co.x
    S.data.vertices[5].co.x += 0.01                                                # one vertex moved 0.1 mm
    S.data.update()
    bpy.context.view_layer.update()
    assert _verdict(draw("CARDIOMAP_PT_frame", bpy.context))[0].startswith("Stale")
    S.data.vertices[5].co.x = x                                 # (a fresh reference: 5.0 shares)
    S.data.update()
    bpy.context.view_layer.update()
    assert bpy.ops.cardiomap.clear_frame_cache() == {'FINISHED'}      # the cache, each draw
    assert _verdict(draw("CARDIOMAP_PT_frame", bpy.context))[0].startswith("Not in the cache")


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
