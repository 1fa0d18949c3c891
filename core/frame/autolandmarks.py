"""Automatic landmarks of bounding surfaces (paper §3.1 and its stated limitation).

- :func:`apex_auto`: the vertex furthest from the centroid of the boundary loop.
- :func:`lv_septal_from_rv`: LV septal landmarks from the RV ones (rays from the centroid of
  the LV base towards each RV landmark, intersected with S_LV, snapped to its boundary).
- :func:`propose_rv_insertions`: the two ends of the stretch of the RV boundary that runs
  along the LV (the septum), for a user to accept or move.
- :func:`landmark_sensitivity`: how far each landmark can move before the flat map of the
  surface changes by more than a tolerance.

Left/right convention (:mod:`core.frame.orientation`, the one of :mod:`core.synthetic`): with ``a``
the LV long axis (apex to base) and ``s`` the direction from the LV towards the RV across the
septum, the left landmark lies on the side of ``-(a x s)`` and the right one on the side of
``+(a x s)``. Both proposals are checked against it as ``build_frame`` checks them: the RV
insertions on S_RV, the LV landmarks on S_LV; what ``build_frame`` would refuse (a mirrored
surface, RV landmarks given the wrong way round) is refused here.
"""

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..common.geometry import segment_triangle_intersections
from ..common.progress import reporter
from ..constants import DEFAULT_RADIAL_EXPONENT, SENSITIVITY_TOL, SENSITIVITY_WARN_GAIN
from ..errors import InputError, info, warning
from ..mesh.surface import edge_topology
from .align import Landmarks, align_flat_map, apex_auto, boundary_centroid, domain_centre, radial_warp
from .inputs import check_frame_inputs
from .openings import close_openings
from .orientation import mirrored_error, septal_order, swapped_text, unless_mirrored
from .settings import FrameSettings

__all__ = ["apex_auto", "lv_septal_from_rv", "propose_rv_insertions", "landmark_sensitivity",
           "LandmarkInfo", "Sensitivity"]


@dataclass
class LandmarkInfo:
    """How automatic landmarks were found.

    Attributes
    ----------
    points : (2, 3) float64, mm
        The point each landmark was derived from (ray hit, or nearest ray point on a miss;
        for insertions: the loop vertices themselves).
    hit : (2,) bool
        Whether each ray met the surface (lv_septal_from_rv); True for insertions.
    distances : (2,) float64, mm
        Distance from each point to the chosen boundary vertex.
    threshold : float, mm
        Distance threshold separating the septal stretch (propose_rv_insertions), else nan.
    stretch : (k,) int64
        Boundary vertices of the RV septal stretch, in loop order (propose_rv_insertions).
    notes : list[str]
    """

    points: np.ndarray
    hit: np.ndarray
    distances: np.ndarray
    threshold: float = float("nan")
    stretch: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    notes: list = field(default_factory=list)


def _lateral(fi, towards):
    """Unit vector a x s (a: LV long axis apex->base, s: from the LV base centre to ``towards``).

    ``fi``: :class:`~core.frame.inputs.FrameInputs` of S_LV (its base loop and apex).
    """
    V_lv = fi.vertices
    c = boundary_centroid(V_lv, fi.loop)
    a = c - V_lv[fi.apex]
    a /= np.linalg.norm(a)
    s = towards - c
    s -= (s @ a) * a
    if np.linalg.norm(s) < 1e-9:
        raise InputError("the RV lies on the LV long axis; left and right are undefined. Check "
                         "that both surfaces are of the same heart, in the same coordinates")
    return np.cross(a, s / np.linalg.norm(s))


def _surface(V, F, name):
    """:func:`~core.frame.inputs.check_frame_inputs` of a surface named ``name`` in its errors."""
    try:
        return check_frame_inputs(V, F)
    except InputError as exc:
        raise InputError(f"{name}: {exc.text}", fix=exc.fix) from None


