"""Label Segments, Segment Measures, Bull's-eye PNG: the add-on's results equal direct engine calls."""

import json
import os

import bpy
import numpy as np
from test_ops_frame_and_map import _rv_surface

from conftest import activate, draw, expect_error, mesh_object, world_mm


def _read(addon, ob, name):
    return addon.cardiomap_addon.blender.bridge.read_point_attribute(ob.data, name)


def test_label_segments_on_s_m_and_a_result(addon, core, hearts, tmp_path):
    frame = hearts.frame(core, "S")
    part = core.frame_partition(frame)
    activate(hearts.S)
    assert bpy.ops.cardiomap.label_segments() == {'FINISHED'}
    seg_s = _read(addon, hearts.S, "cardiomap_segment")
    np.testing.assert_array_equal(seg_s, core.surface_labels(frame, part))
    assert set(seg_s.tolist()) == set(range(1, 18))
    np.testing.assert_array_equal(_read(addon, hearts.S, "cardiomap_layer"), 1)
    mat = hearts.S.data.materials[0]
    assert mat.name == "CardioMap Segments"
    assert any(n.type == 'ATTRIBUTE' and n.attribute_name == "cardiomap_segment_color"
               for n in mat.node_tree.nodes)
    me = hearts.S.data
    rgba = np.empty(4 * len(me.loops), np.float32)
    me.color_attributes["cardiomap_segment_color"].data.foreach_get("color", rgba)
    def mode(labels):                          # the most frequent label of a face, ties: the smallest
        vals, counts = np.unique(labels, return_counts=True)
        return vals[np.argmax(counts)]

    major = np.array([mode(seg_s[list(p.vertices)]) for p in me.polygons])      # triangles: 3 corners
    np.testing.assert_allclose(rgba.reshape(-1, 4)[:, :3],
                               core.analysis.colormap(np.repeat(major, 3), 0, 0, "segments"), atol=1e-6)

    activate(hearts.M)
    assert bpy.ops.cardiomap.label_segments() == {'FINISHED'}
    coords = frame.forward(world_mm(hearts.M), return_flags=True)[0]
    seg_m = _read(addon, hearts.M, "cardiomap_segment")
    assert np.mean(seg_m == part.labels(coords)) > 0.999          # float32 world positions
    assert np.mean(_read(addon, hearts.M, "cardiomap_layer") == core.layers(coords[:, 2])) > 0.999

    activate(hearts.M)
    assert bpy.ops.cardiomap.map_to_reference() == {'FINISHED'}
    ref = next(ob for ob in bpy.data.collections["CardioMap"].objects if ob.cardiomap.result == 'REFERENCE')
    activate(ref)
    assert bpy.ops.cardiomap.label_segments() == {'FINISHED'}
    names = ("cardiomap_x", "cardiomap_y", "cardiomap_depth")
    stored = np.column_stack([_read(addon, ref, n) for n in names]).astype(np.float64)
    np.testing.assert_array_equal(_read(addon, ref, "cardiomap_segment"), part.labels(stored))


