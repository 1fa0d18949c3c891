"""The active object and the selection: what operators run on, why a button is greyed out.

``why_not(context, ...)`` names, in words a user can act on, the first reason an operator cannot
run now (no mesh active, wrong role, wrong mode, a job running); :func:`poll` turns it into the
``poll()`` result and ``poll_message_set`` text. :func:`activate` makes one object the active
and only selected one (what operators and new results use).
"""

import bmesh

from ..jobs import worker

__all__ = ["is_mesh", "active_mesh", "why_not", "detailed_why_not", "poll", "activate", "one_selected_vertex",
           "ROLE_NAMES"]

ROLE_NAMES = {"SURFACE": "Bounding Surface", "DETAILED": "Detailed Mesh"}
_MODES = {"OBJECT": "Object Mode", "EDIT_MESH": "Edit Mode"}


def is_mesh(ob):
    """True for a mesh object (False for None, empties, curves, ...)."""
    return ob is not None and ob.type == 'MESH'


def active_mesh(context):
    """The active object if it is a mesh, else None."""
    ob = context.active_object
    return ob if is_mesh(ob) else None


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


def activate(context, ob):
    """Make ``ob`` the active and only selected object of the view layer."""
    for other in context.view_layer.objects:
        if other.select_get():
            other.select_set(False)
    ob.select_set(True)
    context.view_layer.objects.active = ob


CLASSES = []


def one_selected_vertex(op, ob):
    """The index of the one vertex selected in Edit Mode on ``ob``, or None after reporting an
    ERROR on operator ``op`` (none or several selected)."""
    bm = bmesh.from_edit_mesh(ob.data)
    bm.verts.index_update()
    picked = [v.index for v in bm.verts if v.select]
    if len(picked) != 1:
        op.report({'ERROR'}, f"Select exactly one vertex ({len(picked)} selected)")
        return None
    return picked[0]
