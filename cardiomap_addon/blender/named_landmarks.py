"""Named landmarks of a bounding surface, picked in Edit Mode; Transfer pairs them by name.

Besides the septal pair and the apex, a surface can carry any number of named landmarks
(papillary muscle roots, the RV insertion points, a mark on the anterior wall...), stored on
``Object.cardiomap.named_landmarks`` as (name, vertex index). When the detailed mesh's surface
and the Target both carry landmarks of the same name, Transfer to Target moves each one exactly
onto its namesake (``core.transfer(..., landmarks=pairs)``: a fold-free warp of the flat
domain); names only one of them has are ignored.

Each item keeps its vertex's local position like the septal landmarks (recorded by Add Named
Landmark): after an edit that renumbers the vertices the landmark follows its vertex, and one
whose vertex was deleted is cleared with an error asking to pick it again, never silently moved
to another vertex (:func:`.landmarks.follow_landmarks`, run by every operator that reads them).
"""

import bpy
import numpy as np
from bpy.props import IntProperty, StringProperty

from ...core import InputError
from . import selection
from .landmarks import (
    follow_landmarks,
    position_property,
    record_position,
    recorded_property,
    still_there,
    world_property,
    world_set_property,
)

__all__ = ["CLASSES", "CardioMapNamedLandmark", "named_landmarks", "landmark_pairs", "draw"]


class CardioMapNamedLandmark(bpy.types.PropertyGroup):
    """One named landmark: ``name`` (the PropertyGroup's own) and a vertex of the surface."""

    vertex: IntProperty(name="Vertex", default=-1, min=-1,
                        description="Vertex index of this landmark on the bounding surface")
    vertex_at: position_property("vertex")
    vertex_recorded: recorded_property("vertex")
    vertex_world: world_property("vertex")
    vertex_world_set: world_set_property("vertex")


def named_landmarks(ob):
    """dict name -> vertex index of surface ``ob`` (checked: names set and unique, vertices valid),
    each followed to its vertex after a mesh edit (:func:`.landmarks.follow_landmarks`)."""
    follow_landmarks(ob)
    out = {}
    n = len(ob.data.vertices)
    for item in ob.cardiomap.named_landmarks:
        name = item.name.strip()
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
    a = [item.name.strip() for item in source_ob.cardiomap.named_landmarks if item.vertex >= 0]
    b = [item.name.strip() for item in target_ob.cardiomap.named_landmarks if item.vertex >= 0]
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


class CARDIOMAP_OT_add_named_landmark(bpy.types.Operator):
    """Name the one selected vertex as a landmark (a vertex of that name moves to it)"""

    bl_idname = "cardiomap.add_named_landmark"
    bl_label = "Add Named Landmark"
    bl_options = {'REGISTER', 'UNDO'}

    name: StringProperty(name="Name", default="landmark",
                         description="Name shared by the corresponding landmark on other surfaces")

    @classmethod
    def poll(cls, context):
        return selection.poll(cls, context, selection.why_not(context, role='SURFACE',
                                                              modes=('EDIT_MESH',)))

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        ob = context.edit_object
        name = self.name.strip()
        if not name:
            self.report({'ERROR'}, "Give the landmark a name")
            return {'CANCELLED'}
        index = selection.one_selected_vertex(self, ob)
        if index is None:
            return {'CANCELLED'}
        items = ob.cardiomap.named_landmarks
        item = next((it for it in items if it.name.strip() == name), None)
        if item is None:
            item = items.add()
            item.name = name
        item.vertex = index
        record_position(item, "vertex")        # to follow the vertex through later edits
        self.report({'INFO'}, f"{ob.name}: landmark {name!r} = vertex {index}")
        return {'FINISHED'}


class CARDIOMAP_OT_remove_named_landmark(bpy.types.Operator):
    """Remove this named landmark of the bounding surface"""

    bl_idname = "cardiomap.remove_named_landmark"
    bl_label = "Remove Named Landmark"
    bl_options = {'REGISTER', 'UNDO'}

    index: IntProperty(name="Index", default=0, min=0)

    @classmethod
    def poll(cls, context):
        return selection.poll(cls, context, selection.why_not(context, role='SURFACE'))

    def execute(self, context):
        items = context.active_object.cardiomap.named_landmarks
        if self.index >= len(items):
            self.report({'ERROR'}, f"There is no named landmark {self.index}")
            return {'CANCELLED'}
        items.remove(self.index)
        return {'FINISHED'}


def _vertex_text(ob, item):
    verts = ob.data.vertices
    if item.vertex < 0:
        return "not set"
    if item.vertex >= len(verts) or not still_there(item, "vertex", verts[item.vertex].co):
        return f"vertex {item.vertex}?: mesh edited, re-found on next use"
    return f"vertex {item.vertex}"


def draw(layout, context, ob):
    """The named landmarks of surface ``ob`` (a hook of the Landmarks panel)."""
    box = layout.box()
    box.label(text="Named landmarks (matched by name on Transfer)", icon='BOOKMARKS')
    col = box.column(align=True)
    for k, item in enumerate(ob.cardiomap.named_landmarks):
        row = col.row(align=True)
        row.prop(item, "name", text="")
        row.label(text=_vertex_text(ob, item))
        row.operator("cardiomap.remove_named_landmark", text="", icon='X').index = k
    if context.mode == 'EDIT_MESH':
        box.operator("cardiomap.add_named_landmark", icon='ADD')
    else:
        box.label(text="Edit Mode: select one vertex, then Add Named Landmark", icon='INFO')


CLASSES = [CardioMapNamedLandmark, CARDIOMAP_OT_add_named_landmark, CARDIOMAP_OT_remove_named_landmark]
