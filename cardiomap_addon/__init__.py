"""CardioMap's Blender layer, in rooms by layer (docs/architecture.md, "The add-on's rooms").

- ``blender``: the bpy <-> numpy bridge (arrays in mm), selection, landmarks, results, messages;
- ``jobs``: the frame requests, the frame cache, the modal worker (progress, ESC), poll reasons;
- ``ui``: properties, panels, the landmark overlay, preferences;
- ``ops``: the operators, one module per panel section;
- ``headless``: the headless pipeline and ``blender --command cardiomap``.

Only translation lives here (Blender data -> arrays -> engine -> new objects); every number is
computed by the engine in the sibling package ``core``. Registration is the rooms' own:
:func:`register` calls ``ui.register`` and ``ops.register`` (their classes, properties, handlers)
and adds the command line.
"""

import atexit

from . import ops, ui
from .headless import cli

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
    ui.register()
    ops.register()
    cli.register_cli()
    _state["registered"] = True


def unregister():
    if not _state["registered"]:     # already done by _unregister_at_exit
        return
    _state["registered"] = False
    cli.unregister_cli()
    ops.unregister()                 # first: it ends a running job
    ui.unregister()
