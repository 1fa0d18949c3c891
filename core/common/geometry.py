"""Small vectorized geometric kernels shared by the pipeline stages.

Every function works on whole arrays at once: no Python loop over points.
"""

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["cross_rows", "face_normals", "face_areas", "vertex_normals", "corner_angles",
           "triangle_angles", "triangle_min_angles", "signed_areas_2d", "barycentric_2d",
           "TriangleLocator2D", "segment_triangle_intersections", "TriangleIndex3D",
           "closest_points_on_triangles", "points_inside_closed", "grid_line_crossings",
           "grid_line_key", "InsideGrid"]


# --- triangle meshes: normals, areas, angles ---------------------------------------------
def cross_rows(u, v):
    """Row-wise cross product of (k, 3) arrays (the same numbers as np.cross, less overhead)."""
    out = np.empty_like(u)
    out[:, 0] = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    out[:, 1] = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    out[:, 2] = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    return out


def _vf(V, F):
    return np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64).reshape(-1, 3)


def face_normals(V, F, unit=True):
    """Normal of each triangle (right-hand rule over the winding).

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    unit : bool
        True: unit vectors, ``(0, 0, 0)`` for triangles of zero area; False: the raw cross
        product of two edges (length = twice the area, mm^2).

    Returns
    -------
    normals : (m, 3) float64
    """
    V, F = _vf(V, F)
    p0 = V[F[:, 0]]
    c = cross_rows(V[F[:, 1]] - p0, V[F[:, 2]] - p0)
    if not unit:
        return c
    norm = np.sqrt(np.einsum("ij,ij->i", c, c))
    out = np.zeros_like(c)
    nz = norm > 0
    out[nz] = c[nz] / norm[nz, None]
    return out


def face_areas(V, F):
    """Area of each triangle, (m,) float64 mm^2."""
    c = face_normals(V, F, unit=False)
    return 0.5 * np.sqrt(np.einsum("ij,ij->i", c, c))


def vertex_normals(V, F):
    """Area-weighted unit vertex normals (n, 3) following the faces' winding; 0 where undefined."""
    V, F = _vf(V, F)
    fn = face_normals(V, F, unit=False)
    idx = F.reshape(-1)
    rep = np.repeat(fn, 3, axis=0)
    vn = np.stack([np.bincount(idx, rep[:, j], minlength=len(V)) for j in range(3)], axis=1)
    ln = np.linalg.norm(vn, axis=1, keepdims=True)
    return np.divide(vn, ln, out=np.zeros_like(vn), where=ln > 0)


def corner_angles(p, q, r):
    """Angle in degrees at ``p`` of triangles (p, q, r), row-wise (k, 3) each; 0 if degenerate."""
    a, b = q - p, r - p
    num = np.einsum("ij,ij->i", a, b)
    den = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ang = np.degrees(np.arccos(np.clip(num / den, -1.0, 1.0)))
    return np.where(np.isfinite(ang), ang, 0.0)


def triangle_angles(V, F):
    """Interior angles of every triangle, (m, 3) degrees, column k at corner k; 0 if degenerate."""
    V, F = _vf(V, F)
    P = V[F]
    return np.stack([corner_angles(P[:, k], P[:, (k + 1) % 3], P[:, (k + 2) % 3]) for k in range(3)],
                    axis=1).reshape(len(F), 3)


def triangle_min_angles(V, F):
    """Smallest interior angle of each triangle, (m,) degrees; 0 for degenerate triangles."""
    return triangle_angles(V, F).min(axis=1) if len(np.asarray(F).reshape(-1, 3)) else np.zeros(0)




