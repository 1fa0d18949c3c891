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

import bpy
import numpy as np
from bpy.props import BoolProperty, FloatVectorProperty, IntProperty

from ... import core
from ...core import InputError
from . import bridge

__all__ = ["LANDMARK_ATTR", "landmark_indices", "landmark_name", "position_property", "recorded_property",
           "world_property", "world_set_property", "FOLLOW_MOVE_EDGES",
           "record_position", "still_there", "tracked_landmarks", "follow_landmarks",
           "check_new_landmark", "check_landmarks", "FOLLOW_TOL_REL"]

LANDMARK_ATTR = {"SEPTAL_LEFT": "septal_left", "SEPTAL_RIGHT": "septal_right", "APEX": "apex"}
FOLLOW_TOL_REL = 1e-6     # a vertex within this x the mesh's size of a landmark's position is it
FOLLOW_MOVE_EDGES = 0.5   # its own vertex moved by up to this x the mean edge length: still followed
FOLLOW_SHAPE_REL = 1e-4   # landmarks' mutual distances kept to this (relative): a whole-mesh transform


def _label(attr):
    return attr.replace("_", " ")


def landmark_name(item):
    """The name of named landmark ``item`` (stripped): its ``label``, or the ``name`` of a file
    saved before labels while it is not upgraded (:func:`.named_landmarks.upgrade_names`)."""
    return (item.label or item.name).strip()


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


def world_property(attr):
    """The ``<attr>_world`` property: the vertex's world position when it was recorded."""
    return FloatVectorProperty(name=f"{attr} world position", size=3, options={'HIDDEN'},
                               description="World position of the landmark's vertex when it was "
                                           "set (to find it again after a transform is applied)")


def world_set_property(attr):
    """The ``<attr>_world_set`` property: whether ``<attr>_world`` was recorded."""
    return BoolProperty(name=f"{attr} world recorded", default=False, options={'HIDDEN'})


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
        co = me.vertices[index].co
        setattr(holder, attr + "_at", tuple(co))
        setattr(holder, attr + "_recorded", index)
        if hasattr(holder, attr + "_world"):
            setattr(holder, attr + "_world", tuple(ob.matrix_world @ co))
            setattr(holder, attr + "_world_set", True)
        ob.cardiomap.landmarks_vertex_count = len(me.vertices)
        P = bridge.vertex_positions(me).astype(np.float64)
        fin = np.isfinite(P).all(axis=1)
        ob.cardiomap.landmarks_centroid = tuple(P[fin].mean(axis=0)) if fin.any() else (0.0, 0.0, 0.0)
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
    out += [(item, "vertex", f"named landmark {landmark_name(item)!r}",
             f"select one vertex, Add Named Landmark {landmark_name(item)!r}")
            for item in s.named_landmarks if item.vertex >= 0]
    return out


def _finite_size(P):
    fin = np.isfinite(P).all(axis=1)
    return max(float(np.ptp(P[fin], axis=0).max()), 1e-12) if fin.any() else 1.0


def _mean_edge(me, co):
    """Mean length of the mesh's edges between finite vertices (local units)."""
    E = np.empty(2 * len(me.edges), dtype=np.int64)
    me.edges.foreach_get("vertices", E)
    E = E.reshape(-1, 2)
    L = np.linalg.norm(co[E[:, 0]] - co[E[:, 1]], axis=1)
    L = L[np.isfinite(L)]
    return float(L.mean()) if len(L) else 0.0


def _nearest(P, at):
    """(index, distance) of the finite row of P nearest to ``at``; (-1, inf) if none."""
    d = np.linalg.norm(P - at, axis=1)
    d[~np.isfinite(d)] = np.inf
    j = int(np.argmin(d))
    return (j, float(d[j])) if np.isfinite(d[j]) else (-1, np.inf)


def _same_shape(tracked, co, count):
    """True when the mesh was only transformed as a whole (Apply Rotation / Scale / Location):
    as many vertices as when the landmarks were set, and the landmarks' own vertices and the
    centroid of all vertices keep their mutual distances up to one common scale (relative
    ``FOLLOW_SHAPE_REL``; a smoothing step moves the centroid far more)."""
    if count != len(co) or not tracked:
        return False
    idx = [getattr(h, a) for h, a, _, _ in tracked]
    if max(idx) >= len(co) or any(getattr(h, a + "_recorded") != getattr(h, a) for h, a, _, _ in tracked):
        return False
    fin = np.isfinite(co).all(axis=1)
    centroid = np.array(tracked[0][0].id_data.cardiomap.landmarks_centroid, dtype=np.float64)
    old = np.array([getattr(h, a + "_at") for h, a, _, _ in tracked] + [centroid], dtype=np.float64)
    new = np.vstack([co[idx], co[fin].mean(axis=0)])
    if not np.all(np.isfinite(new)):
        return False
    d_old = np.linalg.norm(old[:, None] - old[None], axis=2)
    d_new = np.linalg.norm(new[:, None] - new[None], axis=2)
    if d_old.max() <= 0:
        return False
    scale = d_new.max() / d_old.max()
    return bool(np.abs(d_new - scale * d_old).max() <= FOLLOW_SHAPE_REL * d_new.max())


