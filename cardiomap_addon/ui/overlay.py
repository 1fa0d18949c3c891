"""Viewport markers for the landmarks of bounding surfaces: a dot and its name (gpu, blf).

Colours are the Okabe-Ito palette (told apart with any colour vision): septal left blue, septal
right orange, the apex reddish purple, the named landmarks sky blue, bluish green, yellow and
vermillion in turn; each dot has its name next to it. With Automatic Apex on, the apex the
engine picks (``core.apex_auto`` on the surface as the frame gets it) is drawn as
"apex (automatic)".

Drawing reads no mesh: :func:`landmark_marks` keeps each surface's marks and recomputes them only
when a cheap signature changes (the mesh's geometry token, its element counts, the transform, the
landmarks); the engine is asked for the automatic apex only when the mesh changed or the
transform changed more than a move, turn or uniform scale (dragging a surface stays smooth).
Does nothing in background mode: the handlers are only added when Blender has a UI.
"""

import bpy

from ... import core
from ...core import InputError
from ..blender import bridge
from ..blender.landmarks import LANDMARK_ATTR, landmark_name, still_there
from ..blender.selection import has_role
from ..jobs.frame_requests import geometry_token

__all__ = ["register_overlay", "unregister_overlay", "landmark_points", "landmark_marks", "COLORS",
           "NAMED_COLORS", "AUTO_APEX_LABEL"]

COLORS = {"septal_left": (0.0, 0.447, 0.698, 1.0),        # Okabe-Ito blue
          "septal_right": (0.902, 0.624, 0.0, 1.0),       # orange
          "apex": (0.8, 0.475, 0.655, 1.0)}               # reddish purple
NAMED_COLORS = ((0.337, 0.706, 0.914, 1.0), (0.0, 0.620, 0.451, 1.0),   # sky blue, bluish green,
                (0.941, 0.894, 0.259, 1.0), (0.835, 0.369, 0.0, 1.0))   # yellow, vermillion
LABELS = {"septal_left": "septal left", "septal_right": "septal right", "apex": "apex"}
AUTO_APEX_LABEL = "apex (automatic)"
POINT_SIZE = 10.0
TEXT_SIZE = 13                   # px at UI scale 1
TEXT_OFFSET = (8, 4)             # px from the dot
_handles = []
_MARKS = {}                      # object name -> (signature, [(label, colour, world position)])
_APEX = {}                       # object name -> (key, the engine's automatic apex or None)


def _token(ob):
    return "edit" if ob.mode == 'EDIT' else geometry_token(ob)     # Edit Mode: the mesh is stale


def _signature(ob):
    s, me = ob.cardiomap, ob.data
    return (me.name, len(me.vertices), len(me.polygons), _token(ob),
            tuple(x for row in ob.matrix_world for x in row), s.septal_left, s.septal_right,
            s.apex, s.apex_auto, tuple((landmark_name(item), item.vertex) for item in s.named_landmarks))


def _shape_of(ob):
    """The object's transform up to rotation, translation and uniform scale (M^T M / its trace,
    rounded): the engine's apex pick depends on nothing else, so moving, turning or scaling a
    surface in the viewport does not ask the engine again."""
    m = ob.matrix_world.to_3x3()
    g = m.transposed() @ m
    trace = g[0][0] + g[1][1] + g[2][2] or 1.0
    return tuple(round(g[i][j] / trace, 9) for i in range(3) for j in range(i, 3))


def _auto_apex(ob, scene):
    """The vertex the engine picks as the apex of surface ``ob`` (world mm, as Build Frame gets
    it), or None when the mesh is no bounding surface yet; asked once per change of the mesh or
    of :func:`_shape_of`."""
    me = ob.data
    key = (me.name, len(me.vertices), len(me.polygons), _token(ob), _shape_of(ob))
    known = _APEX.get(ob.name)
    if known is None or known[0] != key:
        try:
            V, F = bridge.mesh_to_arrays(ob, scene)
            index = core.apex_auto(V, F)
        except (InputError, ValueError):
            index = None
        known = (key, index)
        _APEX[ob.name] = known
    return known[1]


