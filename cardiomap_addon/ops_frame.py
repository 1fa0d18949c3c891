"""Operators on the bounding surface S: landmarks, build the frame, lay S flat."""

import time
from dataclasses import dataclass

import bmesh
import bpy
import numpy as np
from bpy.props import EnumProperty

from ..core import InputError, check_heart_size, require_bounding_surface
from . import bridge, cache, results, worker
from .messages import for_ui
from .landmarks import check_landmark, check_landmarks, landmark_indices
from .props import LANDMARK_ATTR, LANDMARKS, has_role

__all__ = ["FrameRequest", "frame_request", "CLASSES"]


@dataclass
class FrameRequest:
    """Everything a worker needs to get one frame (no Blender data)."""

    name: str
    key: str
    path: str
    V: np.ndarray
    F: np.ndarray
    settings: dict

    def get(self, progress=None):
        return cache.get_frame(self.key, self.path, self.V, self.F, self.settings, progress)


def frame_settings(ob, septal, apex):
    """``build_frame`` keyword arguments from the settings stored on surface ``ob``."""
    s = ob.cardiomap
    return dict(ventricle=s.ventricle, septal=(int(septal[0]), int(septal[1])),
                apex=None if apex is None else int(apex), voxel_size=float(s.voxel_size),
                hemisphere_radius=float(s.hemisphere_radius),
                radial_exponent=None if s.radial_exponent_auto else float(s.radial_exponent))


def frame_request(context, ob):
    """Read and check surface ``ob`` (landmarks included); main thread. Raises InputError."""
    if ob is None or ob.type != 'MESH':
        raise InputError("select a mesh object with the role Bounding Surface")
    if ob.cardiomap.role != 'SURFACE':
        raise InputError(f"{ob.name} is not a bounding surface: set its CardioMap role to "
                         "Bounding Surface")
    V, F = bridge.mesh_to_arrays(ob, context.scene)
    if len(F) == 0:
        raise InputError(f"{ob.name} is empty (no faces): select the bounding surface's mesh")
    try:
        _, _, loops = require_bounding_surface(V, F, openings=True)
    except InputError as exc:
        raise InputError(f"{ob.name}: {exc}") from None
    left = ob.cardiomap.septal_left
    loop = next((lp for lp in loops if left in lp), loops[0])   # the base: the loop of the landmarks
    check_landmarks(ob, V, loop)
    check_heart_size(V, f"{ob.name} (mesh unit {bridge.mesh_unit(ob, context.scene)[1]})")
    left, right, apex = landmark_indices(ob)
    settings = frame_settings(ob, (left, right), apex)
    key = cache.frame_key(V, F, settings)
    return FrameRequest(ob.name, key, cache.frame_path(key), V, F, settings)


def _active_surface(context):
    ob = context.active_object
    return ob if has_role(ob, 'SURFACE') else None


class CARDIOMAP_OT_set_landmark(bpy.types.Operator):
    """Use the one selected vertex as this landmark of the bounding surface"""

    bl_idname = "cardiomap.set_landmark"
    bl_label = "Set Landmark"
    bl_options = {'REGISTER', 'UNDO'}

    landmark: EnumProperty(name="Landmark", items=LANDMARKS)

    @classmethod
    def poll(cls, context):
        return has_role(context.edit_object, 'SURFACE')

    def execute(self, context):
        ob = context.edit_object
        bm = bmesh.from_edit_mesh(ob.data)
        bm.verts.index_update()
        picked = [v.index for v in bm.verts if v.select]
        if len(picked) != 1:
            self.report({'ERROR'}, f"Select exactly one vertex ({len(picked)} selected)")
            return {'CANCELLED'}
        index = picked[0]
        V, F = bridge.mesh_to_arrays(ob, context.scene)
        try:
            _, _, loops = require_bounding_surface(V, F, openings=True)
            loop = next((lp for lp in loops if index in lp), loops[0])   # any opening can be the base
            check_landmark(self.landmark, index, V, loop, ob.name)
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
        if self.landmark == "APEX":
            s.apex_auto = False
        self.report({'INFO'}, f"{ob.name}: {self.landmark.replace('_', ' ').lower()} = vertex {index}")
        return {'FINISHED'}


