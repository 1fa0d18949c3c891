"""The settings of a reference frame, owned by the engine: validated once, defaults from constants.

>>> from core import build_frame
>>> from core.synthetic import hemisphere, hemisphere_landmarks
>>> V, F = hemisphere(30.0, 2.0)
>>> i_left, i_right, _ = hemisphere_landmarks(V, F)
>>> s = FrameSettings(ventricle="LV", voxel_size=2.0)
>>> frame = build_frame(V, F, settings=s, septal=(i_left, i_right))
>>> key = s.cache_key(V, F, septal=(i_left, i_right), apex=None)   # identifies that frame
>>> s.replace(voxel_size=1.0).cache_key(V, F, septal=(i_left, i_right), apex=None) != key
True

A :class:`FrameSettings` is immutable; ``replace(**changes)`` gives a validated copy. The
landmarks (septal pair, apex, RV septal-arc vertex) are indices into one mesh, so they are not
settings: they enter :meth:`FrameSettings.cache_key` next to the mesh.
"""

import hashlib
import json
from dataclasses import dataclass, fields, replace as dc_replace

import numpy as np

from .. import constants as C
from ..common.checks import finite_real, positive_mm
from ..errors import InputError

__all__ = ["FrameSettings"]


def _index_or_none(name, val):
    """A vertex index as build_frame takes it (an integer, or a float of integral value) or None."""
    if val is None:
        return None
    if isinstance(val, (int, np.integer)) and not isinstance(val, (bool, np.bool_)):
        return int(val)
    if finite_real(val) and float(val) == int(val):
        return int(val)
    raise InputError(f"{name} must be a vertex index (an integer) or None, got {val!r}")


@dataclass(frozen=True)
class FrameSettings:
    """What determines a frame besides the surface and its landmarks.

    Attributes
    ----------
    ventricle : "LV" (unit disk) or "RV" (half disk)
    voxel_size : float, mm, spacing of the Laplace grid (default ``constants.DEFAULT_VOXEL_SIZE``)
    hemisphere_radius : float, mm, radius of the inner hemisphere H
        (default ``constants.DEFAULT_HEMISPHERE_RADIUS``)
    radial_exponent : float or None, rho -> rho**n in the flat domain; None = the ventricle's
        default (``constants.DEFAULT_RADIAL_EXPONENT``: LV 1/3, RV 1), see :attr:`exponent`
    """

    ventricle: str = "LV"
    voxel_size: float = C.DEFAULT_VOXEL_SIZE
    hemisphere_radius: float = C.DEFAULT_HEMISPHERE_RADIUS
    radial_exponent: float | None = None

    def __post_init__(self):
        if self.ventricle not in C.VENTRICLES:
            raise InputError(f"ventricle must be 'LV' or 'RV', got {self.ventricle!r}")
        object.__setattr__(self, "voxel_size", positive_mm("voxel_size", self.voxel_size))
        object.__setattr__(self, "hemisphere_radius",
                           positive_mm("hemisphere_radius", self.hemisphere_radius))
        n = self.radial_exponent
        if n is not None:
            if not (finite_real(n) and n > 0):
                raise InputError(f"radial_exponent must be a positive number (1 = no warp), got {n!r}")
            object.__setattr__(self, "radial_exponent", float(n))

    @property
    def exponent(self):
        """The radial exponent in effect: ``radial_exponent``, or the ventricle's default."""
        if self.radial_exponent is None:
            return float(C.DEFAULT_RADIAL_EXPONENT[self.ventricle])
        return self.radial_exponent

    def replace(self, **changes):
        """A validated copy with some fields changed (unknown names raise InputError)."""
        _check_names(changes)
        return dc_replace(self, **changes)

    def to_dict(self):
        """Plain JSON-able dict of the fields (``radial_exponent`` None stays None)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, d):
        """Settings from a dict as written by :meth:`to_dict` (missing fields take their defaults)."""
        if isinstance(d, cls):
            return d
        if not isinstance(d, dict):
            raise InputError(f"frame settings must be a dict or FrameSettings, got {type(d).__name__}")
        _check_names(d)
        return cls(**d)

    def cache_key(self, vertices, faces, septal, apex=None, septal_vertex=None):
        """Hex digest (32 characters) identifying the frame these settings build from a surface.

        It hashes the mesh (vertices as float64 mm, faces as int64, shapes included), the
        landmarks, every setting with the radial exponent in effect (so a change of an engine
        default changes the key) and ``constants.FRAME_FORMAT_VERSION``.
        """
        V = np.ascontiguousarray(vertices, dtype=np.float64)
        F = np.ascontiguousarray(faces, dtype=np.int64)
        try:
            pair = None if isinstance(septal, (str, bytes)) else list(septal)
        except TypeError:
            pair = None
        if pair is None or len(pair) != 2:
            raise InputError(f"septal must be a pair of vertex indices (i_left, i_right), got {septal!r}")
        septal = pair
        marks = dict(septal=[_index_or_none("septal", s) for s in septal],
                     apex=_index_or_none("apex", apex),
                     septal_vertex=_index_or_none("septal_vertex", septal_vertex))
        if None in marks["septal"]:
            raise InputError(f"septal must be a pair of vertex indices (i_left, i_right), got {septal!r}")
        h = hashlib.sha256()
        for a in (V, F):
            h.update(repr(a.shape).encode())
            h.update(a.tobytes())
        h.update(json.dumps(dict(self.to_dict(), radial_exponent=self.exponent, landmarks=marks,
                                 format=C.FRAME_FORMAT_VERSION), sort_keys=True).encode())
        return h.hexdigest()[:32]


_NAMES = tuple(f.name for f in fields(FrameSettings))


def _check_names(d):
    unknown = sorted(set(d) - set(_NAMES))
    if unknown:
        raise InputError(f"unknown frame setting(s) {', '.join(unknown)}; the settings are "
                         f"{', '.join(_NAMES)} (landmarks go to build_frame / cache_key)")
