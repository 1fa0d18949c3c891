"""Surfaces with several openings (paper §5.5.3): one is the base, the others stay holes.

The base loop is the boundary of the flat disk; every other boundary loop of S is an *inner
opening*: it is closed temporarily by a fan around its centroid for the harmonic map (so the
flattening stays a bijection onto the disk), and the fan is removed afterwards, leaving the
opening as a hole in the flat disk.  In the Laplace problem the fan is a zero-flux (Neumann)
cap, like the base.  Points of M beyond an inner opening are flagged
(``FLAG_BEYOND_OPENING``); flat points inside a hole are moved to its edge
(``FLAG_IN_OPENING``).
"""

import warnings
from dataclasses import dataclass

import numpy as np

from .. import constants as C
from ..errors import InputError, MappingWarning
from .align import given_septal, septal_snap_tolerance
from .base import base_frame

__all__ = ["OpeningGeometry", "choose_base_loop", "close_openings", "fan_caps", "opening_geometry",
           "beyond_openings", "flat_holes", "move_out_of_holes", "apex_of_openings", "base_with_openings",
           "check_same_openings", "nudge_onto_flat_boundary"]


def _describe(V, loops):
    out = []
    for k, lp in enumerate(loops):
        P = V[lp]
        per = float(np.linalg.norm(P - np.roll(P, -1, axis=0), axis=1).sum())
        out.append(f"{k}: {len(lp)} vertices, {per:.0f} mm")
    return "; ".join(out)


def choose_base_loop(V, loops, septal, base_loop=None):
    """Index of the base loop among ``loops`` -> (index, note or '').

    Default: the loop holding both septal landmarks (or, for landmarks off the boundary, the
    loop both are nearest to, within :func:`~core.frame.align.septal_snap_tolerance`);
    ``base_loop`` picks it by index into ``core.boundary_loops(F)`` (longest first).
    """
    names = _describe(V, loops)
    if base_loop is not None:
        if isinstance(base_loop, bool) or not isinstance(base_loop, (int, np.integer)) \
                or not 0 <= int(base_loop) < len(loops):
            raise InputError(f"base_loop must be the index of a boundary loop of S, 0 to {len(loops) - 1} "
                             f"(loops {names}), got {base_loop!r}")
        return int(base_loop), f"base loop {int(base_loop)} chosen by base_loop ({names})"
    if len(loops) == 1:
        return 0, ""
    given = [i for i in given_septal(V, septal) if i is not None]
    what = "both septal landmarks" if len(given) == 2 else "the septal landmark"
    holding = [k for k, lp in enumerate(loops) if all(i in lp for i in given)]
    if len(holding) == 1:
        return holding[0], f"base loop {holding[0]} holds {what} ({names})"
    worst = np.array([max(np.linalg.norm(V[lp] - V[i], axis=1).min() for i in given) for lp in loops])
    k = int(np.argmin(worst))
    if worst[k] <= septal_snap_tolerance(V, loops[k]):
        return k, f"base loop {k} is the one nearest {what} ({names})"
    raise InputError(f"S has {len(loops)} openings ({names}) and no one of them holds {what} "
                     f"(vertices {', '.join(map(str, given))}): pick the septal landmarks on the base "
                     f"opening, or name the base loop (base_loop, an index into boundary_loops(F))",
                     fix="base_loop")


def close_openings(V, F, inner):
    """Close each inner loop with a fan around its centroid (for the harmonic map).

    Returns ``(V2, F2, n_fan)``: ``V`` followed by one centre vertex per loop, ``F`` followed
    by the ``n_fan`` fan faces (wound like ``F``; each loop runs along the faces' winding).
    """
    V2, F2, c = [V], [F], len(V)
    for lp in inner:
        V2.append(V[lp].mean(axis=0)[None])
        F2.append(np.stack([np.roll(lp, -1), lp, np.full(len(lp), c)], axis=1))
        c += 1
    n_fan = sum(len(lp) for lp in inner)
    return np.concatenate(V2), np.concatenate(F2).astype(np.int64), n_fan


