"""Prepare Surface: a raw exported ventricle mesh -> a valid bounding surface S in one step.

Calls ``core.prepare_surface`` on the active mesh (world mm) and adds the result as a new
bounding surface; the input is never changed.  The report's first line says how much of the
area was kept and which openings remain; each change follows as its own line.
"""

import bpy

from ... import core
from ..blender import bridge
from ..blender.messages import report_notes
from .prepare import _MeshOperator, _new_surface_object

__all__ = ["CLASSES"]


class CARDIOMAP_OT_prepare_surface(_MeshOperator, bpy.types.Operator):
    """Add a valid bounding surface made from the active mesh as exported by segmentation tools
    (seams merged, duplicates and non-manifold spots removed, small holes filled, openings kept)"""

    bl_idname = "cardiomap.prepare_surface"
    bl_label = "Prepare Surface"
    bl_options = {'REGISTER', 'UNDO'}

    def run(self, context, ob, V, F):
        V2, F2, rep = core.prepare_surface(V, F)
        new = _new_surface_object(context, f"{ob.name} prepared", V2, F2, like=ob)
        new.cardiomap.role = 'SURFACE'
        unit = bridge.mesh_unit(ob, context.scene)[1]
        head = rep.summary().splitlines()[0]
        self.report({'INFO'}, f"Added {new.name}: {head.split(': ', 1)[1]}; mesh unit {unit}")
        report_notes(self, rep.all_notes, "- ")
        if len(rep.openings) > 1:
            self.report({'INFO'}, f"{new.name} has {len(rep.openings)} openings: Build Frame keeps the "
                                  f"one holding both septal landmarks as the base and the others as holes; "
                                  f"or cut them with Add Cut Plane and Cut at Plane")
        return {'FINISHED'}


CLASSES = [CARDIOMAP_OT_prepare_surface]
