"""The one place where Blender data meets engine arrays: units, world transforms, attributes.

The engine works in millimetres in world space. ``mesh_to_arrays`` reads an object's own mesh
(modifiers ignored, so vertex indices are those the user picked) into world-space mm;
``positions_from_mm`` and ``new_mesh_object`` go back. Arrays cross with ``foreach_get`` /
``foreach_set`` on contiguous float32 / int32 buffers.
"""

import bpy
import numpy as np

__all__ = ["mm_per_unit", "mesh_to_arrays", "vertex_positions", "triangles", "set_positions",
           "write_point_attribute", "read_point_attribute", "positions_from_mm",
           "reference_positions", "mesh_from_arrays"]


def mm_per_unit(scene):
    """Millimetres in one Blender unit for ``scene`` (``Scene.cardiomap.units``)."""
    if scene.cardiomap.units == 'MILLIMETRE':
        return 1.0
    return float(scene.unit_settings.scale_length) * 1000.0


def vertex_positions(me):
    """Local vertex positions of mesh ``me`` as an (n, 3) float32 array (Blender units)."""
    co = np.empty(len(me.vertices) * 3, dtype=np.float32)
    position = me.attributes.get("position")   # absent while the mesh is in Edit Mode
    if position is not None:
        position.data.foreach_get("vector", co)
    else:
        me.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def triangles(me):
    """(m, 3) int64 vertex indices of the triangulated faces of ``me`` (loose edges ignored)."""
    me.calc_loop_triangles()
    tri = np.empty(len(me.loop_triangles) * 3, dtype=np.int32)
    me.loop_triangles.foreach_get("vertices", tri)
    return tri.reshape(-1, 3).astype(np.int64)


def _matrix(ob):
    return np.array(ob.matrix_world, dtype=np.float64)


def mesh_to_arrays(ob, scene, faces=True):
    """World-space vertices in mm (and triangles) of mesh object ``ob``.

    Returns
    -------
    V : (n, 3) float64, mm
        In ``ob``'s vertex order (landmark indices refer to it).
    F : (m, 3) int64
        Triangles (quads and n-gons split by Blender), only if ``faces``.
    """
    if ob.mode == 'EDIT':
        ob.update_from_editmode()
    me = ob.data
    M = _matrix(ob)
    V = vertex_positions(me).astype(np.float64) @ M[:3, :3].T + M[:3, 3]
    V *= mm_per_unit(scene)
    return (V, triangles(me)) if faces else V


def positions_from_mm(V_mm, scene):
    """World-space mm -> Blender units (for an object with the identity transform)."""
    return np.asarray(V_mm, dtype=np.float64) / mm_per_unit(scene)


def reference_positions(coords, scene):
    """Reference coordinates (x, y, depth), dimensionless -> Blender units at Reference Size."""
    size_mm = float(scene.cardiomap.reference_size)
    return positions_from_mm(np.asarray(coords, dtype=np.float64) * size_mm, scene)


def set_positions(me, positions):
    """Overwrite the vertex positions of ``me`` with an (n, 3) array (Blender units)."""
    positions = np.ascontiguousarray(positions, dtype=np.float32).reshape(-1)
    if positions.size != 3 * len(me.vertices):
        raise ValueError(f"{positions.size // 3} positions for {len(me.vertices)} vertices")
    me.attributes["position"].data.foreach_set("vector", positions)
    me.update()


def mesh_from_arrays(name, positions, F):
    """A new mesh datablock from (n, 3) positions (Blender units) and (m, 3) triangles."""
    positions = np.ascontiguousarray(positions, dtype=np.float32).reshape(-1)
    F = np.ascontiguousarray(F, dtype=np.int32).reshape(-1)
    me = bpy.data.meshes.new(name)
    me.vertices.add(positions.size // 3)
    me.attributes["position"].data.foreach_set("vector", positions)
    me.loops.add(F.size)
    me.loops.foreach_set("vertex_index", F)
    me.polygons.add(F.size // 3)
    me.polygons.foreach_set("loop_start", np.arange(0, F.size, 3, dtype=np.int32))
    me.update(calc_edges=True)
    me.validate()
    return me


_ATTR = {  # numpy kind -> (Blender attribute type, foreach key, buffer dtype)
    "f": ("FLOAT", "value", np.float32),
    "i": ("INT", "value", np.int32),
    "u": ("INT", "value", np.int32),
}


def write_point_attribute(me, name, values):
    """Write ``values`` (one per vertex) as point attribute ``name`` of ``me`` (replacing it).

    Raises ValueError if the length does not match the number of vertices.
    """
    values = np.asarray(values)
    if values.ndim != 1 or len(values) != len(me.vertices):
        raise ValueError(f"attribute {name!r}: {values.shape} values for the point domain "
                         f"of {len(me.vertices)} vertices")
    attr_type, key, dtype = _ATTR[values.dtype.kind]
    old = me.attributes.get(name)
    if old is not None:
        me.attributes.remove(old)
    attr = me.attributes.new(name, attr_type, 'POINT')
    attr.data.foreach_set(key, np.ascontiguousarray(values, dtype=dtype))
    return attr


def read_point_attribute(me, name):
    """A point attribute of ``me`` as a numpy array (float32 or int32)."""
    attr = me.attributes[name]
    dtype = np.int32 if attr.data_type == 'INT' else np.float32
    out = np.empty(len(attr.data), dtype=dtype)
    attr.data.foreach_get("value", out)
    return out


CLASSES = []
