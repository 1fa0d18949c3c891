"""The "CardioMap" tab of the 3D Viewport sidebar: one panel per section (Landmarks, Frame,
Map, Prepare, Analysis) under the main panel of roles.

Panels only draw: their buttons name the operators (``ops``) by ``bl_idname``.
"""

import bpy

from ..blender import bridge
from ..blender.landmarks import still_there
from ..blender.results import ATLAS_LEGEND, COLUMNS, stored_measures
from ..blender.selection import active_mesh, has_role, labelable
from ..blender.settings import hemisphere_radius, voxel_size
from ..jobs import worker
from ..jobs.frame_requests import panel_status

__all__ = ["CLASSES"]


def _landmark_text(index):
    return "not set" if index < 0 else f"vertex {index}"


class _Panel:
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "CardioMap"


class _SurfacePanel(_Panel):
    """A sub-panel shown for bounding surfaces."""

    bl_parent_id = "CARDIOMAP_PT_main"

    @classmethod
    def poll(cls, context):
        return has_role(context.active_object, 'SURFACE')


class CARDIOMAP_PT_main(_Panel, bpy.types.Panel):
    """Roles of the active object"""

    bl_label = "CardioMap"

    def draw(self, context):
        layout = self.layout
        ob = context.active_object
        scene_settings = context.scene.cardiomap
        _draw_job(layout)
        if active_mesh(context) is None:
            layout.label(text="Select a mesh object", icon='INFO')
            return
        s = ob.cardiomap
        if s.result != 'NONE':
            layout.label(text=f"Result ({s.result.lower()}) of {s.source}", icon='CHECKMARK')
        layout.prop(s, "role")
        if s.role == 'DETAILED':
            layout.prop(s, "surface")
        elif s.role == 'SURFACE':
            layout.prop(s, "ventricle", expand=True)
        col = layout.column(align=True)
        col.prop(s, "length_unit")
        col.label(text=f"Mesh unit: {bridge.mesh_unit(ob, context.scene)[1]}")
        if s.length_unit == 'SCENE':
            col.prop(scene_settings, "units")


def _draw_job(layout):
    """The job in flight: what it does, how far it is, how to stop it."""
    job = worker.current()
    if job is None:
        return
    box = layout.box()
    box.label(text=f"{job.label}: {100 * job.fraction:.0f} %", icon='TIME')
    box.label(text=job.message)
    box.label(text="ESC cancels" if not job.cancelled else "cancelling...")


class CARDIOMAP_PT_landmarks(_SurfacePanel, bpy.types.Panel):
    """Landmarks of the bounding surface, picked in Edit Mode"""

    bl_label = "Landmarks"

    def draw(self, context):
        layout = self.layout
        s = context.active_object.cardiomap
        col = layout.column(align=True)
        col.label(text=f"Septal left (inferior insertion): {_landmark_text(s.septal_left)}")
        col.label(text=f"Septal right (anterior insertion): {_landmark_text(s.septal_right)}")
        col.label(text="Apex: automatic" if s.apex_auto else f"Apex: {_landmark_text(s.apex)}")
        if context.mode == 'EDIT_MESH':
            row = layout.row(align=True)
            for which, text in (("SEPTAL_LEFT", "Septal Left"), ("SEPTAL_RIGHT", "Septal Right"),
                                ("APEX", "Apex")):
                row.operator("cardiomap.set_landmark", text=text).landmark = which
        else:
            layout.label(text="Edit Mode: select one base vertex, then pick", icon='INFO')
        layout.prop(s, "apex_auto")
        row = layout.row(align=True)
        row.prop(context.scene.cardiomap, "show_landmarks")
        row.operator("cardiomap.swap_septal", text="", icon='ARROW_LEFTRIGHT')
        row.operator("cardiomap.clear_landmarks", text="", icon='X')
        _draw_automatic_landmarks(layout.box(), s)
        _draw_named_landmarks(layout, context, context.active_object)


def _vertex_text(ob, item):
    verts = ob.data.vertices
    if item.vertex < 0:
        return "not set"
    if item.vertex >= len(verts) or not still_there(item, "vertex", verts[item.vertex].co):
        return f"vertex {item.vertex}?: mesh edited, re-found on next use"
    return f"vertex {item.vertex}"


NAME_HINT = "name: Transfer matches it on the Target"


