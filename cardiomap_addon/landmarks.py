"""Landmarks of a bounding surface: reading them from the object, following edits, checking them.

Landmarks are vertex indices of the surface S stored on ``Object.cardiomap``: the septal
points P_L and P_R must lie on the base edge dS (its one boundary loop) and differ; the apex is
automatic unless set; the named landmarks (:mod:`.named_landmarks`) are items of
``named_landmarks``. With each index the vertex's local position is kept (``<name>_at``,
recorded by the operators that set landmarks and adopted on first use for an index set
otherwise, see :func:`record_position`), so that after an edit that renumbers the vertices
:func:`follow_landmarks` finds the vertex again, or clears the landmark and says so, instead of
silently pointing at another vertex. (No property ``update`` callbacks: the bpy 4.2 module
crashes at exit with them.) Whether landmarks are valid is the engine's question
(``core.check_frame_inputs``, the check Build Frame runs): its ``InputError`` is passed on with
the object's name.
"""

import numpy as np
from bpy.props import FloatVectorProperty, IntProperty

from .. import core
from ..core import InputError
from . import bridge

__all__ = ["LANDMARK_ATTR", "landmark_indices", "position_property", "recorded_property",
           "record_position", "still_there", "tracked_landmarks", "follow_landmarks",
           "check_new_landmark", "check_landmarks", "FOLLOW_TOL_REL"]

LANDMARK_ATTR = {"SEPTAL_LEFT": "septal_left", "SEPTAL_RIGHT": "septal_right", "APEX": "apex"}
FOLLOW_TOL_REL = 1e-6     # a vertex within this x the mesh's size of a landmark's position is it


def _label(attr):
    return attr.replace("_", " ")


def landmark_indices(ob):
    """``(septal_left, septal_right, apex)`` of ``ob``; apex None when automatic or unset."""
    s = ob.cardiomap
    apex = None if (s.apex_auto or s.apex < 0) else s.apex
    return s.septal_left, s.septal_right, apex


def position_property(attr):
    """The ``<attr>_at`` property of a landmark index ``attr`` (its vertex's local position)."""
    return FloatVectorProperty(name=f"{attr} position", size=3, options={'HIDDEN'},
                               description="Local position of the landmark's vertex when it "
                                           "was set (to find it again after an edit)")


def recorded_property(attr):
    """The ``<attr>_recorded`` property: the index that ``<attr>_at`` belongs to."""
    return IntProperty(name=f"{attr} recorded", default=-1, options={'HIDDEN'},
                       description="The landmark index its recorded position belongs to")


def record_position(holder, attr):
    """Keep the local position of landmark index ``holder.<attr>`` with the index.

    ``holder``: a property group of an object holding ``<attr>``, ``<attr>_at`` and
    ``<attr>_recorded`` (``ob.cardiomap`` with 'septal_left', ..., or a named landmark item with
    'vertex'). Stores the vertex's position in ``<attr>_at`` and the index it belongs to in
    ``<attr>_recorded`` (-1 when the index is not a vertex of the mesh). Works in Edit Mode.
    """
    ob = holder.id_data
    index = getattr(holder, attr)
    me = getattr(ob, "data", None)
    if me is not None and hasattr(me, "vertices") and ob.mode == 'EDIT':
        ob.update_from_editmode()
    if me is not None and hasattr(me, "vertices") and 0 <= index < len(me.vertices):
        setattr(holder, attr + "_at", tuple(me.vertices[index].co))
        setattr(holder, attr + "_recorded", index)
    else:
        setattr(holder, attr + "_recorded", -1)


def still_there(holder, attr, co):
    """False when landmark ``holder.<attr>``'s recorded vertex is no longer at its index (mesh
    edited).

    ``co``: the vertex's current local position. True for a landmark without a recorded
    position (nothing to compare with).
    """
    if getattr(holder, attr + "_recorded") != getattr(holder, attr):
        return True
    at = getattr(holder, attr + "_at")
    return max(abs(a - b) for a, b in zip(at, co)) <= FOLLOW_TOL_REL * max(1.0, *map(abs, at))


