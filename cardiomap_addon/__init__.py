"""CardioMap's Blender layer: properties, operators, panels, the bpy <-> numpy bridge, CLI.

Only translation lives here (Blender data -> arrays -> engine -> new objects); every number is
computed by the engine in the sibling package ``core``. Each module ends with ``CLASSES``;
:func:`register` registers them all in order.
"""

import atexit

import bpy

from .blender import bridge, landmarks, messages, named_landmarks, render, results, selection
from .headless import cli, pipeline
from .jobs import cache, frame_requests, worker
from .ops import (
    analysis as ops_analysis,
    frame as ops_frame,
    landmarks as ops_autolandmarks,
    mapping as ops_map,
    prepare as ops_tools,
    prepare_surface as ops_prepare,
    sequence as ops_sequence,
    vtk as ops_io,
)
from .ui import overlay, panels as panel, preferences, props

_MODULES = (preferences, named_landmarks, props, bridge, cache, worker, selection, results, render,
            landmarks, messages, frame_requests, ops_frame, ops_map, ops_sequence, ops_tools, ops_prepare,
            ops_autolandmarks, ops_io, panel, ops_analysis, overlay, pipeline, cli)
CLASSES = [cls for module in _MODULES for cls in module.CLASSES]


_state = {"registered": False, "atexit": False}


def _unregister_at_exit():
    # bpy 4.2 as a Python module crashes at interpreter exit while Python operators are still
    # registered; unregistering first makes the exit clean (harmless elsewhere).
    if _state["registered"]:
        unregister()


def register():
    if cli.is_python_module() and not _state["atexit"]:
        atexit.register(_unregister_at_exit)
        _state["atexit"] = True
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    props.register_pointers()
    ops_analysis.register_pointers()
    ops_sequence.register_pointers()
    worker.register_handlers()
    frame_requests.register_handlers()
    ops_io.register_menus()
    overlay.register_overlay()
    cli.register_cli()
    cache.use_extension_folder_for_numba()
    _state["registered"] = True


def unregister():
    if not _state["registered"]:     # already done by _unregister_at_exit
        return
    _state["registered"] = False
    cli.unregister_cli()
    overlay.unregister_overlay()
    ops_io.unregister_menus()
    frame_requests.unregister_handlers()
    worker.unregister_handlers()        # ends a running job: no busy state outlives the add-on
    ops_sequence.unregister_pointers()
    ops_analysis.unregister_pointers()
    props.unregister_pointers()
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
    cache.clear_memory()
