"""The Prepare panel's operators: validate (select what is wrong), prepare, repair, cut at the
base, extract S from M.

Each operator reads the active mesh in world mm, calls the engine (``core.validate_surface``,
``core.prepare_surface``, ``core.repair_surface``, ``core.cut_by_plane``,
``core.bounding_surface``) and, except for validation, adds a new object to the "CardioMap"
collection: the input is never changed. *Prepare Surface* turns a raw exported ventricle mesh
into a valid bounding surface S in one step: the report's first line says how much of the area
was kept and which openings remain; each change follows as its own line.
"""

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty
from mathutils import Matrix, Vector

from ... import core
from ...core import CardioMapError
from ...core.constants import BASE_PLANE_MARGIN, DEFAULT_VOXEL_SIZE, EXTRACT_DILATION, REPAIR_MERGE_TOLERANCE
from ..blender import bridge, results, selection
from ..blender.messages import for_ui, report_notes, ui_level
from ..jobs import worker
from ..jobs.poll import poll, why_not

__all__ = ["CLASSES", "extract_notes"]


def _length(**kw):
    """A length property of an operator: mm of the heart, shown in mm and typed in any metric
    unit (``bridge.LENGTH_PROPERTY``), not remembered between runs. Unset, it gets its default
    (mm, ``LENGTHS``) when the operator runs (:func:`_fill_lengths`: the redo panel then shows
    it); it is read in mm with ``bridge.length_mm``."""
    return FloatProperty(**bridge.LENGTH_PROPERTY, options={'SKIP_SAVE'}, precision=3,
                         **kw)


def _fill_lengths(op, context):
    if context.active_object is not None:
        bridge.fill_lengths(op.properties, op.LENGTHS, context.scene, context.active_object)


class _MeshOperator:
    """Operators on the active mesh in Object Mode: ``run(context, ob, V mm, F)``, errors reported.

    ``LENGTHS`` (``{property: default mm}``): the length properties, filled with their defaults
    when it runs; :meth:`mm` reads one in mm.
    """

    LENGTHS = {}

    def mm(self, context, name):
        return bridge.length_mm(self.properties, name, self.LENGTHS[name], context.scene,
                                context.active_object)

    @classmethod
    def poll(cls, context):
        return poll(cls, context, why_not(context, modes=('OBJECT',)))

    def execute(self, context):
        ob = context.active_object
        _fill_lengths(self, context)
        V, F = bridge.mesh_to_arrays(ob, context.scene)
        if len(F) == 0:
            self.report({'ERROR'}, f"{ob.name} is empty ({len(V)} vertices, no faces): select the "
                                   f"mesh of the ventricle and press {self.bl_label} again")
            return {'CANCELLED'}
        try:
            return self.run(context, ob, V, F)
        except CardioMapError as exc:
            self.report({'ERROR'}, for_ui(exc, f"{ob.name}: "))
            return {'CANCELLED'}


def _new_surface_object(context, name, V_mm, F, like=None):
    me = bridge.mesh_from_arrays(name, bridge.positions_from_mm(V_mm, context.scene, like), F)
    ob = results.add_object(context, name, me)
    if like is not None:
        ob.cardiomap.role = like.cardiomap.role
        ob.cardiomap.ventricle = like.cardiomap.ventricle
        for name in ("voxel_size", "hemisphere_radius"):    # the same mm
            if like.cardiomap.is_property_set(name) and getattr(like.cardiomap, name) > 0:
                mm = bridge.length_to_mm(getattr(like.cardiomap, name), context.scene, like)
                bridge.set_length_mm(ob.cardiomap, name, mm, context.scene, ob)
    return ob


