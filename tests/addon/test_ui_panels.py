"""Panels are cheap to draw: the Frame panel hashes the surface once per change, not per redraw."""

import statistics
import time

import bpy

from conftest import FRAME, Hearts, activate, draw, mesh_object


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
