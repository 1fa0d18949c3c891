"""What a worker needs to get a frame, read from Blender on the main thread; the frame's status.

:func:`frame_request` reads a bounding surface (world mm), checks it and its landmarks, builds
its ``core.FrameSettings`` from the object's properties and asks the engine for the cache key;
the resulting :class:`FrameRequest` holds no Blender data, so a worker thread can build or load
the frame (:meth:`FrameRequest.get`). :func:`frame_status` says in words whether the frame last
built for a surface still matches it and is cached; :func:`panel_status` says the same for the
Frame panel, reading and hashing the mesh only once per change.
"""

from dataclasses import dataclass, field
from datetime import datetime

import bpy
import numpy as np
from bpy.app.handlers import persistent

from ... import core
from ...core import InputError, check_heart_size, synthetic
from ..blender import bridge
from ..blender.landmarks import check_landmarks, follow_landmarks, landmark_indices
from ..blender.messages import text_of
from ..blender.selection import is_mesh
from ..blender.settings import hemisphere_radius, preferences, voxel_size
from . import cache

__all__ = ["FrameRequest", "frame_settings", "frame_request", "detailed_request", "hemisphere_request",
           "frame_status", "panel_status", "geometry_token", "record_frame", "register_handlers",
           "unregister_handlers", "HEMISPHERE_EDGES_PER_RADIUS"]

HEMISPHERE_EDGES_PER_RADIUS = 24   # target edge length of the hemisphere = radius / this


@dataclass
class FrameRequest:
    """Everything a worker needs to get one frame (no Blender data)."""

    name: str
    V: np.ndarray
    F: np.ndarray
    settings: core.FrameSettings
    septal: tuple
    apex: object
    folder: str
    limit_bytes: int
    key: str = ""
    notes: list = field(default_factory=list)

    def __post_init__(self):
        if not self.key:
            self.key = self.settings.cache_key(self.V, self.F, septal=self.septal, apex=self.apex)

    def get(self, progress=None):
        """``(frame, origin)``: from memory, the cache folder, or built (see :mod:`.cache`)."""
        return cache.get_frame(self, progress)


def frame_settings(ob, context=None):
    """The ``core.FrameSettings`` of bounding surface ``ob`` (its CardioMap properties, lengths
    in mm through its mesh unit)."""
    s = ob.cardiomap
    return core.FrameSettings(
        ventricle=s.ventricle, voxel_size=voxel_size(ob, context),
        hemisphere_radius=hemisphere_radius(ob, context),
        radial_exponent=None if s.radial_exponent_auto else float(s.radial_exponent))


def _cache_place(context):
    prefs = preferences(context)
    return cache.frames_dir(context), int(prefs.cache_limit_mb) * 1024 * 1024


def _checked_surface(context, ob):
    """(V mm, F, settings, notes) of surface ``ob`` with its landmarks followed and checked by
    the engine (``core.check_frame_inputs``: base loop, snapping, apex, as Build Frame)."""
    if not is_mesh(ob):
        raise InputError("select a mesh object with the role Bounding Surface")
    if ob.cardiomap.role != 'SURFACE':
        raise InputError(f"{ob.name} is not a bounding surface: set its CardioMap role to "
                         "Bounding Surface")
    notes = follow_landmarks(ob)
    V, F = bridge.mesh_to_arrays(ob, context.scene)
    if len(F) == 0:
        raise InputError(f"{ob.name} is empty (no faces): select the bounding surface's mesh")
    settings = frame_settings(ob, context)
    check_landmarks(ob, V, F, settings)
    check_heart_size(V, f"{ob.name} (mesh unit {bridge.mesh_unit(ob, context.scene)[1]})")
    return V, F, settings, notes


def frame_request(context, ob):
    """Read and check surface ``ob`` (landmarks included); main thread. Raises InputError.

    Landmarks whose vertex moved to another index after an edit are followed (a note says
    so); a landmark whose vertex is gone is cleared and the error says to pick it again.
    """
    V, F, settings, notes = _checked_surface(context, ob)
    left, right, apex = landmark_indices(ob)
    folder, limit = _cache_place(context)
    return FrameRequest(ob.name, V, F, settings, (int(left), int(right)),
                        None if apex is None else int(apex), folder, limit, notes=notes)


def detailed_request(context):
    """(M's name, M's world vertices in mm, the FrameRequest of its surface); main thread."""
    ob = context.active_object
    if not is_mesh(ob):
        raise InputError("select the detailed mesh (a mesh object with the role Detailed Mesh)")
    if ob.cardiomap.role != 'DETAILED':
        raise InputError(f"{ob.name} is not a detailed mesh: set its CardioMap role to "
                         "Detailed Mesh and choose its bounding surface")
    surface = ob.cardiomap.surface
    if surface is None:
        raise InputError(f"{ob.name}: choose the bounding surface it lies in (CardioMap panel, "
                         "Surface)")
    V = bridge.mesh_to_arrays(ob, context.scene, faces=False)
    if len(V) == 0:
        raise InputError(f"{ob.name} has no vertices to map")
    return ob.name, V, frame_request(context, surface)


def hemisphere_request(context, surface_req, like=None):
    """FrameRequest of a hemisphere of radius Reference Size (a length of mesh object ``like``,
    the mesh mapped), with the source's settings."""
    radius = bridge.reference_size_mm(context.scene, like)
    V, F = synthetic.hemisphere(radius, radius / HEMISPHERE_EDGES_PER_RADIUS)
    left, right, apex = synthetic.hemisphere_landmarks(V, F, surface_req.settings.ventricle)
    folder, limit = _cache_place(context)
    return FrameRequest(f"hemisphere {radius:g} mm", V, F, surface_req.settings,
                        (int(left), int(right)), int(apex), folder, limit)


