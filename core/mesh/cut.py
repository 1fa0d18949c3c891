"""Cut a surface at the base with a plane, keeping the apex side.

:func:`propose_base_plane` proposes a plane orthogonal to the apex -> base axis, a margin
below the lowest point of all valve rings (boundary loops); :func:`cut_by_plane` splits the
triangles exactly along it (one new vertex per crossing edge, shared by both triangles),
keeps the side ``(x - origin) . normal < 0`` and one connected piece.  Slivers are avoided
by first snapping vertices that lie within ``snap`` x (local edge length) of the plane onto
it (along the normal), so that no new vertex is closer than that to an existing one.
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components as _cc

from ..common.checks import (
    check_arrays,
    finite_point,
    listed as _list,
    require_finite_vertices,
    require_indices_in_range,
    unit_vector,
)
from ..common.geometry import triangle_min_angles
from ..constants import BASE_CUT_DEPTH, BASE_CUT_FRACTION, BASE_PLANE_MARGIN, CUT_REMOVED_WARN, CUT_SNAP_REL
from ..errors import InputError, Note
from .holes import classify_loops
from .surface import (
    _group_rows,
    _half_edges,
    _walk_boundary,
    connected_components,
    edge_topology,
    face_areas,
)

__all__ = ["CutInfo", "cut_by_plane", "propose_base_plane"]



@dataclass
class CutInfo:
    """What :func:`cut_by_plane` did.

    Attributes
    ----------
    origin : (3,) float64, mm
    normal : (3,) float64
        Unit normal; the kept side is ``(x - origin) . normal < 0``.
    n_new_vertices : int
        Vertices created on crossing edges (and kept).
    new_vertices : (k,) int64
        Their indices in the output ``V2``.
    new_vertex_edges : (k, 2) int64
        Original edge ``(a, b)`` (indices into the input ``V``, ``a < b``) of each new vertex.
    new_vertex_t : (k,) float64
        Parameter along that edge: ``V2[new] = (1 - t) V[a] + t V[b]``, ``0 < t < 1``.
    vertex_map : (n,) int64
        Output index of each input vertex, ``-1`` if cut away.
    face_origin : (m2,) int64
        Input face each output face comes from.
    snapped_vertices : (s,) int64
        Input vertices moved onto the plane before splitting (kept ones only).
    max_snap_distance : float, mm
        Largest such move.
    boundary_loops : list of (b_i,) int64
        Boundary loops of the result (output indices), longest first.
    boundary_loop : (b,) int64
        ``boundary_loops[0]``; the cut when the plane cuts a tube-like surface once.
    min_angle_deg : float
        Smallest triangle angle (degrees) among output faces touching the cut.
    n_dropped_components : int
        Pieces on the kept side that were not kept.
    n_removed_vertices : int
        Input vertices cut away (``vertex_map == -1``).
    area_removed : float
        Share (0...1) of the input's area cut away.
    """

    origin: np.ndarray
    normal: np.ndarray
    n_new_vertices: int
    new_vertices: np.ndarray
    new_vertex_edges: np.ndarray
    new_vertex_t: np.ndarray
    vertex_map: np.ndarray
    face_origin: np.ndarray
    snapped_vertices: np.ndarray
    max_snap_distance: float
    boundary_loops: list = field(default_factory=list)
    min_angle_deg: float = float("nan")
    n_dropped_components: int = 0
    n_removed_vertices: int = 0
    area_removed: float = 0.0

    @property
    def notes(self):
        """[:class:`core.Note`]: the summary, a warning when the cut removed more than
        ``CUT_REMOVED_WARN`` of the area (the shared hearts' base cuts remove 13-48 %), else
        information."""
        level = "warning" if self.area_removed > CUT_REMOVED_WARN else "info"
        return [Note(self.summary(), level, "propose_base_plane" if level == "warning" else "")]

    @property
    def boundary_loop(self):
        return self.boundary_loops[0] if self.boundary_loops else np.zeros(0, np.int64)

    def summary(self):
        """One line for a user: what the cut removed first (see :attr:`notes` for its level)."""
        loops = ", ".join(str(len(lp)) for lp in self.boundary_loops) or "none"
        removed = (f"removed {self.n_removed_vertices} vertices ({100 * self.area_removed:.1f} % of "
                   f"the area), {len(self.boundary_loops)} boundary loop(s) left")
        if self.area_removed > CUT_REMOVED_WARN:
            removed += (f"; that is more than {100 * CUT_REMOVED_WARN:g} % of the area (a cut below the "
                        f"valve rings removes less): check the plane")
        return (f"{removed}; cut: {self.n_new_vertices} new vertices, {len(self.snapped_vertices)} snapped "
                f"onto the plane (at most {self.max_snap_distance:.3g} mm), boundary loops: "
                f"{loops}, min angle at the cut {self.min_angle_deg:.1f} deg"
                + (f", {self.n_dropped_components} other pieces dropped"
                   if self.n_dropped_components else ""))


def _checked(V, F):
    V, F = check_arrays(V, F)
    require_indices_in_range(V, F)
    require_finite_vertices(V, "fix or delete them before cutting")
    if len(F) == 0:
        raise InputError("the mesh has no faces: nothing to cut")
    return V, F


def cut_by_plane(V, F, origin, normal, keep="negative", keep_point=None, snap=CUT_SNAP_REL, region=None):
    """Cut a triangle mesh by a plane and keep one connected piece of one side.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    origin : (3,) float, mm
        A point of the plane.
    normal : (3,) float
        Plane normal (any length); for a base cut, pointing away from the apex.
    keep : {'negative', 'positive'}
        Keep ``(x - origin) . normal < 0`` (default: the apex side) or ``> 0``.
    keep_point : (3,) float, mm, optional
        Keep the piece containing the kept vertex closest to this point (e.g. the apex);
        default: the piece with the most faces.
    snap : float
        Vertices closer to the plane than ``snap`` x (mean length of their edges) are moved
        onto it (along the normal) first, so the cut creates no slivers: no new vertex lies
        closer to an old one than that.  Default ``core.constants.CUT_SNAP_REL``; ``0``
        disables snapping (exact splitting, possibly with slivers).
    region : (k,) int, optional
        Cut only locally: remove just the pieces beyond the plane that hold one of these
        vertices (e.g. the loop of the opening the plane is for); the rest of the mesh beyond
        the plane is kept unchanged.  Default: everything beyond the plane.

    Returns
    -------
    V2 : (n2, 3) float64, mm
        Kept input vertices (input order), then the new vertices on the cut.
    F2 : (m2, 3) int64
        Same winding as the input.
    info : CutInfo
        New vertices and where they come from, maps, boundary loops, min angle at the cut.

    Raises
    ------
    InputError
        Bad arrays, NaN vertices, out-of-range faces, a zero normal, or a plane that keeps
        nothing (message says which side the mesh is on).

    Examples
    --------
    >>> from core.synthetic import hemisphere
    >>> V, F = hemisphere(30.0, 3.0)                  # a cup, apex at z = -30 mm
    >>> V2, F2, info = cut_by_plane(V, F, (0.0, 0.0, -10.0), (0.0, 0.0, 1.0))
    >>> float(V2[:, 2].max()), len(info.boundary_loops)  # kept: z <= -10 mm, one new rim
    (-10.0, 1)

    On a ventricle, ``cut_by_plane(V, F, *propose_base_plane(V, F))`` cuts below the valves.
    """
    V, F = _checked(V, F)
    org, nrm, side = _plane(origin, normal, keep)
    n = len(V)
    s = (V - org) @ side                                  # signed distance, mm
    local = None if region is None else _beyond_pieces_at(F, s, region, n)
    Vs, s, snapped = _snap_to_plane(V, F, s, side, snap,
                                    None if local is None else np.isin(np.arange(n), F[local]))
    sg = np.sign(s).astype(np.int8)[F]                    # (m, 3) in {-1, 0, 1}
    whole, cross = _classify_faces(F, sg)
    if local is not None:                                 # beyond the plane elsewhere: kept as is
        whole |= ~local
        cross &= local
    if not whole.any() and not cross.any():
        _refuse_empty(V, org, side, snap)
    cf = np.flatnonzero(cross)
    keys, t, newpos, tris, origin_face = _split_crossing_faces(F[cf], sg[cf], s, Vs, n)
    tris, origin_face = [F[whole]] + tris, [np.flatnonzero(whole)] + [cf[o] for o in origin_face]
    Vall = np.concatenate([Vs, newpos])
    V2, F2, forig, used, remap, ncomp = _keep_one_piece(Vall, np.concatenate(tris),
                                                       np.concatenate(origin_face), keep_point)
    ea, eb = keys // n, keys % n
    new_kept = np.flatnonzero(used[n:])
    loops, _ = _walk_boundary(F2, len(V2))
    sn = snapped[used[snapped]]
    on_cut = np.zeros(len(V2), bool)
    on_cut[remap[n + new_kept]] = True
    on_cut[remap[sn]] = True
    touch = on_cut[F2].any(axis=1)
    min_ang = float(triangle_min_angles(V2, F2[touch]).min()) if touch.any() else float("nan")
    info = CutInfo(origin=org, normal=nrm, n_new_vertices=len(new_kept),
                   new_vertices=remap[n + new_kept],
                   new_vertex_edges=np.stack([ea[new_kept], eb[new_kept]], 1),
                   new_vertex_t=t[new_kept], vertex_map=remap[:n], face_origin=forig,
                   snapped_vertices=sn,
                   max_snap_distance=float(np.abs(((V - org) @ side)[sn]).max()) if len(sn)
                   else 0.0,
                   boundary_loops=loops, min_angle_deg=min_ang,
                   n_dropped_components=int(ncomp - 1))
    info.n_removed_vertices = int(np.count_nonzero(info.vertex_map < 0))
    a_in = float(face_areas(V, F).sum())
    info.area_removed = max(0.0, 1.0 - float(face_areas(V2, F2).sum()) / a_in) if a_in > 0 else 0.0
    return V2, F2, info


def _plane(origin, normal, keep):
    """Checked plane: (origin, unit normal, unit normal pointing to the removed side)."""
    nrm = unit_vector(normal, "the plane normal")
    org = finite_point(origin, "the plane origin")
    if keep not in ("negative", "positive"):
        raise InputError(f"keep must be 'negative' or 'positive', got {keep!r}")
    return org, nrm, nrm if keep == "negative" else -nrm


def _classify_faces(F, sg):
    """Faces kept whole and faces crossing the plane, from the corner signs ``sg`` (m, 3).

    A face lying in the plane is kept where it fills a gap (two of its edges are shared with
    kept or crossing faces).
    """
    smin, smax = sg.min(axis=1), sg.max(axis=1)
    whole = (smax <= 0) & (smin < 0)
    cross = (smin < 0) & (smax > 0)
    flat = (smin == 0) & (smax == 0)                      # lying in the plane
    if flat.any():
        _, _, fe = edge_topology(F)
        kept_per_edge = np.bincount(fe[whole | cross].reshape(-1), minlength=fe.max() + 1)
        whole |= flat & (kept_per_edge[fe].sum(axis=1) >= 2)
    return whole, cross


def _refuse_empty(V, org, side, snap):
    """Raise the InputError of a plane that keeps no face, saying why."""
    s0 = (V - org) @ side
    if np.any(s0 < 0):
        raise InputError(f"the plane keeps nothing: the {int(np.sum(s0 < 0))} vertices on "
                         f"the kept side all lie within snap = {snap} x their edge length "
                         f"of the plane and were snapped onto it; move the plane towards "
                         f"the apex or use a smaller snap")
    raise InputError(f"the plane keeps nothing: every vertex is on the other side (signed "
                     f"distances {s0.min():.3g} to {s0.max():.3g} mm); move the plane "
                     f"towards the apex or flip its normal")


def _split_crossing_faces(Fc, sc, s, Vs, n):
    """Split the faces ``Fc`` that cross the plane (corner signs ``sc``); keep their negative parts.

    Returns ``(keys, t, newpos, tris, origin)``: the cut edges as sorted keys ``lo * n + hi``,
    the new vertices' positions ``t`` along them and coordinates, the kept triangles (lists of
    (k, 3) arrays, new vertex j numbered n + j) and, per list, the row in ``Fc`` of each triangle.
    """
    nneg = (sc < 0).sum(axis=1)
    nzero = (sc == 0).sum(axis=1)
    # rotate each crossing face so that its odd corner comes first (winding preserved)
    odd_val = np.where(nzero == 1, 0, np.where(nneg == 1, -1, 1))
    k = np.argmax(sc == odd_val[:, None], axis=1)
    Fr = Fc[np.arange(len(Fc))[:, None], (k[:, None] + np.arange(3)) % 3]
    a, b, c = Fr[:, 0], Fr[:, 1], Fr[:, 2]
    # new vertices on crossing edges: (a,b) and (a,c) for 1-vs-2 faces, (b,c) with a zero
    one_zero = nzero == 1
    e_list = np.concatenate([np.stack([a, b], 1)[~one_zero], np.stack([a, c], 1)[~one_zero],
                             np.stack([b, c], 1)[one_zero]])
    e_sorted = np.sort(e_list, axis=1)
    keys = np.unique(e_sorted[:, 0] * n + e_sorted[:, 1])
    ea, eb = keys // n, keys % n
    t = s[ea] / (s[ea] - s[eb])
    newpos = (1 - t)[:, None] * Vs[ea] + t[:, None] * Vs[eb]

    def nv(p, q):                                         # index (n + j) of the new vertex on p-q
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        return n + np.searchsorted(keys, lo * n + hi)

    rows = np.arange(len(Fc))
    tris, origin = [], []
    # one zero corner a, b and c on opposite sides: keep the half with the negative corner
    z = one_zero
    if z.any():
        az, bz, cz = a[z], b[z], c[z]
        x = nv(bz, cz)
        b_neg = s[bz] < 0
        tris.append(np.where(b_neg[:, None], np.stack([az, bz, x], 1), np.stack([az, x, cz], 1)))
        origin.append(rows[z])
    # a negative, b and c positive: keep the corner triangle
    q = ~z & (odd_val == -1)
    if q.any():
        tris.append(np.stack([a[q], nv(a[q], b[q]), nv(a[q], c[q])], 1))
        origin.append(rows[q])
    # a positive, b and c negative: keep the quad (x1, b, c, x2), split on its shorter diagonal
    q = ~z & (odd_val == 1)
    if q.any():
        x1, x2, bq, cq = nv(a[q], b[q]), nv(a[q], c[q]), b[q], c[q]
        allpos = np.concatenate([Vs, newpos])
        d1 = np.linalg.norm(allpos[x1] - allpos[cq], axis=1)
        d2 = np.linalg.norm(allpos[bq] - allpos[x2], axis=1)
        use1 = (d1 <= d2)[:, None]
        t1 = np.where(use1, np.stack([x1, bq, cq], 1), np.stack([x1, bq, x2], 1))
        t2 = np.where(use1, np.stack([x1, cq, x2], 1), np.stack([bq, cq, x2], 1))
        tris += [t1, t2]
        origin += [rows[q], rows[q]]
    return keys, t, newpos, tris, origin


def _keep_one_piece(Vall, Fall, forig, keep_point):
    """Keep the connected piece nearest ``keep_point`` (default: piece 0, the largest).

    Returns ``(V2, F2, face_origin, used, remap, n_components)`` with ``used`` / ``remap`` over
    the rows of ``Vall``.
    """
    ncomp, lab = connected_components(Fall, len(Vall))
    piece = 0
    if keep_point is not None:
        kp = np.asarray(keep_point, dtype=np.float64).reshape(3)
        used = np.flatnonzero(lab >= 0)
        piece = lab[used[np.argmin(np.linalg.norm(Vall[used] - kp, axis=1))]]
    fkeep = lab[Fall[:, 0]] == piece
    Fall, forig = Fall[fkeep], forig[fkeep]
    used = np.zeros(len(Vall), bool)
    used[Fall.reshape(-1)] = True
    remap = np.full(len(Vall), -1, np.int64)
    remap[used] = np.arange(np.count_nonzero(used))
    return Vall[used], remap[Fall], forig, used, remap, ncomp


def _beyond_pieces_at(F, s, seeds, n):
    """(m,) bool: faces with a corner beyond the plane (s > 0) in a beyond-piece holding a seed."""
    pos = s > 0
    seeds = np.asarray(seeds, np.int64).reshape(-1)
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    E = E[pos[E].all(axis=1)]
    _, lab = _cc(sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n)), directed=False)
    hit = np.zeros(lab.max() + 1, bool)
    hit[lab[seeds[pos[seeds]]]] = True
    return (pos[F] & hit[lab[F]]).any(axis=1)


def _snap_to_plane(V, F, s, side, snap, allowed=None):
    """Move vertices closer to the plane than ``snap`` x (mean length of their edges) onto it.

    The move is along the plane normal (for a base cut: along the long axis, i.e. mostly
    tangential to the ventricle wall).  Returns ``(V_snapped, s_snapped, snapped_indices)``.
    """
    n = len(V)
    Vs, s = V.copy(), s.copy()
    # even without snapping, a vertex within rounding of the plane is on it: splitting its edges
    # there would make zero-area slivers and duplicate vertices
    snap = max(float(snap), 1e-9)
    he = _half_edges(F)
    el = np.linalg.norm(V[he[:, 0]] - V[he[:, 1]], axis=1)
    deg = np.bincount(he.reshape(-1), minlength=n)
    h = np.bincount(he.reshape(-1), weights=np.repeat(el, 2), minlength=n) / np.maximum(deg, 1)
    near = (np.abs(s) < snap * h) & (s != 0) & (deg > 0)
    near = np.flatnonzero(near if allowed is None else near & allowed)
    Vs[near] -= s[near, None] * side
    s[near] = 0.0
    return Vs, s, near


def _base_rings(V, F):
    """Boundary vertices of the openings (valve rings), and a note on the holes left out.

    Refuses boundaries that are no valve rings: pinch points, or a seam of duplicated vertices.
    """
    loops, bad = _walk_boundary(F, len(V))
    if len(bad):
        raise InputError(f"the boundary has {len(bad)} pinch points (vertices {_list(bad)}), so its "
                         f"loops are not valve rings: prepare the surface first (prepare_surface), then "
                         f"propose the plane", fix="prepare_surface")
    if not loops:
        raise InputError("the surface is closed (no boundary loop, no valve ring): the base "
                         "plane cannot be proposed; place the cut plane yourself", fix="cut_by_plane")
    ring = np.concatenate(loops)
    group, first = _group_rows(V[ring])
    seam = first[group] != np.arange(len(ring))
    if seam.any():
        raise InputError(f"{int(seam.sum())} boundary vertices sit on other boundary vertices: the "
                         f"boundary is a seam of duplicated vertices, not valve rings; prepare the "
                         f"surface first (prepare_surface merges the seam), then propose the plane",
                         fix="prepare_surface")
    is_open, per = classify_loops(V, F, loops)
    if not is_open.any():
        is_open[:] = True
    notes = []
    if not is_open.all():
        notes.append(f"{int((~is_open).sum())} small boundary loop(s) (perimeters "
                     f"{', '.join(f'{p:.1f}' for p in per[~is_open])} mm) are holes, not valve rings: "
                     f"left out of the plane (Prepare Surface fills them)")
    return np.concatenate([lp for lp, o in zip(loops, is_open, strict=True) if o]), notes


def propose_base_plane(V, F, apex=None, margin=BASE_PLANE_MARGIN, *, rule="valves", fraction=None,
                       depth=None):
    """Propose a base plane: orthogonal to the apex -> base axis, below all valve rings.

    The valve rings are the boundary loops that are openings (a perimeter of at least
    ``HOLE_MAX_PERIMETER_REL`` x sqrt(area)); small loops are holes in the wall and are left
    out (fill them with :func:`core.prepare_surface`).  The axis runs from the apex to the
    centroid of the rings' vertices ("the annulus"); the plane is orthogonal to it.  To cut
    each opening on its own (paper Fig. 20) use :func:`core.propose_annulus_planes`.  Where
    along the axis, ``rule``:

    - ``"valves"`` (default): ``margin`` mm below (towards the apex) the boundary vertex lowest
      along the axis.  Keeps as much of S as the valves allow; the height of the cut then
      depends on the shape of each heart's rings.  Use it for one heart on its own.
    - ``"fraction"``: at ``fraction`` of the apex-to-annulus distance (default
      ``constants.BASE_CUT_FRACTION``).  The same anatomical height on every heart, whatever
      its size or phase: use it for hearts whose maps are compared or transferred (a study,
      the frames of one heart over the cycle), with one fraction for all of them.
    - ``"annulus"``: ``depth`` mm below the annulus (default ``constants.BASE_CUT_DEPTH``).
      The same distance from the valves on every heart: for hearts of similar size where the
      basal rim must keep a fixed length of wall.

    The consistent rules refuse a plane that would cross a valve ring (less than ``margin``
    below the lowest ring point) and say which fraction / depth fits.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    apex : int or (3,) float, optional
        Apex vertex index or position; default: the vertex furthest from the centroid of the
        boundary-loop vertices.
    margin : float, mm
        Distance of the plane below the lowest boundary point (rule "valves"), or the least
        such distance (the other rules).
    rule : {"valves", "fraction", "annulus"}
    fraction : float in (0, 1), rule "fraction"; depth : float, mm, rule "annulus"

    Returns
    -------
    origin : (3,) float64, mm
        On the axis.
    normal : (3,) float64
        Unit normal pointing away from the apex (pass both to :func:`cut_by_plane`).

    Raises
    ------
    InputError
        No boundary (a closed surface: give the plane yourself), a boundary that is no set of
        valve rings (pinch points, a seam of duplicated vertices, loops reaching the apex: the
        message says to prepare the surface first), a margin that puts the plane beyond the
        apex (the message gives the largest margin that works), or a fraction / depth that
        crosses a valve ring.
    """
    V, F = _checked(V, F)
    if rule not in ("valves", "fraction", "annulus"):
        raise InputError(f"rule must be 'valves', 'fraction' or 'annulus', got {rule!r}")
    ring, notes = _base_rings(V, F)
    centre = V[ring].mean(axis=0)
    if apex is None:
        used = np.unique(F)
        apex_pos = V[used[np.argmax(np.linalg.norm(V[used] - centre, axis=1))]]
    elif np.ndim(apex) == 0:
        if not 0 <= int(apex) < len(V):
            raise InputError(f"apex index {apex} is outside [0, {len(V)})")
        apex_pos = V[int(apex)]
    else:
        apex_pos = np.asarray(apex, dtype=np.float64).reshape(3)
    axis = centre - apex_pos
    length = np.linalg.norm(axis)
    if length == 0:
        raise InputError("the apex coincides with the centroid of the boundary loops: no "
                         "apex-to-base axis; give the apex explicitly")
    axis /= length
    low = float(((V[ring] - apex_pos) @ axis).min())
    if low <= 0.1 * length:
        raise InputError(f"the boundary reaches down to the apex (its lowest point is {low:.3g} mm above "
                         f"the apex, the valve rings' centre {length:.3g} mm): these loops are not only "
                         f"valve rings (a seam, a tear or a cut through the wall?); prepare the surface "
                         f"first (prepare_surface) or place the plane yourself", fix="prepare_surface")
    if low - margin <= 0:
        raise InputError(f"a margin of {margin:g} mm puts the plane beyond the apex (the lowest valve-ring "
                         f"point is {low:.3g} mm above it along the axis): use a margin below {low:.3g} mm")
    if rule == "valves":
        return apex_pos + (low - margin) * axis, axis
    return apex_pos + _consistent_height(rule, fraction, depth, length, low, margin) * axis, axis


def _consistent_height(rule, fraction, depth, length, low, margin):
    """Height of a consistent base plane above the apex (mm), checked against the valve rings."""
    top = low - margin                                   # highest plane that clears the rings
    if rule == "fraction":
        f = BASE_CUT_FRACTION if fraction is None else fraction
        if not (isinstance(f, (int, float, np.floating)) and 0 < f < 1):
            raise InputError(f"fraction must be a number in (0, 1) (of the apex-to-annulus distance), "
                             f"got {f!r}")
        if f * length > top:
            raise InputError(f"a cut at fraction {f:g} of the apex-to-annulus distance ({length:.1f} mm) "
                             f"crosses a valve ring (the lowest ring point is at {low / length:.3f} of it, "
                             f"margin {margin:g} mm): use fraction <= {top / length:.3f}, the same for "
                             "every heart you compare")
        return f * length
    d = BASE_CUT_DEPTH if depth is None else depth
    if not (isinstance(d, (int, float, np.floating)) and 0 < d < length):
        raise InputError(f"depth must be a distance in (0, {length:.1f}) mm below the annulus, got {d!r}")
    if length - d > top:
        raise InputError(f"a cut {d:g} mm below the annulus crosses a valve ring (the lowest ring point "
                         f"is {length - low:.1f} mm below it, margin {margin:g} mm): use depth >= "
                         f"{length - top:.1f} mm, the same for every heart you compare")
    return length - d
