"""Bounding surface S from a detailed ventricle mesh M (paper §4.2.3).

M (its surface, closed components filled) is rasterized on an isotropic grid, optionally
closed morphologically (to bridge sparse trabeculae: the paper's concave hull), dilated by a
constant distance, its enclosed cavities filled, and the boundary extracted with marching
cubes (PyMCubes, a bundled wheel; see docs/dependencies.md).  The surface is smoothed
(Taubin lambda|mu), cut by a plane orthogonal to the long axis at the highest point of M's
basal rim (lowered only as far as needed to separate the outer from the inner wall), the
outer part kept and remeshed near-uniformly.  The report says how many vertices of M are
not inside the result.

Distances on the grid are exact lattice distances computed in a narrow band (k-d tree of the
occupied boundary nodes), so the cost grows with the surface area of M, not with the grid
volume.
"""

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.ndimage as ndi
from scipy.spatial import cKDTree

from .. import constants as C
from ..common.checks import check_arrays, require_finite_vertices, require_indices_in_range, unit_vector
from ..common.geometry import points_inside_closed, triangle_min_angles
from ..common.progress import reporter
from ..constants import EXTRACT_EDT_FRACTION as _EDT_FRACTION
from ..errors import ComputationError, InputError, info as info_note, warning as warning_note
from .cut import cut_by_plane
from .remesh import boundary_mask, remesh_uniform, taubin_smooth
from .surface import connected_components, edge_topology, validate_surface

__all__ = ["ExtractReport", "bounding_surface", "long_axis"]


@dataclass
class ExtractReport:
    """What :func:`bounding_surface` did and how good the result is.

    Attributes
    ----------
    voxel_size, dilation : float, mm
    closing : float or None, mm
    grid_shape : tuple of int
        Nodes of the grid along x, y, z.
    base_normal : (3,) float64
        Unit long axis, pointing from the apex to the base.
    base_origin : (3,) float64, mm
        A point of the cut plane.
    plane_lowered : float, mm
        How far below the highest point of M the plane had to go to separate the walls.
    n_vertices, n_faces : int
        Size of S.
    n_marching_cubes_vertices : int
        Size of the raw marching-cubes surface (both walls).
    min_angle_deg : float
        Smallest triangle angle of S.
    angle_p1_deg : float
        1st percentile of the per-triangle minimum angle.
    edge_mean, edge_min, edge_max : float, mm
    edge_spread : float
        Standard deviation / mean of the edge lengths.
    outside_vertices : (k,) int64
        Vertices of M (below the cut plane) that are not inside S closed by its base plane.
    above_base_vertices : (j,) int64
        Vertices of M beyond the cut plane (the frame flags these as beyond the base).
    surface : core.SurfaceReport
        Validation of S.
    timings : dict[str, float]
        Seconds per stage.
    notes : list[str]
    """

    voxel_size: float
    dilation: float
    closing: object
    grid_shape: tuple
    base_normal: np.ndarray
    base_origin: np.ndarray
    plane_lowered: float = 0.0
    n_vertices: int = 0
    n_faces: int = 0
    n_marching_cubes_vertices: int = 0
    min_angle_deg: float = float("nan")
    angle_p1_deg: float = float("nan")
    edge_mean: float = float("nan")
    edge_min: float = float("nan")
    edge_max: float = float("nan")
    edge_spread: float = float("nan")
    outside_vertices: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    above_base_vertices: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    surface: object = None
    timings: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    @property
    def n_outside(self):
        """int: vertices of M outside S (below the base plane)."""
        return int(len(self.outside_vertices))

    @property
    def n_above_base(self):
        """int: vertices of M beyond the base plane."""
        return int(len(self.above_base_vertices))

    def summary(self):
        """A few lines for a user."""
        lines = [f"S: {self.n_vertices} vertices, {self.n_faces} faces; min angle "
                 f"{self.min_angle_deg:.1f} deg, edges {self.edge_mean:.2f} mm "
                 f"(spread {100 * self.edge_spread:.0f}%, {self.edge_min:.2f}..{self.edge_max:.2f})",
                 f"grid {self.grid_shape} at {self.voxel_size} mm, dilation {self.dilation} mm"
                 + (f", closing {self.closing} mm" if self.closing else ""),
                 f"M vertices outside S: {self.n_outside}; beyond the base plane: {self.n_above_base}"]
        return "\n".join(lines + self.notes)


