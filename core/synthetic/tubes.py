"""Tubes around centrelines, and the paper's §4.1 circumferential / longitudinal patterns.

Paun et al. 2017, §4.1: circumferential tubes come from clipping a scaled-down copy of S by
equally spaced planes orthogonal to the long axis; longitudinal tubes from planes through the
long axis (apex and centroid of the boundary) every 30 degrees.  The section curves are
uniformly resampled and used as centrelines of tubes of radius 0.7 mm.
"""

import numpy as np

from ..common.checks import as_mesh as _as_mesh
from ..constants import DEFAULT_HEMISPHERE_RADIUS
from ..errors import InputError
from ..mesh.slicing import is_closed, slice_mesh
from ._inside import _Region
from ._mesh import _merge

__all__ = ["tube_mesh", "circumferential_tubes", "longitudinal_tubes"]


def _rotate(v, axis_from, axis_to):
    """Rotate vectors ``v`` by the minimal rotations taking unit ``axis_from`` to ``axis_to``."""
    k = np.cross(axis_from, axis_to)
    s = np.linalg.norm(k, axis=1)
    c = np.einsum("ij,ij->i", axis_from, axis_to)
    small = s < 1e-12
    k = k / np.where(small, 1.0, s)[:, None]
    kv = np.einsum("ij,ij->i", k, v)
    out = v * c[:, None] + np.cross(k, v) * s[:, None] + k * (kv * (1 - c))[:, None]
    out[small] = v[small]
    return out


def _transport_frames(T, closed):
    """Rotation-minimising (parallel transport) normals along unit tangents ``T`` (m, 3).

    A reference normal is picked per point; the transport rotation between neighbours is
    measured as an angle increment and accumulated with ``cumsum`` (no Python loop).  For a
    closed curve the holonomy is spread evenly so the last frame meets the first.
    """
    m = len(T)
    e = np.zeros_like(T)
    e[np.arange(m), np.argmin(np.abs(T), axis=1)] = 1.0
    N0 = np.cross(T, e)
    N0 /= np.linalg.norm(N0, axis=1, keepdims=True)
    nxt = np.roll(np.arange(m), -1) if closed else np.arange(1, m)
    cur = np.arange(m) if closed else np.arange(m - 1)
    moved = _rotate(N0[cur], T[cur], T[nxt])
    beta = np.arctan2(np.einsum("ij,ij->i", np.cross(N0[nxt], moved), T[nxt]),
                      np.einsum("ij,ij->i", N0[nxt], moved))
    alpha = np.concatenate([[0.0], np.cumsum(beta[:m - 1])])
    if closed:
        total = alpha[-1] + beta[-1]
        wrap = np.angle(np.exp(1j * total))
        alpha -= wrap * np.arange(m) / m
    B0 = np.cross(T, N0)
    N = np.cos(alpha)[:, None] * N0 + np.sin(alpha)[:, None] * B0
    return N, np.cross(T, N)


