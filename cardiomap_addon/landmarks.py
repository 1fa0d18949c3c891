"""Landmarks of a bounding surface: reading them from the object, checking them.

Landmarks are vertex indices of the surface S stored on ``Object.cardiomap``: the septal
points P_L and P_R must lie on the base edge dS (its one boundary loop) and differ; the apex is
automatic unless set. Checks raise the engine's ``InputError`` with the fix in the message.
"""

import numpy as np

from ..core import InputError

__all__ = ["landmark_indices", "check_landmark", "check_landmarks"]


def landmark_indices(ob):
    """``(septal_left, septal_right, apex)`` of ``ob``; apex None when automatic or unset."""
    s = ob.cardiomap
    apex = None if (s.apex_auto or s.apex < 0) else s.apex
    return s.septal_left, s.septal_right, apex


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
                             "vertex far from the base, or turn Automatic Apex on")


CLASSES = []
