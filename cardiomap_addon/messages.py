"""Engine messages as Blender shows them: the button to press instead of the core function.

The engine's messages name Python functions (``core.repair.make_winding_consistent``,
``core.cut_by_plane``) so that Python callers know what to call; in Blender the same advice
names the button (*Repair Surface*, *Cut at Plane*).  ``(Python: ...)`` asides are dropped.
"""

import re

__all__ = ["for_ui", "CLASSES"]

_BUTTONS = [   # (pattern, button), most specific first
    (r"core\.(repair\.)?remove_unreferenced_vertices", "Repair Surface"),
    (r"core\.(repair\.)?remove_degenerate_faces", "Repair Surface"),
    (r"core\.(repair\.)?remove_duplicate_faces", "Repair Surface"),
    (r"core\.(repair\.)?merge_duplicate_vertices", "Repair Surface"),
    (r"core\.(repair\.)?keep_largest_component", "Repair Surface"),
    (r"core\.(repair\.)?make_winding_consistent", "Repair Surface"),
    (r"core\.(repair\.)?repair_surface", "Repair Surface"),
    (r"core\.prepare_surface(\([^)]*\))?", "Prepare Surface"),
    (r"core\.(cut\.)?propose_base_plane", "Add Cut Plane"),
    (r"core\.(cut\.)?cut_by_plane", "Cut at Plane"),
    (r"core\.mesh\.openings\.cut_openings|core\.cut_openings", "Cut at Plane (one plane per opening)"),
    (r"core\.bounding_surface(\([^)]*\))?", "Extract Bounding Surface"),
]


def for_ui(text):
    """``text`` with core function names replaced by the buttons that do the same."""
    text = re.sub(r"\s*\(Python: [^()]*(\([^()]*\)[^()]*)*\)", "", str(text))
    for pattern, button in _BUTTONS:
        text = re.sub(pattern, button, text)
    return text


CLASSES = []