# --------------------------------------------------------------------------------------------
# long axis
# --------------------------------------------------------------------------------------------
def long_axis(V, F, base_normal=None, apex=None, points=None):
    """Unit long axis of a ventricle mesh, pointing from the apex to the base.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    base_normal : (3,) float, optional
        Given: it is only normalised.
    apex : int or (3,) float, optional
        Apex vertex index or point; orients the principal axis away from it.
    points : (k, 3) float, mm, optional
        Points whose convex hull shows the opening (default ``V``; :func:`bounding_surface`
        passes the main piece of the extracted surface, so that debris does not tilt it).

    Returns
    -------
    (3,) float64

    Notes
    -----
    Default, in this order: the normal of M's boundary if it is one roughly flat rim (M cut
    at the base, as segmentations are); the outward direction of the opening of M (the
    area x distance weighted normal of the convex-hull facets that bridge empty space: they
    cover the base opening); for a closed, nearly convex M the first principal axis of the
    surface (area-weighted), oriented towards the wider end (the base of a ventricle is wider
    than its apex). An ``apex`` orients the result away from it.
    """
    if base_normal is not None:
        return unit_vector(base_normal, "base_normal")
    n = _planar_rim_normal(V, F)
    if n is None:
        n = _opening_direction(V if points is None else np.asarray(points, float))
    if n is None:
        n = _principal_axis_wide_end(V, F)
    if apex is not None:
        a = np.asarray(apex)
        p = V[int(a)] if a.ndim == 0 else a.astype(float).reshape(3)
        if (p - V.mean(0)) @ n > 0:
            n = -n
    return n


def _principal_axis_wide_end(V, F):
    """First principal axis of the surface (area-weighted), towards its wider end."""
    P = V[F]
    w = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    cen = P.mean(axis=1)
    X = cen - (cen * w[:, None]).sum(0) / w.sum()
    axis = np.linalg.eigh((X * w[:, None]).T @ X / w.sum())[1][:, -1]
    h = X @ axis
    r = np.linalg.norm(X - h[:, None] * axis, axis=1)
    lo, hi = np.quantile(h, [0.15, 0.85])
    wide_top = np.average(r[h >= hi], weights=w[h >= hi]) >= np.average(r[h <= lo], weights=w[h <= lo])
    return axis if wide_top else -axis


def _planar_rim_normal(V, F):
    """Unit normal of M's boundary when it is one roughly flat rim (M cut at the base), else None.

    Oriented away from M's centroid (towards the base). Flat: the boundary vertices lie within
    ``EXTRACT_RIM_FLATNESS`` x (M's extent) of their best-fit plane (RMS).
    """
    _, count, fe = edge_topology(F)
    bedge = count[fe.reshape(-1)] == 1
    if not np.any(bedge):
        return None
    he = np.stack([F, np.roll(F, -1, axis=1)], -1).reshape(-1, 2)
    B = V[np.unique(he[bedge])]
    if len(B) < 3:
        return None
    c = B.mean(0)
    _, sv, vt = np.linalg.svd(B - c, full_matrices=False)
    if sv[-1] / np.sqrt(len(B)) > C.EXTRACT_RIM_FLATNESS * float(np.ptp(V, axis=0).max()) or sv[1] < 1e-9:
        return None
    nrm = vt[-1]
    return nrm if (c - V.mean(0)) @ nrm > 0 else -nrm


def _opening_direction(V, max_points=20000):
    """Outward direction of the opening of a cup-shaped point set, or None if it has none.

    Facets of the convex hull that bridge empty space (far from every point) cover the
    opening; their normals, weighted by area x distance to the points, point out of it.
    Side concavities (gaps between trabeculae) are much smaller and cancel around the axis.
    """
    from scipy.spatial import ConvexHull
    P = V if len(V) <= max_points else V[np.random.default_rng(0).choice(len(V), max_points, replace=False)]
    try:
        hull = ConvexHull(P)
    except Exception:                     # flat or degenerate point set: qhull refuses
        return None
    T = hull.points[hull.simplices]
    area = 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    d, _ = cKDTree(V).query(T.mean(axis=1))
    wgt = area * d
    v = (hull.equations[:, :3] * wgt[:, None]).sum(0)
    scale = float(np.ptp(V, axis=0).max())
    if not np.isfinite(v).all() or wgt.sum() < 0.02 * scale * area.sum() \
            or np.linalg.norm(v) < 0.3 * wgt.sum():
        return None                       # (nearly) convex, or no dominant opening
    return v / np.linalg.norm(v)


