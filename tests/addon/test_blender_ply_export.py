"""PLY export of results (issue 23): integer attributes are written as integer properties.

Blender's own PLY exporter writes every attribute as ``float``; the add-on's export path
(``headless.export_object``, used by the CLI and the demo) writes them with their own type, and
both the engine's reader and Blender's importer read the values back.
"""

import bpy
import numpy as np

from conftest import import_ply, mesh_object


def _header(path):
    with open(path, "rb") as fh:
        data = fh.read()
    return data[:data.index(b"end_header")].decode("ascii").splitlines()


def _mesh_with_attributes(addon):
    bridge = addon.cardiomap_addon.blender.bridge
    V = np.array([(0, 0, 0), (10, 0, 0), (0, 10, 0), (0, 0, 10)], float)
    F = np.array([(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)])
    ob = mesh_object("R", V, F, location=(1.0, 2.0, 3.0))
    flags = np.array([0, 5, 2**20 + 1, 256], np.int32)          # beyond float16, exact in int
    segment = np.array([1, 7, 17, 3], np.int32)
    depth = np.array([0.0, 0.25, 0.5, 1.0], np.float32)
    bridge.write_point_attribute(ob.data, "cardiomap_flag", flags)
    bridge.write_point_attribute(ob.data, "cardiomap_segment", segment)
    bridge.write_point_attribute(ob.data, "cardiomap_depth", depth)
    col = ob.data.color_attributes.new("c", 'FLOAT_COLOR', 'POINT')
    col.data.foreach_set("color", np.tile([1.0, 0.0, 0.0, 1.0], 4).astype(np.float32))
    ob.data.color_attributes.active_color = col
    return ob, V + (1.0, 2.0, 3.0), F, dict(cardiomap_flag=flags, cardiomap_segment=segment,
                                            cardiomap_depth=depth)


def test_integer_attributes_are_int_properties_and_read_back(addon, core, tmp_path):
    ob, V_world, F, want = _mesh_with_attributes(addon)
    path = tmp_path / "r.ply"
    addon.cardiomap_addon.headless.pipeline.export_object(ob, str(path))
    head = _header(path)
    assert "property int cardiomap_flag" in head and "property int cardiomap_segment" in head
    assert "property float cardiomap_depth" in head
    assert "property uchar red" in head                       # the active colour, as before
    V, F2, pd = core.read_mesh(str(path), return_point_data=True)
    np.testing.assert_allclose(V, V_world, atol=1e-5)         # world positions
    np.testing.assert_array_equal(F2, F)
    for name, values in want.items():
        assert pd[name].dtype.kind == values.dtype.kind, (name, pd[name].dtype)
        np.testing.assert_array_equal(pd[name], values)
    np.testing.assert_array_equal(pd["red"], 255)
    np.testing.assert_array_equal(pd["green"], 0)
    back = import_ply(path, "back")                          # Blender's importer reads them too
    read = addon.cardiomap_addon.blender.bridge.read_point_attribute
    for name, values in want.items():
        np.testing.assert_array_equal(read(back.data, name), values)


def test_blender_exporter_alone_would_write_floats(addon, tmp_path):
    """The reason for the add-on's writer: Blender's exporter turns INT attributes into float."""
    ob, _, _, _ = _mesh_with_attributes(addon)
    addon.cardiomap_addon.headless.pipeline.activate(ob)
    path = tmp_path / "blender.ply"
    assert bpy.ops.wm.ply_export(filepath=str(path), export_selected_objects=True,
                                 export_attributes=True, ascii_format=True) == {'FINISHED'}
    assert "property float cardiomap_flag" in _header(path)