# --- planar triangulations -----------------------------------------------------------------
def signed_areas_2d(uv, F):
    """Signed areas of flat triangles.

    Parameters
    ----------
    uv : (n, 2) float
    F : (m, 3) int

    Returns
    -------
    (m,) float, positive for counter-clockwise triangles.
    """
    a, b, c = uv[F[:, 0]], uv[F[:, 1]], uv[F[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def barycentric_2d(p, a, b, c):
    """Barycentric coordinates of points ``p`` (k, 2) in triangles (a, b, c) (k, 2 each) -> (k, 3)."""
    v0, v1, v2 = b - a, c - a, p - a
    den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        l1 = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / den
        l2 = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / den
    return np.stack([1.0 - l1 - l2, l1, l2], axis=1)


class TriangleLocator2D:
    """Point location in a planar triangulation (no overlaps), via a uniform bucket grid.

    Parameters
    ----------
    uv : (n, 2) float, flat vertex positions
    F : (m, 3) int
    """

    def __init__(self, uv, F):
        self.uv = np.asarray(uv, float)
        self.F = np.asarray(F, np.int64)
        tri = self.uv[self.F]                                    # (m, 3, 2)
        lo, hi = tri.min(axis=1), tri.max(axis=1)
        self.origin = lo.min(axis=0) - 1e-9
        extent = hi.max(axis=0) + 1e-9 - self.origin
        m = len(self.F)
        # buckets as small as the small triangles (flat maps are dense near their rim and, after
        # the radial unwarp, queries crowd there too), coarsened only if the big triangles would
        # fill more than ~32 buckets each on average
        size = (hi - lo).max(axis=1)
        cell = float(np.percentile(size, 10)) if m else 1.0
        cell = max(cell, float(extent.max()) / 2048, 1e-12)
        while m and np.prod(np.floor(size[:, None] / cell) + 2, axis=1).sum() > 32 * m:
            cell *= 1.5
        self.nb = max(1, int(np.ceil(extent.max() / cell)))
        self.cell = extent / self.nb
        i0 = np.floor((lo - self.origin) / self.cell).astype(np.int64).clip(0, self.nb - 1)
        i1 = np.floor((hi - self.origin) / self.cell).astype(np.int64).clip(0, self.nb - 1)
        # enumerate every (triangle, bucket) pair of each triangle's bounding box
        nx, ny = i1[:, 0] - i0[:, 0] + 1, i1[:, 1] - i0[:, 1] + 1
        cnt = nx * ny
        t = np.repeat(np.arange(m), cnt)
        r = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        bx = i0[t, 0] + r % nx[t]
        by = i0[t, 1] + r // nx[t]
        key = bx * self.nb + by
        order = np.argsort(key, kind="stable")
        self.tri_of = t[order]
        self.starts = np.searchsorted(key[order], np.arange(self.nb * self.nb + 1))

    def locate(self, p, tol=1e-12):
        """Find the triangle containing each point.

        Returns
        -------
        tri : (k,) int, -1 where no triangle contains the point
        bary : (k, 3) float barycentric coordinates in ``tri`` (NaN where tri == -1)
        """
        p = np.asarray(p, float).reshape(-1, 2)
        k = len(p)
        b = np.floor((p - self.origin) / self.cell).astype(np.int64)
        ok = np.all((b >= 0) & (b < self.nb), axis=1)
        key = np.where(ok, b[:, 0] * self.nb + b[:, 1], 0)
        s, e = self.starts[key], self.starts[key + 1]
        cnt = np.where(ok, e - s, 0)
        q = np.repeat(np.arange(k), cnt)
        cand = self.tri_of[np.repeat(s, cnt) + np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)]
        tri_v = self.uv[self.F[cand]]
        bc = barycentric_2d(p[q], tri_v[:, 0], tri_v[:, 1], tri_v[:, 2])
        score = bc.min(axis=1)                       # >= -tol inside; the best candidate wins
        score = np.where(np.isfinite(score), score, -np.inf)
        tri = np.full(k, -1, np.int64)
        best = np.full(k, -np.inf)
        # q is sorted (candidates come point by point): per-point maximum by reduceat, then the
        # first candidate reaching it
        has = np.flatnonzero(cnt)
        if len(has):
            first = np.cumsum(cnt) - cnt
            best[has] = np.maximum.reduceat(score, first[has])
            win = np.flatnonzero(score == best[q])
            win = win[np.r_[True, q[win][1:] != q[win][:-1]]]
            tri[q[win]] = cand[win]
        tri[best < -tol] = -1
        bary = np.full((k, 3), np.nan)
        hit = tri >= 0
        tv = self.uv[self.F[tri[hit]]]
        bary[hit] = barycentric_2d(p[hit], tv[:, 0], tv[:, 1], tv[:, 2])
        return tri, bary


def _cells_of_boxes(c0, c1, n):
    """Every integer cell of each box [c0, c1] (k, 3) (inclusive) -> (box index, cell key
    ``(i * n[1] + j) * n[2] + k``), boxes one after the other (the keys of a box in C order)."""
    span = c1 - c0 + 1
    cnt = span.prod(axis=1)
    b = np.repeat(np.arange(len(c0)), cnt)
    r = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    i = c0[b, 0] + r % span[b, 0]
    j = c0[b, 1] + (r // span[b, 0]) % span[b, 1]
    k = c0[b, 2] + r // (span[b, 0] * span[b, 1])
    return b, (i * n[1] + j) * n[2] + k


class TriangleIndex3D:
    """Spatial index of the triangles of a 3-D mesh: centroids in a k-d tree (:meth:`candidates`,
    balls of any size) and a bucket grid (:meth:`box_candidates`, small boxes), plane equations.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    """

    def __init__(self, V, F):
        self.V = np.asarray(V, float)
        self.F = np.asarray(F, np.int64)
        tri = self.V[self.F]
        self.centroids = tri.mean(axis=1)
        self.radius = np.linalg.norm(tri - self.centroids[:, None, :], axis=2).max()
        self.tree = cKDTree(self.centroids)

    def candidates(self, centres, radii, k=16):
        """(point index, triangle index) pairs: every triangle that may lie within ``radii`` of ``centres``.

        Uses k-nearest centroid queries (array results, no Python loop over points); points whose
        k-th neighbour is still inside the search radius are queried again with a larger k.
        """
        centres = np.asarray(centres, float).reshape(-1, 3)
        bound = np.broadcast_to(np.asarray(radii, float), (len(centres),)) + self.radius
        q_all, t_all = [], []
        todo = np.arange(len(centres))
        k = min(k, len(self.centroids))
        while len(todo):
            dist, idx = self.tree.query(centres[todo], k=k, distance_upper_bound=float(bound[todo].max()))
            dist, idx = dist.reshape(len(todo), -1), idx.reshape(len(todo), -1)
            keep = dist <= bound[todo, None]
            rows, cols = np.nonzero(keep)
            q_all.append(todo[rows])
            t_all.append(idx[rows, cols])
            saturated = keep[:, -1] & (k < len(self.centroids))
            if not np.any(saturated):
                break
            # redo the saturated points with a larger k (drop what they already produced)
            redo = todo[saturated]
            drop = np.isin(q_all[-1], redo)
            q_all[-1], t_all[-1] = q_all[-1][~drop], t_all[-1][~drop]
            todo, k = redo, min(4 * k, len(self.centroids))
        return np.concatenate(q_all), np.concatenate(t_all)

    def prepare(self):
        """Build the lazily computed tables (planes, bucket grid) now, e.g. before threads share
        the index; returns self."""
        _ = self.planes            # (a property: computed on first use)
        self._buckets()
        return self

    @property
    def planes(self):
        """(unit normals (m, 3), offsets (m,)) of the triangles' planes, computed on first use."""
        if not hasattr(self, "_planes"):
            T = self.V[self.F]
            nrm = cross_rows(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
            with np.errstate(invalid="ignore", divide="ignore"):
                nrm /= np.linalg.norm(nrm, axis=1)[:, None]
            self._planes = (nrm, (nrm * T[:, 0]).sum(1))
        return self._planes

    def _buckets(self):
        """Uniform grid of cells about one triangle wide, each listing the triangles whose
        bounding box reaches it (sorted occupied-cell keys + CSR lists), built on first use."""
        if not hasattr(self, "_cells"):
            tri = self.V[self.F]
            lo, hi = tri.min(axis=1), tri.max(axis=1)
            cell = max(float(np.median((hi - lo).max(axis=1))), 1e-12)
            origin = lo.min(axis=0) - cell
            n = np.floor((hi.max(axis=0) - origin) / cell).astype(np.int64) + 2
            t, key = _cells_of_boxes(np.floor((lo - origin) / cell).astype(np.int64),
                                     np.floor((hi - origin) / cell).astype(np.int64), n)
            order = np.argsort(key, kind="stable")
            key, self._cell_tri = key[order], t[order]
            self._cell_keys, first = np.unique(key, return_index=True)
            self._cell_start = np.append(first, len(key))
            self._cells = (origin, cell, n)
        return self._cells

    def maybe_within(self, X, tol):
        """(k,) bool: False where a point of X (k, 3) is proven farther than ``tol`` from every
        triangle: no triangle whose bounding box meets the cube of half-width ``tol`` about it
        has its plane within ``tol`` of it (a point's distance to a triangle is at least its
        distance to the triangle's plane).  A degenerate triangle (no plane) proves nothing."""
        X = np.asarray(X, float).reshape(-1, 3)
        q, t = self.box_candidates(X - tol, X + tol)
        nrm, off = self.planes
        s = np.abs(np.einsum("ij,ij->i", nrm[t], X[q]) - off[t])
        out = np.zeros(len(X), bool)
        out[q[~(s > tol)]] = True                       # NaN (degenerate): maybe
        return out

    def box_candidates(self, lo, hi):
        """(box index, triangle index) pairs: every triangle whose bounding box may meet the
        axis-aligned box [lo, hi] (k, 3) each -- found in a bucket grid, no tree search.
        Meant for small boxes (a few triangles wide); a triangle can appear more than once."""
        origin, cell, n = self._buckets()
        lo = np.asarray(lo, float).reshape(-1, 3)
        c0 = np.floor((lo - origin) / cell).astype(np.int64).clip(0, n - 1)
        c1 = np.floor((np.asarray(hi, float).reshape(-1, 3) - origin) / cell).astype(np.int64).clip(0, n - 1)
        b, key = _cells_of_boxes(c0, c1, n)
        j = np.searchsorted(self._cell_keys, key).clip(0, len(self._cell_keys) - 1)
        occ = self._cell_keys[j] == key
        b, j = b[occ], j[occ]
        s, e = self._cell_start[j], self._cell_start[j + 1]
        m = e - s
        q = np.repeat(b, m)
        t = self._cell_tri[np.repeat(s, m) + np.arange(m.sum()) - np.repeat(np.cumsum(m) - m, m)]
        return q, t


def segment_triangle_intersections(p0, p1, tri, eps=1e-9):
    """Intersections of segments p0->p1 (k, 3) with triangles ``tri`` (k, 3, 3) (Moller-Trumbore).

    Returns
    -------
    hit : (k,) bool
    t : (k,) float, segment parameter in [0, 1]
    bary : (k, 3) float barycentric coordinates of the hit in the triangle
    """
    d = p1 - p0
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    pv = cross_rows(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        tv = p0 - tri[:, 0]
        u = np.einsum("ij,ij->i", tv, pv) * inv
        qv = cross_rows(tv, e1)
        v = np.einsum("ij,ij->i", d, qv) * inv
        t = np.einsum("ij,ij->i", e2, qv) * inv
    hit = ((np.abs(det) > 1e-300) & (u >= -eps) & (v >= -eps) & (u + v <= 1 + eps)
           & (t >= -eps) & (t <= 1 + eps))
    return hit, t, np.stack([1 - u - v, u, v], axis=1)


def closest_points_on_triangles(p, tri):
    """Closest point of each triangle ``tri`` (k, 3, 3) to each point ``p`` (k, 3).

    Returns
    -------
    q : (k, 3) closest points, bary : (k, 3) their barycentric coordinates.
    (Ericson, Real-Time Collision Detection, 5.1.5, vectorized.)
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac, ap = b - a, c - a, p - a

    def dot(x, y):
        return np.einsum("ij,ij->i", x, y)

    d1, d2 = dot(ab, ap), dot(ac, ap)
    bp = p - b
    d3, d4 = dot(ab, bp), dot(ac, bp)
    cp = p - c
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    k = len(p)
    bary = np.zeros((k, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        den = va + vb + vc
        v_in, w_in = vb / den, vc / den
        bary[:] = np.stack([1 - v_in - w_in, v_in, w_in], axis=1)
        # edge regions
        ab_r = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        t = d1 / (d1 - d3)
        bary[ab_r] = np.stack([1 - t, t, 0 * t], axis=1)[ab_r]
        ac_r = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        t = d2 / (d2 - d6)
        bary[ac_r] = np.stack([1 - t, 0 * t, t], axis=1)[ac_r]
        bc_r = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        bary[bc_r] = np.stack([0 * t, 1 - t, t], axis=1)[bc_r]
    # vertex regions (take precedence)
    for mask, col in (((d1 <= 0) & (d2 <= 0), 0), ((d3 >= 0) & (d4 <= d3), 1), ((d6 >= 0) & (d5 <= d6), 2)):
        bary[mask] = 0.0
        bary[mask, col] = 1.0
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)
    q = np.einsum("ij,ijk->ik", bary, tri)
    return q, bary


def grid_line_key(line, coord, shape, axis):
    """Sort key of a position ``coord`` (grid units) on grid line ``line`` (see
    :func:`grid_line_crossings`): every line owns the key interval [2 line, 2 line + 1)."""
    return 2.0 * line + (coord + 1.0) / (shape[axis] + 2.0)


def grid_line_crossings(T, lo, h, shape, axis):
    """All crossings of the grid lines parallel to ``axis`` with triangles T (m, 3, 3).

    The grid has node (0, 0, 0) at ``lo``, spacing ``h`` and ``shape`` nodes; line number
    ``i_b * shape[c] + i_c`` for the two other axes b < c.  Returns ``(keys, coords, tri)``
    sorted by key: ``keys`` = :func:`grid_line_key` of each crossing, ``coords`` its position
    along the line in grid units, ``tri`` the triangle crossed.
    """
    b, c = [a for a in range(3) if a != axis]
    P = (T - lo) / h                                   # grid units
    pb, pc = P[:, :, b], P[:, :, c]
    i0 = np.ceil(pb.min(1)).astype(np.int64).clip(0, shape[b] - 1)
    i1 = np.floor(pb.max(1)).astype(np.int64).clip(-1, shape[b] - 1)
    j0 = np.ceil(pc.min(1)).astype(np.int64).clip(0, shape[c] - 1)
    j1 = np.floor(pc.max(1)).astype(np.int64).clip(-1, shape[c] - 1)
    nb, nc = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    cnt = nb * nc
    t = np.repeat(np.arange(len(T)), cnt)
    r = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    gb = i0[t] + r % np.maximum(nb[t], 1)
    gc = j0[t] + r // np.maximum(nb[t], 1)
    # 2-D barycentric coordinates of the line in the projected triangle
    ab, ac = pb[t], pc[t]
    den = (ab[:, 1] - ab[:, 0]) * (ac[:, 2] - ac[:, 0]) - (ab[:, 2] - ab[:, 0]) * (ac[:, 1] - ac[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        l1 = ((gb - ab[:, 0]) * (ac[:, 2] - ac[:, 0]) - (ab[:, 2] - ab[:, 0]) * (gc - ac[:, 0])) / den
        l2 = ((ab[:, 1] - ab[:, 0]) * (gc - ac[:, 0]) - (gb - ab[:, 0]) * (ac[:, 1] - ac[:, 0])) / den
        l0 = 1 - l1 - l2
    ok = (den != 0) & (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
    pa = P[t, :, axis]
    coord = l0 * pa[:, 0] + l1 * pa[:, 1] + l2 * pa[:, 2]      # grid units along the axis
    line = gb * shape[c] + gc
    line, coord, tri = line[ok], coord[ok], t[ok]
    key = grid_line_key(line, coord, shape, axis)
    order = np.argsort(key)
    return key[order], coord[order], tri[order]


def points_inside_closed(T, X, cell=None):
    """Inside test of points against a closed triangle soup by ray parity (along a tilted axis).

    Parameters
    ----------
    T : (m, 3, 3) float, triangles of a closed surface; X : (k, 3) float points.
    cell : bucket size of the xy grid (default: mean triangle extent)

    Returns
    -------
    (k,) bool
    """
    # a ray along a generic (tilted) direction never runs exactly through a vertex or an edge of
    # a mesh built on a regular pattern (poles, axis-aligned rings): rotate everything once
    a, b = 0.3127, 0.2183
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    R = Ry @ Rx
    X = np.asarray(X, float) @ R.T
    T = np.asarray(T, float) @ R.T
    lo2, hi2 = T[:, :, :2].min(axis=1), T[:, :, :2].max(axis=1)
    origin = lo2.min(axis=0) - 1e-9
    ext = hi2.max(axis=0) - origin + 1e-9
    if cell is None:
        cell = max(float(np.mean(hi2 - lo2)), float(ext.max()) / 2048)
    nb = np.maximum(np.ceil(ext / cell).astype(np.int64), 1)
    i0 = np.floor((lo2 - origin) / cell).astype(np.int64).clip(0, nb - 1)
    i1 = np.floor((hi2 - origin) / cell).astype(np.int64).clip(0, nb - 1)
    nx, ny = i1[:, 0] - i0[:, 0] + 1, i1[:, 1] - i0[:, 1] + 1
    cnt = nx * ny
    t = np.repeat(np.arange(len(T)), cnt)
    r = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    key = (i0[t, 0] + r % nx[t]) * nb[1] + (i0[t, 1] + r // nx[t])
    order = np.argsort(key, kind="stable")
    tri_of = t[order]
    starts = np.searchsorted(key[order], np.arange(nb[0] * nb[1] + 1))
    b = np.floor((X[:, :2] - origin) / cell).astype(np.int64)
    ok = np.all((b >= 0) & (b < nb), axis=1)
    bk = np.where(ok, b[:, 0] * nb[1] + b[:, 1], 0)
    c = np.where(ok, starts[bk + 1] - starts[bk], 0)
    q = np.repeat(np.arange(len(X)), c)
    cand = tri_of[np.repeat(starts[bk], c) + np.arange(c.sum()) - np.repeat(np.cumsum(c) - c, c)]
    tri = T[cand]
    bc = barycentric_2d(X[q, :2], tri[:, 0, :2], tri[:, 1, :2], tri[:, 2, :2])
    inside2d = np.all(bc >= 0, axis=1) & np.all(np.isfinite(bc), axis=1)
    z = (bc * tri[:, :, 2]).sum(axis=1)
    above = inside2d & (z > X[q, 2])
    count = np.bincount(q[above], minlength=len(X))
    return count % 2 == 1


class InsideGrid:
    """Fast inside test against one closed triangle soup, for many queries.

    Ray parity is evaluated once at the nodes of a voxel grid (crossings of the grid's z lines,
    sorted: O(log m) per node).  A query point whose grid cell meets no triangle's bounding box
    lies on the same side as the cell's nodes; only the points in the thin band of cells that S
    passes through get the exact test (:func:`points_inside_closed`).  Same answer as
    :func:`points_inside_closed`, at a fraction of its cost when most queries are away from S.

    Parameters
    ----------
    T : (m, 3, 3) float, triangles of a closed surface
    spacing : float, grid spacing (about the size of a triangle or the voxel size)
    """

    def __init__(self, T, spacing):
        self.T = np.asarray(T, float)
        h = self.h = float(spacing)
        lo = self.T.reshape(-1, 3).min(axis=0) - 2 * h
        hi = self.T.reshape(-1, 3).max(axis=0) + 2 * h
        # an irrational shift: no node on a vertex, edge or face of a regular pattern
        shift = np.array([1.23456789e-4 * np.sqrt(2), 0.98765432e-4 * np.sqrt(3), 0.5e-4 * np.sqrt(5)])
        self.lo = lo + h * shift
        self.shape = np.ceil((hi - self.lo) / h).astype(np.int64) + 1
        self.zkeys = grid_line_crossings(self.T, self.lo, h, self.shape, 2)[0]
        # cells (named by their lowest node) that a triangle's bounding box reaches
        P = (self.T - self.lo) / h
        _, key = _cells_of_boxes(np.floor(P.min(axis=1)).astype(np.int64),
                                 np.floor(P.max(axis=1)).astype(np.int64), self.shape)
        self.band = np.unique(key)

    def _cells(self, X):
        """Grid coordinates, cell, whether in the grid's box and whether in the band, of X."""
        g = (X - self.lo) / self.h
        cell = np.floor(g).astype(np.int64)
        inbox = np.all((cell >= 0) & (cell < self.shape - 1), axis=1)
        cell = np.where(inbox[:, None], cell, 0)
        flat = (cell[:, 0] * self.shape[1] + cell[:, 1]) * self.shape[2] + cell[:, 2]
        j = np.searchsorted(self.band, flat).clip(0, max(len(self.band) - 1, 0))
        near = inbox & (len(self.band) > 0) & (self.band[j] == flat)
        return g, cell, inbox, near

    def farther_than(self, X, tol):
        """(k,) bool: points X (k, 3) proven farther than ``tol`` from every triangle (their cell
        meets no triangle's bounding box and they lie more than tol inside that cell); False
        means "maybe nearer"."""
        X = np.asarray(X, float).reshape(-1, 3)
        g, cell, inbox, near = self._cells(X)
        frac = g - cell
        margin = np.minimum(frac, 1.0 - frac).min(axis=1) * self.h
        return inbox & ~near & (margin > tol)

    def contains(self, X):
        """(k,) bool: which points X (k, 3) lie inside the closed surface."""
        X = np.asarray(X, float).reshape(-1, 3)
        g, cell, inbox, near = self._cells(X)
        line = cell[:, 0] * self.shape[1] + cell[:, 1]
        keys = self.zkeys
        node_key = grid_line_key(line, cell[:, 2].astype(float), self.shape, 2)
        above = np.searchsorted(keys, 2.0 * line + 1.0) - np.searchsorted(keys, node_key, side="right")
        out = inbox & (above % 2 == 1)
        nb = np.flatnonzero(near)
        if len(nb):
            out[nb] = points_inside_closed(self.T, X[nb])
        return out
