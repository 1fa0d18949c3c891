"""Landmarks fixing the orientation of the flat map (paper §2.2, §3.2, §3.3).

Two septal boundary vertices P_L, P_R and the apex P_A.  Orientation comes from the landmarks,
never from face winding: after alignment P_L lies at y < 0 and P_R at y > 0.

- LV: rotate so that the bisector of the directions to P_L and P_R points along +x, reflect
  if P_L is above the x axis, then thin plate splines move the apex to (0, 0) with every
  boundary vertex held fixed.
- RV: the boundary is already placed by the landmarks (see :mod:`core.frame.flatten`); thin plate
  splines move the apex to (1.75, 0).
- Optional radial warp (eq. 11): radius rho -> rho**n about the domain centre, angle kept.
"""

from dataclasses import dataclass, field

import numpy as np

from .. import constants as C
from ..common.geometry import signed_areas_2d
from ..constants import LV_APEX_UV, MIN_FLAT_AREA_REL, RV_APEX_UV, RV_CENTER_UV
from ..errors import InputError
from ..mesh.surface import surface_loop
from .flatten import FlatMap, flatten_surface, harmonic_map, mean_value_weights
from .tps import thin_plate_spline_warp

__all__ = ["Landmarks", "boundary_centroid", "apex_auto", "snap_to_boundary", "given_septal",
           "landmark_indices", "resolve_septal", "resolve_landmarks", "radial_warp", "radial_unwarp",
           "align_flat_map", "AlignedMap"]


@dataclass
class Landmarks:
    """Landmark vertices of S (indices into its vertices) and how they were obtained."""
    left: int
    right: int
    apex: int
    apex_automatic: bool
    snap_distances: tuple = (0.0, 0.0)      # mm, how far P_L / P_R were moved onto the boundary


def boundary_centroid(V, loop):
    """Centroid of the boundary curve (arc-length weighted) -> (3,) mm."""
    P = V[loop]
    Q = np.roll(P, -1, axis=0)
    w = np.linalg.norm(Q - P, axis=1)
    return ((P + Q) * 0.5 * w[:, None]).sum(axis=0) / w.sum()


def apex_auto(V, F=None, *, loop=None):
    """The apex rule (paper §3.1): the vertex of S furthest from the centroid of its boundary loop.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
        A bounding surface with one boundary loop (checked).
    loop : (k,) int, optional
        S's boundary loop when the caller already has it; then F is not needed.

    Returns
    -------
    int
        Vertex index.
    """
    if loop is None:
        if F is None:
            raise InputError("apex_auto needs the faces F of S (or its boundary loop, loop=)")
        V, F, loop = surface_loop(V, F, "S")
    return int(np.argmax(np.linalg.norm(V - boundary_centroid(V, loop), axis=1)))


def snap_to_boundary(V, loop, index):
    """Nearest boundary vertex to vertex ``index`` -> (boundary vertex index, distance mm)."""
    d = np.linalg.norm(V[loop] - V[index], axis=1)
    k = int(np.argmin(d))
    return int(loop[k]), float(d[k])


def septal_snap_tolerance(V, loop):
    """Farthest a septal landmark may lie from the base loop and still be snapped onto it (mm).

    ``core.constants.SEPTAL_SNAP_MAX_EDGES`` x the mean edge length of the loop; the engine and
    the add-on apply the same rule.
    """
    P = V[np.asarray(loop, np.int64)]
    return C.SEPTAL_SNAP_MAX_EDGES * float(np.linalg.norm(P - np.roll(P, -1, axis=0), axis=1).mean())


def _vertex_index(i):
    """``i`` as a vertex index: an integer (or a float of integral value); else ValueError / TypeError."""
    if isinstance(i, (bool, np.bool_, str, bytes)):
        raise TypeError("not an index")
    if isinstance(i, (int, np.integer)):
        return int(i)
    f = float(i)
    if not np.isfinite(f) or f != int(f):
        raise ValueError("not an integer")
    return int(f)


