"""Cache of built frames, keyed by the engine's key (``core.FrameSettings.cache_key``).

The key covers the surface's world-space geometry (mm), its triangles, the landmarks, every
frame setting and the engine's frame format version. Frames live in memory for the session and
on disk in the Preferences' cache folder (default: the extension's user directory,
``bpy.utils.extension_path_user(<extension>, path="frames")``), written and read with the
engine's ``Frame.save`` / ``load_frame``; so reopening a .blend or mapping a second mesh does
not re-solve. The folder is kept under the Preferences' size limit by deleting the least
recently used frames. Only :func:`frames_dir` touches ``bpy``: the rest runs in worker threads.

The cache never stops a job with a traceback: a folder that cannot be created is one error
naming the preference to change (*Frame Cache Folder*); a cached file that cannot be read is
deleted and the frame built again (an INFO note); a frame that cannot be saved (read-only
folder, full disk) is kept in memory for the session (a WARNING naming the preference). Notes
made inside a job are collected here and reported by the operator when the job ends
(:func:`take_notes`).
"""

import os
from collections import OrderedDict

import bpy

from ... import core
from ..blender import settings

__all__ = ["frames_dir", "use_extension_folder_for_numba", "frame_path", "get_frame", "is_cached", "evict",
           "clear_memory",
           "clear_disk", "take_notes", "MEMORY", "PREFERENCE"]

MEMORY_SLOTS = 4
MEMORY = OrderedDict()   # key -> Frame, most recently used last
SUFFIX = ".npz"
PREFERENCE = ("Frame Cache Folder in Edit > Preferences > Add-ons > CardioMap (empty: the "
              "extension's own folder)")
_NOTES = []              # (level, text) made while getting frames, until take_notes()


def _reason(exc):
    return exc.strerror or str(exc) if isinstance(exc, OSError) else f"{type(exc).__name__}: {exc}"


def _unusable(folder, why):
    return core.InputError(f"the frame cache folder {folder} cannot be used ({why}): change "
                           f"{PREFERENCE}")


def frames_dir(context=None, create=True):
    """The on-disk cache folder, created if needed (``create``). Main thread only.

    Raises InputError naming the preference when the folder cannot be created or is a file
    (never with ``create=False``, which only says where it would be: for drawing panels).
    """
    folder = bpy.path.abspath(settings.preferences(context).cache_folder or "")
    if not folder:
        try:
            return bpy.utils.extension_path_user(settings.EXTENSION, path="frames",
                                                 create=create)
        except OSError as exc:
            raise _unusable("of the extension", _reason(exc)) from None
    if create:
        if os.path.exists(folder) and not os.path.isdir(folder):
            raise _unusable(folder, "it is a file, not a folder")
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as exc:
            raise _unusable(folder, _reason(exc)) from None
    return folder


def use_extension_folder_for_numba():
    """Let the engine's optional numba accelerator (not bundled; used only if the user installed
    numba into Blender's Python) cache its compiled kernel in the extension's user folder
    ("numba"), unless NUMBA_CACHE_DIR is set. Imports and creates nothing (numba creates the
    folder when it first compiles, on the first map, never at register). Returns the folder, or
    None where Blender knows no user folder for the extension (numba then uses its own)."""
    try:
        folder = bpy.utils.extension_path_user(settings.EXTENSION, path="numba", create=False)
    except (OSError, ValueError):
        return None
    return core.set_accel_cache_dir(folder)


def frame_path(key, folder):
    return os.path.join(folder, key + SUFFIX)


def is_cached(key, folder):
    """True when the frame ``key`` is in memory or its file is in ``folder`` (no bpy)."""
    return key in MEMORY or os.path.exists(frame_path(key, folder))


def take_notes():
    """The ``[(level, text)]`` notes of the cache since the last call ('INFO' / 'WARNING')."""
    notes = list(_NOTES)
    del _NOTES[:len(notes)]
    return notes


def _remember(key, frame):
    MEMORY[key] = frame
    MEMORY.move_to_end(key)
    while len(MEMORY) > MEMORY_SLOTS:
        MEMORY.popitem(last=False)


def _load(req, path):
    """The frame in the cache file ``path``, or None when there is none or it cannot be read
    (then the file is deleted and an INFO note says so)."""
    if not os.path.exists(path):
        return None
    try:
        frame = core.load_frame(path)
    except Exception as exc:          # noqa: BLE001 - any unreadable cache file is rebuilt
        try:
            os.remove(path)
            done = "deleted it"
        except OSError as rm:
            done = f"could not delete it ({_reason(rm)})"
        _NOTES.append(('INFO', f"{req.name}: the cached frame file {path} could not be read "
                               f"({_reason(exc)}); {done} and built the frame again"))
        return None
    try:
        os.utime(path)                # most recently used: evicted last
    except OSError:
        pass
    return frame


def _save(req, frame, path):
    """Save ``frame`` as ``path`` (via a temporary file); on failure a WARNING note, no file."""
    tmp = path[:-len(SUFFIX)] + ".partial" + SUFFIX
    try:
        frame.save(tmp)
        os.replace(tmp, path)
    except (OSError, core.CardioMapError) as exc:
        try:
            if os.path.exists(tmp):
                os.remove(tmp)
        except OSError:
            pass
        _NOTES.append(('WARNING', f"{req.name}: the frame could not be saved in the cache folder "
                                  f"{req.folder} ({_reason(exc)}); it is kept for this session "
                                  f"only: change {PREFERENCE}, or free disk space"))
        return False
    return True


def get_frame(req, progress=None):
    """The frame of request ``req``: from memory, else from its file, else built and saved.

    ``req`` has ``name``, ``key``, ``folder``, ``limit_bytes``, ``V``, ``F``, ``settings``
    (``core.FrameSettings``), ``septal``, ``apex`` (see :mod:`.frame_requests`). Returns
    ``(frame, origin)`` with origin ``"memory"``, ``"disk"`` or ``"built"``. Runs without bpy
    (safe in a worker thread).
    """
    frame = MEMORY.get(req.key)
    if frame is not None:
        MEMORY.move_to_end(req.key)
        return frame, "memory"
    path = frame_path(req.key, req.folder)
    frame = _load(req, path)
    if frame is not None:
        _remember(req.key, frame)
        return frame, "disk"
    frame = core.build_frame(req.V, req.F, septal=req.septal, apex=req.apex,
                             settings=req.settings, progress=progress)
    _remember(req.key, frame)
    if _save(req, frame, path):
        try:
            evict(req.folder, req.limit_bytes, keep=path)
        except OSError as exc:
            _NOTES.append(('WARNING', f"the frame cache folder {req.folder} could not be kept "
                                      f"under its size limit ({_reason(exc)}); change "
                                      f"{PREFERENCE}"))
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
    """Delete the frame files in ``folder``; return how many. InputError naming the preference
    when the folder cannot be read or a file not deleted."""
    if not os.path.isdir(folder):
        return 0
    try:
        names = [n for n in os.listdir(folder) if n.endswith(SUFFIX)]
        for name in names:
            os.remove(os.path.join(folder, name))
    except OSError as exc:
        raise _unusable(folder, _reason(exc)) from None
    return len(names)
