"""Small vectorized geometric kernels shared by the pipeline stages.

Every function works on whole arrays at once: no Python loop over points.
"""

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["cross_rows", "face_normals", "face_areas", "vertex_normals", "corner_angles",
           "triangle_angles", "triangle_min_angles", "signed_areas_2d", "barycentric_2d",
           "TriangleLocator2D", "segment_triangle_intersections", "TriangleIndex3D",
           "closest_points_on_triangles", "points_inside_closed"]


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


# --- planar triangulations ---------------------------------------------------------------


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
        self.nb = max(1, int(np.sqrt(m / 2.0)))                   # ~2 triangles per bucket side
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
        order = np.lexsort((score, q))              # last entry of each q is its best score
        last = np.ones(len(order), bool)
        last[:-1] = q[order][1:] != q[order][:-1]
        sel = order[last]
        best[q[sel]] = score[sel]
        tri[q[sel]] = cand[sel]
        tri[best < -tol] = -1
        bary = np.full((k, 3), np.nan)
        hit = tri >= 0
        tv = self.uv[self.F[tri[hit]]]
        bary[hit] = barycentric_2d(p[hit], tv[:, 0], tv[:, 1], tv[:, 2])
        return tri, bary


class TriangleIndex3D:
    """Spatial index of the triangles of a 3-D mesh (centroids in a k-d tree).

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
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        tv = p0 - tri[:, 0]
        u = np.einsum("ij,ij->i", tv, pv) * inv
        qv = np.cross(tv, e1)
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