def lv_septal_from_rv(V, F, rv_landmark_points):
    """LV septal landmarks from the two RV landmark points (paper §3.1).

    From the centroid of ∂S_LV a ray goes towards each RV landmark; its first intersection
    with S_LV is snapped to the closest vertex of ∂S_LV.  A ray that misses S_LV (it leaves
    through the base opening) takes the boundary vertex closest to the ray; ``info`` says so.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
        S_LV, with one or several openings: the rays start from the centroid of its base loop,
        the longest (see :func:`core.check_frame_inputs`).
    rv_landmark_points : (2, 3) float, mm
        The RV landmarks (left, right), e.g. ``S_RV_V[[i_left, i_right]]``.

    Returns
    -------
    i_left, i_right : int
        Boundary vertices of S_LV, in the order of the RV landmarks.
    info : LandmarkInfo

    Raises
    ------
    InputError
        Bad surface, bad points, or both rays landing on one boundary vertex.
    """
    fi = _surface(V, F, "S_LV")
    V, F, loop = fi.vertices, fi.faces, fi.loop
    notes = list(fi.notes)
    P = np.asarray(rv_landmark_points, float)
    if P.shape != (2, 3) or not np.all(np.isfinite(P)):
        raise InputError(f"rv_landmark_points must be a finite (2, 3) array (left, right), "
                         f"got shape {P.shape}")
    c = boundary_centroid(V, loop)
    reach = 4.0 * float(np.ptp(V, axis=0).max()) + float(np.linalg.norm(P - c, axis=1).max())
    tri = V[F]
    out, pts, hit, dist = [], np.zeros((2, 3)), np.zeros(2, bool), np.zeros(2)
    bpts = V[loop]
    for k in range(2):
        d = P[k] - c
        if np.linalg.norm(d) < 1e-9:
            raise InputError(f"RV landmark {k} coincides with the centroid of the LV base; check the points")
        d /= np.linalg.norm(d)
        p1 = c + reach * d
        h, t, _ = segment_triangle_intersections(np.broadcast_to(c, tri[:, 0].shape),
                                                 np.broadcast_to(p1, tri[:, 0].shape), tri)
        h &= t > 1e-9
        if np.any(h):
            pts[k] = c + t[h].min() * reach * d
            hit[k] = True
            j = int(np.argmin(np.linalg.norm(bpts - pts[k], axis=1)))
        else:
            along = np.maximum((bpts - c) @ d, 0.0)
            off = np.linalg.norm(bpts - c - along[:, None] * d, axis=1)
            j = int(np.argmin(off))
            pts[k] = c + along[j] * d
            notes.append(info(f"the ray towards RV landmark {k} misses S_LV (it leaves through an "
                              f"opening); took the base vertex closest to the ray ({off[j]:.2f} mm from it)"))
        out.append(int(loop[j]))
        dist[k] = float(np.linalg.norm(V[loop[j]] - pts[k]))
    if out[0] == out[1]:
        raise InputError(f"both RV landmarks map to the same LV boundary vertex {out[0]}; check that "
                         f"S_LV and the RV landmarks are of the same heart, in the same coordinates")
    notes += _order_notes(fi, out, "LV", "the LV surface")
    return out[0], out[1], LandmarkInfo(points=pts, hit=hit, distances=dist, notes=notes)


def _order_notes(fi, pair, ventricle, name):
    """The septal-order check of ``pair`` on surface ``fi`` (as build_frame will run it) -> notes
    (a warning where the geometry cannot tell); InputError for a mirrored surface or a pair the
    wrong way round (see :mod:`core.frame.orientation`)."""
    order = septal_order(replace(fi, septal=tuple(int(i) for i in pair)), ventricle)
    if order.verdict == "mirrored":
        raise mirrored_error(ventricle, name)
    if order.verdict == "swapped" and ventricle == "LV":
        raise InputError(f"the RV landmarks are given right-then-left (the anterior insertion first), so "
                         f"{swapped_text(*pair, 'LV')}: swap the RV's septal landmarks"
                         + unless_mirrored(order), fix="swap_septal")
    if order.verdict == "swapped":
        raise InputError(f"the ends of the septal stretch (vertices {pair[0]}, {pair[1]}) turn the other "
                         f"way about the RV surface's own long axis than about the LV's: check that both "
                         f"surfaces are of the same heart, in the same coordinates, and pick the RV "
                         f"insertions yourself (Left: the inferior, Right: the anterior one)", fix="septal")
    if order.verdict == "ambiguous":
        return [warning(f"on {name}, the septal landmarks (vertices {pair[0]}, {pair[1]}) are "
                        f"{abs(order.angle):.0f} degrees apart along the base edge, nearly opposite: "
                        f"their order cannot be told from the surface; check that Left is the inferior "
                        f"and Right the anterior RV insertion", fix="septal")]
    return []


