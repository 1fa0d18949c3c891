"""Named landmarks of a bounding surface, picked in Edit Mode; Transfer pairs them by name.

Besides the septal pair and the apex, a surface can carry any number of named landmarks
(papillary muscle roots, the RV insertion points, a mark on the anterior wall...), stored on
``Object.cardiomap.named_landmarks`` as (name, vertex index) items (``CardioMapNamedLandmark``
of ``ui.props``, picked with Add Named Landmark of ``ops.landmarks``). When the detailed mesh's
surface and the Target both carry landmarks of the same name, Transfer to Target moves each one
exactly onto its namesake (``core.transfer(..., landmarks=pairs)``: a fold-free warp of the flat
domain); names only one of them has are ignored.

Each item keeps its vertex's local position like the septal landmarks (recorded by Add Named
Landmark): after an edit that renumbers the vertices the landmark follows its vertex, and one
whose vertex was deleted is cleared with an error asking to pick it again, never silently moved
to another vertex (:func:`.landmarks.follow_landmarks`, run by every operator that reads them).

A landmark's name is its ``label`` (a StringProperty with its own tooltip), not the
PropertyGroup's built-in ``name``: an annotation ``name: StringProperty(description=...)`` adds a
second ``name`` that Blender's UI never shows, and a Python get/set or update callback on an item
crashes the bpy 4.2 module at exit. Files saved before ``label`` hold the name in ``name``:
:func:`landmark_name` reads it from there while ``label`` is empty, and :func:`upgrade_names`
(run on every file load) moves it into ``label``.
"""

import bpy
import numpy as np
from bpy.app.handlers import persistent

from ...core import InputError
from .landmarks import follow_landmarks, landmark_name

__all__ = ["named_landmarks", "match_text", "landmark_pairs", "landmark_name", "upgrade_names",
           "register_handlers", "unregister_handlers"]


def upgrade_names(objects=None):
    """Move the names of named landmarks saved before ``label`` (in the built-in ``name``) into
    ``label``, on ``objects`` (default: every object; linked ones, read-only, are read through
    :func:`.landmarks.landmark_name`); returns how many moved."""
    moved = 0
    for ob in bpy.data.objects if objects is None else objects:
        if ob.library is not None:
            continue
        for item in ob.cardiomap.named_landmarks:
            if not item.label and item.name:
                item.label, item.name = item.name, ""
                moved += 1
    return moved


@persistent
def _upgrade_on_load(*_args):
    upgrade_names()


def register_handlers():
    if _upgrade_on_load not in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.append(_upgrade_on_load)


def unregister_handlers():
    while _upgrade_on_load in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_upgrade_on_load)


def named_landmarks(ob):
    """dict name -> vertex index of surface ``ob`` (checked: names set and unique, vertices valid),
    each followed to its vertex after a mesh edit (:func:`.landmarks.follow_landmarks`)."""
    follow_landmarks(ob)
    out = {}
    n = len(ob.data.vertices)
    for item in ob.cardiomap.named_landmarks:
        name = landmark_name(item)
        if not name:
            raise InputError(f"{ob.name}: a named landmark has no name; name it or remove it "
                             "(CardioMap panel, Landmarks)")
        if name in out:
            raise InputError(f"{ob.name}: two named landmarks are called {name!r}; rename one")
        if item.vertex < 0:
            raise InputError(f"{ob.name}: landmark {name!r} is not set (its vertex was deleted by "
                             "an edit?); pick it again: Edit Mode, select one vertex, Add Named "
                             f"Landmark {name!r}")
        if not 0 <= item.vertex < n:
            raise InputError(f"{ob.name}: landmark {name!r} is vertex {item.vertex} but the mesh has "
                             f"{n} vertices (was it edited?); pick it again")
        out[name] = int(item.vertex)
    return out


def match_text(source_ob, target_ob):
    """One line saying which named landmarks of two surfaces matched by name (for Transfer)."""
    a = [landmark_name(item) for item in source_ob.cardiomap.named_landmarks if item.vertex >= 0]
    b = [landmark_name(item) for item in target_ob.cardiomap.named_landmarks if item.vertex >= 0]
    if not a and not b:
        return "no named landmarks on either surface: the transfer follows the septal landmarks and apex"
    common = [n for n in a if n in b]
    only_a, only_b = [n for n in a if n not in b], [n for n in b if n not in a]
    parts = [f"named landmarks matched by name: {', '.join(common)}" if common else
             "no named landmark matched by name: the transfer follows the septal landmarks and apex"]
    if only_a:
        parts.append(f"only on {source_ob.name}: {', '.join(only_a)}")
    if only_b:
        parts.append(f"only on {target_ob.name}: {', '.join(only_b)}")
    return "; ".join(parts)


def landmark_pairs(source_ob, target_ob):
    """(k, 2) int array of (source vertex, target vertex) for the names both surfaces carry,
    or None when they share none; main thread. Raises InputError for bad landmarks."""
    a, b = named_landmarks(source_ob), named_landmarks(target_ob)
    common = [name for name in a if name in b]
    if not common:
        return None
    return np.array([[a[name], b[name]] for name in common], np.int64)
