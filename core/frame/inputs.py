"""What :func:`core.build_frame` checks before it computes anything, as one public function.

:func:`check_frame_inputs` is the composed check: S valid with its openings, the choice of the
base loop among them, the septal landmarks resolved (range, snapped onto the base loop within
:func:`~core.frame.align.septal_snap_tolerance`, distinct), the apex (given or automatic, never on
a rim) and the orientation of the septal pair (:mod:`core.frame.orientation`). ``build_frame``
runs exactly this function first; callers that need a valid S or valid landmarks (the add-on's
operators, the automatic landmarks) ask it instead of repeating its rules.
"""

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, info, warning
from ..mesh.holes import require_no_holes
from ..mesh.surface import require_bounding_surface
from .align import Landmarks, _vertex_index, apex_auto, given_septal, landmark_indices, resolve_septal
from .openings import apex_of_openings, choose_base_loop
from .orientation import check_septal_order

__all__ = ["FrameInputs", "check_frame_inputs", "check_named_landmarks"]


@dataclass
class FrameInputs:
    """The checked inputs of a frame (see :func:`check_frame_inputs`).

    Attributes
    ----------
    vertices : (n, 3) float64, mm; faces : (m, 3) int64 -- S as checked (copies)
    loops : list of (k,) int64 -- every boundary loop of S, longest first (``core.boundary_loops``)
    base_loop : int -- index into ``loops`` of the base (the flat disk's boundary)
    septal : (left, right) -- boundary vertices of the base loop after snapping; an entry is None
        where that landmark was not given
    snap_distances : (2,) float, mm -- how far each septal landmark was moved onto the base loop
    apex : int -- the apex vertex (given, or automatic)
    apex_automatic : bool
    notes : list of :class:`core.Note` -- what was chosen or moved, each with its level and fix
    """

    vertices: np.ndarray
    faces: np.ndarray
    loops: list
    base_loop: int
    septal: tuple
    snap_distances: tuple
    apex: int
    apex_automatic: bool
    notes: list = field(default_factory=list)

    @property
    def loop(self):
        """(b,) int64, the base loop."""
        return self.loops[self.base_loop]

    @property
    def openings(self):
        """list of (k,) int64: the inner openings (every loop but the base)."""
        return [lp for j, lp in enumerate(self.loops) if j != self.base_loop]

    @property
    def landmarks(self):
        """:class:`~core.frame.align.Landmarks` of the frame, or None unless both septal are given."""
        if None in self.septal:
            return None
        return Landmarks(self.septal[0], self.septal[1], self.apex, self.apex_automatic,
                         tuple(self.snap_distances))

    @property
    def warnings(self):
        """The notes that need the user's attention (level ``"warning"``)."""
        return [n for n in self.notes if n.warning]


def _check_apex(V, loops, k_base, apex):
    apex = landmark_indices(V, (0, 0), apex)[2]         # an integer, a vertex of S
    for j, lp in enumerate(loops):
        if apex in lp:
            where = ("the boundary of S (the base)" if j == k_base else
                     f"the rim of an inner opening of S ({len(lp)} vertices)")
            raise InputError(f"the apex landmark {apex} lies on {where}; the apex must be an interior "
                             "vertex: pick the vertex at the tip of the ventricle, or leave it automatic",
                             fix="apex")
    return apex