def _septal_threshold(d):
    """Distance below which a boundary vertex runs along the septum.

    The septal stretch is a plateau (the septal wall thickness) from which the free wall
    departs steadily; the plateau level is the median of the nearest quarter of the loop and
    the threshold twice that level (at least that level + 2 mm).
    """
    low = np.sort(d)[: max(2, len(d) // 4)]
    p = float(np.median(low))
    return max(2.0 * p, p + 2.0)


def _longest_cyclic_run(mask):
    """(start, length) of the longest cyclic run of True in ``mask``."""
    n = len(mask)
    if mask.all():
        return 0, n
    r = int(np.argmin(mask))                         # start scanning at a False
    m = np.roll(mask, -r).astype(np.int8)
    d = np.diff(np.concatenate([[0], m, [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    if len(starts) == 0:
        return 0, 0
    j = int(np.argmax(ends - starts))
    return (int(starts[j]) + r) % n, int(ends[j] - starts[j])


def propose_rv_insertions(V_lv, F_lv, V_rv, F_rv):
    """Propose the RV insertion points: the ends of the stretch of ∂S_RV closest to S_LV.

    The distance of each ∂S_RV vertex to S_LV (nearest vertex, k-d tree) is thresholded at
    twice its plateau level (the septal wall: median of the nearest quarter of the loop); the
    longest run of near vertices along the loop is the septal stretch, its ends the insertion
    points.

    Parameters
    ----------
    V_lv : (n, 3) float, mm
    F_lv : (m, 3) int
        S_LV, same heart and coordinates as S_RV; one or several openings.
    V_rv : (p, 3) float, mm
    F_rv : (q, 3) int
        S_RV, one or several openings: the septal stretch is sought on its base loop, the
        longest (see :func:`core.check_frame_inputs`).

    Returns
    -------
    i_left, i_right : int
        Boundary vertices of S_RV (see the module docstring for left/right).
    info : LandmarkInfo
        ``threshold`` and ``stretch`` (the septal part of the loop), ``distances`` of the two
        ends to S_LV.

    Raises
    ------
    InputError
        Bad surfaces, or no clear septal stretch (the RV boundary is nowhere near the LV).
    """
    fi_lv, fi_rv = _surface(V_lv, F_lv, "S_LV"), _surface(V_rv, F_rv, "S_RV")
    V_lv, V_rv, loop_rv = fi_lv.vertices, fi_rv.vertices, fi_rv.loop
    d, _ = cKDTree(V_lv).query(V_rv[loop_rv])
    thr = _septal_threshold(d)
    near = d <= thr
    start, length = _longest_cyclic_run(near)
    if length < 2 or length == len(loop_rv) or np.median(d[near]) > 0.5 * np.median(d[~near]) \
            or length > 0.8 * len(loop_rv):
        raise InputError(f"no septal stretch found: the RV boundary's distances to S_LV range "
                         f"{d.min():.1f}..{d.max():.1f} mm without two clear groups; check that both "
                         f"surfaces are of the same heart and in the same coordinates")
    idx = (start + np.arange(length)) % len(loop_rv)
    stretch = loop_rv[idx]
    ends = np.array([stretch[0], stretch[-1]])
    lat = _lateral(fi_lv, boundary_centroid(V_rv, loop_rv))
    if (V_rv[ends[0]] - V_rv[ends[1]]) @ lat > 0:
        ends = ends[::-1]
    dist = d[[idx[0], idx[-1]]] if ends[0] == stretch[0] else d[[idx[-1], idx[0]]]
    notes = fi_lv.notes + fi_rv.notes + [
        info(f"septal stretch: {length} of {len(loop_rv)} base vertices within {thr:.1f} mm of S_LV")]
    notes += _order_notes(fi_rv, ends, "RV", "the RV surface")
    return int(ends[0]), int(ends[1]), LandmarkInfo(points=V_rv[ends], hit=np.ones(2, bool),
                                                    distances=dist, threshold=float(thr),
                                                    stretch=stretch, notes=notes)


# --------------------------------------------------------------------------------------------
@dataclass
class Sensitivity:
    """How far one landmark can move before the flat map changes by more than ``tol``.

    Attributes
    ----------
    name : str
        ``"left"``, ``"right"`` or ``"apex"``.
    steps : int
        Largest move (boundary vertices along ∂S for left/right, rings of neighbours for
        the apex) in every direction tried with a map change <= tol (0: even one step is
        too much).
    distance_mm : float
        The corresponding distance (arc length along ∂S, or straight distance for the apex).
    changes : dict[int, float]
        Max displacement of surface_uv (flat units) for each step tried.
    gains : dict[int, float]
        For each step tried, that change over how far the landmark itself moved in the flat
        map (about 1 where the map follows the landmark; ``SENSITIVITY_WARN_GAIN`` or more:
        the map amplifies a misplacement).
    notes : list of :class:`core.Note`
        A warning where one step's gain reaches ``SENSITIVITY_WARN_GAIN``; information where
        one step already exceeds ``tol`` (the tolerance is finer than the mesh).
    """

    name: str
    steps: int
    distance_mm: float
    changes: dict = field(default_factory=dict)
    gains: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


def landmark_sensitivity(V, F, ventricle, septal, apex=None, tol=SENSITIVITY_TOL, max_steps=16,
                         radial_exponent=None, progress=None):
    """Sensitivity of the flat map of S to each landmark.

    Each landmark is moved 1, 2, 4, ... vertices (both ways along ∂S for the septal ones;
    to the farthest vertices of the k-th ring of neighbours for the apex) and the flat map
    (:func:`core.frame.align.align_flat_map`, then the radial warp, as ``Frame.surface_uv``)
    is recomputed; the change is the largest displacement of any vertex of S in the flat
    domain.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
        S, one or several openings (the base: the loop holding the septal landmarks; the
        others closed for the flat map as :func:`core.build_frame` does).
    ventricle : {"LV", "RV"}
    septal : (int, int)
        Septal landmarks (i_left, i_right), checked and snapped as by :func:`core.check_frame_inputs`.
    apex : int, optional
        Apex vertex (default :func:`apex_auto`).
    tol : float
        Largest acceptable change of surface_uv (unit-disk units).
    max_steps : int
        Largest move tried.
    radial_exponent : float, optional
        As in ``build_frame`` (default LV 1/3, RV 1).
    progress : callable(fraction, message), optional
        As in ``build_frame``: called before each of the flat maps tried (a fraction of a second
        each on a few thousand vertices); raising from it stops with :class:`core.Cancelled`.

    Returns
    -------
    list of Sensitivity
        For "left", "right", "apex".
    """
    if ventricle not in ("LV", "RV"):
        raise InputError(f"ventricle must be 'LV' or 'RV', got {ventricle!r}", fix="ventricle")
    if not tol > 0:
        raise InputError(f"tol must be > 0, got {tol}", fix="tol")
    if septal is None or None in tuple(septal):
        raise InputError("septal landmarks are missing: pass septal=(i_left, i_right)", fix="septal")
    fi = check_frame_inputs(V, F, septal, apex, FrameSettings(ventricle=ventricle))
    V, loop, inner = fi.vertices, fi.loop, fi.openings
    Vc, Fc, _ = close_openings(V, fi.faces, inner)      # as build_frame flattens S
    F = fi.faces
    (i_l, i_r), a = fi.septal, fi.apex
    pos = {int(v): k for k, v in enumerate(loop)}
    n, b = len(V), len(loop)

    expo = DEFAULT_RADIAL_EXPONENT[ventricle] if radial_exponent is None else float(radial_exponent)
    centre = domain_centre(ventricle)

    tell = reporter(progress, "landmark sensitivity")
    steps_tried = [s for s in (1, 2, 4, 8, 16, 32, 64) if s <= max_steps]
    where = {"fraction": 0.0}

    def uv(l, r, ap):
        tell(where["fraction"], f"flat map with landmarks {l}, {r}, apex {ap}")
        flat = align_flat_map(Vc, Fc, loop, ventricle, Landmarks(l, r, ap, apex is None)).uv[:n]
        return radial_warp(flat, expo, centre)

    base = uv(i_l, i_r, a)
    seg = np.linalg.norm(V[np.roll(loop, -1)] - V[loop], axis=1)     # edge k: loop[k] -> loop[k+1]
    E, _, _ = edge_topology(F)
    A = sp.coo_matrix((np.ones(2 * len(E)), (E.ravel(), E[:, ::-1].ravel())), shape=(n, n)).tocsr()
    onb = np.zeros(n, bool)
    onb[loop] = True
    result = []
    for i_name, name in enumerate(("left", "right", "apex")):
        changes, gains, ok_steps, ok_mm = {}, {}, 0, 0.0
        for i_step, s in enumerate(steps_tried):
            where["fraction"] = (i_name + i_step / len(steps_tried)) / 3
            worst, far_mm, gain = 0.0, np.inf, 0.0
            if name == "apex":
                ring = _ring(A, a, s) & ~onb
                cand = np.flatnonzero(ring)
                if len(cand) == 0:
                    break
                dv = V[cand] - V[a]
                pick = np.unique([cand[np.argmax(dv @ e)] for e in _tangent_dirs(dv)])
                for p in pick:
                    change = _moved(uv(i_l, i_r, int(p)), base)
                    worst = max(worst, change)
                    gain = max(gain, change / max(float(np.linalg.norm(base[p] - base[a])), 1e-12))
                far_mm = float(np.linalg.norm(V[pick] - V[a], axis=1).min())
            else:
                k0 = pos[i_l if name == "left" else i_r]
                for sgn in (-1, 1):
                    k1 = (k0 + sgn * s) % b
                    moved = int(loop[k1])
                    if moved in (i_l, i_r):
                        worst = np.inf
                        continue
                    l, r = (moved, i_r) if name == "left" else (i_l, moved)
                    try:
                        change = _moved(uv(l, r, a), base)
                    except InputError:
                        change = np.inf
                    worst = max(worst, change)
                    own = float(np.linalg.norm(base[moved] - base[loop[k0]]))
                    gain = max(gain, change / max(own, 1e-12))
                    walked = (k0 + np.arange(s)) % b if sgn > 0 else (k0 - 1 - np.arange(s)) % b
                    far_mm = min(far_mm, float(seg[walked].sum()))
            changes[s], gains[s] = worst, gain
            if worst > tol:
                break
            ok_steps, ok_mm = s, far_mm
        result.append(Sensitivity(name, ok_steps, float(ok_mm), changes, gains,
                                  _sensitivity_notes(name, ok_steps, changes, gains, tol)))
    tell(1.0, "landmark sensitivity done")
    return result


def _sensitivity_notes(name, steps, changes, gains, tol):
    """Notes of one landmark's sensitivity (see :class:`Sensitivity`)."""
    what = "apex" if name == "apex" else f"{name} septal landmark"
    one = "one ring of neighbours" if name == "apex" else "one base vertex"
    fix = "apex" if name == "apex" else "septal"
    first = gains.get(1, 0.0)
    if first >= SENSITIVITY_WARN_GAIN:
        return [warning(f"moving the {what} by {one} changes the flat map {first:.1f} x as much as the "
                        f"landmark itself moves there (from {SENSITIVITY_WARN_GAIN:g} x on the map "
                        f"amplifies a misplacement): place it carefully", fix=fix)]
    if steps == 0 and 1 in changes:
        return [info(f"moving the {what} by {one} already changes the flat map by {changes[1]:.3f}, "
                     f"more than the tolerance {tol:g}, but no more than the landmark itself moves "
                     f"(gain {first:.1f}): the tolerance is finer than the mesh", fix="tol")]
    return []


def _moved(uv, base):
    """Largest displacement (Euclidean, flat units) of any vertex between two flat maps."""
    return float(np.linalg.norm(uv - base, axis=1).max())


def _ring(A, v, k):
    """(n,) bool: vertices at graph distance exactly k from v."""
    n = A.shape[0]
    seen = np.zeros(n, bool)
    seen[v] = True
    front = seen.copy()
    for _ in range(k):
        nxt = (A @ front.astype(np.float64)) > 0
        front = nxt & ~seen
        seen |= front
    return front


def _tangent_dirs(dv):
    """Four directions spanning the offsets dv (principal plane, both signs)."""
    c = dv - dv.mean(0)
    _, _, vt = np.linalg.svd(c if len(c) > 1 else dv, full_matrices=False)
    u = vt[0]
    w = vt[1] if len(vt) > 1 else np.cross(u, [0, 0, 1.0])
    return [u, -u, w, -w]