def _find(holder, attr, co, W, tol, wtol, move_tol, rigid=False):
    """Where landmark ``holder.<attr>`` is now -> (index or -1, how, distance moved (local))."""
    index = getattr(holder, attr)
    at = np.array(getattr(holder, attr + "_at"), dtype=np.float64)
    here = index < len(co) and np.all(np.isfinite(co[index]))
    if here and np.linalg.norm(co[index] - at) <= tol:
        return index, "", 0.0
    if here and rigid:
        return index, "transformed", 0.0
    j, d = _nearest(co, at)
    if d <= tol:
        return j, "renumbered", 0.0
    world = np.array(getattr(holder, attr + "_world", (0.0, 0.0, 0.0)), dtype=np.float64)
    if getattr(holder, attr + "_world_set", False):
        jw, dw = _nearest(W, world)
        if dw <= wtol:
            return jw, "transformed", 0.0
    if here:
        moved = float(np.linalg.norm(co[index] - at))
        if moved <= move_tol and j == index:            # its own vertex, moved a little
            return index, "moved", moved
    return -1, "gone", (float(np.linalg.norm(co[index] - at)) if here else d)


def follow_landmarks(ob):
    """Re-find each landmark of ``ob`` (septal, apex, named) after a mesh edit.

    A landmark follows its vertex when that vertex is found at its recorded local position under
    another index (vertices renumbered); under its own index when the whole mesh was transformed
    (Apply Rotation / Scale / Location: the vertex count is unchanged and the landmarks and the
    mesh's centroid keep their mutual distances up to one scale, ``FOLLOW_SHAPE_REL``), or at its
    recorded world position;
    or under its own index moved by at most
    ``FOLLOW_MOVE_EDGES`` x the mesh's mean edge length and still the vertex nearest to the old
    place (a smoothing step, a small move). Only where no vertex is plausibly the same one is the
    landmark cleared; InputError then says which edit did it and which to pick again. Vertices
    with NaN/inf coordinates are ignored (they are the engine's to refuse, not a reason to clear a
    landmark). A landmark without a recorded position adopts its vertex's current one.

    Returns notes ("septal left landmark followed its vertex: 644 -> 630").
    """
    if ob.mode == 'EDIT':
        ob.update_from_editmode()
    co = bridge.vertex_positions(ob.data).astype(np.float64)
    if len(co) == 0:
        return []
    M = np.array(ob.matrix_world, dtype=np.float64)
    W = co @ M[:3, :3].T + M[:3, 3]
    tol, wtol = FOLLOW_TOL_REL * _finite_size(co), FOLLOW_TOL_REL * _finite_size(W)
    move_tol = FOLLOW_MOVE_EDGES * _mean_edge(ob.data, co)
    mm = bridge.mm_per_unit(bpy.context.scene, ob) * float(np.cbrt(abs(np.linalg.det(M[:3, :3]))))
    count = ob.cardiomap.landmarks_vertex_count
    notes, gone, how = [], [], []
    tracked = tracked_landmarks(ob)
    rigid = _same_shape(tracked, co, count)
    for holder, attr, label, pick in tracked:
        index = getattr(holder, attr)
        if getattr(holder, attr + "_recorded") != index:   # set by a script, or before positions
            record_position(holder, attr)                  # were kept: its vertex is the landmark
            continue
        j, why, moved = _find(holder, attr, co, W, tol, wtol, move_tol, rigid)
        if why == "":
            continue
        if why != "gone":
            setattr(holder, attr, j)
            record_position(holder, attr)
            said = {"renumbered": f"vertex {index} is now vertex {j}",
                    "transformed": f"a transform was applied; vertex {index} is now vertex {j}",
                    "moved": f"vertex {j} moved {moved * mm:.2f} mm, within the "
                             f"{move_tol * mm:.2f} mm ({FOLLOW_MOVE_EDGES:g} mean edge) a landmark follows"}
            notes.append(f"{ob.name}: the {label} followed its vertex after the edit ({said[why]})")
            continue
        setattr(holder, attr, -1)
        if count and len(co) < count:
            edit = f"{count - len(co)} vertices were deleted ({count} -> {len(co)})"
        elif count and len(co) > count:
            edit = f"vertices were added ({count} -> {len(co)}) and none is at its place"
        else:
            edit = (f"its vertex moved {moved * mm:.2f} mm, more than the {move_tol * mm:.2f} mm "
                    f"({FOLLOW_MOVE_EDGES:g} mean edge) a landmark follows")
        gone.append(f"the {label} (vertex {index}: {edit})")
        how.append(pick)
    if gone:
        raise InputError(f"{ob.name}: {' and '.join(gone)} no longer exist: no vertex is plausibly the "
                         f"same one, so they were cleared; pick them again "
                         f"(Edit Mode: {'; '.join(dict.fromkeys(how))})")
    return notes


def _named(ob, exc):
    """The engine's InputError about ``ob``'s surface, with the object's name in front."""
    return InputError(f"{ob.name}: {getattr(exc, 'text', exc)}", fix=getattr(exc, "fix", ""))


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