def _draw_named_landmarks(layout, context, ob):
    """The named landmarks of surface ``ob`` (the Landmarks panel's box)."""
    box = layout.box()
    box.label(text="Named landmarks (matched by name on Transfer)", icon='BOOKMARKS')
    col = box.column(align=True)
    for k, item in enumerate(ob.cardiomap.named_landmarks):
        row = col.row(align=True)
        # a file saved before labels, not yet upgraded (blender.named_landmarks): its name
        row.prop(item, "label" if item.label or not item.name else "name", text="",
                 placeholder=NAME_HINT)
        row.label(text=_vertex_text(ob, item))
        row.operator("cardiomap.remove_named_landmark", text="", icon='X').index = k
    if context.mode == 'EDIT_MESH':
        box.operator("cardiomap.add_named_landmark", icon='ADD')
    else:
        box.label(text="Edit Mode: select one vertex, then Add Named Landmark", icon='INFO')


def _draw_automatic_landmarks(box, s):
    """The "Automatic landmarks" box: from the other ventricle, and the sensitivity report."""
    box.label(text="Automatic landmarks", icon='AUTO')
    box.prop(s, "other_ventricle", text="RV" if s.ventricle == 'LV' else "LV")
    if s.ventricle == 'RV':
        box.operator("cardiomap.propose_rv_insertions", icon='SNAP_VERTEX')
    else:
        box.operator("cardiomap.lv_septal_from_rv", icon='SNAP_VERTEX')
    row = box.row(align=True)
    row.prop(s, "sensitivity_tolerance")
    row.operator("cardiomap.landmark_sensitivity", text="Sensitivity", icon='VIEWZOOM')
    if s.sensitivity:
        col = box.column(align=True)
        for line in s.sensitivity.split("; "):
            col.label(text=line)


class CARDIOMAP_PT_frame(_SurfacePanel, bpy.types.Panel):
    """Frame settings and building"""

    bl_label = "Frame"

    def draw(self, context):
        layout = self.layout
        ob = context.active_object
        s = ob.cardiomap
        col = layout.column(align=True)
        col.prop(s, "voxel_size")
        if not (s.is_property_set("voxel_size") and s.voxel_size > 0):
            col.label(text=f"0: the Preferences' {voxel_size(ob, context):g} mm applies")
        col.prop(s, "hemisphere_radius")
        col.label(text=f"For the engine: {voxel_size(ob, context):g} mm voxels, hemisphere "
                       f"{hemisphere_radius(ob, context):g} mm")
        col.prop(s, "radial_exponent_auto")
        sub = col.row()
        sub.enabled = not s.radial_exponent_auto
        sub.prop(s, "radial_exponent")
        col = layout.column(align=True)
        col.operator("cardiomap.build_frame", icon='MOD_LATTICE')
        col.operator("cardiomap.flatten_surface", icon='MESH_CIRCLE')
        lines, ok = panel_status(context, context.active_object)
        box = layout.box()
        row = box.row(align=True)
        row.label(text=lines[0], icon='CHECKMARK' if ok else 'FILE_CACHE')
        row.operator("cardiomap.clear_frame_cache", text="", icon='TRASH')
        col = box.column(align=True)
        for line in lines[1:]:
            col.label(text=line)


class CARDIOMAP_PT_map(_Panel, bpy.types.Panel):
    """Mapping the detailed mesh"""

    bl_label = "Map"
    bl_parent_id = "CARDIOMAP_PT_main"

    @classmethod
    def poll(cls, context):
        return has_role(context.active_object, 'DETAILED')

    def draw(self, context):
        layout = self.layout
        scene_settings = context.scene.cardiomap
        col = layout.column(align=True)
        col.prop(scene_settings, "reference_size")
        size = bridge.reference_size_mm(context.scene, context.active_object)
        col.label(text=f"Reference size: {size:g} mm"
                       + ("" if scene_settings.reference_size > 0 else " (0: the default)"))
        col = layout.column(align=True)
        col.operator("cardiomap.map_to_reference", icon='MESH_CYLINDER')
        col.operator("cardiomap.map_to_hemisphere", icon='MESH_UVSPHERE')
        layout.prop(scene_settings, "target")
        layout.prop(scene_settings, "refine_correspondence")
        layout.operator("cardiomap.transfer", icon='FORWARD')
        layout.prop(context.scene, "cardiomap_sequence")           # Transfer to Sequence
        layout.operator("cardiomap.transfer_sequence", icon='RENDER_ANIMATION')


