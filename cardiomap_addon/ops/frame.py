"""Operators on the bounding surface S: landmarks, build the frame, lay S flat."""

import time

import bpy
import numpy as np
from bpy.props import EnumProperty

from ...core import InputError
from ..blender import bridge, results, selection
from ..blender.landmarks import LANDMARK_ATTR, check_new_landmark, record_position
from ..blender.messages import for_ui, ui_level
from ..jobs import cache, worker
from ..jobs.frame_requests import frame_request, record_frame
from ..ui.props import LANDMARKS

__all__ = ["CLASSES", "frame_notes"]


def frame_notes(frame, name):
    """``[(level, text)]`` of a frame's remarks: WARNING for those needing attention, else INFO."""
    return [(ui_level(note), for_ui(note, f"{name}: ")) for note in frame.report.notes]


def _surface_why_not(context, idle=True):
    return selection.why_not(context, role='SURFACE', idle=idle)


class CARDIOMAP_OT_set_landmark(bpy.types.Operator):
    """Use the one selected vertex as this landmark of the bounding surface"""

    bl_idname = "cardiomap.set_landmark"
    bl_label = "Set Landmark"
    bl_options = {'REGISTER', 'UNDO'}

    landmark: EnumProperty(name="Landmark", items=LANDMARKS)

    @classmethod
    def poll(cls, context):
        return selection.poll(cls, context, selection.why_not(context, role='SURFACE',
                                                              modes=('EDIT_MESH',)))

    def execute(self, context):
        ob = context.edit_object
        index = selection.one_selected_vertex(self, ob)
        if index is None:
            return {'CANCELLED'}
        V, F = bridge.mesh_to_arrays(ob, context.scene)
        try:
            check_new_landmark(ob, self.landmark, index, V, F)
        except InputError as exc:
            self.report({'ERROR'}, for_ui(exc))
            return {'CANCELLED'}
        s = ob.cardiomap
        others = {k: getattr(s, a) for k, a in LANDMARK_ATTR.items() if k != self.landmark}
        clash = [k for k, v in others.items() if v == index and not (k == "APEX" and s.apex_auto)]
        if clash:
            self.report({'ERROR'}, f"Vertex {index} is already the {clash[0].replace('_', ' ').lower()}"
                                   " landmark; landmarks must be distinct vertices")
            return {'CANCELLED'}
        setattr(s, LANDMARK_ATTR[self.landmark], index)
        record_position(s, LANDMARK_ATTR[self.landmark])
        if self.landmark == "APEX":
            s.apex_auto = False
        self.report({'INFO'}, f"{ob.name}: {self.landmark.replace('_', ' ').lower()} = vertex {index}")
        return {'FINISHED'}


class CARDIOMAP_OT_swap_septal(bpy.types.Operator):
    """Swap Septal Left and Septal Right (Left is the inferior, Right the anterior RV insertion)"""

    bl_idname = "cardiomap.swap_septal"
    bl_label = "Swap Septal"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        why = _surface_why_not(context, idle=False)
        if not why and min(context.active_object.cardiomap.septal_left,
                           context.active_object.cardiomap.septal_right) < 0:
            why = "Set both septal landmarks first"
        return selection.poll(cls, context, why)

    def execute(self, context):
        ob = context.active_object
        s = ob.cardiomap
        for a in ("", "_at", "_recorded"):
            left, right = getattr(s, "septal_left" + a), getattr(s, "septal_right" + a)
            left = tuple(left) if a == "_at" else left
            right = tuple(right) if a == "_at" else right
            setattr(s, "septal_left" + a, right)
            setattr(s, "septal_right" + a, left)
        self.report({'INFO'}, f"{ob.name}: septal left = vertex {s.septal_left}, right = vertex "
                              f"{s.septal_right} (swapped)")
        return {'FINISHED'}


class CARDIOMAP_OT_clear_landmarks(bpy.types.Operator):
    """Forget the landmarks of the active bounding surface (septal, apex and named ones)"""

    bl_idname = "cardiomap.clear_landmarks"
    bl_label = "Clear Landmarks"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return selection.poll(cls, context, _surface_why_not(context, idle=False))

    def execute(self, context):
        s = context.active_object.cardiomap
        s.septal_left = s.septal_right = s.apex = -1
        s.apex_auto = True
        n_named = len(s.named_landmarks)
        s.named_landmarks.clear()
        s.frame_key = ""
        self.report({'INFO'}, f"{context.active_object.name}: septal landmarks, apex and "
                              f"{n_named} named landmark(s) cleared")
        return {'FINISHED'}