def tube_mesh(polyline, radius=0.7, closed=None, sides=8, step=None, caps=True):
    """Watertight triangle tube around a centreline.

    The centreline is resampled uniformly in arc length; ring frames are parallel-transported
    (no twist, no flips at inflections); closed centrelines give a torus-like tube, open
    ones are capped with a fan at each end.

    Parameters
    ----------
    polyline : (k, 3) float, mm
        Centreline points, in order.
    radius : float or (k,) float, mm
        Tube radius, constant or given at each centreline point (linear in arc length in
        between: e.g. a cone).
    closed : bool, optional
        Treat the centreline as a closed loop.  Default: closed iff it repeats its first
        point at the end (:func:`~core.mesh.slicing.is_closed`).
    sides : int
        Vertices per ring (>= 3).
    step : float, mm, optional
        Spacing of the rings along the centreline; default the side length of a ring of the
        mean radius, so the quads are square.
    caps : bool
        Close open tubes with end caps (watertight).  Ignored for closed tubes.

    Returns
    -------
    V : (n, 3) float64, mm
        Ring ``i`` holds vertices ``i * sides ... (i + 1) * sides - 1``; for a capped tube the
        two cap centres are the last two vertices.
    F : (m, 3) int64
        Outward-facing triangles; every edge belongs to exactly two faces (closed or capped).

    Raises
    ------
    InputError
        Fewer than two distinct points, non-positive radius, ``sides < 3``.
    """
    P = np.asarray(polyline, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or not np.all(np.isfinite(P)):
        raise InputError(f"polyline must be a finite (k, 3) array of points in mm, got shape "
                         f"{P.shape}.")
    if closed is None:
        closed = is_closed(P)
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(P),)).copy() \
        if np.ndim(radius) == 0 or np.shape(radius) == (len(P),) else None
    if r is None:
        raise InputError(f"radius must be a number or one value per centreline point "
                         f"({len(P)}), got shape {np.shape(radius)}.")
    if not np.all(np.isfinite(r)) or r.min() <= 0:
        raise InputError("radius must be positive (mm) everywhere along the tube.")
    if int(sides) != sides or sides < 3:
        raise InputError(f"sides must be an integer >= 3, got {sides!r}.")
    sides = int(sides)
    if closed and len(P) > 1 and np.array_equal(P[0], P[-1]):
        P, r = P[:-1], r[:-1]
    keep = np.ones(len(P), bool)
    keep[1:] = np.linalg.norm(np.diff(P, axis=0), axis=1) > 0
    P, r = P[keep], r[keep]
    if len(P) < 2 or (closed and len(P) < 3):
        raise InputError("the centreline needs at least two distinct points (three for a "
                         "closed loop).")
    Q, R = (np.vstack([P, P[:1]]), np.append(r, r[0])) if closed else (P, r)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
    if step is None:
        step = 2.0 * r.mean() * np.sin(np.pi / sides)
    if not (np.isfinite(step) and step > 0):
        raise InputError(f"step must be a positive length in mm, got {step!r}.")
    if closed:
        m = max(3, int(np.ceil(s[-1] / step)))
        si = s[-1] * np.arange(m) / m
    else:
        m = max(2, int(np.ceil(s[-1] / step)) + 1)
        si = np.linspace(0.0, s[-1], m)
    C = np.column_stack([np.interp(si, s, Q[:, k]) for k in range(3)])
    rad = np.interp(si, s, R)
    if closed:
        T = np.roll(C, -1, axis=0) - np.roll(C, 1, axis=0)
    else:
        T = np.gradient(C, axis=0)
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    N, B = _transport_frames(T, closed)
    th = 2 * np.pi * np.arange(sides) / sides
    ring = np.cos(th)[None, :, None] * N[:, None, :] + np.sin(th)[None, :, None] * B[:, None, :]
    V = (C[:, None, :] + rad[:, None, None] * ring).reshape(-1, 3)
    i = np.arange(m if closed else m - 1)[:, None]
    j = np.arange(sides)[None, :]
    i1 = (i + 1) % m
    j1 = (j + 1) % sides
    a, b, c, d = i * sides + j, i * sides + j1, i1 * sides + j1, i1 * sides + j
    F = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3),
                        np.stack([b, c, d], -1).reshape(-1, 3)])
    if not closed and caps:
        c0, c1 = len(V), len(V) + 1
        V = np.vstack([V, C[0], C[-1]])
        j, j1 = j.ravel(), j1.ravel()
        last = (m - 1) * sides
        F = np.concatenate([F, np.column_stack([np.full(sides, c0), j1, j]),
                            np.column_stack([np.full(sides, c1), last + j, last + j1])])
    return V, F.astype(np.int64)


# ------------------------------------------------------------------------------------------
# §4.1 patterns
# ------------------------------------------------------------------------------------------
def _runs(mask, closed):
    """Maximal runs of True in ``mask`` as index arrays (a run may wrap round a closed loop)."""
    n = len(mask)
    if mask.all():
        return [np.arange(n)]
    if not mask.any():
        return []
    if closed:                                   # rotate so index 0 starts a run of False
        shift = int(np.argmin(mask))
        idx = np.roll(np.arange(n), -shift)
    else:
        idx = np.arange(n)
    m = mask[idx].astype(np.int8)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], m, [0]])))
    return [idx[a:b] for a, b in zip(edges[::2], edges[1::2])]


def _fit_tubes(region, centrelines, radius, sides=8, min_length=None):
    """Tubes around the centrelines, trimmed so that every vertex is in the allowed region.

    A centreline is resampled, its tube built, and the rings with a vertex outside
    ``region`` (outside S, too close to the base or to H) are cut away; what remains is
    rebuilt as open capped tubes.  Pieces shorter than ``min_length`` are dropped.

    Returns
    -------
    meshes : list of (V, F)
    kept : list of (k, 3) centrelines actually used (closed ones repeat their first point)
    """
    min_length = 4.0 * radius if min_length is None else min_length
    step = 2.0 * radius * np.sin(np.pi / sides)
    meshes, kept = [], []
    todo = [(P, is_closed(P)) for P in centrelines]
    for _ in range(3):                           # trim, rebuild, re-check (caps move)
        if not todo:
            break
        built = [tube_mesh(Q, radius, closed=closed, sides=sides, step=step) for Q, closed in todo]
        ok_all = region.allowed(np.concatenate([TV for TV, _ in built]))
        split = np.cumsum([len(TV) for TV, _ in built])[:-1]
        nxt = []
        for (Q, closed), (TV, TF), ok in zip(todo, built, np.split(ok_all, split)):
            m = (len(TV) if closed else len(TV) - 2) // sides
            ring_ok = ok[:m * sides].reshape(m, sides).all(1)
            if not closed:
                ring_ok[0] &= ok[-2]
                ring_ok[-1] &= ok[-1]
            if ring_ok.all():
                meshes.append((TV, TF))
                kept.append(Q)
                continue
            C = TV[:m * sides].reshape(m, sides, 3).mean(1)
            for idx in _runs(ring_ok, closed):
                piece = C[idx[1:-1]]             # drop the rings next to the failures
                if len(piece) >= 2 and \
                        np.linalg.norm(np.diff(piece, axis=0), axis=1).sum() >= min_length:
                    nxt.append((piece, False))
        todo = nxt
    return meshes, kept


