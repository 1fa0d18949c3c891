"""Landmarks of a bounding surface: reading them from the object, following edits, checking them.

Landmarks are vertex indices of the surface S stored on ``Object.cardiomap``: the septal
points P_L and P_R must lie on the base edge dS (its one boundary loop) and differ; the apex is
automatic unless set. With each index the vertex's local position is kept (``<name>_at``,
recorded by the operators that set landmarks and adopted on first use for an index set
otherwise, see :func:`record_position`), so that after an edit that renumbers the vertices
:func:`follow_landmarks` finds the vertex again, or clears the landmark and says so, instead of
silently pointing at another vertex. (No property ``update`` callbacks: the bpy 4.2 module
crashes at exit with them.) Checks raise the engine's
``InputError`` with the fix in the message.
"""

import numpy as np

from ..core import InputError
from . import bridge

__all__ = ["LANDMARK_ATTR", "landmark_indices", "record_position", "still_there", "follow_landmarks",
           "check_landmark", "check_landmarks", "FOLLOW_TOL_REL"]

LANDMARK_ATTR = {"SEPTAL_LEFT": "septal_left", "SEPTAL_RIGHT": "septal_right", "APEX": "apex"}
FOLLOW_TOL_REL = 1e-6     # a vertex within this x the mesh's size of a landmark's position is it


def _label(attr):
    return attr.replace("_", " ")


def landmark_indices(ob):
    """``(septal_left, septal_right, apex)`` of ``ob``; apex None when automatic or unset."""
    s = ob.cardiomap
    apex = None if (s.apex_auto or s.apex < 0) else s.apex
    return s.septal_left, s.septal_right, apex


def record_position(settings, attr):
    """Keep the local position of landmark ``attr`` ('septal_left', ...) with its index.

    Stores the vertex's position in ``<attr>_at`` and the index it belongs to in
    ``<attr>_recorded`` (-1 when the index is not a vertex of the mesh).
    """
    ob = settings.id_data
    index = getattr(settings, attr)
    me = getattr(ob, "data", None)
    if me is not None and hasattr(me, "vertices") and 0 <= index < len(me.vertices):
        setattr(settings, attr + "_at", tuple(me.vertices[index].co))
        setattr(settings, attr + "_recorded", index)
    else:
        setattr(settings, attr + "_recorded", -1)


def still_there(settings, attr, co):
    """False when landmark ``attr``'s recorded vertex is no longer at its index (mesh edited).

    ``co``: the vertex's current local position. True for a landmark without a recorded
    position (nothing to compare with).
    """
    if getattr(settings, attr + "_recorded") != getattr(settings, attr):
        return True
    at = getattr(settings, attr + "_at")
    return max(abs(a - b) for a, b in zip(at, co)) <= FOLLOW_TOL_REL * max(1.0, *map(abs, at))


def _used(ob):
    s = ob.cardiomap
    return [a for a in LANDMARK_ATTR.values() if not (a == "apex" and s.apex_auto)
            and getattr(s, a) >= 0]


def follow_landmarks(ob):
    """Re-find each landmark of ``ob`` at its recorded position after a mesh edit.

    Returns notes ("septal left followed its vertex: 644 -> 630"). A landmark whose vertex is
    gone (no vertex at its position) is cleared, and InputError says which to pick again.
    A landmark without a recorded position (set before positions were kept) adopts its
    vertex's current position.
    """
    if ob.mode == 'EDIT':
        ob.update_from_editmode()
    s = ob.cardiomap
    co = bridge.vertex_positions(ob.data).astype(np.float64)
    if len(co) == 0:
        return []
    tol = FOLLOW_TOL_REL * max(float(np.ptp(co, axis=0).max()), 1e-12)
    notes, gone = [], []
    for attr in _used(ob):
        index = getattr(s, attr)
        if getattr(s, attr + "_recorded") != index:    # set by a script, or before positions
            record_position(s, attr)                   # were kept: its vertex is the landmark
            continue
        at = np.array(getattr(s, attr + "_at"), dtype=np.float64)
        if index < len(co) and np.linalg.norm(co[index] - at) <= tol:
            continue
        dist = np.linalg.norm(co - at, axis=1)
        j = int(np.argmin(dist))
        if dist[j] <= tol:
            setattr(s, attr, j)
            record_position(s, attr)
            notes.append(f"{ob.name}: the {_label(attr)} landmark followed its vertex after the "
                         f"edit (vertex {index} is now vertex {j})")
        else:
            setattr(s, attr, -1)
            gone.append(f"the {_label(attr)} landmark (vertex {index})")
    if gone:
        raise InputError(f"{ob.name}: {' and '.join(gone)} no longer exist: the mesh was edited "
                         "and no vertex is left where they were, so they were cleared; pick them "
                         "again (Edit Mode: select one vertex, press the landmark's button)")
    return notes


def _nearest_on_loop(V, loop, i):
    return int(loop[np.argmin(np.linalg.norm(V[loop] - V[i], axis=1))])


def check_landmark(which, index, V, loop, ob_name):
    """Raise InputError unless vertex ``index`` can be landmark ``which`` ('SEPTAL_LEFT', ...)."""
    label = which.replace("_", " ").lower()
    if index < 0:
        raise InputError(f"{ob_name}: the {label} landmark is not set; in Edit Mode select one "
                         f"vertex of the base edge and press '{label.title()}'")
    if index >= len(V):
        raise InputError(f"{ob_name}: the {label} landmark is vertex {index} but the mesh has "
                         f"{len(V)} vertices (was it edited?); pick the landmark again")
    if which != "APEX" and not np.isin(index, loop):
        near = _nearest_on_loop(V, loop, index)
        raise InputError(f"{ob_name}: vertex {index} is not on the base edge (the open boundary "
                         f"of the surface); select a boundary vertex for the {label} landmark, "
                         f"e.g. vertex {near}, the nearest one")


def check_landmarks(ob, V, loop):
    """Check all landmarks of surface ``ob`` (V mm, its boundary ``loop``); raise InputError."""
    left, right, apex = landmark_indices(ob)
    check_landmark("SEPTAL_LEFT", left, V, loop, ob.name)
    check_landmark("SEPTAL_RIGHT", right, V, loop, ob.name)
    if left == right:
        raise InputError(f"{ob.name}: septal left and right are the same vertex {left}; pick two "
                         "different vertices of the base edge")
    if apex is not None:
        check_landmark("APEX", apex, V, loop, ob.name)
        if np.isin(apex, loop):
            raise InputError(f"{ob.name}: the apex (vertex {apex}) lies on the base edge; pick a "
                             f"vertex far from the base, or turn Automatic Apex on")


CLASSES = []