def given_septal(V, septal):
    """The septal landmarks given so far as vertex indices of ``V`` -> (left or None, right or None).

    ``septal`` is None or a pair whose entries are vertex indices or None (not set yet).  Raises
    InputError for anything else: an index must be an integer (a float of integral value counts;
    2208.5 is refused, never taken as 2208) and a vertex of ``V``.
    """
    if septal is None:
        return (None, None)
    try:
        pair = tuple(septal)
        if len(pair) != 2:
            raise ValueError("not a pair")
        pair = tuple(None if i is None else _vertex_index(i) for i in pair)
    except (TypeError, ValueError, IndexError, KeyError, OverflowError):
        raise InputError(f"septal must be two vertex indices (i_left, i_right), integers, got {septal!r}",
                         fix="septal") from None
    n = len(V)
    for name, i in zip(("left septal", "right septal"), pair):
        if i is not None and not 0 <= i < n:
            raise InputError(f"the {name} landmark {i} is not a vertex of S (it has {n} vertices, "
                             f"indices 0..{n - 1}); pick a vertex of the bounding surface", fix="septal")
    return pair


def landmark_indices(V, septal, apex=None):
    """Septal pair and apex as vertex indices of ``V`` -> (i_left, i_right, apex or None).

    Raises InputError for anything but two integers (a float of integral value counts) and an
    optional third, each a vertex of ``V`` (see :func:`given_septal`).
    """
    i_left, i_right = given_septal(V, septal)
    if i_left is None or i_right is None:
        raise InputError(f"septal must be two vertex indices (i_left, i_right), integers, got {septal!r}",
                         fix="septal")
    if apex is not None:
        try:
            apex = _vertex_index(apex)
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"the apex must be a vertex index (an integer) or None, got {apex!r}",
                             fix="apex") from None
        n = len(V)
        if not 0 <= apex < n:
            raise InputError(f"the apex landmark {apex} is not a vertex of S (it has {n} vertices, "
                             f"indices 0..{n - 1}); pick a vertex of the bounding surface", fix="apex")
    return i_left, i_right, apex


def resolve_septal(V, loop, septal):
    """Septal landmarks onto the base loop -> ((left, right), (snap mm, snap mm)).

    An entry of ``septal`` may be None (not given; stays None). A landmark off ``loop`` is
    snapped to its nearest vertex if it lies within :func:`septal_snap_tolerance` of it.
    Raises InputError for one farther than that, or both on one vertex.
    """
    on_b = set(np.asarray(loop).tolist())
    snaps = [0.0, 0.0]
    lr = list(septal)
    tol = septal_snap_tolerance(V, loop)
    for k, name in enumerate(("left", "right")):
        if lr[k] is not None and lr[k] not in on_b:
            near, dist = snap_to_boundary(V, loop, lr[k])
            if dist > tol:
                raise InputError(f"the {name} septal landmark (vertex {lr[k]}) is {dist:.1f} mm from the "
                                 f"base edge, farther than the {tol:.1f} mm ({C.SEPTAL_SNAP_MAX_EDGES:g} "
                                 f"boundary edge lengths) a landmark is snapped: pick a vertex on the base "
                                 f"edge, e.g. vertex {near}, the nearest one", fix="septal")
            lr[k], snaps[k] = near, dist
    if lr[0] is not None and lr[0] == lr[1]:
        raise InputError(f"both septal landmarks are the same boundary vertex ({lr[0]}"
                         f"{', after snapping to the boundary' if any(snaps) else ''}); pick two "
                         "distinct vertices on the boundary of S where the septum meets the free wall",
                         fix="septal")
    return tuple(lr), tuple(snaps)


def resolve_landmarks(V, loop, septal, apex=None):
    """Check and complete the landmarks -> :class:`Landmarks` (one base loop; see
    :func:`core.check_frame_inputs` for a surface with several openings).

    Septal landmarks off the base loop are snapped to its nearest vertex if they lie within
    :func:`septal_snap_tolerance` of it.  Raises InputError for indices out of range, a
    septal landmark farther from the base loop than that, or both septal landmarks on one vertex.
    """
    i_left, i_right, apex = landmark_indices(V, septal, apex)
    lr, snaps = resolve_septal(V, loop, (i_left, i_right))
    if apex is None:
        return Landmarks(lr[0], lr[1], apex_auto(V, loop=loop), True, tuple(snaps))
    apex = int(apex)
    if apex in set(np.asarray(loop).tolist()):
        raise InputError(f"the apex landmark {apex} lies on the boundary of S; the apex must be an "
                         "interior vertex (or leave it automatic)")
    return Landmarks(lr[0], lr[1], apex, False, tuple(snaps))


