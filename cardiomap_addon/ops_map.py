"""Operators mapping a detailed mesh M: to the reference frame, onto another heart, a hemisphere.

Each adds a new object (M's mesh copied, vertices moved) to the "CardioMap" collection and
never changes M or the surfaces; points that could not be mapped cleanly are kept, flagged in
``cardiomap_flag`` and counted in a WARNING report.
"""

import bpy
import numpy as np

from ..core import InputError, synthetic
from ..core.constants import describe_flags
from . import bridge, cache, results, worker
from .ops_frame import FrameRequest, _reference_positions, frame_request
from .props import has_role

__all__ = ["CLASSES", "hemisphere_request"]

HEMISPHERE_EDGES_PER_RADIUS = 24   # target edge length of the hemisphere = radius / this


def _active_detailed(context):
    ob = context.active_object
    return ob if has_role(ob, 'DETAILED') else None


def _detailed_request(context):
    """(M's name, M's world vertices in mm, the FrameRequest of its surface); main thread."""
    ob = context.active_object
    if ob is None or ob.type != 'MESH':
        raise InputError("select the detailed mesh (a mesh object with the role Detailed Mesh)")
    if ob.cardiomap.role != 'DETAILED':
        raise InputError(f"{ob.name} is not a detailed mesh: set its CardioMap role to "
                         "Detailed Mesh and choose its bounding surface")
    surface = ob.cardiomap.surface
    if surface is None:
        raise InputError(f"{ob.name}: choose the bounding surface it lies in (CardioMap panel, "
                         "Surface)")
    V = bridge.mesh_to_arrays(ob, context.scene, faces=False)
    if len(V) == 0:
        raise InputError(f"{ob.name} has no vertices to map")
    return ob.name, V, frame_request(context, surface)


def hemisphere_request(context, surface_req):
    """FrameRequest of a hemisphere of radius Reference Size, with the source's settings."""
    radius = float(context.scene.cardiomap.reference_size)
    V, F = synthetic.hemisphere(radius, radius / HEMISPHERE_EDGES_PER_RADIUS)
    left, right, apex = synthetic.hemisphere_landmarks(V, F)
    settings = dict(surface_req.settings, septal=(left, right), apex=apex)
    key = cache.frame_key(V, F, settings)
    return FrameRequest(f"hemisphere {radius:g} mm", key, cache.frame_path(key), V, F, settings)


class _MapOperator(worker.JobOperator):
    """Shared prepare/finish of the operators that map a detailed mesh."""

    kind = ""
    verb = ""

    @classmethod
    def poll(cls, context):
        ob = _active_detailed(context)
        return ob is not None and ob.cardiomap.surface is not None and not worker.busy()

    def target_request(self, context, surface_req):
        return None

    def positions(self, context, coords, moved, like=None):
        raise NotImplementedError

    def prepare(self, context):
        name, V, src = _detailed_request(context)
        dst = self.target_request(context, src)

        def compute(progress):
            frame, _ = src.get(progress)
            coords, flags = frame.forward(V, return_flags=True)
            moved = None
            if dst is not None:
                target, _ = dst.get(progress)
                moved, flags_back = target.inverse(coords, return_flags=True)
                flags = np.asarray(flags) | np.asarray(flags_back)
            return np.asarray(coords), np.asarray(flags), moved

        def finish(context, result):
            coords, flags, moved = result
            src_ob = bpy.data.objects.get(name)
            if src_ob is None:
                raise InputError(f"{name} was removed while it was being mapped")
            me = src_ob.data.copy()
            me.name = f"{name} {self.verb}"
            bridge.set_positions(me, self.positions(context, coords, moved, src_ob))
            ob = results.new_result_object(context, me.name, me, self.kind, name, coords, flags)
            self.report({'INFO'}, f"Added {ob.name}: {len(coords)} vertices of {name} mapped")
            n_bad = int(np.count_nonzero(flags))
            if n_bad:
                self.report({'WARNING'}, f"{n_bad} of {len(flags)} vertices could not be mapped "
                                         f"cleanly ({describe_flags(flags)}); they are kept and "
                                         "flagged in the cardiomap_flag attribute")
            return {'FINISHED'}

        return worker.Job(compute, finish, f"{self.bl_label}: {name}")


class CARDIOMAP_OT_map_to_reference(_MapOperator, bpy.types.Operator):
    """Add a copy of the detailed mesh in the normalized cylinder (LV) or half cylinder (RV)"""

    bl_idname = "cardiomap.map_to_reference"
    bl_label = "Map to Reference"
    bl_options = {'REGISTER', 'UNDO'}
    kind, verb = "REFERENCE", "reference"

    def positions(self, context, coords, moved, like=None):
        return _reference_positions(coords, context, like)


class CARDIOMAP_OT_transfer(_MapOperator, bpy.types.Operator):
    """Add a copy of the detailed mesh mapped into the target surface (another heart)"""

    bl_idname = "cardiomap.transfer"
    bl_label = "Transfer to Target"
    bl_options = {'REGISTER', 'UNDO'}
    kind, verb = "TRANSFER", "transferred"

    @classmethod
    def poll(cls, context):
        return super().poll(context) and context.scene.cardiomap.target is not None

    def target_request(self, context, surface_req):
        target = context.scene.cardiomap.target
        if target is None:
            raise InputError("choose a Target surface (CardioMap panel) to transfer onto")
        req = frame_request(context, target)
        if req.settings["ventricle"] != surface_req.settings["ventricle"]:
            raise InputError(f"{target.name} is a {req.settings['ventricle']} surface but "
                             f"{surface_req.name} is {surface_req.settings['ventricle']}: "
                             "choose a target of the same ventricle")
        return req

    def positions(self, context, coords, moved, like=None):
        return bridge.positions_from_mm(moved, context.scene, like)


class CARDIOMAP_OT_map_to_hemisphere(_MapOperator, bpy.types.Operator):
    """Add a copy of the detailed mesh mapped into a hemisphere of radius Reference Size"""

    bl_idname = "cardiomap.map_to_hemisphere"
    bl_label = "Map to Hemisphere"
    bl_options = {'REGISTER', 'UNDO'}
    kind, verb = "HEMISPHERE", "hemisphere"

    def target_request(self, context, surface_req):
        return hemisphere_request(context, surface_req)

    def positions(self, context, coords, moved, like=None):
        return bridge.positions_from_mm(moved, context.scene, like)


CLASSES = [CARDIOMAP_OT_map_to_reference, CARDIOMAP_OT_transfer, CARDIOMAP_OT_map_to_hemisphere]