class CARDIOMAP_OT_validate_surface(bpy.types.Operator):
    """Check whether the active mesh can be a bounding surface; select what is wrong"""

    bl_idname = "cardiomap.validate_surface"
    bl_label = "Validate Surface"
    bl_options = {'REGISTER', 'UNDO'}

    select: BoolProperty(name="Select Problems", default=True,
                         description="Enter Edit Mode with the offending elements selected")

    @classmethod
    def poll(cls, context):
        return poll(cls, context, why_not(context))

    def execute(self, context):
        ob = context.active_object
        was_edit = ob.mode == 'EDIT'
        if was_edit:
            bpy.ops.object.mode_set(mode='OBJECT')
        V, F = bridge.mesh_to_arrays(ob, context.scene)
        if len(F) == 0:
            self.report({'ERROR'}, f"{ob.name} is empty ({len(V)} vertices, no faces): nothing to "
                                   f"validate; select the mesh of the ventricle")
            return {'CANCELLED'}
        report = core.validate_surface(V, F)
        if report.is_valid_bounding_surface:
            self.report({'INFO'}, f"{ob.name}: {report.summary()} (mesh unit "
                                  f"{bridge.mesh_unit(ob, context.scene)[1]})")
            if was_edit:
                bpy.ops.object.mode_set(mode='EDIT')
            return {'FINISHED'}
        if self.select:
            n_v, n_p = selection.select_problems(ob, report)
            note = f" ({n_v} vertices, {n_p} faces selected)"
        else:
            note = ""
        head = report.summary().splitlines()[0]
        self.report({'INFO'}, f"{ob.name}: {head}{note} (mesh unit "
                              f"{bridge.mesh_unit(ob, context.scene)[1]})")
        report_notes(self, report.notes, f"{ob.name}: ")
        return {'FINISHED'}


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


class CARDIOMAP_OT_repair_surface(_MeshOperator, bpy.types.Operator):
    """Add a repaired copy of the active mesh (merge duplicates, drop degenerate faces, ...)"""

    bl_idname = "cardiomap.repair_surface"
    bl_label = "Repair Surface"
    bl_options = {'REGISTER', 'UNDO'}

    LENGTHS = {"tolerance": REPAIR_MERGE_TOLERANCE}
    tolerance: _length(name="Merge Distance", default=REPAIR_MERGE_TOLERANCE, min=0.0,
                       description="Vertices closer than this are merged")

    def run(self, context, ob, V, F):
        V2, F2, log = core.repair_surface(V, F, tolerance=self.mm(context, "tolerance"))
        new = _new_surface_object(context, f"{ob.name} repaired", V2, F2, like=ob)
        self.report({'INFO'}, f"Added {new.name}: {log.summary()}".replace("\n", "; "))
        return {'FINISHED'}


def _plane_matrix(origin_bu, normal, size):
    rot = Vector(normal).to_track_quat('Z', 'Y').to_matrix().to_4x4()
    return Matrix.Translation(Vector(origin_bu)) @ rot @ Matrix.Scale(size, 4)


class CARDIOMAP_OT_add_cut_plane(_MeshOperator, bpy.types.Operator):
    """Add a plane proposed below the valve rings; move or tilt it, then Cut at Plane"""

    bl_idname = "cardiomap.add_cut_plane"
    bl_label = "Add Cut Plane"
    bl_options = {'REGISTER', 'UNDO'}

    LENGTHS = {"margin": BASE_PLANE_MARGIN, "depth": core.constants.BASE_CUT_DEPTH}
    margin: _length(name="Margin", default=BASE_PLANE_MARGIN, min=0.0,
                    description="Distance of the plane below the lowest valve-ring point")
    rule: EnumProperty(
        name="Rule", default="valves",
        items=[("valves", "Below the Valves", "Margin below the lowest valve-ring point: keeps "
                "the most wall; for one heart on its own"),
               ("fraction", "Fraction of the Axis", "At a fixed fraction of the apex-to-annulus "
                "distance: the same anatomical height on every heart (hearts you compare or "
                "transfer between)"),
               ("annulus", "Below the Annulus", "A fixed distance below the annulus: the same "
                "length of basal wall on hearts of similar size")],
        description="Where along the long axis the plane goes (use one rule for all hearts you "
                    "compare)")
    fraction: FloatProperty(name="Fraction", default=core.constants.BASE_CUT_FRACTION, min=0.05,
                            max=0.99, description="Rule Fraction: height of the plane as a "
                                                  "fraction of the apex-to-annulus distance")
    depth: _length(name="Depth", default=core.constants.BASE_CUT_DEPTH, min=0.0,
                   description="Rule Below the Annulus: distance of the plane below the annulus")

    def run(self, context, ob, V, F):
        origin, normal = core.propose_base_plane(V, F, margin=self.mm(context, "margin"),
                                                 rule=self.rule, fraction=self.fraction,
                                                 depth=self.mm(context, "depth"))
        size = max(ob.dimensions) * 0.75
        me = bridge.mesh_from_arrays(f"{ob.name} cut plane",
                                     [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)],
                                     [(0, 1, 2), (0, 2, 3)])
        plane = bpy.data.objects.new(me.name, me)
        plane.matrix_world = _plane_matrix(bridge.positions_from_mm(origin, context.scene, ob),
                                           normal, size)
        plane.display_type = 'WIRE'
        results.result_collection(context).objects.link(plane)
        ob.cardiomap.cut_plane = plane
        self.report({'INFO'}, f"Added {plane.name}: its +Z points away from the apex; adjust "
                              "it, then Cut at Plane")
        return {'FINISHED'}


