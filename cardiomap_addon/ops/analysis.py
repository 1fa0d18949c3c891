"""Analysis in the reference frame: label segments and layers, per-segment measures, bull's-eye.

- *Label Segments* (on S, on M, or on any result): integer point attributes
  ``cardiomap_segment`` (AHA 1..17 on an LV, RV regions 1..6 on an RV) and ``cardiomap_layer``
  (transmural band of depth, 1 at S), a face-corner colour attribute ``cardiomap_segment_color``
  (each face in the colour of its most frequent segment, so boundaries stay crisp) and the
  material *CardioMap Segments* showing it, so a render shows the segments on the heart, on the
  flat disk and in the cylinder.  S is labelled from its flat map, M through the forward map,
  a result from its stored ``cardiomap_x`` / ``_y`` / ``_depth``.
- *Segment Measures* (on M): the per-segment and per-layer table of ``core.segment_measures``
  written as ``<M>_<partition>_segments.csv`` next to the saved .blend or into the Analysis
  Folder (never the extension's user folder) and shown in the panel as an aligned table.
- *Bull's-eye PNG* (on M, LV or RV): one column of that table as a bull's-eye picture, drawn by
  the engine with numpy (no matplotlib in Blender), the sector rule written under it; loaded
  as the packed image ``<M> <partition> <column>`` and shown in the Image Editors.

The settings they read (``Scene.cardiomap_analysis``) are in ``ui.props``, the Analysis panel
in ``ui.panels``, the stored table's columns in ``blender.results``.
"""

import json
import os

import bpy
import numpy as np
from bpy.props import FloatProperty

from ...core import (
    InputError,
    analysis,
    bullseye,
    flat_map,
    frame_partition,
    layers,
    rv_partition,
    segment_measures,
)
from ..blender import bridge, nodes, results
from ..blender.images import load_image
from ..blender.nodes import SEGMENT_COLOR
from ..blender.results import COLUMNS, MEASURES_KEY, stored_measures
from ..blender.selection import labelable
from ..jobs import worker
from ..jobs.frame_requests import frame_request
from ..jobs.poll import poll, why_not

__all__ = ["CLASSES"]

def _settings(context):
    return context.scene.cardiomap_analysis


def _output_dir(context):
    """The folder of tables and pictures (created). InputError naming the panel's Folder field
    when it is a file or cannot be created or written."""
    d = bpy.path.abspath(_settings(context).directory) if _settings(context).directory else ""
    if not d and not bpy.data.filepath:
        raise InputError("this .blend file is not saved, so there is no folder next to it for the "
                         "tables and pictures: save the file (File > Save) or choose an Analysis "
                         "Folder in the CardioMap Analysis panel")
    try:
        if not d:
            d = bpy.path.abspath("//")
        if os.path.exists(d) and not os.path.isdir(d):
            raise NotADirectoryError(0, "it is a file, not a folder")
        os.makedirs(d, exist_ok=True)
        if not os.access(d, os.W_OK | os.X_OK):
            raise PermissionError(0, "not writable")
    except OSError as exc:
        raise InputError(_folder_error(d, exc)) from None
    return d


def _folder_error(folder, exc):
    return (f"cannot write to the analysis folder {folder} ({exc.strerror or exc}): change "
            "Analysis Folder in the CardioMap Analysis panel")


def _write_atomically(path, write):
    """``write(tmp)`` then rename to ``path``: a failed write (full disk, read-only folder)
    leaves no half file. InputError naming the Folder field."""
    stem, ext = os.path.splitext(path)
    tmp = f"{stem}.partial{ext}"
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise InputError(_folder_error(os.path.dirname(path), exc)) from None


IMAGE_RULE = "cardiomap_sector_rule"       # image ID property: the sector rule of the picture


def partition_key(ventricle, sectors):
    """The partition as it appears in file and image names: AHA-landmarks, AHA-equal or RV-6."""
    return "RV-6" if ventricle == "RV" else f"AHA-{sectors}"


def sector_rule(ventricle, sectors):
    """One line stating how the regions were cut (written under the bull's-eye)."""
    if ventricle == "RV":
        p = rv_partition()
        return (f"RV regions: apical within {p.apical_radius:g} of the apex, septal = first "
                f"{100 * p.septal_fraction:g}% from the septal edge")
    if sectors == "equal":
        return "AHA sectors: six equal 60° sectors from the mid septum"
    return "AHA sectors: landmark rule (septal segments between the RV insertions)"