class CARDIOMAP_PT_prepare(_Panel, bpy.types.Panel):
    """Preparing a surface: validate, repair, cut at the base, extract from a detailed mesh"""

    bl_label = "Prepare"
    bl_parent_id = "CARDIOMAP_PT_main"
    bl_options = {'DEFAULT_CLOSED'}

    @classmethod
    def poll(cls, context):
        return active_mesh(context) is not None

    def draw(self, context):
        layout = self.layout
        ob = context.active_object
        col = layout.column(align=True)
        col.operator("cardiomap.validate_surface", icon='CHECKMARK')
        col.operator("cardiomap.prepare_surface", icon='MODIFIER')
        col.operator("cardiomap.repair_surface", icon='TOOL_SETTINGS')
        col = layout.column(align=True)
        col.operator("cardiomap.add_cut_plane", icon='MESH_PLANE')
        col.prop(ob.cardiomap, "cut_plane", text="Plane")
        col.operator("cardiomap.cut_at_plane", icon='SCULPTMODE_HLT')
        if ob.cardiomap.role == 'DETAILED':
            layout.operator("cardiomap.extract_surface", icon='MOD_SHRINKWRAP')
        row = layout.row(align=True)
        row.operator("cardiomap.import_vtk", text="Import VTK", icon='IMPORT')
        row.operator("cardiomap.export_vtk", text="Export VTK", icon='EXPORT')


class CARDIOMAP_PT_analysis(_Panel, bpy.types.Panel):
    """Segments, layers and per-segment measures in the reference frame; cohort atlases"""

    bl_label = "Analysis"
    bl_parent_id = "CARDIOMAP_PT_main"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.layout
        st = context.scene.cardiomap_analysis
        ob = context.active_object
        layout.operator("cardiomap.import_atlas", icon='IMPORT')
        if ob is not None and ATLAS_LEGEND in ob:
            col = layout.box().column(align=True)
            for line in ob[ATLAS_LEGEND].split("\n"):
                col.label(text=line)
        if not labelable(ob):
            layout.label(text="Select a surface, a detailed mesh or a result to label it",
                         icon='INFO')
            return
        row = layout.row(align=True)
        row.prop(st, "sectors", text="")
        row.prop(st, "layer_bands")
        layout.operator("cardiomap.label_segments", icon='MESH_CIRCLE')
        if "cardiomap_depth" in ob.data.attributes:
            layout.operator("cardiomap.add_depth_geometry_nodes", icon='GEOMETRY_NODES')
        layout.prop(st, "directory")
        layout.operator("cardiomap.flat_map", icon='IMAGE_DATA')
        if has_role(ob, 'DETAILED') and ob.cardiomap.result == 'NONE':
            layout.operator("cardiomap.segment_measures", icon='SPREADSHEET')
            data = stored_measures(ob)
            if data is not None:
                row = layout.row(align=True)
                row.prop(st, "column", text="")
                row.operator("cardiomap.bullseye", text="Bull's-eye", icon='IMAGE_DATA')
                _draw_table(layout.box(), data["rows"])


TABLE = [("vertices", "Verts", "{:d}"), ("area_mm2", "Area", "{:.0f}"),
         ("depth_p95", "d p95", "{:.2f}"), ("fractal_dimension", "FD", "{:.2f}")]
NAME_FACTOR = 0.46                # of the panel's width: "18 basal inferolateral" fits at 300 px


def _table_row(layout, first, cells):
    """One aligned row: the first text in a fixed share of the width, the rest in equal columns."""
    split = layout.split(factor=NAME_FACTOR, align=True)
    split.label(text=first)
    cols = split.row(align=True)                     # labels in a row share its width equally
    for text in cells:
        cols.label(text=text)


def _draw_table(layout, rows):
    """The measures of all layers per segment: full names, units in the header, aligned columns."""
    units = {c[0]: c[3] for c in COLUMNS}
    col = layout.column(align=True)
    _table_row(col, "Segment", [h for _k, h, _f in TABLE])
    _table_row(col, "", [units[k] or "-" for k, _h, _f in TABLE])
    for r in rows:
        if r["layer"] == 0:
            _table_row(col, f"{r['segment']:>2} {r['name']}",
                       [f.format(r[k]) if r[k] == r[k] else "n/a" for k, _h, f in TABLE])


CLASSES = [CARDIOMAP_PT_main, CARDIOMAP_PT_landmarks, CARDIOMAP_PT_frame, CARDIOMAP_PT_map,
           CARDIOMAP_PT_prepare, CARDIOMAP_PT_analysis]