def fan_caps(X, loops):
    """(t, 3, 3) triangles closing each loop of points ``X`` with a fan around its centroid."""
    caps = []
    for lp in loops:
        lp = np.asarray(lp, np.int64)
        c = np.broadcast_to(X[lp].mean(axis=0), (len(lp), 3))
        caps.append(np.stack([c, X[lp], X[np.roll(lp, -1)]], axis=1))
    return np.concatenate(caps) if caps else np.zeros((0, 3, 3))


@dataclass
class OpeningGeometry:
    """Best-fit disk of each inner opening (local coordinates): centre, outward normal, radius."""
    centre: np.ndarray     # (k, 3)
    normal: np.ndarray     # (k, 3), pointing out of the ventricle
    radius: np.ndarray     # (k,)


def opening_geometry(X, loops, surface_points):
    """:class:`OpeningGeometry` of ``loops`` of points ``X``; normals point away from most of
    ``surface_points`` (out of the ventricle)."""
    k = len(loops)
    C_, N, R = np.zeros((k, 3)), np.zeros((k, 3)), np.zeros(k)
    for j, lp in enumerate(loops):
        P = X[np.asarray(lp, np.int64)]
        c = P.mean(axis=0)
        _, _, vt = np.linalg.svd(P - c, full_matrices=False)
        n = vt[2]
        if np.mean((surface_points - c) @ n > 0) > 0.5:
            n = -n
        C_[j], N[j], R[j] = c, n, np.linalg.norm(P - c, axis=1).max()
    return OpeningGeometry(C_, N, R)


def beyond_openings(X, geo, slack=1.25):
    """(n,) bool: points beyond an inner opening (outer side of its disk, within ``slack`` x its radius)."""
    out = np.zeros(len(X), bool)
    for c, n, r in zip(geo.centre, geo.normal, geo.radius, strict=True):
        s = (X - c) @ n
        radial = np.linalg.norm((X - c) - s[:, None] * n, axis=1)
        out |= (s > 0) & (radial <= slack * r)
    return out


def flat_holes(uv, loops):
    """Polygons (list of (k, 2)) of the holes left in the flat mesh by the inner openings."""
    return [uv[np.asarray(lp, np.int64)] for lp in loops]