class CARDIOMAP_OT_clear_frame_cache(bpy.types.Operator):
    """Delete every cached frame (they are rebuilt when needed)"""

    bl_idname = "cardiomap.clear_frame_cache"
    bl_label = "Clear Frame Cache"
    bl_options = {'REGISTER'}

    @classmethod
    def poll(cls, context):
        return selection.poll(cls, context, worker.BUSY_MESSAGE if worker.busy() else "")

    def execute(self, context):
        cache.clear_memory()
        try:
            n = cache.clear_disk(cache.frames_dir(context, create=False))
        except InputError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        self.report({'INFO'}, f"Deleted {n} cached frame(s); surfaces show their frames as not "
                              "cached until built again")
        return {'FINISHED'}


def _origin_text(origin, seconds):
    return {"memory": "reused: the same surface, landmarks and settings were built before",
            "disk": "loaded from the cache (built before with the same surface, landmarks and "
                    "settings)",
            "built": f"built in {seconds:.1f} s"}[origin]


class _SurfaceJobOperator(worker.JobOperator):
    """A job on the active bounding surface (greyed out while another job runs)."""

    @classmethod
    def poll(cls, context):
        return selection.poll(cls, context, _surface_why_not(context))


class CARDIOMAP_OT_build_frame(_SurfaceJobOperator, bpy.types.Operator):
    """Build the reference frame of the active bounding surface (or reuse it from the cache)"""

    bl_idname = "cardiomap.build_frame"
    bl_label = "Build Frame"
    bl_options = {'REGISTER', 'UNDO'}

    def prepare(self, context):
        req = frame_request(context, context.active_object)
        for note in req.notes:
            self.report({'INFO'}, note)

        def compute(progress):
            t0 = time.perf_counter()
            frame, origin = req.get(progress)
            return origin, time.perf_counter() - t0, frame_notes(frame, req.name)

        def finish(context, result):
            origin, seconds, notes = result
            ob = bpy.data.objects.get(req.name)
            if ob is not None:
                record_frame(ob, req, origin, seconds)
            self.report({'INFO'}, f"{req.name}: frame {_origin_text(origin, seconds)}")
            if origin == "built":             # the remarks were made when it was built
                for level, text in notes:
                    self.report(level, text)
            return {'FINISHED'}

        return worker.Job(compute, finish, f"Frame of {req.name}")


class CARDIOMAP_OT_flatten_surface(_SurfaceJobOperator, bpy.types.Operator):
    """Add a copy of the active bounding surface laid flat on the disk (LV) or half disk (RV)"""

    bl_idname = "cardiomap.flatten_surface"
    bl_label = "Flatten Surface"
    bl_options = {'REGISTER', 'UNDO'}

    def prepare(self, context):
        req = frame_request(context, context.active_object)

        def compute(progress):
            frame, _ = req.get(progress)
            uv = np.asarray(frame.surface_uv, dtype=np.float64)
            return np.column_stack([uv, np.zeros(len(uv))])

        def finish(context, coords):
            src = bpy.data.objects.get(req.name)
            if src is None:
                raise InputError(f"{req.name} was removed while its frame was being built")
            me = src.data.copy()
            me.name = f"{req.name} flat"
            bridge.set_positions(me, bridge.reference_positions(coords, context.scene, src))
            beside = results.world_bounds(bridge.positions_from_mm(req.V, context.scene, src))
            ob = results.new_result_object(context, me.name, me, "FLAT", req.name, coords,
                                           np.zeros(len(coords), np.int32), beside=beside)
            self.report({'INFO'}, f"Added {ob.name} beside {req.name}: {req.name} laid flat")
            return {'FINISHED'}

        return worker.Job(compute, finish, f"Flatten {req.name}")


CLASSES = [CARDIOMAP_OT_set_landmark, CARDIOMAP_OT_swap_septal, CARDIOMAP_OT_clear_landmarks,
           CARDIOMAP_OT_build_frame, CARDIOMAP_OT_flatten_surface, CARDIOMAP_OT_clear_frame_cache]
