"""Label Segments keeps the user's material; the Geometry Nodes example (Add Depth Geometry Nodes)
evaluates to the attribute-driven result; the shader examples read their attributes."""

import bpy
import numpy as np
import pytest
from test_ops_analysis import _render_from_above

from conftest import activate, draw


def _read(addon, ob, name):
    return addon.cardiomap_addon.blender.bridge.read_point_attribute(ob.data, name)


def _attribute_feeds(mat, attribute, socket="Base Color"):
    """True when an Attribute node reading ``attribute`` feeds the BSDF's ``socket`` (maybe
    through other nodes, e.g. a colour ramp)."""
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.type == 'BSDF_PRINCIPLED')
    todo, seen = [bsdf.inputs[socket]], set()
    while todo:
        sock = todo.pop()
        for link in sock.links:
            node = link.from_node
            if node.type == 'ATTRIBUTE' and node.attribute_name == attribute:
                return True
            if node.name not in seen:
                seen.add(node.name)
                todo.extend(node.inputs)
    return False


def _mine():
    mat = bpy.data.materials.new("Mine")
    mat.diffuse_color = (0.9, 0.1, 0.1, 1.0)
    return mat


def test_label_segments_keeps_the_users_material(addon, core, hearts):
    mine = _mine()
    hearts.M.data.materials.append(mine)
    activate(hearts.M)
    assert bpy.ops.cardiomap.label_segments() == {'FINISHED'}
    me = hearts.M.data
    assert [m.name for m in me.materials] == ["Mine", "CardioMap Segments"]
    index = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("material_index", index)
    assert (index == 0).all()                                   # the user's material on every face
    assert _attribute_feeds(me.materials[1], "cardiomap_segment_color")
    assert me.color_attributes.active_color.name == "cardiomap_segment_color"
    assert bpy.ops.cardiomap.label_segments() == {'FINISHED'}           # again: no second slot
    assert [m.name for m in me.materials] == ["Mine", "CardioMap Segments"]


def _normals(me):
    N = np.empty(3 * len(me.vertices), np.float32)
    me.vertex_normals.foreach_get("vector", N)
    return N.reshape(-1, 3).astype(np.float64)


def _evaluated(ob):
    deps = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(deps)
    me = ev.to_mesh()
    P = np.empty(3 * len(me.vertices), np.float32)
    me.vertices.foreach_get("co", P)
    mats = [m.name if m else None for m in me.materials]
    index = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("material_index", index)
    used = {mats[i] for i in set(index.tolist())}
    ev.to_mesh_clear()
    return P.reshape(-1, 3).astype(np.float64), used


def test_depth_geometry_nodes_on_a_transferred_mesh(addon, core, hearts):
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    ob = bpy.context.active_object
    assert ob.cardiomap.result == 'TRANSFER'
    assert ("operator", "cardiomap.add_depth_geometry_nodes") in draw("CARDIOMAP_PT_analysis", bpy.context)
    me = ob.data
    V = np.array([tuple(v.co) for v in me.vertices], np.float64)
    depth = _read(addon, ob, "cardiomap_depth").astype(np.float64)
    flag = _read(addon, ob, "cardiomap_flag")
    N = _normals(me)
    assert bpy.ops.cardiomap.add_depth_geometry_nodes(share=0.05) == {'FINISHED'}
    (mod,) = [m for m in ob.modifiers if m.type == 'NODES']
    assert mod.node_group.name == "CardioMap Depth"
    offset = 0.05 * float(np.max(np.ptp(V, axis=0)))
    P, used = _evaluated(ob)
    clean = flag == 0
    assert clean.mean() > 0.9 and np.ptp(depth[clean]) > 0.1
    expected = V + np.where(clean, depth, 0.0)[:, None] * offset * N
    np.testing.assert_allclose(P, expected, atol=1e-5 * offset + 1e-6)
    moved = np.linalg.norm(P - V, axis=1)
    np.testing.assert_allclose(moved[clean], depth[clean] * offset, rtol=1e-4, atol=1e-6)
    assert used == {"CardioMap Depth"}                      # not labelled yet: the depth colours
    assert _attribute_feeds(bpy.data.materials["CardioMap Depth"], "cardiomap_depth")
    assert bpy.ops.cardiomap.label_segments() == {'FINISHED'}
    assert bpy.ops.cardiomap.add_depth_geometry_nodes(share=0.05) == {'FINISHED'}
    assert len([m for m in ob.modifiers if m.type == 'NODES']) == 1        # the same modifier
    assert _evaluated(ob)[1] == {"CardioMap Segments"}
    assert [m.name for m in me.materials] == ["CardioMap Segments"]      # CardioMap's own replaced


def test_geometry_nodes_show_segments_in_a_render_with_the_users_material(addon, core, hearts):
    activate(hearts.S)
    assert bpy.ops.cardiomap.flatten_surface() == {'FINISHED'}
    flat = bpy.context.active_object
    flat.data.materials.clear()
    flat.data.materials.append(_mine())
    assert bpy.ops.cardiomap.label_segments() == {'FINISHED'}
    assert flat.data.materials[0].name == "Mine"
    assert bpy.ops.cardiomap.add_depth_geometry_nodes() == {'FINISHED'}
    co = np.array([tuple(v.co) for v in flat.data.vertices]) + np.array(flat.location)
    centre = (co.min(axis=0) + co.max(axis=0)) / 2
    radius = float(np.ptp(co[:, 0])) / 2
    size = 32
    px = _render_from_above(flat, centre, 1.1 * radius, size)
    lin = core.analysis.SEGMENT_COLOURS[1:18]
    palette = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    chroma = palette / palette.sum(axis=1, keepdims=True)
    a = core.analysis.septal_half_angle(hearts.frame(core, "S"))
    for seg, (r, ang) in {2: (0.87, a / 2), 4: (0.87, -np.pi / 2), 16: (0.33, np.pi)}.items():
        x, y = r * radius * np.cos(ang), r * radius * np.sin(ang)
        c = px[round((0.5 - y / (2.2 * radius)) * size - 0.5), round((x / (2.2 * radius) + 0.5) * size - 0.5)]
        assert 1 + int(np.argmin(np.linalg.norm(chroma - c / max(c.sum(), 1e-6), axis=1))) == seg, (seg, c)


def test_depth_geometry_nodes_needs_a_mapped_mesh(addon, hearts):
    activate(hearts.M)
    assert not bpy.ops.cardiomap.add_depth_geometry_nodes.poll()
    with pytest.raises(RuntimeError, match="Select a mapped mesh"):          # the greyed-out tooltip
        bpy.ops.cardiomap.add_depth_geometry_nodes()
