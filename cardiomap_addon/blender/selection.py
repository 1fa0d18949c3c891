"""The active object and the selection: what operators run on, what a mesh is for CardioMap.

:func:`has_role` and :func:`labelable` say what an object is; :func:`activate` makes one object
the active and only selected one (what operators and new results use); :func:`select_elements`
and :func:`select_problems` show vertices and faces in Edit Mode. Why a button is greyed out is
:mod:`..jobs.poll`'s (it knows whether a job runs).
"""

import bmesh
import bpy
import numpy as np

__all__ = ["is_mesh", "active_mesh", "has_role", "labelable", "activate", "one_selected_vertex",
           "select_elements", "select_problems", "ROLE_NAMES"]

ROLE_NAMES = {"SURFACE": "Bounding Surface", "DETAILED": "Detailed Mesh"}


def is_mesh(ob):
    """True for a mesh object (False for None, empties, curves, ...)."""
    return ob is not None and ob.type == 'MESH'


def active_mesh(context):
    """The active object if it is a mesh, else None."""
    ob = context.active_object
    return ob if is_mesh(ob) else None


def has_role(ob, role):
    """True for a mesh object whose CardioMap role is ``role`` ('SURFACE', 'DETAILED')."""
    return is_mesh(ob) and ob.cardiomap.role == role


def labelable(ob):
    """True for what Label Segments works on: a surface, a detailed mesh or a CardioMap result."""
    return ob is not None and ob.type == 'MESH' and (
        has_role(ob, 'SURFACE') or has_role(ob, 'DETAILED') or ob.cardiomap.result != 'NONE')


def activate(context, ob):
    """Make ``ob`` the active and only selected object of the view layer."""
    for other in context.view_layer.objects:
        if other.select_get():
            other.select_set(False)
    ob.select_set(True)
    context.view_layer.objects.active = ob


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


def _polygon_of_triangle(me):
    me.calc_loop_triangles()
    poly = np.empty(len(me.loop_triangles), dtype=np.int32)
    me.loop_triangles.foreach_get("polygon_index", poly)
    return poly


def select_problems(ob, report):
    """Enter Edit Mode on ``ob`` with just the elements named by ``report.problems`` selected.

    Returns (vertices, faces) selected. Loops only over the offending elements.
    """
    me = ob.data
    tri_poly = _polygon_of_triangle(me)
    verts, faces = set(), set()
    for problem in report.problems:
        idx = np.asarray(problem.indices, dtype=np.int64).ravel()
        if problem.element == 'face':
            faces.update(tri_poly[idx[(idx >= 0) & (idx < len(tri_poly))]].tolist())
        else:
            verts.update(idx[(idx >= 0) & (idx < len(me.vertices))].tolist())
    select_elements(ob, verts, faces)
    return len(verts), len(faces)


def select_elements(ob, verts, faces=()):
    """Enter Edit Mode on the active object ``ob`` with just these vertices and faces selected."""
    me = ob.data
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='DESELECT')
    bm = bmesh.from_edit_mesh(me)
    bm.verts.ensure_lookup_table()
    bm.faces.ensure_lookup_table()
    for i in verts:
        bm.verts[i].select_set(True)
    for i in faces:
        bm.faces[i].select_set(True)
    bm.select_flush_mode()
    bmesh.update_edit_mesh(me)
