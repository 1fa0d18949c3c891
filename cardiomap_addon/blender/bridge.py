"""The one place where Blender data meets engine arrays: units, world transforms, attributes.

The engine works in millimetres in world space. Each mesh object has a length unit
(``Object.cardiomap.length_unit``: automatic from its size by default, see :func:`mesh_unit`).
``mesh_to_arrays`` reads an object's own mesh (modifiers ignored, so vertex indices are those
the user picked) into world-space mm;
``positions_from_mm`` and ``new_mesh_object`` go back. Arrays cross with ``foreach_get`` /
``foreach_set`` on contiguous float32 / int32 buffers.

Length properties (voxel size, hemisphere radius, margins, Reference Size, ...) hold
millimetres of the heart, whatever the scene's unit system and the mesh's unit: they have
Blender's camera-length unit (:data:`LENGTH_PROPERTY`), which Blender shows in mm and which
takes typed units for what they say ("1 mm" is 1, "0.1 cm" is 1, "0.001 m" is 1), independent
of the scene's unit scale. (Blender's scene-length subtype would show 1 mm of a mm heart in a
default scene as "1 m", and store a typed "1 mm" as 0.001.) They cross to the engine here only
(:func:`length_mm`, :func:`length_to_mm`, :func:`length_from_mm`); the mesh unit converts
positions, not these lengths.
"""

import bpy
import numpy as np

from ... import core

__all__ = ["mm_per_unit", "scene_mm_per_unit", "mesh_unit", "object_extent", "mesh_to_arrays",
           "vertex_positions", "triangles", "set_positions",
           "write_point_attribute", "read_point_attribute", "positions_from_mm",
           "reference_positions", "mesh_from_arrays", "length_to_mm", "length_from_mm",
           "length_mm", "set_length_mm", "typed_length_mm", "fill_lengths", "reference_size_mm",
           "REFERENCE_SIZE_MM", "LENGTH_PROPERTY"]


REFERENCE_SIZE_MM = 40.0   # default Reference Size: radius/height of the unit frame's results, mm

LENGTH_PROPERTY = {"subtype": 'DISTANCE_CAMERA', "unit": 'CAMERA'}
"""Keyword arguments of every length ``FloatProperty``: a value in mm, shown as "1.5 mm", typed
units converted (Blender's camera-length unit, which ignores the scene's unit scale)."""

_UNIT_MM = {"MILLIMETRE": 1.0, "CENTIMETRE": 10.0, "METRE": 1000.0}
_UNIT_NAME = {1.0: "mm", 10.0: "cm", 1000.0: "m"}


def scene_mm_per_unit(scene):
    """Millimetres in one Blender unit by the scene's settings (``Scene.cardiomap.units``)."""
    if scene.cardiomap.units == 'MILLIMETRE':
        return 1.0
    return float(scene.unit_settings.scale_length) * 1000.0


def object_extent(ob):
    """Largest side of ``ob``'s world-space bounding box, in Blender units (0 if empty)."""
    M = _matrix(ob)
    box = np.array([tuple(c) for c in ob.bound_box], dtype=np.float64) @ M[:3, :3].T + M[:3, 3]
    return float(np.ptp(box, axis=0).max()) if len(ob.data.vertices) else 0.0


def mesh_unit(ob, scene):
    """``(mm per unit, text)`` of mesh object ``ob``: its length unit (``Object.cardiomap.length_unit``).

    Automatic, from the size of ``ob`` (a heart is 20-300 mm across): the first of mm, m and cm
    that makes it heart-sized (20-300 units across -> mm, a PLY/OBJ/STL/VTK file in mm whatever
    the scene; 0.02-0.3 -> m; 2-30 -> cm), otherwise the scene's unit.  ``text`` says which,
    e.g. ``"mm (automatic: 94 units across)"``.
    """
    choice = ob.cardiomap.length_unit if ob is not None else 'SCENE'
    if choice in _UNIT_MM:
        mm = _UNIT_MM[choice]
        return mm, f"{_UNIT_NAME[mm]} (set)"
    sc = scene_mm_per_unit(scene)
    if choice == 'SCENE' or ob is None:
        return sc, f"{sc:g} mm (scene)"
    ext = object_extent(ob)
    lo, hi = core.constants.HEART_SIZE_MM
    for mm in (1.0, 1000.0, 10.0):
        if lo <= ext * mm <= hi:
            return mm, f"{_UNIT_NAME[mm]} (automatic: {ext:.3g} units across)"
    return sc, f"{sc:g} mm (scene; automatic: {ext:.3g} units across)"