def record_frame(ob, req, origin, seconds):
    """Store on surface ``ob`` which frame it has now (key, settings in words, when built)."""
    s = ob.cardiomap
    s.frame_key = req.key
    st = req.settings
    s.frame_info = (f"{st.ventricle}, {st.voxel_size:g} mm voxels, "
                    f"hemisphere {st.hemisphere_radius:g} mm")
    stamp = datetime.now().strftime("%Y-%m-%d %H:%M")
    if origin == "built":
        s.frame_built = f"built {stamp} in {seconds:.1f} s"
    elif not s.frame_built.startswith("built 20"):
        s.frame_built = f"built earlier, loaded from the cache {stamp}"


def _key_and_lines(context, ob):
    """``(key, lines)`` of surface ``ob`` out of Edit Mode: the engine's cache key of the mesh as
    it is now (None when its settings need attention) and the status lines before the verdict.
    Reads and hashes the whole mesh: the panel calls it once per change (:func:`panel_status`)."""
    s = ob.cardiomap
    try:
        V, F = bridge.mesh_to_arrays(ob, context.scene)
        left, right, apex = landmark_indices(ob)
        key = frame_settings(ob, context).cache_key(V, F, septal=(left, right), apex=apex)
    except InputError as exc:
        return None, [f"Frame: {s.frame_info}", f"Settings need attention: {text_of(exc)}"]
    return key, [f"Frame: {s.frame_info}", s.frame_built]


def _verdict(context, ob, key, lines):
    if key is None:
        return lines, False
    if key != ob.cardiomap.frame_key:
        return lines + ["Stale: the mesh, landmarks or settings changed; press Build Frame"], False
    if not cache.is_cached(key, cache.frames_dir(context, create=False)):   # draw: never raises
        return lines + ["Not in the cache (deleted): Build Frame rebuilds it"], False
    return lines + ["Cached: mapping reuses it"], True


def _unchecked(ob):
    """The status lines that need no look at the mesh, or None."""
    s = ob.cardiomap
    if not s.frame_key:
        return ["No frame yet: press Build Frame"], False
    if ob.mode == 'EDIT':
        return [f"Frame: {s.frame_info}", "(leave Edit Mode to check it against the mesh)"], False
    return None


def frame_status(context, ob):
    """``(lines, ok)``: the frame of surface ``ob`` in words; ``ok`` when current and cached.

    Hashes the mesh every call; panels use :func:`panel_status`."""
    return _unchecked(ob) or _verdict(context, ob, *_key_and_lines(context, ob))


# --- the Frame panel's status, computed once per change ---------------------------------------
# A panel is redrawn several times a second (every 0.2 s during a job); hashing a 150 k-vertex
# surface costs ~0.1 s. So the key is computed only when a cheap signature changes: the object's
# and mesh's names, element counts, transform, unit, settings, landmarks, recorded frame, and
# counters that a depsgraph handler bumps when the object's or mesh's geometry is updated (an
# edit, a modifier, leaving Edit Mode) and that undo, redo and loading a file bump for all.
_GEOMETRY = {}         # object or mesh name -> geometry updates seen
_EPOCH = [0]           # undo / redo / file loads
_STATUS = {}           # object name -> (signature, key or None, lines before the verdict)


def _signature(context, ob):
    s, me = ob.cardiomap, ob.data
    return (me.name, len(me.vertices), len(me.polygons), len(me.loops), _EPOCH[0],
            _GEOMETRY.get(ob.name, 0), _GEOMETRY.get(me.name, 0),
            tuple(x for row in ob.matrix_world for x in row),
            bridge.mesh_unit(ob, context.scene)[0], frame_settings(ob, context),
            landmark_indices(ob), s.frame_key, s.frame_info, s.frame_built)


def geometry_token(ob):
    """A cheap value that changes whenever ``ob``'s or its mesh's geometry may have changed (a
    depsgraph geometry update, undo, redo, a file load): what a drawing cache keys on."""
    return (_EPOCH[0], _GEOMETRY.get(ob.name, 0), _GEOMETRY.get(ob.data.name, 0))


def panel_status(context, ob):
    """:func:`frame_status` for drawing: the mesh is read and hashed only when its signature
    changed since the last call for ``ob`` (once per change), else the remembered key is
    compared with the recorded frame and the cache (a file lookup)."""
    quick = _unchecked(ob)
    if quick is not None:
        return quick
    sig = _signature(context, ob)
    known = _STATUS.get(ob.name)
    if known is None or known[0] != sig:
        known = (sig, *_key_and_lines(context, ob))
        _STATUS[ob.name] = known
    return _verdict(context, ob, known[1], list(known[2]))


@persistent
def _geometry_updated(_scene, depsgraph):
    for update in depsgraph.updates:
        if update.is_updated_geometry:
            name = update.id.name
            _GEOMETRY[name] = _GEOMETRY.get(name, 0) + 1


@persistent
def _everything_may_differ(*_args):
    _EPOCH[0] += 1
    _STATUS.clear()


_HANDLERS = (("depsgraph_update_post", _geometry_updated), ("undo_post", _everything_may_differ),
             ("redo_post", _everything_may_differ), ("load_post", _everything_may_differ))


def register_handlers():
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn not in handlers:
            handlers.append(fn)


def unregister_handlers():
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while fn in handlers:
            handlers.remove(fn)
    _STATUS.clear()