def _prepare(V, F, scale, radius, apex, base_clearance, h_radius):
    V, F = _as_mesh(V, F)
    if not (np.isfinite(scale) and 0 < scale <= 1):
        raise InputError(f"scale must lie in (0, 1] (a scaled-down copy of S), got {scale!r}.")
    if not (np.isfinite(radius) and radius > 0):
        raise InputError(f"radius must be a positive length in mm, got {radius!r}.")
    if apex is not None and not (0 <= int(apex) < len(V)):
        raise InputError(f"apex must be a vertex index in [0, {len(V) - 1}], got {apex!r}.")
    region = _Region(V, F, apex, base_clearance, h_radius)
    c = region.centre
    Vs = c + scale * (V - c)
    tip = Vs[region.apex]
    axis = c - tip
    length = np.linalg.norm(axis)
    return V, F, region, Vs, tip, axis / length, length


def _reference_direction(axis):
    """Unit vector orthogonal to ``axis``: +x projected (our shapes' septal side), else +y."""
    for e in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        u = e - (e @ axis) * axis
        if np.linalg.norm(u) > 0.3:
            return u / np.linalg.norm(u)


def circumferential_tubes(V, F, n_planes=8, scale=0.85, radius=0.7, apex=None, sides=8,
                          base_clearance=1.0, h_radius=DEFAULT_HEMISPHERE_RADIUS):
    """Circumferential tubes (paper §4.1, Fig. 8a).

    ``S`` is scaled by ``scale`` about the centroid of its boundary loop (so the copy lies
    inside S) and cut by ``n_planes`` planes orthogonal to the long axis (apex -> centroid of
    the boundary loop), equally spaced: plane ``i`` at fraction ``i / (n_planes + 1)`` of the
    scaled axis from the apex.  Each section curve becomes the centreline of a tube; parts of
    a tube that would leave the allowed region (inside S, ``base_clearance`` below the base
    plane, outside the hemisphere H of radius ``h_radius`` at the centroid) are trimmed.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
        Bounding surface S (one boundary loop; its base plane is fitted to the loop, it need
        not be z = 0).
    n_planes : int
    scale : float
        In (0, 1].
    radius : float, mm
        Tube radius (the paper: 0.7 mm).
    apex : int, optional
        Apex vertex of S; default the vertex farthest from the base plane.
    sides : int
        Vertices per tube ring.
    base_clearance, h_radius : float, mm

    Returns
    -------
    TV : (p, 3) float64, mm
    TF : (q, 3) int64
        All tubes merged (one component per tube).
    centrelines : list of (k, 3) float64, mm
        The centrelines used (closed ones repeat their first point at the end).
    """
    if int(n_planes) != n_planes or n_planes < 1:
        raise InputError(f"n_planes must be a positive integer, got {n_planes!r}.")
    V, F, region, Vs, tip, axis, length = _prepare(V, F, scale, radius, apex, base_clearance,
                                                   h_radius)
    curves = []
    for i in range(1, int(n_planes) + 1):
        curves += slice_mesh(Vs, F, tip + axis * length * i / (n_planes + 1), axis)
    meshes, kept = _fit_tubes(region, curves, radius, sides)
    TV, TF = _merge(meshes)
    return TV, TF, kept


def longitudinal_tubes(V, F, angle_step=30.0, scale=0.85, radius=0.7, apex=None, sides=8,
                       base_clearance=1.0, h_radius=DEFAULT_HEMISPHERE_RADIUS):
    """Longitudinal tubes (paper §4.1, Fig. 8b).

    Planes through the long axis (apex and centroid of the boundary loop), rotated by
    ``angle_step`` degrees from 0 up to (not including) 180, cut the scaled-down copy of S;
    each section runs from the base over the apex back to the base and becomes a tube
    centreline, trimmed like in :func:`circumferential_tubes`.  Angle 0 is the plane
    containing +x (projected orthogonally to the axis; +y if the axis is along x).

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    angle_step : float, degrees
        Must divide 180 into at least one plane.
    scale, radius, apex, sides, base_clearance, h_radius
        As in :func:`circumferential_tubes`.

    Returns
    -------
    TV : (p, 3) float64, mm
    TF : (q, 3) int64
    centrelines : list of (k, 3) float64, mm
    """
    if not (np.isfinite(angle_step) and 0 < angle_step <= 180):
        raise InputError(f"angle_step must lie in (0, 180] degrees, got {angle_step!r}.")
    V, F, region, Vs, tip, axis, length = _prepare(V, F, scale, radius, apex, base_clearance,
                                                   h_radius)
    u = _reference_direction(axis)
    w = np.cross(axis, u)
    curves = []
    for ang in np.radians(np.arange(0.0, 180.0 - 1e-9, angle_step)):
        in_plane = np.cos(ang) * u + np.sin(ang) * w
        curves += slice_mesh(Vs, F, tip, np.cross(axis, in_plane))
    meshes, kept = _fit_tubes(region, curves, radius, sides)
    TV, TF = _merge(meshes)
    return TV, TF, kept
