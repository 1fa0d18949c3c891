"""The operators, one module per panel section (vtk, atlas: the File menu's imports, export)."""

# No module of this room imports another: what two sections share lives in blender or jobs
# (tests/core/test_architecture.py).

import bpy

from ..jobs import cache, worker
from . import analysis, atlas, frame, landmarks, mapping, prepare, vtk

CLASSES = [*landmarks.CLASSES, *frame.CLASSES, *mapping.CLASSES, *prepare.CLASSES, *vtk.CLASSES,
           *analysis.CLASSES, *atlas.CLASSES]


def register():
    """The room's operators and what they need: the File menu entries, the handler that ends a
    running job before another file is loaded, the folder the optional numba kernel caches in."""
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    vtk.register_menus()
    atlas.register_menus()
    worker.register_handlers()
    cache.use_extension_folder_for_numba()


def unregister():
    worker.unregister_handlers()        # ends a running job: no busy state outlives the add-on
    atlas.unregister_menus()
    vtk.unregister_menus()
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
    cache.clear_memory()
