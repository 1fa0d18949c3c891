"""Cache of built frames, keyed by everything that determines a frame.

The key is the engine's (``core.FrameSettings.cache_key``): the surface's world-space geometry
(mm), its triangles, the landmarks, every frame setting and the engine's frame format version. Frames live in
memory for the session and on disk in the extension's user directory
(``bpy.utils.extension_path_user(<extension>, path="frames")``), written and read with the
engine's ``Frame.save`` / ``load_frame``; so reopening a .blend or mapping a second mesh does
not re-solve. Only :func:`frames_dir` touches ``bpy``: the rest runs in worker threads.
"""

import os
from collections import OrderedDict

import bpy

from .. import core

__all__ = ["frame_key", "frames_dir", "frame_path", "get_frame", "clear_memory", "clear_disk",
           "MEMORY"]

EXTENSION = __package__.rpartition(".")[0]   # bl_ext.<repo>.cardiomap
MEMORY_SLOTS = 4
MEMORY = OrderedDict()   # key -> Frame, most recently used last
SUFFIX = ".npz"


def frame_key(V, F, settings):
    """Key of the frame of surface (V mm, F) built with ``settings`` (``build_frame`` keywords).

    Computed by the engine (``core.FrameSettings.cache_key``), so a change of an engine default
    or of the frame format gives a new key.
    """
    s = dict(settings)
    marks = dict(septal=s.pop("septal", None), apex=s.pop("apex", None),
                 septal_vertex=s.pop("septal_vertex", None))
    return core.FrameSettings.from_dict(s).cache_key(V, F, **marks)


def frames_dir():
    """The on-disk cache folder (created if needed). Main thread only."""
    return bpy.utils.extension_path_user(EXTENSION, path="frames", create=True)


def frame_path(key):
    return os.path.join(frames_dir(), key + SUFFIX)


def _remember(key, frame):
    MEMORY[key] = frame
    MEMORY.move_to_end(key)
    while len(MEMORY) > MEMORY_SLOTS:
        MEMORY.popitem(last=False)


def get_frame(key, path, V, F, settings, progress=None):
    """The frame for ``key``: from memory, else from ``path``, else built and saved there.

    Returns ``(frame, origin)`` with origin ``"memory"``, ``"disk"`` or ``"built"``. Runs
    without bpy (safe in a worker thread). ``settings`` are ``build_frame`` keyword arguments.
    """
    frame = MEMORY.get(key)
    if frame is not None:
        MEMORY.move_to_end(key)
        return frame, "memory"
    if os.path.exists(path):
        frame = core.load_frame(path)
        _remember(key, frame)
        return frame, "disk"
    frame = core.build_frame(V, F, progress=progress, **settings)
    tmp = path[:-len(SUFFIX)] + ".partial" + SUFFIX
    frame.save(tmp)
    os.replace(tmp, path)
    _remember(key, frame)
    return frame, "built"


def clear_memory():
    MEMORY.clear()


def clear_disk(folder):
    """Delete the frame files in ``folder``; return how many."""
    names = [n for n in os.listdir(folder) if n.endswith(SUFFIX)]
    for name in names:
        os.remove(os.path.join(folder, name))
    return len(names)


CLASSES = []
