"""The Landmarks panel's operators: pick, swap and clear the landmarks of a bounding surface,
name extra ones, and propose them automatically.

- *Set Landmark* (Edit Mode, one vertex selected): that vertex becomes Septal Left, Septal Right
  or the Apex, once the engine accepts it (``core.check_frame_inputs``); *Swap Septal*, *Clear
  Landmarks*; *Add / Remove Named Landmark*: the extra landmarks Transfer pairs by name
  (:mod:`..blender.named_landmarks`).

Automatic landmarks are thin wrappers over the engine's automatic-landmark functions:

- *Propose RV Insertions* (on an RV surface, with the LV of the same heart): the two ends of the
  RV base edge's septal stretch become its septal landmarks, selected in Edit Mode so the user
  can accept them or move them with the Septal Left / Right buttons;
- *LV Septal from RV* (on an LV surface, with the RV whose septal landmarks are set): the LV's
  septal landmarks from the RV ones (paper §3.1);
- *Landmark Sensitivity* (on a surface with landmarks): how far each landmark can move before
  the flat map changes by more than a tolerance; stored as text on the surface.

The other ventricle is ``Object.cardiomap.other_ventricle``, else the one other selected surface
of the other ventricle, else the one surface of the other ventricle that names this one. Only
landmark properties (and the selection) change; no geometry is ever modified.
"""

import bpy
from bpy.props import EnumProperty, IntProperty, StringProperty

from ... import core
from ...core import CardioMapError, InputError
from ..blender import bridge, selection
from ..blender.landmarks import (
    LANDMARK_ATTR,
    check_landmarks,
    check_new_landmark,
    follow_landmarks,
    landmark_indices,
    landmark_name,
    record_position,
)
from ..blender.messages import for_ui, report_notes, ui_level
from ..blender.selection import has_role, select_elements
from ..jobs import worker
from ..jobs.frame_requests import frame_settings
from ..jobs.poll import poll, why_not

__all__ = ["other_ventricle", "sensitivity_text", "CLASSES"]

OTHER = {"LV": "RV", "RV": "LV"}


def _surface_of(ob, ventricle):
    return has_role(ob, 'SURFACE') and ob.cardiomap.ventricle == ventricle


def other_ventricle(context, ob):
    """The bounding surface of the other ventricle of ``ob``'s heart; raise InputError if none."""
    want = OTHER[ob.cardiomap.ventricle]
    named = ob.cardiomap.other_ventricle
    if named is not None:
        if not _surface_of(named, want):
            raise InputError(f"{ob.name}: its Other Ventricle {named.name} is not a bounding "
                             f"surface with Ventricle {want}; set its role and ventricle, or "
                             f"pick the {want} surface")
        return named
    for pool in ([o for o in context.selected_objects if o is not ob],
                 [o for o in context.scene.objects if o.cardiomap.other_ventricle == ob]):
        found = [o for o in pool if _surface_of(o, want)]
        if len(found) == 1:
            return found[0]
    raise InputError(f"{ob.name}: no {want} surface of the same heart; set Other Ventricle to "
                     f"the {want} bounding surface (or select it too)")


def _surface_arrays(ob, scene):
    """World mm V, F of surface ``ob`` (the engine checks them, naming the object)."""
    return bridge.mesh_to_arrays(ob, scene)


def _check_surface(ob, V, F):
    """The engine's check of surface ``ob`` (``core.check_frame_inputs``), errors named after it."""
    try:
        return core.check_frame_inputs(V, F)
    except InputError as exc:
        raise InputError(f"{ob.name}: {exc.text}", fix=exc.fix) from None


def _show_landmarks(context, ob, indices):
    """Edit Mode on ``ob`` alone (others deselected) with the vertices ``indices`` selected.

    Returns False when Blender cannot enter Edit Mode (e.g. ``ob`` is hidden).
    """
    try:
        if context.mode != 'OBJECT':
            bpy.ops.object.mode_set(mode='OBJECT')
        selection.activate(context, ob)
        context.tool_settings.mesh_select_mode = (True, False, False)
        select_elements(ob, indices)
    except RuntimeError:
        return False
    return True


def _set_septal(ob, left, right):
    s = ob.cardiomap
    s.septal_left, s.septal_right = int(left), int(right)
    record_position(s, "septal_left")
    record_position(s, "septal_right")


LANDMARKS = [
    ("SEPTAL_LEFT", "Septal Left", "P_L: the INFERIOR (posterior) RV insertion on the base edge, where "
     "the septum meets the free wall towards the diaphragm"),
    ("SEPTAL_RIGHT", "Septal Right", "P_R: the ANTERIOR RV insertion on the base edge, where the septum "
     "meets the free wall towards the chest"),
    ("APEX", "Apex", "Apex landmark (automatic unless set)"),
]


