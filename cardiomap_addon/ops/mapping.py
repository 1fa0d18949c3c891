"""Operators mapping a detailed mesh M: to the reference frame, onto another heart, a hemisphere.

Each adds a new object (M's mesh copied, vertices moved) to the "CardioMap" collection and
never changes M or the surfaces; points that could not be mapped cleanly are kept, flagged in
``cardiomap_flag`` and counted in a WARNING report. The engine does the mapping
(``Frame.forward``, ``core.transfer``), with progress and ESC to cancel. With the scene's
*Refine Correspondence* (off by default) Transfer to Target fits ``core.refine_warp`` first, as a
stage of its own (it takes no progress callback: ESC stops the job when the fit ends), and
reports how far apart the surfaces were before and after from its ``RefineReport``.
"""

import bpy
import numpy as np

from ... import core
from ...core import InputError
from ...core.constants import describe_flags
from ..blender import bridge, messages, named_landmarks, results, selection
from ..jobs import worker
from ..jobs.frame_requests import detailed_request, frame_request, hemisphere_request
from ..ui import preferences

__all__ = ["CLASSES", "map_job"]


def _target_request(context, kind, src):
    if kind == "REFERENCE":
        return None
    if kind == "HEMISPHERE":
        return hemisphere_request(context, src, context.active_object)
    target = context.scene.cardiomap.target
    if target is None:
        raise InputError("choose a Target surface (CardioMap panel) to transfer onto")
    req = frame_request(context, target)
    if req.settings.ventricle != src.settings.ventricle:
        raise InputError(f"{target.name} is a {req.settings.ventricle} surface but {src.name} is "
                         f"{src.settings.ventricle}: choose a target of the same ventricle")
    return req


_VERB = {"REFERENCE": "reference", "TRANSFER": "transferred", "HEMISPHERE": "hemisphere"}


def map_job(context, kind, report):
    """The :class:`worker.Job` mapping the active detailed mesh (``kind``: 'REFERENCE',
    'TRANSFER' or 'HEMISPHERE'); ``report(level, text)`` is the operator's. Main thread."""
    name, V, src = detailed_request(context)
    dst = _target_request(context, kind, src)
    workers = int(preferences.get(context).workers)
    refine = kind == "TRANSFER" and context.scene.cardiomap.refine_correspondence
    pairs = (named_landmarks.landmark_pairs(context.active_object.cardiomap.surface,
                                            context.scene.cardiomap.target)
             if kind == "TRANSFER" else None)       # names both surfaces carry (issue 13)
    for note in src.notes + (dst.notes if dst is not None else []):
        report({'INFO'}, note)
    if kind == "TRANSFER":
        report({'INFO'}, named_landmarks.match_text(context.active_object.cardiomap.surface,
                                                    context.scene.cardiomap.target))

    def compute(progress):
        build_to = 0.3 if dst is None else 0.2
        frame, _ = src.get(worker.span(progress, 0.0, build_to))
        if dst is None:
            coords, flags = frame.forward(V, return_flags=True, workers=workers,
                                          progress=worker.span(progress, build_to, 1.0))
            return coords, flags, None, None
        target, _ = dst.get(worker.span(progress, build_to, 2 * build_to))
        start = 2 * build_to
        fit = None
        if refine:              # the fit takes no progress callback: a stage of its own
            start = 0.7
            progress(2 * build_to, "refining the correspondence (fitting the warp of the flat map)")
            fit = core.refine_warp(frame, target, pairs).refine_report   # cached with the frames
        coords, moved, flags = core.transfer(V, frame, target, return_flags=True, landmarks=pairs,
                                             return_coords=True, workers=workers, refine=refine,
                                             progress=worker.span(progress, start, 1.0))
        return coords, flags, moved, fit

    def finish(context, result):
        coords, flags, moved, fit = result
        src_ob = bpy.data.objects.get(name)
        if src_ob is None:
            raise InputError(f"{name} was removed while it was being mapped")
        me = src_ob.data.copy()
        me.name = f"{name} {_VERB[kind]}"
        if moved is None:            # reference units, placed beside M
            bridge.set_positions(me, bridge.reference_positions(coords, context.scene, src_ob))
        else:
            like = context.scene.cardiomap.target if kind == "TRANSFER" else src_ob   # the result's unit
            bridge.set_positions(me, bridge.positions_from_mm(moved, context.scene, like))
        beside = (results.world_bounds(bridge.positions_from_mm(V, context.scene, src_ob))
                  if kind != "TRANSFER" else None)       # a transfer lies inside its target
        ob = results.new_result_object(context, me.name, me, kind, name, coords, flags,
                                       beside=beside)
        where = "inside the target" if kind == "TRANSFER" else f"beside {name}"
        report({'INFO'}, f"Added {ob.name} ({where}): {len(coords)} vertices of {name} mapped")
        if fit is not None:
            report({'INFO'}, messages.refine_text(fit))
        n_bad = int(np.count_nonzero(flags))
        if n_bad:
            report({'WARNING'}, f"{n_bad} of {len(flags)} vertices could not be mapped cleanly "
                                f"({describe_flags(flags)}); they are kept and flagged in the "
                                "cardiomap_flag attribute")
        return {'FINISHED'}

    label = {"REFERENCE": "Map to Reference", "TRANSFER": "Transfer to Target",
             "HEMISPHERE": "Map to Hemisphere"}[kind]
    return worker.Job(compute, finish, f"{label}: {name}")


class _MapOperator(worker.JobOperator):
    """Shared poll/prepare of the operators that map a detailed mesh."""

    kind = ""

    @classmethod
    def why_not(cls, context):
        return selection.detailed_why_not(context)

    @classmethod
    def poll(cls, context):
        return selection.poll(cls, context, cls.why_not(context))

    def prepare(self, context):
        return map_job(context, self.kind, self.report)


class CARDIOMAP_OT_map_to_reference(_MapOperator, bpy.types.Operator):
    """Add a copy of the detailed mesh in the normalized cylinder (LV) or half cylinder (RV)"""

    bl_idname = "cardiomap.map_to_reference"
    bl_label = "Map to Reference"
    bl_options = {'REGISTER', 'UNDO'}
    kind = "REFERENCE"


class CARDIOMAP_OT_transfer(_MapOperator, bpy.types.Operator):
    """Add a copy of the detailed mesh mapped into the target surface (another heart)"""

    bl_idname = "cardiomap.transfer"
    bl_label = "Transfer to Target"
    bl_options = {'REGISTER', 'UNDO'}
    kind = "TRANSFER"

    @classmethod
    def why_not(cls, context):
        why = super().why_not(context)
        if not why and context.scene.cardiomap.target is None:
            why = "Choose a Target surface to transfer onto (CardioMap panel, Map)"
        return why


class CARDIOMAP_OT_map_to_hemisphere(_MapOperator, bpy.types.Operator):
    """Add a copy of the detailed mesh mapped into a hemisphere of radius Reference Size"""

    bl_idname = "cardiomap.map_to_hemisphere"
    bl_label = "Map to Hemisphere"
    bl_options = {'REGISTER', 'UNDO'}
    kind = "HEMISPHERE"


CLASSES = [CARDIOMAP_OT_map_to_reference, CARDIOMAP_OT_transfer, CARDIOMAP_OT_map_to_hemisphere]
