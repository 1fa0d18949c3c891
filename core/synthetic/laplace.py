"""Voxel Laplace systems with analytic boundaries: the solver's benchmark and test problems.

:func:`gibou_system` builds the 7-point Laplacian on a voxel grid for a domain between
ellipsoids, with sub-voxel Dirichlet boundaries after Gibou et al. (2002) (exact crossing
fractions along each grid link) and an optional zero-flux plane -- the same kind of system
the frame's field stage solves, with a known answer for concentric spheres.
"""

import numpy as np
import scipy.sparse as sp

from ..errors import ComputationError

__all__ = ["gibou_system"]

THETA_MIN = 1e-6   # crossing fractions are clipped here: diagonal <= ~1e6 / h^2


def gibou_system(h, outer, inners=(), plane_z=None, offset=(0.5, 0.5, 0.5), theta_min=THETA_MIN):
    """7-point Laplace system with sub-voxel Dirichlet boundaries on a voxel grid.

    Parameters
    ----------
    h : float
        Grid spacing, mm.
    outer : (center (3,), semi_axes (3,), value)
        The domain lies inside this ellipsoid; its surface carries ``u = value``.
    inners : sequence of (center, semi_axes, value)
        Ellipsoids cut out of the domain (Dirichlet ``u = value`` on their surface).
    plane_z : float or None
        If given, the domain is ``z < plane_z``; links across the plane are dropped (Neumann).
        Nodes beyond the plane are never Dirichlet values for nodes below it.
    offset : (3,) float
        Node ``(i, j, k)`` lies at ``h * ((i, j, k) + offset)``.

    Returns
    -------
    A : (n, n) scipy.sparse.csr_matrix, float64, SPD, units 1/mm^2
    b : (n,) float64
    grid_index : (n, 3) int64
    points : (n, 3) float64, mm
    """
    c0, a0, _ = outer
    c0 = np.asarray(c0, float)
    a0 = np.asarray(a0, float)
    off = np.asarray(offset, float)
    lo = np.floor((c0 - a0) / h - off).astype(np.int64) - 1
    hi = np.ceil((c0 + a0) / h - off).astype(np.int64) + 1
    axes = [np.arange(lo[d], hi[d] + 1) for d in range(3)]
    shape = tuple(len(ax) for ax in axes)
    coords = [h * (ax + off[d]) for d, ax in enumerate(axes)]
    X, Y, Z = np.meshgrid(*coords, indexing="ij")
    P = np.stack([X, Y, Z], axis=-1)

    surfaces = [(np.asarray(c, float), np.asarray(a, float), float(v), True) for c, a, v in [outer]]
    surfaces += [(np.asarray(c, float), np.asarray(a, float), float(v), False) for c, a, v in inners]

    def level(c, a):
        return np.sum(((P - c) / a) ** 2, axis=-1) - 1.0

    ok_surf = np.ones(shape, bool)
    for c, a, _, is_outer in surfaces:
        g = level(c, a)
        ok_surf &= (g < 0) if is_outer else (g > 0)
    beyond = np.zeros(shape, bool) if plane_z is None else (Z >= plane_z)
    inside = ok_surf & ~beyond
    ids = -np.ones(shape, np.int64)
    n = int(inside.sum())
    ids[inside] = np.arange(n)
    grid_index = np.argwhere(inside).astype(np.int64) + lo
    points = P[inside]

    rows, cols = [], []
    diag = np.zeros(n)
    b = np.zeros(n)
    for d in range(3):
        for s in (-1, 1):
            src = [slice(None)] * 3
            dst = [slice(None)] * 3
            if s == 1:
                src[d], dst[d] = slice(0, -1), slice(1, None)
            else:
                src[d], dst[d] = slice(1, None), slice(0, -1)
            src, dst = tuple(src), tuple(dst)
            p_in = inside[src]
            q_in = inside[dst]
            i_p = ids[src]
            i_q = ids[dst]
            link = p_in & q_in
            rows.append(i_p[link])
            cols.append(i_q[link])
            diag[i_p[link]] += 1.0 / h ** 2
            cross = p_in & ~q_in & ~beyond[dst]      # beyond the plane: Neumann, link dropped
            ip = i_p[cross]
            pp = P[src][cross]
            theta = np.full(ip.size, np.inf)
            ub = np.zeros(ip.size)
            qq = P[dst][cross]
            for c, a, v, is_outer in surfaces:
                gq = np.sum(((qq - c) / a) ** 2, axis=-1) - 1.0
                viol = (gq >= 0) if is_outer else (gq <= 0)
                w = 1.0 - np.sum(np.delete((pp - c) / a, d, axis=1) ** 2, axis=1)
                root = a[d] * np.sqrt(np.maximum(w, 0.0))
                t1 = (c[d] - root - pp[:, d]) / (s * h)
                t2 = (c[d] + root - pp[:, d]) / (s * h)
                t1 = np.where(t1 > 0, t1, np.inf)
                t2 = np.where(t2 > 0, t2, np.inf)
                t = np.minimum(t1, t2)
                t = np.where(viol & (w >= 0), t, np.inf)
                better = t < theta
                theta[better] = t[better]
                ub[better] = v
            if not np.all(np.isfinite(theta)):
                raise ComputationError("a boundary link has no crossing fraction: the ellipsoids "
                                       "are too small for this grid spacing; use a smaller h")
            theta = np.clip(theta, theta_min, 1.0)
            np.add.at(diag, ip, 1.0 / (theta * h ** 2))
            np.add.at(b, ip, ub / (theta * h ** 2))
    r = np.concatenate(rows)
    cidx = np.concatenate(cols)
    A = sp.csr_matrix((np.full(r.size, -1.0 / h ** 2), (r, cidx)), shape=(n, n))
    A = (A + sp.diags(diag)).tocsr()
    A.sort_indices()
    return A, b, grid_index, points
