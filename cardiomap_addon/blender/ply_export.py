"""PLY export through the engine's writer (``core.write_mesh``): integer attributes stay integers.

Blender's own PLY exporter writes every point attribute as a ``float`` property, so
``cardiomap_flag`` (bits of ``core.constants.FLAG_*``), ``cardiomap_segment`` and
``cardiomap_layer`` would come back as floats. Here each point attribute keeps its type
(Blender INT -> PLY ``int``, FLOAT -> ``float``), the active colour attribute is written as the
usual ``red green blue alpha`` uchar properties (sRGB, as Blender's exporter does), and the
coordinates are the object's world positions in Blender units (what Blender's exporter writes
with its default axes and scale).
"""

import bpy
import numpy as np

from ...core import write_mesh
from . import bridge

__all__ = ["point_attributes", "colour_columns", "write_ply"]

_COLOUR_NAMES = ("red", "green", "blue", "alpha")


def point_attributes(me):
    """{name: (n,) array} of the user's point attributes of ``me`` (FLOAT as float32, INT as
    int32); Blender's internal (``.name``) attributes and ``position`` left out."""
    out = {}
    for attr in me.attributes:
        if (attr.domain == 'POINT' and attr.data_type in ('FLOAT', 'INT')
                and not attr.name.startswith(".") and attr.name != "position"):
            out[attr.name] = bridge.read_point_attribute(me, attr.name)
    return out


def colour_columns(me):
    """``{"red": .., "green": .., "blue": .., "alpha": ..}`` (n,) uint8 of the active point colour
    attribute of ``me`` in sRGB, or {} when it has none on the point domain."""
    col = me.color_attributes.active_color
    if col is None or col.domain != 'POINT' or len(col.data) != len(me.vertices):
        return {}
    rgba = np.empty(len(col.data) * 4, dtype=np.float32)
    col.data.foreach_get("color_srgb", rgba)
    rgba = np.round(np.clip(rgba.reshape(-1, 4), 0.0, 1.0) * 255.0).astype(np.uint8)
    return dict(zip(_COLOUR_NAMES, rgba.T))


def write_ply(ob, path, binary=True):
    """Write mesh object ``ob`` to ``path`` (.ply): world positions (Blender units), triangles,
    its point attributes with their own types and its colours. Raises ``core.InputError`` when
    the file cannot be written (the message names it)."""
    bpy.context.view_layer.update()          # a location just set is in matrix_world
    me = ob.data
    M = np.array(ob.matrix_world, dtype=np.float64)
    V = bridge.vertex_positions(me).astype(np.float64) @ M[:3, :3].T + M[:3, 3]
    data = point_attributes(me)
    clash = sorted(set(data) & set(_COLOUR_NAMES))
    data.update({} if clash else colour_columns(me))   # an attribute named "red" wins
    write_mesh(path, V, bridge.triangles(me), point_data=data, binary=binary)


