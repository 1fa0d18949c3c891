"""The Frame panel's operators on the bounding surface S: build the frame, lay S flat, clear the cache."""

import time

import bpy
import numpy as np

from ...core import InputError
from ..blender import bridge, results
from ..blender.messages import for_ui, ui_level
from ..jobs import cache, worker
from ..jobs.frame_requests import frame_request, record_frame
from ..jobs.poll import poll, why_not

__all__ = ["CLASSES", "frame_notes"]


def frame_notes(frame, name):
    """``[(level, text)]`` of a frame's remarks: WARNING for those needing attention, else INFO."""
    return [(ui_level(note), for_ui(note, f"{name}: ")) for note in frame.report.notes]


def _surface_why_not(context, idle=True):
    return why_not(context, role='SURFACE', idle=idle)


class CARDIOMAP_OT_clear_frame_cache(bpy.types.Operator):
    """Delete every cached frame (they are rebuilt when needed)"""

    bl_idname = "cardiomap.clear_frame_cache"
    bl_label = "Clear Frame Cache"
    bl_options = {'REGISTER'}

    @classmethod
    def poll(cls, context):
        return poll(cls, context, worker.BUSY_MESSAGE if worker.busy() else "")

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
        return poll(cls, context, _surface_why_not(context))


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


CLASSES = [CARDIOMAP_OT_build_frame, CARDIOMAP_OT_flatten_surface, CARDIOMAP_OT_clear_frame_cache]