def check_frame_inputs(vertices, faces, septal=None, apex=None, settings=None, *, base_loop=None,
                       septal_vertex=None):
    """Check a bounding surface and its landmarks as :func:`core.build_frame` does -> :class:`FrameInputs`.

    Parameters
    ----------
    vertices : (n, 3) float, mm; faces : (m, 3) int -- S, with one or several openings
    septal : (i_left, i_right) or None; either entry may be None (not set yet): what is given is
        checked and snapped onto the base loop (within ``core.septal_snap_tolerance``)
    apex : vertex index or None (automatic: the vertex farthest from the centroid of the base
        loop, or of all rims when S has inner openings)
    settings : :class:`core.FrameSettings` or None: with both septal landmarks, their order is
        checked against the handedness convention for ``settings.ventricle`` (default LV; see
        :mod:`core.frame.orientation`)
    base_loop : int or None, index into ``core.boundary_loops(faces)``; default the loop holding
        the septal landmarks given, else (no landmark yet) the longest loop
    septal_vertex : RV only, as in ``build_frame``: a vertex of the base loop on the septal arc
        (default: the shorter arc), the arc whose direction the septal-order check measures

    Returns
    -------
    FrameInputs

    Raises
    ------
    InputError
        Whatever ``build_frame`` would refuse before computing: an invalid S, landmarks out of
        range, off the base or on one vertex, an apex on a rim, a swapped septal pair (fix
        ``swap_septal``), a surface whose outflow opening shows it mirrored (fix ``mirror``).
        A pair nearly opposite, whose order the geometry cannot tell, is a warning instead.
    """
    V, F, loops = require_bounding_surface(vertices, faces, openings=True)
    require_no_holes(V, F, loops)                      # a hole is never taken for an opening
    given = given_septal(V, septal)
    notes = []
    if base_loop is None and len(loops) > 1 and given == (None, None):
        k_base = 0
        notes.append(info(f"S has {len(loops)} openings: the longest (loop 0, {len(loops[0])} vertices) is "
                          f"taken as the base until septal landmarks on another one choose it",
                          fix="base_loop"))
    else:
        k_base, note = choose_base_loop(V, loops, given, base_loop)
        if note:
            notes.append(info(note, fix="base_loop"))
    loop = loops[k_base]
    resolved, snaps = resolve_septal(V, loop, given)
    for name, dist in zip(("left", "right"), snaps):
        if dist > 0:
            notes.append(warning(f"the {name} septal landmark was not on the boundary: snapped "
                                 f"{dist:.3f} mm to the nearest boundary vertex", fix="septal"))
    inner = [lp for j, lp in enumerate(loops) if j != k_base]
    if apex is None:
        a = apex_of_openings(V, loops) if inner else apex_auto(V, loop=loop)
        for lp in inner:
            if a in lp:
                raise InputError(f"the automatic apex (vertex {a}) lies on the rim of an inner opening "
                                 f"of S ({len(lp)} vertices); the apex must be an interior vertex: pick "
                                 f"it yourself, or fill that hole (prepare_surface)", fix="apex")
    else:
        a = _check_apex(V, loops, k_base, apex)
    fi = FrameInputs(V, F, loops, k_base, tuple(resolved), tuple(snaps), a, apex is None, notes)
    if None not in resolved:
        ventricle = "LV" if settings is None else settings.ventricle
        if septal_vertex is not None:
            try:
                septal_vertex = _vertex_index(septal_vertex)
            except (TypeError, ValueError, OverflowError):
                raise InputError(f"septal_vertex must be a vertex index (an integer) or None, got "
                                 f"{septal_vertex!r}") from None
            if septal_vertex not in set(np.asarray(loop).tolist()):
                raise InputError(f"the septal-arc vertex {septal_vertex} is not on the base loop of S; "
                                 "name a boundary vertex between the two septal landmarks")
        fi.notes += check_septal_order(fi, ventricle, septal_vertex if ventricle == "RV" else None)
    return fi


def check_named_landmarks(named, n_vertices):
    """Validate named landmarks (dict name -> vertex index of S) -> a new plain dict (str -> int)."""
    if named is None:
        return {}
    if not isinstance(named, dict):
        raise InputError(f"named landmarks must be a dict name -> vertex index, got {type(named).__name__}")
    out = {}
    for name, v in named.items():
        if not isinstance(name, str) or not name.strip():
            raise InputError(f"a landmark name must be a non-empty string, got {name!r}")
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
            raise InputError(f"landmark {name!r} must be a vertex index (an integer), got {v!r}")
        if not 0 <= int(v) < n_vertices:
            raise InputError(f"landmark {name!r} is vertex {int(v)}, but S has {n_vertices} vertices "
                             f"(indices 0..{n_vertices - 1}); pick a vertex of the bounding surface")
        out[name] = int(v)
    return out
