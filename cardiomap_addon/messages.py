"""Engine messages as Blender shows them: the button to press instead of the core function.

The engine's messages name Python functions (``core.repair.make_winding_consistent``,
``core.cut_by_plane``) so that Python callers know what to call; in Blender the same advice
names the button (*Repair Surface*, *Cut at Plane*).  ``(Python: ...)`` asides are dropped.
"""

import re

__all__ = ["for_ui", "ui_level", "CLASSES"]

_P = r"core\.(?:mesh\.)?(?:repair\.|cut\.|openings\.)?"   # core.f, core.mesh.f, core.mesh.repair.f, ...
_BUTTONS = [   # (function names, button)
    ("remove_unreferenced_vertices|remove_degenerate_faces|remove_duplicate_faces|"
     "merge_duplicate_vertices|keep_largest_component|make_winding_consistent|repair_surface",
     "Repair Surface"),
    (r"prepare_surface(?:\([^)]*\))?", "Prepare Surface"),
    ("propose_base_plane", "Add Cut Plane"),
    ("cut_by_plane", "Cut at Plane"),
    ("cut_openings", "Cut at Plane (one plane per opening)"),
    (r"bounding_surface(?:\([^)]*\))?", "Extract Bounding Surface"),
]


def ui_level(note):
    """``{'WARNING'}`` for an engine note of level "warning", else ``{'INFO'}``."""
    return {'WARNING'} if getattr(note, "level", "info") == "warning" else {'INFO'}


def for_ui(text):
    """``text`` with core function names replaced by the buttons that do the same."""
    text = re.sub(r"\s*\(Python: [^()]*(\([^()]*\)[^()]*)*\)", "", str(text))
    for names, button in _BUTTONS:
        text = re.sub(_P + "(?:" + names + ")", button, text)
    return text


CLASSES = []
