"""Whether an operator can run now, and why not: the greyed-out button's tooltip.

``why_not(context, ...)`` names, in words a user can act on, the first reason an operator cannot
run now (no mesh active, wrong role, wrong mode, a job running); :func:`poll` turns it into the
``poll()`` result and ``poll_message_set`` text.
"""

from ..blender.selection import ROLE_NAMES, active_mesh
from . import worker

__all__ = ["why_not", "detailed_why_not", "poll"]

_MODES = {"OBJECT": "Object Mode", "EDIT_MESH": "Edit Mode"}


def why_not(context, role=None, modes=None, idle=False):
    """Why an operator on the active mesh cannot run now ('' if it can).

    ``role``: 'SURFACE' / 'DETAILED' the active mesh must have; ``modes``: context modes it
    works in ('OBJECT', 'EDIT_MESH'); ``idle``: it starts a job (none may be running).
    """
    if idle and worker.busy():
        return worker.BUSY_MESSAGE
    ob = active_mesh(context)
    if ob is None:
        return "Select a mesh object first (click it in the viewport or the Outliner)"
    if role is not None and ob.cardiomap.role != role:
        return (f"{ob.name} is not a {ROLE_NAMES[role]}: set its Role in the CardioMap panel "
                f"to {ROLE_NAMES[role]}")
    if modes is not None and context.mode not in modes:
        return f"Works in {' or '.join(_MODES[m] for m in modes)} only: switch mode first"
    return ""


def detailed_why_not(context):
    """Why a map of the active detailed mesh cannot run now (its role, its Surface), or ""."""
    why = why_not(context, role='DETAILED', idle=True)
    if not why and context.active_object.cardiomap.surface is None:
        why = "Choose the Surface this detailed mesh lies in (CardioMap panel)"
    return why


def poll(cls, context, reason):
    """``poll()`` result for ``reason`` (from :func:`why_not`); sets the greyed-out tooltip."""
    if reason:
        cls.poll_message_set(reason)
        return False
    return True