class CARDIOMAP_OT_clear_landmarks(bpy.types.Operator):
    """Forget the landmarks of the active bounding surface"""

    bl_idname = "cardiomap.clear_landmarks"
    bl_label = "Clear Landmarks"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return _active_surface(context) is not None

    def execute(self, context):
        s = context.active_object.cardiomap
        s.septal_left = s.septal_right = s.apex = -1
        s.apex_auto = True
        s.frame_key = ""
        return {'FINISHED'}


class CARDIOMAP_OT_clear_frame_cache(bpy.types.Operator):
    """Delete every cached frame (they are rebuilt when needed)"""

    bl_idname = "cardiomap.clear_frame_cache"
    bl_label = "Clear Frame Cache"
    bl_options = {'REGISTER'}

    @classmethod
    def poll(cls, context):
        return not worker.busy()

    def execute(self, context):
        cache.clear_memory()
        n = cache.clear_disk(cache.frames_dir())
        for ob in bpy.data.objects:
            ob.cardiomap.frame_key = ""
        self.report({'INFO'}, f"Deleted {n} cached frame(s)")
        return {'FINISHED'}


def _origin_text(origin, seconds):
    return {"memory": "reused (cached)", "disk": "loaded from the cache",
            "built": f"built in {seconds:.1f} s"}[origin]


class _SurfaceJobOperator(worker.JobOperator):
    """A job on the active bounding surface (greyed out while another job runs)."""

    @classmethod
    def poll(cls, context):
        return _active_surface(context) is not None and not worker.busy()


class CARDIOMAP_OT_build_frame(_SurfaceJobOperator, bpy.types.Operator):
    """Build the reference frame of the active bounding surface (or reuse it from the cache)"""

    bl_idname = "cardiomap.build_frame"
    bl_label = "Build Frame"
    bl_options = {'REGISTER', 'UNDO'}

    def prepare(self, context):
        req = frame_request(context, context.active_object)

        def compute(progress):
            t0 = time.perf_counter()
            frame, origin = req.get(progress)
            return origin, time.perf_counter() - t0, list(frame.report.notes)

        def finish(context, result):
            origin, seconds, notes = result
            ob = bpy.data.objects.get(req.name)
            if ob is not None:
                ob.cardiomap.frame_key = req.key
            self.report({'INFO'}, f"{req.name}: frame {_origin_text(origin, seconds)}")
            for note in notes:                  # the engine's remarks on this surface
                self.report({'WARNING'}, f"{req.name}: {note}")
            return {'FINISHED'}

        return worker.Job(compute, finish, f"Frame of {req.name}")


def _reference_positions(coords, context, like=None):
    """Reference coordinates (x, y, depth), dimensionless -> Blender units at Reference Size
    (in the length unit of ``like``, the source object)."""
    return bridge.positions_from_mm(np.asarray(coords) * context.scene.cardiomap.reference_size,
                                    context.scene, like)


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
            bridge.set_positions(me, _reference_positions(coords, context, src))
            ob = results.new_result_object(context, me.name, me, "FLAT", req.name, coords,
                                           np.zeros(len(coords), np.int32))
            self.report({'INFO'}, f"Added {ob.name}: {req.name} laid flat")
            return {'FINISHED'}

        return worker.Job(compute, finish, f"Flatten {req.name}")


CLASSES = [CARDIOMAP_OT_set_landmark, CARDIOMAP_OT_clear_landmarks, CARDIOMAP_OT_build_frame,
           CARDIOMAP_OT_flatten_surface, CARDIOMAP_OT_clear_frame_cache]
