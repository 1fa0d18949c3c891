"""Node trees built for the user: the segment and atlas materials, the Geometry Nodes example.

Every colour here comes from an attribute of the mesh through an Attribute node (Cycles and
EEVEE; Workbench shows the same colour attribute with *Color > Attribute*):

- *CardioMap Segments*: ``cardiomap_segment_color`` (face corners, each face in the colour of
  its most frequent ``cardiomap_segment``, written by Label Segments);
- *CardioMap Atlas*: ``cardiomap_atlas_color`` (the engine's colour of each atlas cell).

:func:`show_segments` gives a mesh the segment material without taking the user's away: a mesh
with no material (or only CardioMap's own, e.g. a result's *CardioMap Depth*) gets it on all
faces; a mesh with the user's materials keeps them on their faces and gets the segment material
as one more slot (assign it, or use the Geometry Nodes example).

:func:`depth_node_group` is the Geometry Nodes example *CardioMap Depth*: each cleanly mapped
point (``cardiomap_flag`` = ``FLAG_OK``, 0) moves along its normal by ``cardiomap_depth`` x
*Offset at d = 1* (trabeculae deeper in the wall grow thicker), and every face gets the group's
*Material* input (set on the evaluated mesh only: the object's own materials stay as they are).
"""

import bpy

from ...core.constants import FLAG_OK
from .results import MATERIAL, node_material

__all__ = ["SEGMENT_MATERIAL", "SEGMENT_COLOR", "ATLAS_MATERIAL", "ATLAS_COLOR", "DEPTH_GROUP",
           "DEPTH_OFFSET", "DEPTH_MATERIAL_INPUT", "segment_material", "atlas_material",
           "show_segments", "depth_node_group", "set_modifier_input"]

SEGMENT_MATERIAL = "CardioMap Segments"
SEGMENT_COLOR = "cardiomap_segment_color"
ATLAS_MATERIAL = "CardioMap Atlas"
ATLAS_COLOR = "cardiomap_atlas_color"
DEPTH_GROUP = "CardioMap Depth"
DEPTH_OFFSET = "Offset at d = 1"
DEPTH_MATERIAL_INPUT = "Material"


def _attribute_material(name, attribute):
    """A matte material whose Base Color is the colour attribute ``attribute`` (created once)."""
    mat = bpy.data.materials.get(name)
    if mat is not None:
        return mat
    mat, bsdf = node_material(name)
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_type = 'GEOMETRY'
    attr.attribute_name = attribute
    attr.location = (-400, 300)
    links.new(attr.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 1.0          # matte: the colours read as they are
    if "Specular IOR Level" in bsdf.inputs:
        bsdf.inputs["Specular IOR Level"].default_value = 0.0
    return mat


def segment_material():
    """The material showing ``cardiomap_segment_color`` (created once)."""
    return _attribute_material(SEGMENT_MATERIAL, SEGMENT_COLOR)


def atlas_material():
    """The material showing ``cardiomap_atlas_color`` (created once)."""
    return _attribute_material(ATLAS_MATERIAL, ATLAS_COLOR)


def show_segments(me):
    """Give mesh ``me`` the segment material, keeping the user's: -> "assigned" when it had no
    material but CardioMap's own (a result's *CardioMap Depth*; now the segments on all faces),
    "added" when the user's stay on their faces and the segment material became one more slot,
    "present" when it already was one of its slots next to the user's."""
    mat = segment_material()
    own = {mat, bpy.data.materials.get(MATERIAL)}
    if not any(m is not None and m not in own for m in me.materials):
        me.materials.clear()
        me.materials.append(mat)
        return "assigned"
    if mat.name in me.materials:
        return "present"
    me.materials.append(mat)
    return "added"


def _socket(ng, name, kind, description, **values):
    sock = ng.interface.new_socket(name=name, in_out='INPUT', socket_type=kind)
    sock.description = description
    for key, value in values.items():
        setattr(sock, key, value)
    return sock


def depth_node_group():
    """The Geometry Nodes group *CardioMap Depth* (made once; see the module docstring)."""
    ng = bpy.data.node_groups.get(DEPTH_GROUP)
    if ng is not None and ng.bl_idname == 'GeometryNodeTree':
        return ng
    ng = bpy.data.node_groups.new(DEPTH_GROUP, 'GeometryNodeTree')
    if hasattr(ng, "is_modifier"):                       # listed under Add Modifier (4.x, 5.x)
        ng.is_modifier = True
    _socket(ng, "Geometry", 'NodeSocketGeometry', "A mesh mapped by CardioMap")
    _socket(ng, DEPTH_OFFSET, 'NodeSocketFloat',
            "How far a point at depth d = 1 moves along its normal (scene units); a point at "
            "depth d moves d times this", default_value=0.0, min_value=-1e6, max_value=1e6)
    _socket(ng, DEPTH_MATERIAL_INPUT, 'NodeSocketMaterial',
            "The material every face of the result shows (CardioMap Depth or CardioMap Segments)")
    ng.interface.new_socket(name="Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    n, link = ng.nodes, ng.links.new
    gin, gout = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    depth = n.new("GeometryNodeInputNamedAttribute")
    depth.data_type = 'FLOAT'
    depth.inputs["Name"].default_value = "cardiomap_depth"
    flag = n.new("GeometryNodeInputNamedAttribute")
    flag.data_type = 'INT'
    flag.inputs["Name"].default_value = "cardiomap_flag"
    clean = n.new("ShaderNodeMath")                      # flag == FLAG_OK (integers: within 0.5)
    clean.operation = 'COMPARE'
    clean.inputs[1].default_value, clean.inputs[2].default_value = float(FLAG_OK), 0.5
    amount = n.new("ShaderNodeMath")
    amount.operation = 'MULTIPLY'
    normal = n.new("GeometryNodeInputNormal")
    offset = n.new("ShaderNodeVectorMath")
    offset.operation = 'SCALE'
    move = n.new("GeometryNodeSetPosition")
    paint = n.new("GeometryNodeSetMaterial")
    link(flag.outputs["Attribute"], clean.inputs[0])
    link(depth.outputs["Attribute"], amount.inputs[0])
    link(gin.outputs[DEPTH_OFFSET], amount.inputs[1])
    link(normal.outputs["Normal"], offset.inputs[0])
    link(amount.outputs["Value"], offset.inputs["Scale"])
    link(gin.outputs["Geometry"], move.inputs["Geometry"])
    link(clean.outputs["Value"], move.inputs["Selection"])
    link(offset.outputs["Vector"], move.inputs["Offset"])
    link(move.outputs["Geometry"], paint.inputs["Geometry"])
    link(gin.outputs[DEPTH_MATERIAL_INPUT], paint.inputs["Material"])
    link(paint.outputs["Geometry"], gout.inputs["Geometry"])
    for node, x, y in ((gin, -900, 0), (depth, -700, -250), (flag, -700, 250), (clean, -500, 250),
                       (amount, -500, -250), (normal, -500, -50), (offset, -300, -150),
                       (move, -100, 0), (paint, 100, 0), (gout, 300, 0)):
        node.location = (x, y)
    return ng


def set_modifier_input(mod, name, value):
    """Set input ``name`` of Geometry Nodes modifier ``mod`` (its interface socket's identifier)."""
    sock = next(item for item in mod.node_group.interface.items_tree
                if item.item_type == 'SOCKET' and item.in_out == 'INPUT' and item.name == name)
    mod[sock.identifier] = value
