"""New result objects: the "CardioMap" collection, their attributes and the depth material.

Every result is a new object (the inputs are never modified) in the "CardioMap" collection,
with point attributes ``cardiomap_x``, ``cardiomap_y``, ``cardiomap_depth`` (reference
coordinates) and ``cardiomap_flag`` (0 = mapped cleanly, else ``core.constants.FLAG_*`` bits),
and a material colouring ``cardiomap_depth`` through an Attribute node and a colour ramp
(Cycles and EEVEE; Workbench shows it with Color = Attribute via ``cardiomap_depth_color``).

A new result becomes the active and only selected object. Results in reference units (flat,
reference, hemisphere) are placed beside their source: the offset is the object's location,
so the mesh data stays in reference units.

Segment Measures keeps its table on the detailed mesh (the ID property ``cardiomap_measures``,
JSON, its columns ``COLUMNS``); :func:`stored_measures` reads it back.
"""

import json

import bpy
import numpy as np

from . import bridge
from .selection import activate

__all__ = ["COLLECTION", "MATERIAL", "ATTRIBUTES", "result_collection", "depth_material",
           "node_material", "new_result_object", "add_object", "world_bounds", "place_beside",
           "GAP_FRACTION", "COLUMNS", "MEASURES_KEY", "stored_measures", "ATLAS_LEGEND"]

GAP_FRACTION = 0.25      # space between a result placed beside its source and the source (x its size)

COLLECTION = "CardioMap"
MATERIAL = "CardioMap Depth"
ATTRIBUTES = ("cardiomap_x", "cardiomap_y", "cardiomap_depth", "cardiomap_flag")
DEPTH_COLOR = "cardiomap_depth_color"
_RAMP = ((0.0, (0.85, 0.15, 0.10, 1.0)), (0.5, (0.95, 0.85, 0.35, 1.0)),
         (1.0, (0.10, 0.25, 0.80, 1.0)))   # wall (d = 0) red -> hemisphere (d = 1) blue


def result_collection(context):
    """The "CardioMap" collection of the scene (created and linked if missing)."""
    coll = bpy.data.collections.get(COLLECTION)
    if coll is None:
        coll = bpy.data.collections.new(COLLECTION)
    if coll.name not in context.scene.collection.children:
        context.scene.collection.children.link(coll)
    return coll


def node_material(name):
    """A new node material ``name`` (nodes on in every version) and its Principled BSDF node."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):   # always on (and deprecated) from Blender 5.0
        mat.use_nodes = True
    return mat, next(n for n in mat.node_tree.nodes if n.type == 'BSDF_PRINCIPLED')


def depth_material():
    """The material rendering ``cardiomap_depth`` as a colour ramp (created once)."""
    mat = bpy.data.materials.get(MATERIAL)
    if mat is not None:
        return mat
    mat, bsdf = node_material(MATERIAL)
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_type = 'GEOMETRY'
    attr.attribute_name = "cardiomap_depth"
    attr.location = (-600, 300)
    ramp = nodes.new("ShaderNodeValToRGB")
    ramp.location = (-350, 300)
    elements = ramp.color_ramp.elements
    elements[0].position, elements[0].color = _RAMP[0]
    elements[1].position, elements[1].color = _RAMP[-1]
    for pos, color in _RAMP[1:-1]:
        elements.new(pos).color = color
    links.new(attr.outputs["Fac"], ramp.inputs["Fac"])
    links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    mat.diffuse_color = _RAMP[1][1]
    return mat


def _depth_colors(depth):
    """Per-vertex RGBA of the material's ramp (for Workbench's attribute colouring)."""
    pos = np.array([p for p, _ in _RAMP])
    cols = np.array([c for _, c in _RAMP])
    d = np.nan_to_num(np.clip(depth, 0.0, 1.0), nan=0.0)
    return np.stack([np.interp(d, pos, cols[:, k]) for k in range(4)], axis=1)


def world_bounds(V):
    """(lo, hi) corners of the finite points of V (n, 3), or None if there are none."""
    V = np.asarray(V, dtype=np.float64)
    V = V[np.all(np.isfinite(V), axis=1)]
    return (V.min(axis=0), V.max(axis=0)) if len(V) else None


def place_beside(ob, source_bounds):
    """Put ``ob`` (identity rotation/scale) on the +X side of ``source_bounds`` (lo, hi, units).

    Centred on the source in Y and Z, a gap of ``GAP_FRACTION`` x the source's size between.
    """
    own = world_bounds(bridge.vertex_positions(ob.data))
    if own is None or source_bounds is None:
        return
    (slo, shi), (olo, ohi) = source_bounds, own
    gap = GAP_FRACTION * float(np.max(shi - slo))
    shift = (slo + shi) / 2 - (olo + ohi) / 2          # centred on the source ...
    shift[0] = shi[0] + gap - olo[0]                   # ... and beside it along +X
    ob.location = tuple(float(c) for c in shift)


def add_object(context, name, mesh):
    """A new object for ``mesh`` in the CardioMap collection, made the active and only selected."""
    ob = bpy.data.objects.new(name, mesh)
    result_collection(context).objects.link(ob)
    activate(context, ob)
    return ob


def new_result_object(context, name, mesh, kind, source, coords, flags, beside=None):
    """Add a result object for ``mesh`` (selected, active) with the reference attributes.

    ``coords`` (n, 3): reference x, y, depth of each vertex; ``flags`` (n,) int; ``beside``:
    world bounds (lo, hi) in Blender units of the source to place the result next to, or None
    to leave it where its vertices are.
    """
    coords = np.asarray(coords)
    for attr_name, values in zip(ATTRIBUTES[:3], coords.T):
        bridge.write_point_attribute(mesh, attr_name, values.astype(np.float32))
    bridge.write_point_attribute(mesh, "cardiomap_flag", np.asarray(flags).astype(np.int32))
    col = mesh.color_attributes.get(DEPTH_COLOR) or mesh.color_attributes.new(
        DEPTH_COLOR, 'FLOAT_COLOR', 'POINT')
    col.data.foreach_set("color", _depth_colors(coords[:, 2]).astype(np.float32).ravel())
    mesh.materials.clear()
    mesh.materials.append(depth_material())
    ob = add_object(context, name, mesh)
    ob.cardiomap.result = kind
    ob.cardiomap.source = source
    if beside is not None:
        place_beside(ob, beside)
    return ob


ATLAS_LEGEND = "cardiomap_atlas_legend"      # ID property of an imported atlas mesh: its legend
MEASURES_KEY = "cardiomap_measures"          # ID property: JSON rows of the last measures
COLUMNS = [("vertices", "Vertices", "Vertex count of M", ""),      # (key, label, description, units)
           ("area_mm2", "Area", "Surface area of M", "mm²"),
           ("volume_mm3", "Volume", "Trabeculated volume (closed M)", "mm³"),
           ("depth_mean", "Mean Depth", "Mean depth d of M's vertices", "d"),
           ("depth_p95", "Depth p95", "95th percentile of d (trabecular extent)", "d"),
           ("fractal_dimension", "Fractal Dimension", "3-D box-counting dimension of M", "")]


def stored_measures(ob):
    """The last Segment Measures of ``ob`` (dict with path, box_sizes, rows) or None."""
    raw = ob.get(MEASURES_KEY) if ob is not None else None
    return json.loads(raw) if raw else None
