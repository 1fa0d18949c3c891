"""Viewport markers for the landmarks of bounding surfaces (a gpu draw handler).

Does nothing in background mode: the handler is only added when Blender has a UI.
"""

import bpy

from ..blender.landmarks import LANDMARK_ATTR, still_there
from ..blender.selection import has_role

__all__ = ["register_overlay", "unregister_overlay", "landmark_points"]

COLORS = {"septal_left": (0.95, 0.2, 0.2, 1.0), "septal_right": (0.2, 0.85, 0.3, 1.0),
          "apex": (0.25, 0.45, 1.0, 1.0), "named": (1.0, 0.75, 0.1, 1.0)}
POINT_SIZE = 10.0
_handle = []


def landmark_points(scene):
    """{color: [world positions]} of the set landmarks of visible surfaces of ``scene`` (septal,
    apex, and the named ones in ``COLORS["named"]``).

    A landmark whose vertex was renumbered by an edit is not drawn (at another vertex) until
    an operator follows it (see :func:`..blender.landmarks.follow_landmarks`).
    """
    out = {}
    for ob in scene.objects:
        if not has_role(ob, 'SURFACE') or not ob.visible_get():
            continue
        s, verts, mw = ob.cardiomap, ob.data.vertices, ob.matrix_world
        marks = [(s, a, COLORS[a]) for a in LANDMARK_ATTR.values()
                 if not (a == "apex" and s.apex_auto)]
        marks += [(item, "vertex", COLORS["named"]) for item in s.named_landmarks]
        for holder, attr, color in marks:
            i = getattr(holder, attr)
            if 0 <= i < len(verts) and still_there(holder, attr, verts[i].co):  # not a moved index
                out.setdefault(color, []).append(tuple(mw @ verts[i].co))
    return out


def _draw():
    import gpu
    from gpu_extras.batch import batch_for_shader
    scene = bpy.context.scene
    if scene is None or not scene.cardiomap.show_landmarks:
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


def register_overlay():
    if bpy.app.background or _handle:
        return
    _handle.append(bpy.types.SpaceView3D.draw_handler_add(_draw, (), 'WINDOW', 'POST_VIEW'))


def unregister_overlay():
    while _handle:
        bpy.types.SpaceView3D.draw_handler_remove(_handle.pop(), 'WINDOW')
