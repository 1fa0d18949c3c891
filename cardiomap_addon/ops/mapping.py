"""The Map panel's operators: a detailed mesh M to the reference frame, onto another heart, a
hemisphere, or every frame of a sequence.

Each adds a new object (M's mesh copied, vertices moved) to the "CardioMap" collection and
never changes M or the surfaces; points that could not be mapped cleanly are kept, flagged in
``cardiomap_flag`` and counted in a WARNING report. The engine does the mapping
(``Frame.forward``, ``core.transfer``), with progress and ESC to cancel. With the scene's
*Refine Correspondence* (off by default) Transfer to Target fits ``core.refine_warp`` first, as a
stage of its own (it takes no progress callback: ESC stops the job when the fit ends), and
reports how far apart the surfaces were before and after from its ``RefineReport``.

*Transfer to Sequence* maps M onto every frame of a beating heart, as one animated mesh. The
frames are the bounding surfaces in the collection chosen as **Frames** (CardioMap panel, Map),
in the order of their names (numbers in names compare as numbers: "frame 2" before "frame 10").
The engine (``core.transfer_sequence``) maps M onto each; where the frames share one template (a
fitted model's phases: the same vertices and faces), the mesh follows the template's motion from
the first frame, else each frame gets its own transfer (the report says which). The result is
ONE new object in the "CardioMap" collection: M's mesh at the first frame, a shape key per frame
(named after its surface) keyed on the timeline, from the scene's start frame, ``Frames per
Phase`` apart: each key's value is 1 on its frame and 0 on the others (linear in between, so the
phases blend while it plays); the scene's end frame is set to the last phase. M, the surfaces
and the collection are never changed.
"""

import re

import bpy
import numpy as np
from bpy.props import IntProperty

from ... import core
from ...core import InputError
from ...core.constants import describe_flags
from ..blender import bridge, messages, named_landmarks, results, selection, settings
from ..jobs import worker
from ..jobs.frame_requests import detailed_request, frame_request, hemisphere_request
from ..jobs.poll import detailed_why_not, poll

__all__ = ["CLASSES", "map_job", "sequence_job", "sequence_targets", "shape_key_fcurves"]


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
    workers = int(settings.preferences(context).workers)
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
        return detailed_why_not(context)

    @classmethod
    def poll(cls, context):
        return poll(cls, context, cls.why_not(context))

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


# --- Transfer to Sequence ---------------------------------------------------------------------

_SEQUENCE = "SEQUENCE"   # the result kind of Transfer to Sequence


def _natural(name):
    """Sort key of a name with its numbers compared as numbers."""
    return [(0, int(p), "") if p.isdigit() else (1, 0, p.lower()) for p in re.split(r"(\d+)", name) if p]


def sequence_targets(context):
    """The frames' surface objects in order (the Frames collection, by name). Raises InputError."""
    coll = context.scene.cardiomap_sequence
    if coll is None:
        raise InputError("choose the Frames collection (CardioMap panel, Map): the bounding surfaces "
                         "of the sequence, in the order of their names")
    obs = sorted(coll.objects, key=lambda ob: _natural(ob.name))
    if not obs:
        raise InputError(f"the Frames collection {coll.name} is empty: put the bounding surfaces of "
                         "the sequence in it")
    wrong = [ob.name for ob in obs if not selection.is_mesh(ob) or ob.cardiomap.role != 'SURFACE']
    if wrong:
        raise InputError(f"{', '.join(wrong[:3])}{' ...' if len(wrong) > 3 else ''} in the Frames "
                         f"collection {coll.name} {'is' if len(wrong) == 1 else 'are'} not a bounding "
                         "surface: set the Role to Bounding Surface, or move it out of the collection")
    return obs