def radial_warp(uv, n, centre):
    """Paper eq. (11): rho -> rho**n about ``centre``, angle kept.  (k, 2) -> (k, 2)."""
    if n == 1.0:
        return np.array(uv, float, copy=True)
    d = uv - centre
    r = np.linalg.norm(d, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(r > 0, r ** (n - 1.0), 0.0)
    return centre + d * s[:, None]


def radial_unwarp(xy, n, centre):
    """Inverse of :func:`radial_warp`."""
    return radial_warp(xy, 1.0 / n, centre)


@dataclass
class AlignedMap:
    """Flat map of S after landmark alignment (before the optional radial warp)."""
    flat: FlatMap
    uv: np.ndarray              # (n', 2) aligned positions of flat.V
    landmarks: Landmarks
    reflected: bool
    notes: list = field(default_factory=list)


def _orientation_ok(uv, F, domain_area):
    a = signed_areas_2d(uv, F)
    sign = 1.0 if np.sum(a > 0) >= np.sum(a < 0) else -1.0
    return int(np.count_nonzero(sign * a <= MIN_FLAT_AREA_REL * domain_area))


def align_flat_map(V, F, loop, ventricle, landmarks, septal_vertex=None):
    """Flatten S and align it by its landmarks -> :class:`AlignedMap`.

    Parameters
    ----------
    V : (n, 3) float mm; F : (m, 3) int; loop : (b,) int ordered boundary of S
    ventricle : "LV" | "RV"; landmarks : :class:`Landmarks`
    septal_vertex : RV only, a boundary vertex on the septal arc (default: the shorter arc)
    """
    lm = landmarks
    flat = flatten_surface(V, F, loop, ventricle, lm.left, lm.right, septal_vertex)
    uv = flat.uv.copy()
    notes = list(flat.notes)
    reflected = False
    if ventricle == "LV":
        ul, ur = uv[lm.left], uv[lm.right]
        bis = ul + ur
        if np.linalg.norm(bis) < 1e-6:
            raise InputError("the septal landmarks are diametrically opposite on the boundary, so the "
                             "bisector that orients the disk is undefined; move one of them")
        ang = np.arctan2(bis[1], bis[0])
        c, s = np.cos(-ang), np.sin(-ang)
        uv = uv @ np.array([[c, s], [-s, c]])
        if uv[lm.left, 1] > 0:
            uv[:, 1] *= -1
            reflected = True
        uv[loop] /= np.linalg.norm(uv[loop], axis=1)[:, None]     # exactly on the circle
        target, domain_area = LV_APEX_UV, np.pi
    else:
        target, domain_area = RV_APEX_UV, np.pi / 2
    fixed_uv = uv[loop].copy()
    controls = np.vstack([fixed_uv, uv[lm.apex]])
    targets = np.vstack([fixed_uv, target])
    try:
        warped = thin_plate_spline_warp(uv, controls, targets)
        warped[loop] = fixed_uv
        warped[lm.apex] = target
        bad = _orientation_ok(warped, flat.F, domain_area)
    except np.linalg.LinAlgError:       # the apex lands on a rim vertex in the flat map: no spline
        bad = len(flat.F)
    if bad:
        notes.append(f"thin plate splines folded {bad} triangles moving the apex; re-solved the "
                     "harmonic map with the apex pinned (mean value weights)")
        fixed = np.append(loop, lm.apex)
        warped = harmonic_map(mean_value_weights(flat.V, flat.F), fixed, np.vstack([fixed_uv, target]))
        bad = _orientation_ok(warped, flat.F, domain_area)
        if bad and lm.apex_automatic:
            raise InputError(f"moving the automatic apex (vertex {lm.apex}) to its place in the flat map "
                             f"folds {bad} triangles: S is too coarse or degenerate there for a one-to-one "
                             "flat map (a few large triangles, a fold, a spike); give S more, well-shaped "
                             "triangles (core.bounding_surface remeshes it) or pick the apex yourself")
        if bad:
            raise InputError(f"moving the apex to its place in the flat map folds {bad} triangles; the "
                             "apex landmark is probably wrong (it should be the vertex at the tip of "
                             "the ventricle): pick it again or leave it automatic")
    return AlignedMap(flat=flat, uv=warped, landmarks=lm, reflected=reflected, notes=notes)


def domain_centre(ventricle):
    """Centre of the planar domain used by the radial warp -> (2,)."""
    return LV_APEX_UV if ventricle == "LV" else RV_CENTER_UV