def _surface_why_not(context, idle=True):
    return why_not(context, role='SURFACE', idle=idle)


class CARDIOMAP_OT_set_landmark(bpy.types.Operator):
    """Use the one selected vertex as this landmark of the bounding surface"""

    bl_idname = "cardiomap.set_landmark"
    bl_label = "Set Landmark"
    bl_options = {'REGISTER', 'UNDO'}

    landmark: EnumProperty(name="Landmark", items=LANDMARKS)

    @classmethod
    def poll(cls, context):
        return poll(cls, context, why_not(context, role='SURFACE', modes=('EDIT_MESH',)))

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
        return poll(cls, context, why)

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
        return poll(cls, context, _surface_why_not(context, idle=False))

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


class CARDIOMAP_OT_add_named_landmark(bpy.types.Operator):
    """Name the one selected vertex as a landmark (a vertex of that name moves to it)"""

    bl_idname = "cardiomap.add_named_landmark"
    bl_label = "Add Named Landmark"
    bl_options = {'REGISTER', 'UNDO'}

    name: StringProperty(name="Name", default="landmark",
                         description="Name shared by the corresponding landmark on other surfaces")

    @classmethod
    def poll(cls, context):
        return poll(cls, context, why_not(context, role='SURFACE', modes=('EDIT_MESH',)))

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        ob = context.edit_object
        name = self.name.strip()
        if not name:
            self.report({'ERROR'}, "Give the landmark a name")
            return {'CANCELLED'}
        index = selection.one_selected_vertex(self, ob)
        if index is None:
            return {'CANCELLED'}
        items = ob.cardiomap.named_landmarks
        item = next((it for it in items if landmark_name(it) == name), None)
        if item is None:
            item = items.add()
        item.label, item.name = name, ""       # (an item of an older file: upgraded)
        item.vertex = index
        record_position(item, "vertex")        # to follow the vertex through later edits
        self.report({'INFO'}, f"{ob.name}: landmark {name!r} = vertex {index}")
        return {'FINISHED'}


class CARDIOMAP_OT_remove_named_landmark(bpy.types.Operator):
    """Remove this named landmark of the bounding surface"""

    bl_idname = "cardiomap.remove_named_landmark"
    bl_label = "Remove Named Landmark"
    bl_options = {'REGISTER', 'UNDO'}

    index: IntProperty(name="Index", default=0, min=0)

    @classmethod
    def poll(cls, context):
        return poll(cls, context, why_not(context, role='SURFACE'))

    def execute(self, context):
        items = context.active_object.cardiomap.named_landmarks
        if self.index >= len(items):
            self.report({'ERROR'}, f"There is no named landmark {self.index}")
            return {'CANCELLED'}
        items.remove(self.index)
        return {'FINISHED'}


class _AutoLandmarkOperator:
    """On the active bounding surface of ``ventricle``; CardioMapError -> ERROR, nothing changed."""

    bl_options = {'REGISTER', 'UNDO'}
    ventricle = None

    @classmethod
    def poll(cls, context):
        why = why_not(context, role='SURFACE', modes=('OBJECT', 'EDIT_MESH'),
                                idle=True)
        if not why and context.active_object.cardiomap.ventricle != cls.ventricle:
            why = (f"Works on an {cls.ventricle} surface: {context.active_object.name} is "
                   f"{context.active_object.cardiomap.ventricle}")
        return poll(cls, context, why)

    def execute(self, context):
        ob = context.active_object
        try:
            other = other_ventricle(context, ob)
            left, right, lines, notes = self.run(context, ob, other)
        except CardioMapError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        ob.cardiomap.other_ventricle = other
        _set_septal(ob, left, right)
        shown = ("selected in Edit Mode: keep them, or pick others with Septal Left / Right"
                 if _show_landmarks(context, ob, (left, right)) else
                 "could not enter Edit Mode to select them (is the object hidden?)")
        self.report({'INFO'}, f"{ob.name}: septal left = vertex {left}, right = vertex {right} "
                              f"({lines}); {shown}")
        for note in notes:
            self.report(ui_level(note), for_ui(note, f"{ob.name}: "))
        return {'FINISHED'}


class CARDIOMAP_OT_propose_rv_insertions(_AutoLandmarkOperator, bpy.types.Operator):
    """Septal landmarks of the active RV surface: the ends of its base edge's stretch along the LV"""

    bl_idname = "cardiomap.propose_rv_insertions"
    bl_label = "Propose RV Insertions"
    ventricle = "RV"

    def run(self, context, rv, lv):
        V_lv, F_lv = _surface_arrays(lv, context.scene)
        V_rv, F_rv = _surface_arrays(rv, context.scene)
        _check_surface(lv, V_lv, F_lv)
        _check_surface(rv, V_rv, F_rv)
        i, j, info = core.propose_rv_insertions(V_lv, F_lv, V_rv, F_rv)
        d = info.distances
        text = (f"{d[0]:.1f} and {d[1]:.1f} mm from {lv.name}; {len(info.stretch)} base-edge "
                f"vertices within {info.threshold:.1f} mm of it")
        return i, j, text, list(info.notes)


