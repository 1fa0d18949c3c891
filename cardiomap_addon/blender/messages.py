"""Engine notes and errors as Blender shows them: their level, their text, the button for the fix.

The engine gives every remark as a ``core.Note`` (a ``str`` with ``level`` "info" / "warning" and
``fix``, the name of the public function or setting that addresses it) and every refusal as a
``core.InputError`` with ``fix``. Here nothing reads the prose: the level picks INFO or WARNING and
``FIX_BUTTONS`` turns the fix's name into the button (or property) to use in Blender.
"""

__all__ = ["FIX_BUTTONS", "for_ui", "text_of", "ui_level", "report_notes", "refine_text"]

# fix name (a public core function, or a setting) -> what to press or set in Blender
FIX_BUTTONS = {
    "repair_surface": "Repair Surface",
    "prepare_surface": "Prepare Surface",
    "propose_base_plane": "Add Cut Plane",
    "cut_by_plane": "Add Cut Plane, then Cut at Plane",
    "cut_openings": "Add Cut Plane, then Cut at Plane (one plane per opening)",
    "bounding_surface": "Extract Bounding Surface",
    "septal": "Septal Left / Septal Right (Edit Mode, one vertex selected)",
    "swap_septal": "Swap Septal",
    "base_loop": "Septal Left / Septal Right, both on the base opening",
    "apex": "Apex, or Automatic Apex",
    "voxel_size": "Voxel Size",
    "hemisphere_radius": "Hemisphere Radius",
    "radial_exponent": "Radial Exponent",
    "ventricle": "Ventricle",
    "tol": "Tolerance",
    "max_area_removed": "the input mesh (check what was removed)",
    "dilation": "Dilation",
    "closing": "Closing",
    "mirror": "mirror the mesh back (Object > Mirror, then Apply Scale)",
}


def text_of(item):
    """The text of an engine note or error, without the ``(fix: name)`` that Python shows."""
    if hasattr(item, "text"):
        return item.text
    return str(item)


def for_ui(item, prefix=""):
    """``prefix`` + the text of an engine note or error + the button of its fix, if there is one."""
    text = text_of(item)
    button = FIX_BUTTONS.get(getattr(item, "fix", ""))
    return f"{prefix}{text}" + (f" [{button}]" if button else "")


def ui_level(note):
    """``{'WARNING'}`` for an engine note of level "warning", else ``{'INFO'}``."""
    return {'WARNING'} if getattr(note, "level", "info") == "warning" else {'INFO'}


def report_notes(operator, notes, prefix=""):
    """Report each engine note on ``operator`` at its level, with its fix's button."""
    for note in notes:
        operator.report(ui_level(note), for_ui(note, prefix))


def refine_text(fit, where=""):
    """The report line of a refinement (``fit``: a core.RefineReport)."""
    return (f"Refine Correspondence{where}: the surfaces were {fit.before:.2f} mm apart before "
            f"refinement, {fit.after:.2f} mm after ({fit.rounds} rounds, {fit.seconds:.1f} s)")
