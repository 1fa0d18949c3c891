"""VTK / VTP import and export (File menus, drag-and-drop), through ``core.read_mesh`` / ``core.write_mesh``.

Point data become point attributes on import (an (n, k) array as ``name_0 .. name_{k-1}``);
on export the mesh's point attributes (``cardiomap_*`` included) are written as point data.
Coordinates are world-space millimetres in the file (see :mod:`..blender.bridge` for units).
"""

import os

import bpy
import numpy as np
from bpy.props import BoolProperty, CollectionProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

from ...core import InputError, read_mesh, write_mesh
from ..blender import bridge
from ..blender.ply_export import point_attributes
from ..jobs.poll import poll, why_not

__all__ = ["CLASSES", "register_menus", "unregister_menus"]

_EXTENSIONS = ".vtk;.vtp"


def import_vtk(context, path):
    """A new object from a .vtk/.vtp file (point data as attributes); returns it."""
    V, F, point_data = read_mesh(path, return_point_data=True)
    name = os.path.splitext(os.path.basename(path))[0]
    me = bridge.mesh_from_arrays(name, V, F)      # 1 file unit = 1 Blender unit, like Blender's importers
    for key, values in point_data.items():
        values = np.asarray(values)
        kind = np.float32 if values.dtype.kind == 'f' else np.int32
        columns = [values] if values.ndim == 1 else list(values.reshape(len(values), -1).T)
        for k, column in enumerate(columns):
            bridge.write_point_attribute(me, key if len(columns) == 1 else f"{key}_{k}",
                                         column.astype(kind))
    ob = bpy.data.objects.new(name, me)
    context.collection.objects.link(ob)
    return ob


class CARDIOMAP_OT_import_vtk(bpy.types.Operator, ImportHelper):
    """Import VTK (.vtk) or VTK XML PolyData (.vtp) surfaces, with their point data"""

    bl_idname = "cardiomap.import_vtk"
    bl_label = "Import VTK (CardioMap)"
    bl_options = {'REGISTER', 'UNDO', 'PRESET'}

    filter_glob: StringProperty(default="*.vtk;*.vtp", options={'HIDDEN'})
    directory: StringProperty(subtype='DIR_PATH', options={'SKIP_SAVE', 'HIDDEN'})
    files: CollectionProperty(type=bpy.types.OperatorFileListElement,
                              options={'SKIP_SAVE', 'HIDDEN'})

    def execute(self, context):
        paths = ([os.path.join(self.directory, f.name) for f in self.files if f.name]
                 or [self.filepath])
        try:
            obs = [import_vtk(context, p) for p in paths]
        except InputError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        self.report({'INFO'}, f"Imported {', '.join(ob.name for ob in obs)}")
        return {'FINISHED'}

    def invoke(self, context, event):
        if self.filepath or self.files:
            return self.execute(context)
        return ImportHelper.invoke(self, context, event)


class CARDIOMAP_OT_export_vtk(bpy.types.Operator, ExportHelper):
    """Export the active mesh (world space, mm) with its point attributes as .vtp or .vtk"""

    bl_idname = "cardiomap.export_vtk"
    bl_label = "Export VTK (CardioMap)"
    bl_options = {'REGISTER'}

    filename_ext = ".vtp"
    filter_glob: StringProperty(default="*.vtk;*.vtp", options={'HIDDEN'})
    binary: BoolProperty(name="Binary", default=True)

    @classmethod
    def poll(cls, context):
        return poll(cls, context, why_not(context))

    def execute(self, context):
        ob = context.active_object
        if os.path.splitext(self.filepath)[1].lower() not in (".vtk", ".vtp"):
            self.report({'ERROR'}, f"{self.filepath}: use a .vtk or .vtp file name")
            return {'CANCELLED'}
        V, F = bridge.mesh_to_arrays(ob, context.scene)
        try:
            write_mesh(self.filepath, V, F, point_data=point_attributes(ob.data),
                       binary=self.binary)
        except InputError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        self.report({'INFO'}, f"Wrote {self.filepath}")
        return {'FINISHED'}


class CARDIOMAP_FH_vtk(bpy.types.FileHandler):
    bl_idname = "CARDIOMAP_FH_vtk"
    bl_label = "VTK surface (CardioMap)"
    bl_import_operator = "cardiomap.import_vtk"
    bl_export_operator = "cardiomap.export_vtk"
    bl_file_extensions = _EXTENSIONS

    @classmethod
    def poll_drop(cls, context):
        return context.area is not None and context.area.type == 'VIEW_3D'


def _menu_import(self, _context):
    self.layout.operator(CARDIOMAP_OT_import_vtk.bl_idname, text="VTK (.vtk/.vtp, CardioMap)")


def _menu_export(self, _context):
    self.layout.operator(CARDIOMAP_OT_export_vtk.bl_idname, text="VTK (.vtk/.vtp, CardioMap)")


def register_menus():
    bpy.types.TOPBAR_MT_file_import.append(_menu_import)
    bpy.types.TOPBAR_MT_file_export.append(_menu_export)


def unregister_menus():
    bpy.types.TOPBAR_MT_file_export.remove(_menu_export)
    bpy.types.TOPBAR_MT_file_import.remove(_menu_import)


CLASSES = [CARDIOMAP_OT_import_vtk, CARDIOMAP_OT_export_vtk, CARDIOMAP_FH_vtk]
