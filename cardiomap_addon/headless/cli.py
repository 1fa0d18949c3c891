"""``blender --command cardiomap VERB ...``: the headless pipeline as a Blender CLI command.

Same verbs and options as examples/transfer_headless.py (see :mod:`.pipeline`), e.g.::

    blender --command cardiomap transfer --detailed M.ply --surface S.ply --septal 12,40 \
        --target T.ply --target-septal 7,33 --ventricle LV --out moved.ply

and ``blender --command cardiomap cohort run|atlas ...``: the cohort tool of :mod:`core.cohort`
(one heart at a time inside Blender), for people who only have Blender.
"""

import bpy

from ... import core
from . import pipeline

__all__ = ["register_cli", "unregister_cli", "COMMAND"]

COMMAND = "cardiomap"
_handles = []


def is_python_module():
    """True when Blender runs as the ``bpy`` Python module (``bpy.app.module`` from 4.4 on)."""
    return getattr(bpy.app, "module", not bpy.app.binary_path)


def _command(argv):
    if argv and argv[0] == "cohort":
        return core.cohort.main(argv[1:], prog=f"blender --command {COMMAND} cohort")
    return pipeline.main(argv, prog=f"blender --command {COMMAND}")


def register_cli():
    # Only a Blender binary takes `--command`; as a Python module (the bpy wheel) there is no
    # command line to serve, and bpy 4.2 crashes at exit with a CLI command still registered.
    if is_python_module():
        return
    _handles.append(bpy.utils.register_cli_command(COMMAND, _command))


def unregister_cli():
    while _handles:
        bpy.utils.unregister_cli_command(_handles.pop())