def test_measures_table_and_bullseye(addon, core, hearts, tmp_path):
    bpy.context.scene.cardiomap_analysis.directory = str(tmp_path)
    activate(hearts.M)
    log = draw("CARDIOMAP_PT_analysis", bpy.context)
    assert ("operator", "cardiomap.segment_measures") in log
    assert bpy.ops.cardiomap.segment_measures() == {'FINISHED'}
    data = json.loads(hearts.M["cardiomap_measures"])
    assert os.path.isfile(data["path"])
    frame = hearts.frame(core, "S")
    V = world_mm(hearts.M)
    F = np.array([tuple(p.vertices) for p in hearts.M.data.polygons], dtype=np.int64)
    direct = core.segment_measures(frame, V, F, core.frame_partition(frame))
    got = {(r["segment"], r["layer"]): r for r in data["rows"]}
    for r in direct.rows:
        g = got[(r["segment"], r["layer"])]
        assert abs(g["vertices"] - r["vertices"]) <= 2
        assert np.isclose(g["area_mm2"], r["area_mm2"], rtol=0.02, atol=0.5)
    assert os.path.dirname(data["path"]) == str(tmp_path)
    assert os.path.basename(data["path"]) == "M_AHA-landmarks_segments.csv"
    log = draw("CARDIOMAP_PT_analysis", bpy.context)
    assert ("operator", "cardiomap.bullseye") in log
    labels = [text for kind, text in log if kind == "label"]
    for k, name in core.AHA_NAMES.items():              # full names, never cut
        assert f"{k:>2} {name}" in labels
    assert {"Verts", "Area", "d p95", "FD", "mm²"} <= set(labels)          # header and units
    bpy.context.scene.cardiomap_analysis.column = "area_mm2"
    assert bpy.ops.cardiomap.bullseye() == {'FINISHED'}
    path = hearts.M["cardiomap_bullseye"]
    assert os.path.basename(path) == "M_AHA-landmarks_area_mm2.png"
    img = core.analysis.read_png(path)
    assert img.shape == (470, 560, 3) and len(np.unique(img.reshape(-1, 3), axis=0)) > 17
    assert (img[-14:].astype(int).sum(axis=2) < 300).sum() > 100          # the sector rule line
    _check_image("M AHA-landmarks area_mm2", img, "landmark rule")
    assert bpy.ops.cardiomap.bullseye() == {'FINISHED'}                   # again: replaced, not .001
    assert [i.name for i in bpy.data.images] == ["M AHA-landmarks area_mm2"]
    blend = str(tmp_path / "figures.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    os.remove(path)                                    # the picture lives in the .blend now
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    assert not bpy.data.images
    bpy.ops.wm.open_mainfile(filepath=blend)
    _check_image("M AHA-landmarks area_mm2", img, "landmark rule")


def _check_image(name, png, rule):
    """The image datablock ``name`` is packed and holds the pixels of the PNG ``png``."""
    im = bpy.data.images[name]
    assert im.packed_file is not None and tuple(im.size) == (png.shape[1], png.shape[0])
    assert rule in im["cardiomap_sector_rule"]
    px = np.empty(4 * im.size[0] * im.size[1], np.float32)
    im.pixels.foreach_get(px)
    rgb = px.reshape(im.size[1], im.size[0], 4)[::-1, :, :3]               # Blender: bottom row first
    assert np.abs(rgb * 255 - png).max() <= 1.5


def test_csv_next_to_the_saved_blend_never_in_the_user_folder(addon, core, hearts, tmp_path):
    activate(hearts.M)
    bpy.context.scene.cardiomap_analysis.directory = ""
    user = bpy.utils.extension_path_user(addon.cardiomap_addon.blender.settings.EXTENSION)
    before = sorted(os.listdir(user)) if os.path.isdir(user) else []
    expect_error(bpy.ops.cardiomap.segment_measures, "not saved", "Analysis Folder")
    assert (sorted(os.listdir(user)) if os.path.isdir(user) else []) == before
    blend = tmp_path / "saved" / "heart.blend"
    blend.parent.mkdir()
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    activate(bpy.data.objects["M"])
    assert bpy.ops.cardiomap.segment_measures() == {'FINISHED'}
    assert set(os.listdir(blend.parent)) == {"heart.blend", "M_AHA-landmarks_segments.csv"}


def test_rv_bullseye_image(addon, core, hearts, tmp_path):
    """An RV table (6 regions) gives the RV bull's-eye, its regions in their colours."""
    bpy.context.scene.cardiomap_analysis.directory = str(tmp_path)
    bpy.context.scene.cardiomap_analysis.column = "depth_mean"
    rows = [{"segment": k, "layer": 0, "name": n, "vertices": 10 * k, "area_mm2": float(k),
             "volume_mm3": float("nan"), "depth_mean": 0.1 * k, "depth_p95": 0.2,
             "fractal_dimension": 2.0} for k, n in core.RV_NAMES.items()]
    hearts.M["cardiomap_measures"] = json.dumps({"path": "", "box_sizes": [], "rows": rows,
                                                 "ventricle": "RV", "sectors": "landmarks"})
    activate(hearts.M)
    log = draw("CARDIOMAP_PT_analysis", bpy.context)
    assert " 1 inlet septal" in [text for _kind, text in log]
    assert bpy.ops.cardiomap.bullseye() == {'FINISHED'}
    path = hearts.M["cardiomap_bullseye"]
    assert os.path.basename(path) == "M_RV-6_depth_mean.png"
    png = core.analysis.read_png(path)
    direct = tmp_path / "direct.png"
    core.bullseye({r["segment"]: r["depth_mean"] for r in rows}, str(direct),
                  title="M: Mean Depth (d)", units="d", partition=core.rv_partition(),
                  caption=bpy.data.images["M RV-6 depth_mean"]["cardiomap_sector_rule"])
    np.testing.assert_array_equal(png, core.analysis.read_png(direct))
    _check_image("M RV-6 depth_mean", png, "RV regions")
    hearts.M["cardiomap_measures"] = json.dumps({"path": "", "box_sizes": [], "rows": rows[:5],
                                                 "ventricle": "RV", "sectors": "landmarks"})
    expect_error(bpy.ops.cardiomap.bullseye, "RV bull's-eye shows 6 regions", "Segment Measures")


def test_label_segments_needs_a_role(addon):
    me = bpy.data.meshes.new("plain")
    me.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    ob = bpy.data.objects.new("plain", me)
    bpy.context.scene.collection.objects.link(ob)
    activate(ob)
    assert not bpy.ops.cardiomap.label_segments.poll()
    log = draw("CARDIOMAP_PT_analysis", bpy.context)              # only Import Atlas, and why
    assert log == [("operator", "cardiomap.import_atlas"),
                   ("label", "Select a surface, a detailed mesh or a result to label it")]


def _render_from_above(ob, centre, half_width, size=48):
    """A Cycles render (CPU, few samples, Standard view) of ``ob`` seen from +Z -> (size, size, 3)."""
    scene = bpy.context.scene
    for other in scene.objects:
        other.hide_render = other is not ob
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.type, cam.data.ortho_scale = 'ORTHO', 2 * half_width
    cam.location = (centre[0], centre[1], centre[2] + 10.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.world = scene.world or bpy.data.worlds.new("w")
    scene.world.color = (1.0, 1.0, 1.0)
    if scene.world.node_tree is not None:
        bg = next((n for n in scene.world.node_tree.nodes if n.type == 'BACKGROUND'), None)
        if bg is not None:
            bg.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    scene.render.engine = 'CYCLES'
    scene.cycles.device, scene.cycles.samples = 'CPU', 4
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = 'Standard'
    bpy.ops.render.render()
    img = bpy.data.images["Render Result"]
    path = os.path.join(bpy.app.tempdir or "/tmp", "cardiomap_segments_render.png")
    img.save_render(path)
    loaded = bpy.data.images.load(path)
    px = np.array(loaded.pixels[:], dtype=np.float32).reshape(size, size, -1)[::-1, :, :3]
    return px                                            # row 0 at the top


def test_segment_material_renders_the_segments_on_the_disk(addon, core, hearts):
    activate(hearts.S)
    assert bpy.ops.cardiomap.flatten_surface() == {'FINISHED'}
    flat = next(ob for ob in bpy.data.collections["CardioMap"].objects if ob.cardiomap.result == 'FLAT')
    activate(flat)
    assert bpy.ops.cardiomap.label_segments() == {'FINISHED'}
    co = np.array([tuple(v.co) for v in flat.data.vertices]) @ np.array(flat.matrix_world)[:3, :3].T \
        + np.array(flat.matrix_world)[:3, 3]                          # world, Blender units
    centre = (co.min(axis=0) + co.max(axis=0)) / 2
    radius = float(np.ptp(co[:, 0])) / 2
    size = 48
    px = _render_from_above(flat, centre, 1.1 * radius, size)
    lin = core.analysis.SEGMENT_COLOURS[1:18]
    palette = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)   # as sRGB
    chroma = palette / palette.sum(axis=1, keepdims=True)
    a = core.analysis.septal_half_angle(hearts.frame(core, "S"))
    # (segment 17 is a handful of faces on this coarse S: its faces take the apical colours)
    for seg, (r, ang) in {2: (0.87, a / 2), 3: (0.87, -a / 2), 1: (0.87, np.pi / 2),
                          4: (0.87, -np.pi / 2), 8: (0.6, a / 2), 16: (0.33, np.pi)}.items():
        x, y = r * radius * np.cos(ang), r * radius * np.sin(ang)
        col = round((x / (2.2 * radius) + 0.5) * size - 0.5)
        row = round((0.5 - y / (2.2 * radius)) * size - 0.5)
        c = px[row, col]
        nearest = 1 + int(np.argmin(np.linalg.norm(chroma - c / max(c.sum(), 1e-6), axis=1)))
        assert nearest == seg, (seg, c)


def test_flat_map_image(addon, core, hearts, tmp_path):
    bpy.context.scene.cardiomap_analysis.directory = str(tmp_path)
    activate(hearts.S)
    assert ("operator", "cardiomap.flat_map") in draw("CARDIOMAP_PT_analysis", bpy.context)
    assert bpy.ops.cardiomap.flat_map() == {'FINISHED'}
    path = tmp_path / "S_AHA-landmarks_flat_segments.png"
    png = core.analysis.read_png(path)
    _check_image("S AHA-landmarks flat segments", png, "landmark rule")
    frame = hearts.frame(core, "S")
    direct = tmp_path / "direct.png"
    part = core.frame_partition(frame)
    lay = core.flat_map(frame, part.labels(frame.surface_uv), str(direct), partition=part,
                        cmap="segments", title="S: segments, flat map",
                        caption=bpy.data.images["S AHA-landmarks flat segments"]["cardiomap_sector_rule"])
    want = core.analysis.read_png(direct)
    assert np.mean(np.any(png != want, axis=2)) < 0.01       # the same picture (float32 positions)
    px = np.round(lay.pixel(np.array([[0.0, 0.0]]))).astype(int)[0]
    apex = np.round(core.analysis.SEGMENT_COLOURS[17] * 255)
    assert np.abs(png[px[1], px[0]].astype(int) - apex).max() <= 2


def test_rv_measures_bullseye_and_flat_map_of_a_real_rv_frame(addon, core, tmp_path):
    """An RV surface (synthetic crescent) and a copy of it as M: 6 regions, RV-6 pictures."""
    rv, V, F, _septal = _rv_surface(core)
    m = mesh_object("RV M", V, F)
    m.cardiomap.role, m.cardiomap.surface = 'DETAILED', rv
    st = bpy.context.scene.cardiomap_analysis
    st.directory, st.column = str(tmp_path), "area_mm2"
    activate(m)
    assert bpy.ops.cardiomap.segment_measures() == {'FINISHED'}
    data = json.loads(m["cardiomap_measures"])
    assert data["ventricle"] == "RV" and os.path.basename(data["path"]) == "RV_M_RV-6_segments.csv"
    rows = [r for r in data["rows"] if r["layer"] == 0]
    assert [r["name"] for r in rows] == list(core.RV_NAMES.values())
    assert bpy.ops.cardiomap.bullseye() == {'FINISHED'}
    png = core.analysis.read_png(m["cardiomap_bullseye"])
    _check_image("RV M RV-6 area_mm2", png, "RV regions")
    activate(rv)
    assert bpy.ops.cardiomap.flat_map() == {'FINISHED'}
    _check_image("RV RV-6 flat segments",
                 core.analysis.read_png(tmp_path / "RV_RV-6_flat_segments.png"), "RV regions")