# --------------------------------------------------------------------------------------------
# grid stages
# --------------------------------------------------------------------------------------------
def _rasterize(V, F, origin, h, shape):
    """Nodes of the grid nearest to points sampled on every triangle (spacing <= 0.7 h)."""
    occ = np.zeros(shape, bool)
    P = V[F]
    L = np.max(np.linalg.norm(P - np.roll(P, 1, axis=1), axis=2), axis=1)
    sub = np.maximum(np.ceil(L / (0.7 * h)).astype(np.int64), 1)
    for s in np.unique(sub):
        tri = P[sub == s]
        i, j = np.meshgrid(np.arange(s + 1), np.arange(s + 1), indexing="ij")
        keep = i + j <= s
        wb = np.stack([s - i[keep] - j[keep], i[keep], j[keep]], axis=1) / s    # (q, 3)
        for chunk in range(0, len(tri), max(1, 2_000_000 // len(wb))):
            pts = np.einsum("qk,tkd->tqd", wb, tri[chunk:chunk + max(1, 2_000_000 // len(wb))])
            idx = np.rint((pts.reshape(-1, 3) - origin) / h).astype(np.int64)
            occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    return occ


def _distance_to(occ, cap, below=0.0):
    """Lattice distance (voxels, float32) from each node to the nearest True node.

    Exact where it lies in ``(below, cap)``; nodes farther than ``cap`` get ``cap``, and nodes
    surely nearer than ``below`` (Chebyshev distance <= below / sqrt(3)) get 0 without a query.
    Distances come from a k-d tree of the boundary nodes of ``occ``, queried only in the band
    (or from one full Euclidean transform when the band is a large part of the grid).
    """
    D = np.full(occ.shape, cap, np.float32)
    if not occ.any():
        return D
    k = int(np.ceil(cap))
    u8 = occ.view(np.uint8)
    band = ndi.maximum_filter(u8, size=2 * k + 1).view(bool)
    k_in = int(np.floor(below / np.sqrt(3.0)))
    near = ndi.maximum_filter(u8, size=2 * k_in + 1).view(bool) if k_in > 0 else occ
    band &= ~near
    if int(np.count_nonzero(band)) > _EDT_FRACTION * occ.size:   # a full transform is cheaper
        return np.minimum(ndi.distance_transform_edt(~occ), cap).astype(np.float32)
    rim = occ & ~ndi.binary_erosion(occ, border_value=1)
    q = np.argwhere(band)
    if len(q):
        d, _ = cKDTree(np.argwhere(rim)).query(q, distance_upper_bound=cap)
        D[q[:, 0], q[:, 1], q[:, 2]] = np.minimum(d, cap)
    D[near] = 0.0
    return D


def _fill_cavities(inside):
    """Fill the parts of the complement not connected to the grid border."""
    lab, nlab = ndi.label(~inside)
    if nlab <= 1:
        return inside
    faces = [lab[[0, -1]].ravel(), lab[:, [0, -1]].ravel(), lab[:, :, [0, -1]].ravel()]
    border = np.unique(np.concatenate(faces))
    enclosed = ~np.isin(lab, border) & (lab > 0)
    return inside | enclosed


def _closed(occ, h, radius):
    """Morphological closing of ``occ`` by a ball of ``radius`` mm (cavities filled).

    Computed on a coarser grid (``s`` fine voxels per coarse one, at least 4 coarse voxels per
    radius) with exact Euclidean transforms, then interpolated back (trilinear) and united
    with ``occ``: the closing only adds material, so M stays inside whatever the coarse grid
    loses; the added bridges are accurate to about half a coarse voxel.
    """
    s = max(1, int(np.floor(radius / (4.0 * h))))
    shape = np.array(occ.shape)
    cshape = (shape - 1 + s - 1) // s + 1
    occ_c = np.zeros(tuple(cshape), bool)
    idx = np.rint(np.argwhere(occ) / s).astype(np.int64)
    occ_c[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    R = radius / (s * h)
    A = _fill_cavities(ndi.distance_transform_edt(~occ_c) <= R)
    g = (ndi.distance_transform_edt(A) - R).astype(np.float32)      # > 0 inside the closing
    if s > 1:
        # corners to corners: coarse node j lands on fine node j * s
        g = ndi.zoom(g, ((cshape - 1) * s + 1) / cshape, order=1, grid_mode=False,
                     output=np.float32, mode="nearest")
    g = g[:shape[0], :shape[1], :shape[2]]
    return occ | (g > 0)


def _field(occ, h, dilation, closing):
    """Scalar field on the grid, positive inside the dilated (closed, filled) set."""
    if closing:
        occ = _closed(occ, h, closing)
    r = dilation / h
    D = _distance_to(occ, r + 1.5, below=r - 1.5)    # exact near the iso-level r only
    f = (r + 1e-3) - D                       # the offset keeps the iso-surface off the nodes
    inside = _fill_cavities(f > 0)
    f[inside & (f <= 0)] = 0.5
    return f


# --------------------------------------------------------------------------------------------
# cut
# --------------------------------------------------------------------------------------------
def _large_pieces_below(SV, SF, height, axis, share=0.05):
    """Connected pieces formed by the faces entirely below ``height``, holding >= ``share`` of them."""
    below = SF[((SV @ axis)[SF] < height).all(axis=1)]
    if len(below) == 0:
        return 0
    n, lab = connected_components(below, len(SV))
    size = np.bincount(lab[below[:, 0]], minlength=n)
    return int(np.count_nonzero(size >= share * len(below)))


def _cut_outer(SV, SF, axis, top, h, M):
    """Highest plane (to within 2 h) below ``top`` whose cut leaves the outer wall alone.

    If M has a cavity, the closed extracted surface has an outer and an inner wall joined over
    the rim: below a mid-height plane they are two large separate pieces.  A plane is then
    accepted once the faces below it form two large pieces again (the rim is cut through
    everywhere) and the piece kept (the one holding the most apical vertex) has one boundary
    loop.  Without a cavity (a solid M) the first plane leaving one loop is accepted.
    """
    low_point = SV[np.argmin(SV @ axis)]
    hM = M @ axis
    centre = M.mean(0)
    cavity = _large_pieces_below(SV, SF, 0.5 * (hM.min() + hM.max()), axis) >= 2
    if not cavity:
        from scipy.spatial import ConvexHull
        P = SV[:: max(1, len(SV) // 20000)]
        T = SV[SF]
        vol = np.einsum("ij,ij->i", T[:, 0], np.cross(T[:, 1], T[:, 2])).sum() / 6.0
        if vol < 0.5 * ConvexHull(P).volume:
            raise ComputationError(
                "the extracted surface is neither a solid nor a cup with an inner wall along the "
                f"long axis {np.round(axis, 3).tolist()}; pass base_normal (apex -> base direction) if "
                f"that axis is wrong, or a closing radius if M has gaps (a network without a wall)")

    def plane(drop):
        return centre + (top - drop - centre @ axis) * axis

    def attempt(drop):
        org = plane(drop)
        if cavity and _large_pieces_below(SV, SF, org @ axis, axis) < 2:
            return None
        V2, F2, info = cut_by_plane(SV, SF, org, axis, keep="negative", keep_point=low_point)
        if len(info.boundary_loops) != 1:
            return None
        return V2, F2, info, org, drop

    drop, bad, depth = 0.0, None, float(np.ptp(hM)) / 2
    while drop <= depth:
        res = attempt(drop)
        if res is not None:
            break
        bad, drop = drop, (h if drop == 0 else 2 * drop)
    else:
        raise ComputationError(
            f"no plane orthogonal to the long axis within {depth:.1f} mm below the top of M "
            f"separates the outer from the inner wall of the extracted surface; pass base_normal "
            f"(apex -> base direction) explicitly, or a larger closing radius if M has gaps")
    good = drop
    while bad is not None and good - bad > 2 * h:          # bisect between bad and good
        mid = 0.5 * (good + bad)
        r = attempt(mid)
        if r is not None:
            good, res = mid, r
        else:
            bad = mid
    return res


def _inside_below_plane(SV, SF, X, axis):
    """Inside test of points X below the base plane against the open surface S.

    Ray parity along a direction orthogonal to the long axis: such a ray stays below the
    base plane, so it crosses S an odd number of times exactly when it starts inside S
    closed by the base (the cap itself is never hit).
    """
    u = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    R = np.stack([axis, np.cross(u, axis), u], axis=1)        # columns: new x, y, z (ray)
    return points_inside_closed((SV @ R)[SF], X @ R)


# --------------------------------------------------------------------------------------------
def _main_piece(SV, SF):
    """Largest connected piece of the marching-cubes surface -> (V, F, number of other pieces)."""
    n, lab = connected_components(SF, len(SV))
    if n <= 1:
        return SV, SF, 0
    flab = lab[SF[:, 0]]
    main = int(np.argmax(np.bincount(flab, minlength=n)))
    used = np.flatnonzero(lab == main)
    remap = np.full(len(SV), -1, np.int64)
    remap[used] = np.arange(len(used))
    return SV[used], remap[SF[flab == main]], n - 1


def bounding_surface(V, F, voxel_size=C.DEFAULT_VOXEL_SIZE, dilation=C.EXTRACT_DILATION, closing=None,
                     smooth_iterations=C.EXTRACT_SMOOTH_ITERATIONS, target_edge=None, base_normal=None,
                     apex=None, progress=None):
    """Extract the bounding surface S of a detailed ventricle mesh M (paper §4.2.3).

    Parameters
    ----------
    V : (n, 3) float, mm
        Vertices of M (trabeculae, papillary muscles, ...; any number of components).
    F : (m, 3) int
        Triangles of M. Closed components are filled (solid), open ones count as surfaces.
    voxel_size : float, mm
        Grid spacing (paper: 0.5 mm).
    dilation : float, mm
        Constant distance between M and S (paper: 1.0 mm); at least ``voxel_size``.
    closing : float, mm, optional
        Radius of a morphological closing applied before the dilation, to bridge gaps between
        sparse trabeculae (the concave hull); about half the widest gap to bridge.  Default:
        none where M is a wall or a solid; where that gives no valid S (a trabecular network
        without a wall), radii from the typical gap between M's pieces upwards (doubling, up to
        a quarter of M's size) are tried and the first that works is used (said in the notes).
        A given radius that fails raises with the radius that works.
    smooth_iterations : int
        Taubin lambda|mu pairs on the marching-cubes surface.
    target_edge : float, mm, optional
        Edge length of the remeshed S (default ``EXTRACT_EDGE_FACTOR * voxel_size``).
    base_normal : (3,) float, optional
        Long axis pointing from apex to base (default: see :func:`long_axis`).
    apex : int or (3,) float, optional
        Apex of M (vertex index or point), used to orient the default long axis.
    progress : callable(fraction, message), optional
        Called before each stage and after each remeshing pass (a few tenths of a second apart
        for M of 50 k vertices at 0.5 mm); if it raises, the extraction stops with
        :class:`core.errors.Cancelled`.

    Returns
    -------
    S_V : (k, 3) float64, mm
    S_F : (l, 3) int64
        An open surface with one boundary loop (the base), outward (away from M) normals.
    report : ExtractReport
        Quality (min angle, edge spread), vertices of M outside S, timings.

    Raises
    ------
    InputError
        Bad arrays, NaN vertices, bad settings, or a grid too large for the memory.
    ComputationError
        No plane separates the outer from the inner wall (wrong axis, or M has gaps wider
        than the dilation and no ``closing`` was given), or the result is not a valid S.
    Cancelled
        ``progress`` raised.
    """
    tell = reporter(progress, "bounding surface extraction")
    V, F, h, te = _checked_inputs(V, F, voxel_size, dilation, closing, target_edge, base_normal)
    args = (V, F, h, te, dilation, smooth_iterations, base_normal, apex)
    if closing is not None:
        try:
            return _extract(*args, closing, tell)
        except ComputationError as err:
            larger = [c for c in _closing_candidates(V, F, h, dilation) if c > closing]
            works = _closing_that_works(args, larger)
            if works is None:
                raise
            raise ComputationError(f"{err}\nclosing={works[0]:g} mm works for this M: set Closing to "
                                   f"{works[0]:g} mm (Extract Bounding Surface panel; Python: "
                                   f"closing={works[0]:g})") from None
    try:
        return _extract(*args, None, tell)
    except ComputationError as first:
        cands = _closing_candidates(V, F, h, dilation)
        works = _closing_that_works(args, cands, tell)
        if works is None:
            raise ComputationError(f"{first}\nno closing radius up to {cands[-1]:g} mm helped either "
                                   f"(tried {', '.join(f'{c:g}' for c in cands)} mm): give base_normal "
                                   f"(apex -> base direction) or a larger closing") from None
        c, (SV, SF, report) = works
        report.notes.insert(0, info_note(f"closing {c:g} mm chosen automatically: without it (and with "
                                         f"smaller radii) the dilated M is no cup or solid (gaps between "
                                         f"its strands)", fix="closing"))
        return SV, SF, report


def _closing_candidates(V, F, h, dilation):
    """Closing radii to try, mm: from the typical gap between M's pieces, doubling, to 1/4 of M."""
    k, lab = connected_components(F, len(V))
    gap = 2.0 * dilation
    if k > 1:
        d, i = cKDTree(V).query(V[:: max(1, len(V) // 20000)], k=16)
        other = lab[i] != lab[:: max(1, len(V) // 20000), None]
        dd = np.where(other, d, np.inf).min(axis=1)
        if np.isfinite(dd).any():
            gap = max(gap, float(np.percentile(dd[np.isfinite(dd)], 90)))
    top = 0.25 * float(np.ptp(V, axis=0).max())
    c, out = max(gap, 2.0 * h), []
    while c <= top:
        out.append(float(np.round(c, 1)))
        c *= 2.0
    return out or [float(np.round(top, 1))]


def _closing_that_works(args, candidates, tell=None):
    """First closing radius of ``candidates`` whose extraction succeeds -> (radius, result) or None."""
    for c in candidates:
        try:
            return c, _extract(*args, c, tell or (lambda f, m: None))
        except ComputationError:
            continue
    return None


def _extract(V, F, h, te, dilation, smooth_iterations, base_normal, apex, closing, tell):
    """One extraction with fixed settings -> (SV, SF, report); ComputationError if no valid S."""
    t_all = time.perf_counter()
    timings = {}
    t = time.perf_counter()
    origin, shape = _grid(V, h, dilation, closing)
    tell(0.02, "rasterizing M")
    occ = _rasterize(V, F, origin, h, shape)
    timings["rasterize"] = time.perf_counter() - t
    t = time.perf_counter()
    tell(0.15, "dilating")
    fld = _field(occ, h, dilation, closing)
    del occ
    timings["dilate"] = time.perf_counter() - t
    t = time.perf_counter()
    tell(0.35, "marching cubes")
    SV, SF = _marching_cubes(fld, origin, h)
    del fld
    n_mc = len(SV)
    SV, SF, n_debris = _main_piece(SV, SF)
    axis = long_axis(V, F, base_normal, apex, points=SV)
    timings["marching_cubes"] = time.perf_counter() - t

    t = time.perf_counter()
    tell(0.45, "smoothing")
    SV = taubin_smooth(SV, SF, smooth_iterations)
    timings["smooth"] = time.perf_counter() - t
    t = time.perf_counter()
    tell(0.5, "cutting at the base")
    top = float((V @ axis).max())
    SV, SF, info, org, drop = _cut_outer(SV, SF, axis, top, h, V)
    timings["cut"] = time.perf_counter() - t
    t = time.perf_counter()
    tell(0.6, "remeshing")
    SV, SF = remesh_uniform(SV, SF, te, iterations=C.EXTRACT_REMESH_ITERATIONS,
                            pinned=boundary_mask(SF, len(SV)),
                            progress=lambda f, m: tell(0.6 + 0.25 * f, m))
    timings["remesh"] = time.perf_counter() - t

    t = time.perf_counter()
    tell(0.85, "checking that M lies inside S")
    rep = validate_surface(SV, SF)
    if not rep.is_valid_bounding_surface:
        raise ComputationError("the extracted surface is not a valid bounding surface:\n" + rep.summary())
    above, outside = _m_outside_s(SV, SF, V, org, axis, h)
    timings["inside_check"] = time.perf_counter() - t
    report = _extract_report(SV, SF, rep, timings, voxel_size=h, dilation=float(dilation), closing=closing,
                             grid_shape=shape, base_normal=axis, base_origin=org, plane_lowered=float(drop),
                             n_marching_cubes_vertices=n_mc, outside_vertices=outside,
                             above_base_vertices=above)
    if n_debris:
        report.notes.append(info_note(f"{n_debris} small separate piece(s) of the extracted surface "
                                      f"(parts of M away from the rest) were left out; their vertices "
                                      f"count as outside S"))
    if len(outside):
        report.notes.append(warning_note(f"{len(outside)} vertices of M lie outside S "
                                         f"(report.outside_vertices): disconnected pieces or gaps; try a "
                                         f"larger dilation or closing", fix="dilation"))
    timings["total"] = time.perf_counter() - t_all
    tell(1.0, "done")
    return SV, SF, report


def _checked_inputs(V, F, voxel_size, dilation, closing, target_edge, base_normal):
    """Check M and the settings of :func:`bounding_surface` -> (V, F, voxel size, target edge)."""
    V, F = check_arrays(V, F)
    if len(V) == 0 or len(F) == 0:
        raise InputError("M is empty; pass the detailed mesh's vertices and faces")
    require_finite_vertices(V, "remove or fix them first", what="M")
    require_indices_in_range(V, F, "fix the face indices", what="M")
    h = float(voxel_size)
    if not h > 0:
        raise InputError(f"voxel_size must be > 0 mm, got {voxel_size}")
    if not dilation >= h:
        raise InputError(f"dilation ({dilation} mm) must be at least voxel_size ({h} mm), or the "
                         f"rasterized M has holes; raise dilation or lower voxel_size")
    if closing is not None and not closing > 0:
        raise InputError(f"closing must be a radius > 0 mm or None, got {closing}")
    te = float(target_edge) if target_edge is not None else C.EXTRACT_EDGE_FACTOR * h
    if not te > 0:
        raise InputError(f"target_edge must be > 0 mm, got {target_edge}")
    if base_normal is not None:
        long_axis(V, F, base_normal)               # checks it before any work
    return V, F, h, te


def _grid(V, h, dilation, closing):
    """Origin and shape of the voxel grid around M, refused beyond EXTRACT_MAX_GRID_NODES."""
    pad = dilation + (closing or 0.0) + 3 * h
    origin = V.min(0) - pad
    shape = tuple(int(s) for s in np.ceil((V.max(0) + pad - origin) / h).astype(np.int64) + 1)
    nodes = int(np.prod(shape))
    if nodes > C.EXTRACT_MAX_GRID_NODES:
        raise InputError(f"a {shape} grid ({nodes / 1e6:.0f} M nodes) at voxel_size {h} mm is too "
                         f"large (limit {C.EXTRACT_MAX_GRID_NODES / 1e6:.0f} M); raise voxel_size "
                         f"or check that M is in mm")
    return origin, shape


def _marching_cubes(fld, origin, h):
    """Zero level set of the grid field ``fld`` -> (SV mm, SF)."""
    try:
        import mcubes  # bundled wheel (requirements-bundle.txt)
    except ImportError:
        raise ComputationError("marching cubes needs the PyMCubes package (import name 'mcubes'), "
                               "which ships inside the CardioMap extension; outside Blender install "
                               "it with: pip install PyMCubes==0.1.6") from None
    mv, mf = mcubes.marching_cubes(fld, 0.0)          # float32 field, no copy
    return origin + np.asarray(mv, float) * h, np.asarray(mf, np.int64)


def _m_outside_s(SV, SF, V, org, axis, h):
    """Vertices of M beyond the base plane, and those below it that lie outside S."""
    hM = (V - org) @ axis
    above = np.flatnonzero(hM > 1e-9)
    below = np.flatnonzero(hM <= 1e-9)
    # points on the plane are tested a hair below it (a ray in the plane grazes the base loop)
    X = V[below] - np.maximum(hM[below] + 1e-3 * h, 0.0)[:, None] * axis
    return above, below[~_inside_below_plane(SV, SF, X, axis)]


def _extract_report(SV, SF, rep, timings, **fields):
    """ExtractReport with S's quality numbers (angles, edge lengths) and the base-plane note."""
    ang = triangle_min_angles(SV, SF)
    E, _, _ = edge_topology(SF)
    L = np.linalg.norm(SV[E[:, 0]] - SV[E[:, 1]], axis=1)
    report = ExtractReport(
        n_vertices=len(SV), n_faces=len(SF), min_angle_deg=float(ang.min()),
        angle_p1_deg=float(np.percentile(ang, 1)), edge_mean=float(L.mean()),
        edge_min=float(L.min()), edge_max=float(L.max()), edge_spread=float(L.std() / L.mean()),
        surface=rep, timings=timings, **fields)
    drop = fields["plane_lowered"]
    if drop > 0:
        report.notes.append(info_note(f"the base plane was lowered {drop:.2f} mm below the top of M to "
                                 f"separate the outer wall from the inner one"))
    return report