def tracked_landmarks(ob):
    """``[(holder, attr, label, how to pick it again)]`` for every set landmark of ``ob``: the
    septal pair, the apex when not automatic, and the named landmarks."""
    s = ob.cardiomap
    out = [(s, a, f"{_label(a)} landmark", "select one vertex, press the landmark's button")
           for a in LANDMARK_ATTR.values()
           if not (a == "apex" and s.apex_auto) and getattr(s, a) >= 0]
    out += [(item, "vertex", f"named landmark {item.name.strip()!r}",
             f"select one vertex, Add Named Landmark {item.name.strip()!r}")
            for item in s.named_landmarks if item.vertex >= 0]
    return out


def follow_landmarks(ob):
    """Re-find each landmark of ``ob`` (septal, apex, named) at its recorded position after a
    mesh edit.

    Returns notes ("septal left landmark followed its vertex: 644 -> 630"). A landmark whose
    vertex is gone (no vertex at its position) is cleared, and InputError says which to pick
    again. A landmark without a recorded position (set before positions were kept, or by a
    script) adopts its vertex's current position.
    """
    if ob.mode == 'EDIT':
        ob.update_from_editmode()
    co = bridge.vertex_positions(ob.data).astype(np.float64)
    if len(co) == 0:
        return []
    tol = FOLLOW_TOL_REL * max(float(np.ptp(co, axis=0).max()), 1e-12)
    notes, gone, how = [], [], []
    for holder, attr, label, pick in tracked_landmarks(ob):
        index = getattr(holder, attr)
        if getattr(holder, attr + "_recorded") != index:   # set by a script, or before positions
            record_position(holder, attr)                  # were kept: its vertex is the landmark
            continue
        at = np.array(getattr(holder, attr + "_at"), dtype=np.float64)
        if index < len(co) and np.linalg.norm(co[index] - at) <= tol:
            continue
        dist = np.linalg.norm(co - at, axis=1)
        j = int(np.argmin(dist))
        if dist[j] <= tol:
            setattr(holder, attr, j)
            record_position(holder, attr)
            notes.append(f"{ob.name}: the {label} followed its vertex after the edit (vertex "
                         f"{index} is now vertex {j})")
        else:
            setattr(holder, attr, -1)
            gone.append(f"the {label} (vertex {index})")
            how.append(pick)
    if gone:
        raise InputError(f"{ob.name}: {' and '.join(gone)} no longer exist: the mesh was edited "
                         "and no vertex is left where they were, so they were cleared; pick them "
                         f"again (Edit Mode: {'; '.join(dict.fromkeys(how))})")
    return notes


def _named(ob, exc):
    """The engine's InputError about ``ob``'s surface, with the object's name in front."""
    return InputError(f"{ob.name}: {exc}", fix=getattr(exc, "fix", ""))


def _require_set(ob, attr):
    if getattr(ob.cardiomap, attr) < 0:
        label = _label(attr)
        raise InputError(f"{ob.name}: the {label} landmark is not set; in Edit Mode select one "
                         f"vertex of the base edge and press '{label.title()}'")


def check_new_landmark(ob, which, index, V, F):
    """Raise InputError unless vertex ``index`` can become landmark ``which`` ('SEPTAL_LEFT', ...)
    of surface ``ob`` (V mm, F); the engine decides (``core.check_frame_inputs``)."""
    septal = {"SEPTAL_LEFT": (index, None), "SEPTAL_RIGHT": (None, index)}.get(which)
    try:
        return core.check_frame_inputs(V, F, septal, index if which == "APEX" else None)
    except InputError as exc:
        raise _named(ob, exc) from None


def check_landmarks(ob, V, F, settings=None):
    """Check surface ``ob`` (V mm, F) and all its landmarks as Build Frame will ->
    ``core.FrameInputs`` (the engine's check, ``core.check_frame_inputs``); raise InputError."""
    _require_set(ob, "septal_left")
    _require_set(ob, "septal_right")
    left, right, apex = landmark_indices(ob)
    try:
        return core.check_frame_inputs(V, F, (left, right), apex, settings)
    except InputError as exc:
        raise _named(ob, exc) from None


CLASSES = []