def _inside_polygon(p, poly):
    """(n,) bool: points ``p`` (n, 2) inside polygon ``poly`` (k, 2) (even-odd rule)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    py = p[:, 1:2]
    straddle = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (b[None, :, 0] - a[None, :, 0]) / (b[None, :, 1] - a[None, :, 1])
        xs = a[None, :, 0] + (py - a[None, :, 1]) * slope
    return (straddle & (p[:, :1] < xs)).sum(axis=1) % 2 == 1


def _nearest_on_polygon(p, poly):
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.einsum("nkj,kj->nk", p[:, None] - a[None], ab) / np.maximum((ab ** 2).sum(1), 1e-300)
    q = a[None] + t.clip(0, 1)[..., None] * ab[None]
    d = np.linalg.norm(q - p[:, None], axis=2)
    j = np.argmin(d, axis=1)
    return q[np.arange(len(p)), j]


def move_out_of_holes(uv, holes, inset=1e-7):
    """Move flat points inside a hole onto its edge -> (uv, moved mask).

    The points land a hair (``inset`` x the hole's size) off the edge, on the disk's side.
    """
    uv = np.array(uv, float, copy=True)
    moved = np.zeros(len(uv), bool)
    for poly in holes:
        inside = _inside_polygon(uv, poly)
        if not inside.any():
            continue
        i = np.flatnonzero(inside)
        q = _nearest_on_polygon(uv[i], poly)
        c = poly.mean(axis=0)
        size = np.linalg.norm(poly - c, axis=1).max()
        away = q - c
        away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-300)
        uv[i] = q + inset * size * away
        moved[i] = True
    return uv, moved


def apex_of_openings(V, loops):
    """Automatic apex of a surface with several openings: the vertex farthest from the centroid
    of all their rims (the base rim alone may point the axis up an outflow tract) -> int."""
    ring = np.concatenate(loops)
    return int(np.argmax(np.linalg.norm(V - V[ring].mean(axis=0), axis=1)))


def _rise(V, loops, k, apex, voxel_size):
    """Base frame with loop k as the base, and how far S rises above its base plane (mm)."""
    inner = [lp for j, lp in enumerate(loops) if j != k]
    on_rim = np.zeros(len(V), bool)
    on_rim[loops[k]] = True
    rest = np.flatnonzero(~on_rim)
    for _ in range(3):                       # lower the parts of S still above the plane too
        try:
            base = base_frame(V, loops[k], apex, inner, clearance=2.0 * voxel_size)
        except np.linalg.LinAlgError:
            return None, np.inf
        z = base.to_local(V[rest])[:, 2]
        high = rest[z > -voxel_size]
        known = np.concatenate(inner)
        high = np.setdiff1d(high, known)
        if not len(high) or z.max() <= 0:
            break
        inner = inner + [high]
    return base, float(z.max())


def base_with_openings(V, loops, k, apex, voxel_size):
    """Base frame for base loop ``k`` that keeps every inner opening below the base plane.

    The rim warp also lowers the inner openings' rims (see :func:`~core.frame.base.base_frame`).
    Raises InputError, naming a base loop that works (or the cut to make), where S still
    rises above the base plane (by more than ``ON_SURFACE_TOL_REL`` voxels): the field is
    solved only below it.
    """
    tol = C.ON_SURFACE_TOL_REL * voxel_size
    base, rise = _rise(V, loops, k, apex, voxel_size)
    if rise <= tol:
        return base
    ok = [j for j in range(len(loops)) if j != k and _rise(V, loops, j, apex, voxel_size)[1] <= tol]
    fix = (f"choose loop {ok[0]} as the base (base_loop), which keeps the others below it, or cut "
           if ok else "cut ")
    raise InputError(f"with boundary loop {k} as the base, S rises {rise:.1f} mm above the base plane (an "
                     f"opening beyond the base, e.g. an outflow tract): the field is solved only below it; "
                     f"{fix}that opening off (cut_openings)", fix="cut_openings")


def check_same_openings(source_frame, target_frame):
    """Warn (MappingWarning) when two frames have different numbers of inner openings.

    Transfer then maps through the base alone: the target's holes take nothing (points that
    land in one are moved to its edge and flagged ``FLAG_IN_OPENING``) and the region of the
    source's holes maps onto the target's surface there.
    """
    ns, nt = len(source_frame.openings), len(target_frame.openings)
    if ns != nt:
        warnings.warn(f"transfer: the source S has {ns} inner opening(s), the target {nt}: mapping through "
                      f"the base alone (points landing in a hole of the target's flat disk are moved to its "
                      f"edge and flagged); for a one-to-one map give both hearts the same openings "
                      f"(Prepare Surface keeps them, Cut at Plane removes them)", MappingWarning,
                      stacklevel=3)


def nudge_onto_flat_boundary(uv, outer, centre, holes=(), inset=1e-9):
    """Flat points just off the flat mesh -> the nearest point of its edge, a hair inside.

    ``outer``: (b, 2) polygon of the disk's rim (the points lie on the arc between its vertices);
    ``holes``: polygons of the inner openings.  Moves towards ``centre`` from the rim and away
    from a hole's centre from its edge.
    """
    q = _nearest_on_polygon(uv, outer)
    q = centre + (q - centre) * (1 - inset)
    best = np.linalg.norm(q - uv, axis=1)
    for poly in holes:
        qh = _nearest_on_polygon(uv, poly)
        c = poly.mean(axis=0)
        qh = c + (qh - c) * (1 + inset)
        dh = np.linalg.norm(qh - uv, axis=1)
        closer = dh < best
        q[closer], best[closer] = qh[closer], dh[closer]
    return q