class CARDIOMAP_OT_lv_septal_from_rv(_AutoLandmarkOperator, bpy.types.Operator):
    """Septal landmarks of the active LV surface from those of the RV of the same heart"""

    bl_idname = "cardiomap.lv_septal_from_rv"
    bl_label = "LV Septal from RV"
    ventricle = "LV"

    def run(self, context, lv, rv):
        followed = follow_landmarks(rv)
        V_rv, F_rv = _surface_arrays(rv, context.scene)
        rv_in = check_landmarks(rv, V_rv, F_rv, frame_settings(rv))
        s = rv.cardiomap
        V_lv, F_lv = _surface_arrays(lv, context.scene)
        _check_surface(lv, V_lv, F_lv)
        i, j, info = core.lv_septal_from_rv(V_lv, F_lv, V_rv[list(rv_in.septal)])
        d = info.distances
        text = (f"from {rv.name}'s vertices {s.septal_left}, {s.septal_right}; snapped "
                f"{d[0]:.1f} and {d[1]:.1f} mm onto the base edge")
        return i, j, text, [core.Note(n) for n in followed] + list(rv_in.notes) + list(info.notes)


_UNITS = {"left": ("vertex", "vertices"), "right": ("vertex", "vertices"),
          "apex": ("ring", "rings")}


def sensitivity_text(results, tol, landmarks):
    """One short line per landmark, e.g. ``left 644: 2 vertices / 2.3 mm``.

    ``results``: ``core.Sensitivity`` list; ``landmarks``: (left, right, apex or
    None). "or more" when no move tried exceeded ``tol``; for 0 steps, the change of one step.
    """
    lines = []
    for r, index in zip(results, landmarks):
        one, many = _UNITS[r.name]
        label = f"{r.name} {'auto' if index is None else index}"
        if r.steps == 0:
            first = r.changes.get(1, float("nan"))
            lines.append(f"{label}: under 1 {one} (1 {one} changes the map by {first:.3f})")
        else:
            more = " or more" if all(c <= tol for c in r.changes.values()) else ""
            unit = one if r.steps == 1 else many
            lines.append(f"{label}: {r.steps} {unit}{more} / {r.distance_mm:.1f} mm")
    return lines


class CARDIOMAP_OT_landmark_sensitivity(worker.JobOperator, bpy.types.Operator):
    """How far each landmark can move before the flat map changes by more than the tolerance"""

    bl_idname = "cardiomap.landmark_sensitivity"
    bl_label = "Landmark Sensitivity"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return poll(cls, context, why_not(
            context, role='SURFACE', modes=('OBJECT', 'EDIT_MESH'), idle=True))

    def prepare(self, context):
        ob = context.active_object
        for note in follow_landmarks(ob):
            self.report({'INFO'}, note)
        V, F = _surface_arrays(ob, context.scene)
        settings = frame_settings(ob)
        check_landmarks(ob, V, F, settings)
        left, right, apex = landmark_indices(ob)
        tol = float(ob.cardiomap.sensitivity_tolerance)
        name = ob.name

        def compute(progress):
            return core.landmark_sensitivity(
                V, F, settings.ventricle, (left, right), apex=apex, tol=tol,
                radial_exponent=settings.radial_exponent, progress=progress)

        def finish(context, results):
            target = bpy.data.objects.get(name)
            if target is None:
                raise InputError(f"{name} was removed during the sensitivity analysis")
            lines = sensitivity_text(results, tol, (left, right, apex))
            target.cardiomap.sensitivity = "; ".join([f"Tolerance {tol:g}:", *lines])
            self.report({'INFO'}, f"{name}: largest landmark moves with a flat-map change "
                                  f"<= {tol:g}: " + "; ".join(lines))
            for r in results:            # the engine says which landmark needs care
                report_notes(self, r.notes, f"{name}: ")
            return {'FINISHED'}

        return worker.Job(compute, finish, f"Landmark sensitivity of {name}")


CLASSES = [CARDIOMAP_OT_set_landmark, CARDIOMAP_OT_swap_septal, CARDIOMAP_OT_clear_landmarks,
           CARDIOMAP_OT_add_named_landmark, CARDIOMAP_OT_remove_named_landmark,
           CARDIOMAP_OT_propose_rv_insertions, CARDIOMAP_OT_lv_septal_from_rv,
           CARDIOMAP_OT_landmark_sensitivity]
