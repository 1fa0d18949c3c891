"""What the user sees and stores: properties, panels, the landmark overlay, preferences."""

import bpy

from ..blender import named_landmarks
from ..jobs import frame_requests
from . import overlay, panels, preferences, props

CLASSES = [*preferences.CLASSES, *props.CLASSES, *panels.CLASSES]


def register():
    """The room's classes (preferences, property groups, panels, in that order) and what goes
    with them: the property pointers on Object and Scene, the handlers that keep the Frame
    panel's status current, the viewport overlay."""
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    props.register_pointers()
    frame_requests.register_handlers()
    named_landmarks.register_handlers()
    overlay.register_overlay()


def unregister():
    overlay.unregister_overlay()
    named_landmarks.unregister_handlers()
    frame_requests.unregister_handlers()
    props.unregister_pointers()
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
