"""Cache of built frames, keyed by the engine's key (``core.FrameSettings.cache_key``).

The key covers the surface's world-space geometry (mm), its triangles, the landmarks, every
frame setting and the engine's frame format version. Frames live in memory for the session and
on disk in the Preferences' cache folder (default: the extension's user directory,
``bpy.utils.extension_path_user(<extension>, path="frames")``), written and read with the
engine's ``Frame.save`` / ``load_frame``; so reopening a .blend or mapping a second mesh does
not re-solve. The folder is kept under the Preferences' size limit by deleting the least
recently used frames. Only :func:`frames_dir` touches ``bpy``: the rest runs in worker threads.
"""

import os
from collections import OrderedDict

import bpy

from .. import core
from . import preferences

__all__ = ["frames_dir", "frame_path", "get_frame", "is_cached", "evict", "clear_memory",
           "clear_disk", "MEMORY"]

MEMORY_SLOTS = 4
MEMORY = OrderedDict()   # key -> Frame, most recently used last
SUFFIX = ".npz"


def frames_dir(context=None):
    """The on-disk cache folder (created if needed). Main thread only."""
    folder = bpy.path.abspath(preferences.get(context).cache_folder or "")
    if not folder:
        return bpy.utils.extension_path_user(preferences.EXTENSION, path="frames", create=True)
    os.makedirs(folder, exist_ok=True)
    return folder


def frame_path(key, folder):
    return os.path.join(folder, key + SUFFIX)


def is_cached(key, folder):
    """True when the frame ``key`` is in memory or its file is in ``folder`` (no bpy)."""
    return key in MEMORY or os.path.exists(frame_path(key, folder))


def _remember(key, frame):
    MEMORY[key] = frame
    MEMORY.move_to_end(key)
    while len(MEMORY) > MEMORY_SLOTS:
        MEMORY.popitem(last=False)


def get_frame(req, progress=None):
    """The frame of request ``req``: from memory, else from its file, else built and saved.

    ``req`` has ``key``, ``folder``, ``limit_bytes``, ``V``, ``F``, ``settings``
    (``core.FrameSettings``), ``septal``, ``apex`` (see :mod:`.frame_requests`). Returns
    ``(frame, origin)`` with origin ``"memory"``, ``"disk"`` or ``"built"``. Runs without bpy
    (safe in a worker thread).
    """
    frame = MEMORY.get(req.key)
    path = frame_path(req.key, req.folder)
    if frame is not None:
        MEMORY.move_to_end(req.key)
        return frame, "memory"
    if os.path.exists(path):
        frame = core.load_frame(path)
        os.utime(path)                      # most recently used: evicted last
        _remember(req.key, frame)
        return frame, "disk"
    frame = core.build_frame(req.V, req.F, septal=req.septal, apex=req.apex,
                             settings=req.settings, progress=progress)
    tmp = path[:-len(SUFFIX)] + ".partial" + SUFFIX
    frame.save(tmp)
    os.replace(tmp, path)
    _remember(req.key, frame)
    evict(req.folder, req.limit_bytes, keep=path)
    return frame, "built"


def evict(folder, limit_bytes, keep=None):
    """Delete the least recently used frame files of ``folder`` until they fit ``limit_bytes``.

    ``keep`` (a path) is never deleted. Returns the number of files deleted.
    """
    files = [os.path.join(folder, n) for n in os.listdir(folder) if n.endswith(SUFFIX)]
    files.sort(key=os.path.getmtime)                 # oldest use first
    total = sum(os.path.getsize(p) for p in files)
    deleted = 0
    for path in files:
        if total <= limit_bytes:
            break
        if path == keep:
            continue
        total -= os.path.getsize(path)
        os.remove(path)
        deleted += 1
    return deleted


def clear_memory():
    MEMORY.clear()


def clear_disk(folder):
    """Delete the frame files in ``folder``; return how many."""
    names = [n for n in os.listdir(folder) if n.endswith(SUFFIX)]
    for name in names:
        os.remove(os.path.join(folder, name))
    return len(names)


CLASSES = []
