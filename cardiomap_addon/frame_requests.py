"""What a worker needs to get a frame, read from Blender on the main thread; the frame's status.

:func:`frame_request` reads a bounding surface (world mm), checks it and its landmarks, builds
its ``core.FrameSettings`` from the object's properties and asks the engine for the cache key;
the resulting :class:`FrameRequest` holds no Blender data, so a worker thread can build or load
the frame (:meth:`FrameRequest.get`). :func:`frame_status` says in words whether the frame last
built for a surface still matches it and is cached.
"""

from dataclasses import dataclass, field
from datetime import datetime

import numpy as np

from .. import core
from ..core import InputError, check_heart_size, synthetic
from . import bridge, cache, preferences
from .landmarks import check_landmarks, follow_landmarks, landmark_indices
from .messages import text_of
from .props import hemisphere_radius, voxel_size
from .selection import is_mesh

__all__ = ["FrameRequest", "frame_settings", "frame_request", "hemisphere_request",
           "frame_status", "record_frame", "HEMISPHERE_EDGES_PER_RADIUS"]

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
    prefs = preferences.get(context)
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


def frame_status(context, ob):
    """``(lines, ok)``: the frame of surface ``ob`` in words; ``ok`` when current and cached."""
    s = ob.cardiomap
    if not s.frame_key:
        return ["No frame yet: press Build Frame"], False
    if ob.mode == 'EDIT':
        return [f"Frame: {s.frame_info}", "(leave Edit Mode to check it against the mesh)"], False
    try:
        V, F = bridge.mesh_to_arrays(ob, context.scene)
        left, right, apex = landmark_indices(ob)
        key = frame_settings(ob).cache_key(V, F, septal=(left, right), apex=apex)
    except InputError as exc:
        return [f"Frame: {s.frame_info}", f"Settings need attention: {text_of(exc)}"], False
    lines = [f"Frame: {s.frame_info}", s.frame_built]
    if key != s.frame_key:
        return lines + ["Stale: the mesh, landmarks or settings changed; press Build Frame"], False
    if not cache.is_cached(key, cache.frames_dir(context, create=False)):   # draw: never raises
        return lines + ["Not in the cache (deleted): Build Frame rebuilds it"], False
    return lines + ["Cached: mapping reuses it"], True


CLASSES = []