def mm_per_unit(scene, ob=None):
    """Millimetres in one Blender unit: of mesh object ``ob`` (see :func:`mesh_unit`), else the scene's."""
    return mesh_unit(ob, scene)[0] if ob is not None else scene_mm_per_unit(scene)


def length_to_mm(value, _scene=None, _ob=None):
    """The mm of a length property's value (:data:`LENGTH_PROPERTY`: it holds mm for meshes of
    any unit in scenes of any unit; ``scene`` and ``ob`` are not needed).

    The float32 nearest (a property holds float32), i.e. exactly the number a length typed in mm
    was stored as: "1.5 mm" typed -> 1.5, "0.15 cm" -> 1.5.
    """
    return float(np.float32(float(value)))


def length_from_mm(mm, _scene=None, _ob=None):
    """mm -> what a length property holds (mm: :data:`LENGTH_PROPERTY`)."""
    return float(mm)


def typed_length_mm(text):
    """The mm that Blender stores when ``text`` (e.g. ``"1 mm"``, ``"0.1 cm"``, ``"2"``) is typed
    into a length property: Blender's own unit parser for :data:`LENGTH_PROPERTY`."""
    return float(bpy.utils.units.to_value('METRIC', LENGTH_PROPERTY["unit"], text))


def length_mm(owner, name, default_mm, scene, ob=None, zero_is_default=False):
    """mm of length property ``name`` of ``owner`` (a property group or ``Operator.properties``);
    ``default_mm`` (from ``core.constants``) while it is not
    set, or is 0 where ``zero_is_default``."""
    value = float(getattr(owner, name))
    if not owner.is_property_set(name) or (zero_is_default and value <= 0.0):
        return None if default_mm is None else float(default_mm)
    return length_to_mm(value, scene, ob)


def set_length_mm(owner, name, mm, scene, ob=None):
    """Set length property ``name`` of ``owner`` to ``mm`` millimetres."""
    setattr(owner, name, length_from_mm(mm, scene, ob))


def fill_lengths(owner, defaults_mm, scene, ob=None):
    """Set each length property of ``owner`` not set yet to its default (``{name: mm}``): an
    operator's dialog then shows its defaults."""
    for name, mm in defaults_mm.items():
        if not owner.is_property_set(name):
            set_length_mm(owner, name, mm, scene, ob)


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
    V *= mm_per_unit(scene, ob)
    return (V, triangles(me)) if faces else V


def positions_from_mm(V_mm, scene, like=None):
    """World-space mm -> Blender units (for an object with the identity transform), in the
    length unit of mesh object ``like`` (a result takes its source's unit), else the scene's."""
    return np.asarray(V_mm, dtype=np.float64) / mm_per_unit(scene, like)


def reference_size_mm(scene, like=None):
    """Reference Size in mm (of the result's source ``like``: a length in mm, whatever its unit)."""
    return length_mm(scene.cardiomap, "reference_size", REFERENCE_SIZE_MM, scene, like,
                     zero_is_default=True)


def reference_positions(coords, scene, like=None):
    """Reference coordinates (x, y, depth), dimensionless -> Blender units at Reference Size
    (in the length unit of mesh object ``like``, the result's source)."""
    size_mm = reference_size_mm(scene, like)
    return positions_from_mm(np.asarray(coords, dtype=np.float64) * size_mm, scene, like)


def set_positions(me, positions):
    """Overwrite the vertex positions of ``me`` with an (n, 3) array (Blender units)."""
    positions = np.ascontiguousarray(positions, dtype=np.float32).reshape(-1)
    if positions.size != 3 * len(me.vertices):
        raise ValueError(f"{positions.size // 3} positions for {len(me.vertices)} vertices")
    # through vertices.co, which tags the positions changed: written through the "position"
    # attribute, a copied mesh kept its source's bounds, and Blender culled it from renders and
    # views where the source's bounds were out of sight
    me.vertices.foreach_set("co", positions)
    me.update()


def mesh_from_arrays(name, positions, F):
    """A new mesh datablock from (n, 3) positions (Blender units) and (m, 3) triangles."""
    positions = np.ascontiguousarray(positions, dtype=np.float32).reshape(-1)
    F = np.ascontiguousarray(F, dtype=np.int32).reshape(-1)
    me = bpy.data.meshes.new(name)
    me.vertices.add(positions.size // 3)
    if positions.size:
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