class CARDIOMAP_OT_cut_at_plane(_MeshOperator, bpy.types.Operator):
    """Add a copy of the active mesh cut at its cut plane, keeping the apex side"""

    bl_idname = "cardiomap.cut_at_plane"
    bl_label = "Cut at Plane"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        why = why_not(context, modes=('OBJECT',))
        if not why and context.active_object.cardiomap.cut_plane is None:
            why = "Add a cut plane first (Add Cut Plane), or pick one as Plane"
        return poll(cls, context, why)

    def run(self, context, ob, V, F):
        M = np.array(ob.cardiomap.cut_plane.matrix_world)
        origin = M[:3, 3] * bridge.mm_per_unit(context.scene, ob)
        V2, F2, info = core.cut_by_plane(V, F, origin, M[:3, 2], keep="negative")
        new = _new_surface_object(context, f"{ob.name} cut", V2, F2, like=ob)
        new.cardiomap.role = 'SURFACE'
        report_notes(self, info.notes, f"Added {new.name}: ")
        return {'FINISHED'}


class CARDIOMAP_OT_extract_surface(worker.JobOperator, bpy.types.Operator):
    """Add the bounding surface of the active detailed mesh (its concave hull, cut at the base)"""

    bl_idname = "cardiomap.extract_surface"
    bl_label = "Extract Bounding Surface"
    bl_options = {'REGISTER', 'UNDO'}

    LENGTHS = {"voxel_size": DEFAULT_VOXEL_SIZE, "dilation": EXTRACT_DILATION}
    voxel_size: _length(name="Voxel Size", default=DEFAULT_VOXEL_SIZE, min=0.0,
                        description="Grid spacing of the extraction")
    dilation: _length(name="Dilation", default=EXTRACT_DILATION, min=0.0,
                      description="Distance between the detailed mesh and the surface "
                                  "(at least the voxel size)")
    closing: _length(name="Closing", default=0.0, min=0.0,
                     description="Radius that bridges gaps between strands (0: automatic, "
                                 "chosen from the gaps of the detailed mesh)")

    @classmethod
    def poll(cls, context):
        return poll(cls, context, why_not(context, modes=('OBJECT',), idle=True))

    def prepare(self, context):
        ob = context.active_object
        name = ob.name
        V, F = bridge.mesh_to_arrays(ob, context.scene)
        if len(F) == 0:
            raise core.InputError(f"{name} is empty (no faces): select the detailed mesh and press "
                                  f"Extract Bounding Surface again")
        _fill_lengths(self, context)
        voxel, dilation = (bridge.length_mm(self.properties, name, mm, context.scene, ob)
                           for name, mm in self.LENGTHS.items())     # the engine checks them
        closing = bridge.length_mm(self.properties, "closing", None, context.scene, ob,
                                   zero_is_default=True)             # None: automatic

        def compute(progress):
            return core.bounding_surface(V, F, voxel_size=voxel, dilation=dilation, closing=closing,
                                         progress=progress)

        def finish(context, result):
            SV, SF, report = result
            new = _new_surface_object(context, f"{name} surface", SV, SF, like=bpy.data.objects.get(name))
            new.cardiomap.role = 'SURFACE'
            self.report({'INFO'}, f"Added {new.name}: {len(SV)} vertices; pick its landmarks, "
                                  f"then set it as the Surface of {name}")
            for level, text in extract_notes(report, name):
                self.report(level, text)
            return {'FINISHED'}

        return worker.Job(compute, finish, f"Bounding surface of {name}")


def extract_notes(report, name):
    """``[(level, text)]`` of an extraction's notes, each at the engine's level."""
    return [(ui_level(note), for_ui(note, f"{name}: ")) for note in report.notes]


CLASSES = [CARDIOMAP_OT_validate_surface, CARDIOMAP_OT_prepare_surface, CARDIOMAP_OT_repair_surface,
           CARDIOMAP_OT_add_cut_plane,
           CARDIOMAP_OT_cut_at_plane, CARDIOMAP_OT_extract_surface]