def sequence_job(context, report, step=1):
    """The :class:`worker.Job` transferring the active detailed mesh onto every frame; main thread."""
    name, V, src = detailed_request(context)
    targets = sequence_targets(context)
    reqs = []
    for ob in targets:
        req = frame_request(context, ob)
        if req.settings.ventricle != src.settings.ventricle:
            raise InputError(f"{ob.name} (Frames) is a {req.settings.ventricle} surface but {src.name} is "
                             f"{src.settings.ventricle}: every frame must be of the same ventricle")
        reqs.append(req)
    pairs = named_landmarks.landmark_pairs(context.active_object.cardiomap.surface, targets[0])
    names = [ob.name for ob in targets]
    workers = int(settings.preferences(context).workers)
    refine = context.scene.cardiomap.refine_correspondence
    for note in src.notes + [n for r in reqs for n in r.notes]:
        report({'INFO'}, note)
    builds = 1 + len(reqs)
    build_to = min(0.5, 0.1 * builds)

    def compute(progress):
        frame, _ = src.get(worker.span(progress, 0.0, build_to / builds))
        frames = []
        for k, req in enumerate(reqs, start=1):
            frames.append(req.get(worker.span(progress, build_to * k / builds,
                                              build_to * (k + 1) / builds))[0])
        start, extra = build_to, {}
        if refine:              # extra={} keeps the plain sequence bit-identical
            extra = {"refine": True}
            start = build_to + 0.5 * (1.0 - build_to) / len(frames)
            progress(build_to, "refining the correspondence onto frame 1 (fitting the warp)")
            core.refine_warp(frame, frames[0], pairs)        # cached: the sequence reuses it
        res = core.transfer_sequence(V, frame, frames, landmarks=pairs, workers=workers,
                                     progress=worker.span(progress, start, 1.0), **extra)
        fits = []
        if refine:              # the warps the sequence used, from the cache (no new work)
            used = frames[:1] if res.follows_template else frames
            fits = [core.refine_warp(frame, t, pairs).refine_report for t in used]
        return res, fits

    def finish(context, result):
        res, fits = result
        src_ob = bpy.data.objects.get(name)
        if src_ob is None:
            raise InputError(f"{name} was removed while it was being mapped")
        like = bpy.data.objects.get(names[0]) or src_ob
        me = src_ob.data.copy()
        me.name = f"{name} sequence"
        positions = [bridge.positions_from_mm(P, context.scene, like) for P in res.positions]
        bridge.set_positions(me, positions[0])
        flags = np.bitwise_or.reduce(res.flags, axis=0)
        ob = results.new_result_object(context, me.name, me, _SEQUENCE, name, res.coords, flags)
        _write_shape_keys(context, ob, names, positions, step)
        rule = ("follows the frames' shared template" if res.follows_template
                else "one transfer per frame")
        last = context.scene.frame_end
        report({'INFO'}, f"Added {ob.name}: {len(V)} vertices of {name} on {len(names)} frames "
                         f"({rule}), a shape key per frame keyed on frames "
                         f"{context.scene.frame_start}-{last}")
        for note in res.notes:
            report({'INFO'}, note)
        for k, fit in enumerate(fits):
            report({'INFO'}, messages.refine_text(fit, f" onto {names[k]}"))
        n_bad = int(np.count_nonzero(flags))
        if n_bad:
            report({'WARNING'}, f"{n_bad} of {len(flags)} vertices could not be mapped cleanly on some "
                                f"frame ({describe_flags(flags)}); they are kept and flagged in the "
                                "cardiomap_flag attribute")
        return {'FINISHED'}

    return worker.Job(compute, finish, f"Transfer to Sequence: {name} onto {len(names)} frames")


def _write_shape_keys(context, ob, names, positions, step):
    """A Basis and one shape key per frame on ``ob``, keyed 1 on its frame, 0 on the others."""
    if ob.data.shape_keys is not None:        # M's own shape keys came with the copy
        ob.shape_key_clear()
    ob.shape_key_add(name="Basis", from_mix=False)
    keys = []
    for k, (label, P) in enumerate(zip(names, positions), start=1):
        key = ob.shape_key_add(name=f"{k:0{len(str(len(names)))}d} {label}", from_mix=False)
        key.data.foreach_set("co", np.ascontiguousarray(P, dtype=np.float32).ravel())
        keys.append(key)
    scene = context.scene
    start = scene.frame_start
    for j in range(len(keys)):
        for k, key in enumerate(keys):
            key.value = 1.0 if j == k else 0.0
            key.keyframe_insert("value", frame=start + j * step)
    for fc in shape_key_fcurves(ob.data.shape_keys):
        for kp in fc.keyframe_points:
            kp.interpolation = 'LINEAR'
    scene.frame_end = start + (len(keys) - 1) * step
    scene.frame_set(start)


def shape_key_fcurves(key):
    """The fcurves animating shape key datablock ``key`` (Blender 4.2 actions and 4.4+ slots)."""
    ad = key.animation_data
    if ad is None or ad.action is None:
        return []
    if hasattr(ad.action, "fcurves"):         # 4.2: the action holds them
        return list(ad.action.fcurves)
    from bpy_extras import anim_utils  # 4.4+: layered actions, one channel bag per slot
    bag = anim_utils.action_get_channelbag_for_slot(ad.action, ad.action_slot)
    return [] if bag is None else list(bag.fcurves)


class CARDIOMAP_OT_transfer_sequence(worker.JobOperator, bpy.types.Operator):
    """Add one copy of the detailed mesh transferred onto every surface of the Frames collection
    (in the order of their names), with a shape key per frame keyed on the timeline"""

    bl_idname = "cardiomap.transfer_sequence"
    bl_label = "Transfer to Sequence"
    bl_options = {'REGISTER', 'UNDO'}

    frame_step: IntProperty(name="Frames per Phase", default=1, min=1, max=1000,
                            description="Timeline frames from one phase of the sequence to the next")

    @classmethod
    def why_not(cls, context):
        why = detailed_why_not(context)
        if not why and context.scene.cardiomap_sequence is None:
            why = "Choose the Frames collection: the surfaces of the sequence (CardioMap panel, Map)"
        return why

    @classmethod
    def poll(cls, context):
        return poll(cls, context, cls.why_not(context))

    def prepare(self, context):
        return sequence_job(context, self.report, self.frame_step)


CLASSES = [CARDIOMAP_OT_map_to_reference, CARDIOMAP_OT_transfer, CARDIOMAP_OT_map_to_hemisphere,
           CARDIOMAP_OT_transfer_sequence]