def _compute_marks(ob, scene):
    s, verts, mw = ob.cardiomap, ob.data.vertices, ob.matrix_world
    marks = [(s, a, LABELS[a], COLORS[a]) for a in LANDMARK_ATTR.values()
             if not (a == "apex" and s.apex_auto)]
    marks += [(item, "vertex", landmark_name(item) or "(no name)", NAMED_COLORS[k % len(NAMED_COLORS)])
              for k, item in enumerate(s.named_landmarks)]
    out = []
    for holder, attr, label, color in marks:
        i = getattr(holder, attr)
        if 0 <= i < len(verts) and still_there(holder, attr, verts[i].co):  # not a moved index
            out.append((label, color, tuple(mw @ verts[i].co)))
    if s.apex_auto:
        i = _auto_apex(ob, scene)
        if i is not None and i < len(verts):
            out.append((AUTO_APEX_LABEL, COLORS["apex"], tuple(mw @ verts[i].co)))
    return out


def landmark_marks(scene):
    """[(label, colour, world position)] of the set landmarks of the visible surfaces of
    ``scene``: septal, apex (the engine's automatic one too), the named ones by name.

    Each surface's marks are recomputed only when its signature changed (once per change). A
    landmark whose vertex was renumbered by an edit is not drawn (at another vertex) until an
    operator follows it (see :func:`..blender.landmarks.follow_landmarks`).
    """
    out = []
    for ob in scene.objects:
        if not has_role(ob, 'SURFACE') or not ob.visible_get():
            continue
        sig = _signature(ob)
        known = _MARKS.get(ob.name)
        if known is None or known[0] != sig:
            known = (sig, _compute_marks(ob, scene))
            _MARKS[ob.name] = known
        out += known[1]
    return out


def landmark_points(scene):
    """{colour: [world positions]} of :func:`landmark_marks` (what the dots are drawn from)."""
    out = {}
    for _label, color, pos in landmark_marks(scene):
        out.setdefault(color, []).append(pos)
    return out


def _shown(scene):
    return scene is not None and scene.cardiomap.show_landmarks


def _draw_dots():
    import gpu
    from gpu_extras.batch import batch_for_shader
    scene = bpy.context.scene
    if not _shown(scene):
        return
    points = landmark_points(scene)
    if not points:
        return
    try:
        shader = gpu.shader.from_builtin('POINT_UNIFORM_COLOR')
    except ValueError:   # older builtin names
        shader = gpu.shader.from_builtin('UNIFORM_COLOR')
    gpu.state.point_size_set(POINT_SIZE)
    gpu.state.depth_test_set('NONE')
    for color, pos in points.items():
        batch = batch_for_shader(shader, 'POINTS', {"pos": pos})
        shader.uniform_float("color", color)
        batch.draw(shader)
    gpu.state.point_size_set(1.0)


def _draw_labels():
    import blf
    from bpy_extras.view3d_utils import location_3d_to_region_2d
    context = bpy.context
    if not _shown(context.scene) or context.region_data is None:
        return
    scale = context.preferences.view.ui_scale
    blf.size(0, TEXT_SIZE * scale)
    for label, color, pos in landmark_marks(context.scene):
        xy = location_3d_to_region_2d(context.region, context.region_data, pos)
        if xy is None:                                          # behind the viewer
            continue
        blf.position(0, xy.x + TEXT_OFFSET[0] * scale, xy.y + TEXT_OFFSET[1] * scale, 0)
        blf.color(0, *color)
        blf.draw(0, label)


def register_overlay():
    if bpy.app.background or _handles:
        return
    add = bpy.types.SpaceView3D.draw_handler_add
    _handles.append(add(_draw_dots, (), 'WINDOW', 'POST_VIEW'))
    _handles.append(add(_draw_labels, (), 'WINDOW', 'POST_PIXEL'))


def unregister_overlay():
    while _handles:
        bpy.types.SpaceView3D.draw_handler_remove(_handles.pop(), 'WINDOW')
    _MARKS.clear()
    _APEX.clear()
