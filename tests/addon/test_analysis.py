"""Label Segments, Segment Measures, Bull's-eye PNG: the add-on's results equal direct engine calls."""

import json
import os

import bpy
import numpy as np
from conftest import activate, draw, world_mm


def _read(addon, ob, name):
    return addon.cardiomap_addon.bridge.read_point_attribute(ob.data, name)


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
    rgba = np.empty(4 * len(seg_s), np.float32)
    hearts.S.data.color_attributes["cardiomap_segment_color"].data.foreach_get("color", rgba)
    np.testing.assert_allclose(rgba.reshape(-1, 4)[:, :3],
                               core.analysis.colormap(seg_s, 0, 0, "segments"), atol=1e-6)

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
    stored = np.column_stack([_read(addon, ref, n) for n in ("cardiomap_x", "cardiomap_y", "cardiomap_depth")])
    np.testing.assert_array_equal(_read(addon, ref, "cardiomap_segment"), part.labels(stored.astype(np.float64)))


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
    log = draw("CARDIOMAP_PT_analysis", bpy.context)
    assert ("operator", "cardiomap.bullseye") in log
    assert any(kind == "label" and text.startswith("17 apex") for kind, text in log)
    bpy.context.scene.cardiomap_analysis.column = "area_mm2"
    assert bpy.ops.cardiomap.bullseye() == {'FINISHED'}
    img = core.analysis.read_png(hearts.M["cardiomap_bullseye"])
    assert img.shape == (470, 560, 3) and len(np.unique(img.reshape(-1, 3), axis=0)) > 17


def test_label_segments_needs_a_role(addon):
    me = bpy.data.meshes.new("plain")
    me.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    ob = bpy.data.objects.new("plain", me)
    bpy.context.scene.collection.objects.link(ob)
    activate(ob)
    assert not bpy.ops.cardiomap.label_segments.poll()
    assert draw("CARDIOMAP_PT_analysis", bpy.context) is None