def _surface_of(context, ob):
    """The bounding surface whose frame labels ``ob`` (S itself, M's surface, a result's source)."""
    s = ob.cardiomap
    if s.role == 'SURFACE' and s.result == 'NONE':
        return ob
    if s.role == 'DETAILED' and s.result == 'NONE':
        if s.surface is None:
            raise InputError(f"{ob.name}: choose the bounding surface it lies in (CardioMap panel, Surface)")
        return s.surface
    if s.result != 'NONE':
        src = bpy.data.objects.get(s.source)
        if src is None:
            raise InputError(f"{ob.name} is a result of {s.source!r}, which is no longer in the file")
        return _surface_of(context, src)
    raise InputError(f"{ob.name}: set its CardioMap role (Bounding Surface or Detailed Mesh) first")


def _request(context):
    """(active object, FrameRequest of its surface, sectors, layer bands); main thread."""
    ob = context.active_object
    st = _settings(context)
    return ob, frame_request(context, _surface_of(context, ob)), st.sectors, int(st.layer_bands)


def _face_labels(me, seg):
    """Per face corner, the most frequent vertex label of its face (crisp segment colours)."""
    n_loops = len(me.loops)
    verts = np.empty(n_loops, np.int32)
    me.loops.foreach_get("vertex_index", verts)
    total = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("loop_total", total)
    poly = np.repeat(np.arange(len(total)), total)
    k = int(seg.max()) + 1
    keys, counts = np.unique(poly.astype(np.int64) * k + seg[verts], return_counts=True)
    order = np.lexsort((-counts, keys // k))             # per face: the largest count first
    first = np.ones(len(order), bool)
    first[1:] = (keys[order] // k)[1:] != (keys[order] // k)[:-1]
    face = np.zeros(len(total), np.int64)
    face[keys[order][first] // k] = keys[order][first] % k
    return face[poly]


def _write_labels(ob, seg, lay):
    me = ob.data
    if len(seg) != len(me.vertices) or len(lay) != len(me.vertices):
        raise InputError(f"{ob.name} changed while it was being labelled: press Label Segments "
                         "again")
    corner = _face_labels(me, seg)                 # everything computed before anything is written
    rgba = np.column_stack([analysis.colormap(corner, 0, 0, "segments"), np.ones(len(corner))])
    bridge.write_point_attribute(me, "cardiomap_segment", seg.astype(np.int32))
    bridge.write_point_attribute(me, "cardiomap_layer", lay.astype(np.int32))
    old = me.color_attributes.get(SEGMENT_COLOR)
    if old is not None:
        me.color_attributes.remove(old)
    col = me.color_attributes.new(SEGMENT_COLOR, 'FLOAT_COLOR', 'CORNER')
    col.data.foreach_set("color", rgba.astype(np.float32).ravel())
    me.color_attributes.active_color = col          # what Solid view's Color > Attribute shows
    return nodes.show_segments(me)


DEPTH_OFFSET_SHARE = 0.02     # Add Depth Geometry Nodes: offset at d = 1 / the mesh's size (a look)

MATERIAL_NOTE = {
    "assigned": "it shows the CardioMap Segments material",
    "present": "its CardioMap Segments material shows them where it is assigned",
    "added": "its own materials are kept; CardioMap Segments was added as one more material slot "
             "(assign it, or see them with Solid shading, Color: Attribute, or Add Depth Geometry "
             "Nodes with Material CardioMap Segments)",
}


def _polllabelable(cls, context):
    """Poll of the operators that work on a surface, a detailed mesh or a result (idle only)."""
    reason = why_not(context, idle=True)
    if not reason and not labelable(context.active_object):
        reason = "Select a bounding surface, a detailed mesh or a CardioMap result"
    return poll(cls, context, reason)


class CARDIOMAP_OT_label_segments(worker.JobOperator, bpy.types.Operator):
    """Label each vertex with its segment (AHA 17 on an LV, 6 regions on an RV) and layer"""

    bl_idname = "cardiomap.label_segments"
    bl_label = "Label Segments"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return _polllabelable(cls, context)

    def prepare(self, context):
        ob = context.active_object
        if len(ob.data.vertices) == 0:
            raise InputError(f"{ob.name} has no vertices: there is nothing to label; select the "
                             "mesh to label")
        ob, req, sectors, bands = _request(context)
        s = ob.cardiomap
        me = ob.data
        if s.result != 'NONE':
            missing = [n for n in ("cardiomap_x", "cardiomap_y", "cardiomap_depth") if n not in me.attributes]
            if missing:
                raise InputError(f"{ob.name} has no {', '.join(missing)}: map it again")
            coords = np.column_stack([bridge.read_point_attribute(me, n).astype(np.float64)
                                      for n in ("cardiomap_x", "cardiomap_y", "cardiomap_depth")])
            points = None
        elif s.role == 'SURFACE':
            coords, points = None, None
        else:
            coords, points = None, bridge.mesh_to_arrays(ob, context.scene, faces=False)
        name, n = ob.name, len(me.vertices)

        def compute(progress):
            frame, _ = req.get(worker.span(progress, 0.0, 0.3))
            part = frame_partition(frame, sectors)
            c = coords
            if c is None and points is None:
                if len(frame.vertices) != n:
                    raise InputError(f"{name} changed since its frame was built: build it again")
                c = np.column_stack([frame.surface_uv, np.zeros(n)])
            elif c is None:
                c = frame.forward(points, return_flags=True, progress=worker.span(progress, 0.3, 1.0))[0]
            return part.labels(c), layers(c[:, 2], bands), part.names

        def finish(context, result):
            seg, lay, names = result
            target = bpy.data.objects.get(name)
            if target is None:
                raise InputError(f"{name} was removed while it was being labelled")
            shown = _write_labels(target, seg, lay)
            target["cardiomap_segments"] = json.dumps({str(k): v for k, v in names.items()})
            found = len(set(seg.tolist()) - {0})
            self.report({'INFO'}, f"{name}: {found} of {len(names)} segments and "
                                  f"{len(set(lay.tolist()) - {0})} layers labelled; "
                                  f"{MATERIAL_NOTE[shown]}")
            return {'FINISHED'}

        return worker.Job(compute, finish, f"{self.bl_label}: {name}")


class CARDIOMAP_OT_segment_measures(worker.JobOperator, bpy.types.Operator):
    """Measure the detailed mesh per segment and layer and write a CSV table (see the panel)"""

    bl_idname = "cardiomap.segment_measures"
    bl_label = "Segment Measures"
    bl_options = {'REGISTER'}

    @classmethod
    def poll(cls, context):
        reason = why_not(context, role='DETAILED', idle=True)
        if not reason and context.active_object.cardiomap.surface is None:
            reason = "Choose the bounding surface of this detailed mesh (CardioMap panel, Surface)"
        return poll(cls, context, reason)

    def prepare(self, context):
        ob, req, sectors, bands = _request(context)
        V, F = bridge.mesh_to_arrays(ob, context.scene)
        folder = _output_dir(context)
        name = ob.name

        def compute(progress):
            frame, _ = req.get(worker.span(progress, 0.0, 0.3))
            table = segment_measures(frame, V, F, frame_partition(frame, sectors), bands,
                                     progress=worker.span(progress, 0.3, 1.0))
            key = partition_key(frame.ventricle, sectors)
            path = os.path.join(folder, f"{bpy.path.clean_name(name)}_{key}_segments.csv")
            _write_atomically(path, table.to_csv)
            return table, path, frame.ventricle

        def finish(context, result):
            table, path, ventricle = result
            target = bpy.data.objects.get(name)
            if target is None:
                raise InputError(f"{name} was removed while it was being measured")
            target[MEASURES_KEY] = json.dumps({"path": path, "box_sizes": table.box_sizes,
                                               "rows": table.rows, "ventricle": ventricle,
                                               "sectors": sectors})
            self.report({'INFO'}, f"{name}: measures of {len(table.rows)} regions written to {path}")
            for note in table.notes:
                self.report({'WARNING'}, note)
            return {'FINISHED'}

        return worker.Job(compute, finish, f"{self.bl_label}: {name}")


class CARDIOMAP_OT_bullseye(bpy.types.Operator):
    """Write the bull's-eye plot (PNG) of one per-segment measure of the detailed mesh and load it
    as a packed image (shown in an Image Editor)"""

    bl_idname = "cardiomap.bullseye"
    bl_label = "Bull's-eye PNG"
    bl_options = {'REGISTER'}

    @classmethod
    def poll(cls, context):
        if stored_measures(context.active_object) is None:
            cls.poll_message_set("Press Segment Measures first")
            return False
        return True

    def execute(self, context):
        ob = context.active_object
        data = stored_measures(ob)
        st = _settings(context)
        label, units = next((c[1], c[3]) for c in COLUMNS if c[0] == st.column)
        rows = [r for r in data["rows"] if r["layer"] == 0]
        # tables written before the ventricle was stored: an LV with the landmark rule
        ventricle, sectors = data.get("ventricle", "LV"), data.get("sectors", "landmarks")
        expected = 6 if ventricle == "RV" else 17
        if len(rows) != expected:
            self.report({'ERROR'}, f"{ob.name}: the {ventricle} bull's-eye shows {expected} regions; "
                                   f"this table has {len(rows)} (see its CSV): press Segment "
                                   "Measures again")
            return {'CANCELLED'}
        values = {r["segment"]: float(r[st.column]) for r in rows}
        key = partition_key(ventricle, sectors)
        rule = sector_rule(ventricle, sectors)
        part = rv_partition() if ventricle == "RV" else None
        try:
            path = os.path.join(_output_dir(context),
                                f"{bpy.path.clean_name(ob.name)}_{key}_{st.column}.png")
            _write_atomically(path, lambda tmp: bullseye(
                values, tmp, title=f"{ob.name}: {label}" + (f" ({units})" if units else ""),
                units=units, partition=part, caption=rule))
        except InputError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        ob["cardiomap_bullseye"] = path
        img, shown = load_image(context, path, f"{ob.name} {key} {st.column}", {IMAGE_RULE: rule})
        where = "shown in the Image Editor" if shown else "open an Image Editor to see it"
        self.report({'INFO'}, f"Wrote {path}; image {img.name!r} packed in the .blend ({where})")
        return {'FINISHED'}


class CARDIOMAP_OT_flat_map(worker.JobOperator, bpy.types.Operator):
    """Draw the bounding surface's flat map with its segments (PNG) and load it as a packed image
    (shown in an Image Editor)"""

    bl_idname = "cardiomap.flat_map"
    bl_label = "Flat Map PNG"
    bl_options = {'REGISTER'}

    @classmethod
    def poll(cls, context):
        return _polllabelable(cls, context)

    def prepare(self, context):
        ob, req, sectors, _bands = _request(context)
        surface = _surface_of(context, ob).name
        folder = _output_dir(context)

        def compute(progress):
            frame, _ = req.get(progress)
            part = frame_partition(frame, sectors)
            key = partition_key(frame.ventricle, sectors)
            rule = sector_rule(frame.ventricle, sectors)
            path = os.path.join(folder, f"{bpy.path.clean_name(surface)}_{key}_flat_segments.png")
            _write_atomically(path, lambda tmp: flat_map(
                frame, part.labels(frame.surface_uv), tmp, title=f"{surface}: segments, flat map",
                partition=part, cmap="segments", caption=rule))
            return path, key, rule

        def finish(context, result):
            path, key, rule = result
            img, shown = load_image(context, path, f"{surface} {key} flat segments", {IMAGE_RULE: rule})
            where = "shown in the Image Editor" if shown else "open an Image Editor to see it"
            self.report({'INFO'}, f"Wrote {path}; image {img.name!r} packed in the .blend ({where})")
            return {'FINISHED'}

        return worker.Job(compute, finish, f"{self.bl_label}: {surface}")


class CARDIOMAP_OT_add_depth_geometry_nodes(bpy.types.Operator):
    """Add the Geometry Nodes example CardioMap Depth to the active mapped mesh: trabeculae
    thickened along their normals in proportion to cardiomap_depth, faces in the segment
    colours (after Label Segments) or the depth colours"""

    bl_idname = "cardiomap.add_depth_geometry_nodes"
    bl_label = "Add Depth Geometry Nodes"
    bl_options = {'REGISTER', 'UNDO'}

    share: FloatProperty(name="Offset Share", default=DEPTH_OFFSET_SHARE, min=0.0, soft_max=0.2,
                         description="Offset at d = 1 as a share of the mesh's largest side "
                                     "(change it later in the modifier)")

    @classmethod
    def poll(cls, context):
        reason = why_not(context)
        if not reason and "cardiomap_depth" not in context.active_object.data.attributes:
            reason = ("Select a mapped mesh (a CardioMap result with cardiomap_depth: Map to "
                      "Reference Frame, Transfer to Target, ...)")
        return poll(cls, context, reason)

    def execute(self, context):
        ob = context.active_object
        ng = nodes.depth_node_group()
        mod = next((m for m in ob.modifiers if m.type == 'NODES' and m.node_group == ng), None)
        if mod is None:
            mod = ob.modifiers.new(nodes.DEPTH_GROUP, 'NODES')
            mod.node_group = ng
        P = bridge.vertex_positions(ob.data)
        P = P[np.all(np.isfinite(P), axis=1)]
        size = float(np.max(np.ptp(P, axis=0))) if len(P) else 0.0
        labelled = SEGMENT_COLOR in ob.data.color_attributes
        mat = nodes.segment_material() if labelled else results.depth_material()
        nodes.set_modifier_input(mod, nodes.DEPTH_OFFSET, self.share * size)
        nodes.set_modifier_input(mod, nodes.DEPTH_MATERIAL_INPUT, mat)
        ob.update_tag()
        self.report({'INFO'}, f"{ob.name}: modifier {mod.name!r} ({nodes.DEPTH_GROUP} node group): "
                              f"offset {self.share * size:.3g} units at d = 1, material {mat.name}"
                              + ("" if labelled else " (Label Segments first for segment colours)"))
        return {'FINISHED'}


CLASSES = [CARDIOMAP_OT_label_segments, CARDIOMAP_OT_add_depth_geometry_nodes,
           CARDIOMAP_OT_segment_measures, CARDIOMAP_OT_bullseye, CARDIOMAP_OT_flat_map]
