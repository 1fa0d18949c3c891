"""Laplace's equation between S and the hemisphere H on a voxel grid (paper §2.4, eqs. 3-5).

The grid lives in the *base frame* of S: origin at the centroid of the boundary loop, z along
the normal of the base plane pointing out of the cavity, so the cavity is z < 0.  Node layers
sit at z = -(k + 1/2) h, so the base plane lies exactly midway between the top layer and its
mirror image: the zero-flux (Neumann) condition through the basal opening is exact (the mirror
link carries no flux), and f is extended above the plane by reflection.

f = -1 on S, f = +1 on H (radius r_H, centred at the origin, z <= 0).  Dirichlet boundaries are
treated at sub-voxel precision with the symmetric second-order scheme of Gibou et al. (2002),
using the exact crossing distances of each grid link with the triangles of S (ray casting along
the three grid axes) and with the sphere of H.  The system is solved by multigrid-preconditioned
conjugate gradients (:mod:`core.frame.solver`) to a stated relative residual.  f is then
extended a few layers beyond the domain (through S, into H) so that its interpolant is smooth
across the boundaries: the streamlines' B-splines (:mod:`core.frame.streamlines`) take f's node
values as cubic and its gradient's node samples as quadratic coefficients.
"""

import os
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy import ndimage

from ..common.geometry import grid_line_crossings, grid_line_key
from ..constants import (
    BUILD_FIXED_BYTES,
    BYTES_PER_GRID_NODE,
    BYTES_PER_UNKNOWN,
    FIELD_EXTEND as EXTEND,
    FIELD_MIRROR as MIRROR,
    FIELD_PAD as PAD,
    MAX_GRID_BYTES_FRACTION,
    SOLVER_RTOL,
)
from ..errors import InputError
from ..mesh.prepare import check_heart_size
from .openings import fan_caps
from .solver import LaplaceSolver

__all__ = ["LaplaceField", "solve_field", "extend_grid", "available_memory", "estimate_build_bytes",
           "estimate_unknowns", "check_grid_memory", "grid_bytes"]


def available_memory():
    """Bytes of memory available to this process (best effort, all platforms)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 8 * 1024 ** 3


@dataclass
class LaplaceField:
    """The solved field on its grid, in the base frame.

    Attributes
    ----------
    f : (nx, ny, nz) float64, the extended solution (NaN beyond the extension)
    lo : (3,) float, local coordinates of node (0, 0, 0), mm; h : float voxel size, mm
    domain : (nx, ny, nz) bool, nodes where Laplace's equation was solved
    radius : float, r_H mm; info : dict of numbers for the report
    """
    f: np.ndarray
    lo: np.ndarray
    h: float
    domain: np.ndarray
    radius: float
    nzd: int
    info: dict


@dataclass
class _Grid:
    """The voxel grid: node (0, 0, 0) at ``lo``, spacing ``h``, ``shape`` nodes, of which the
    first ``nzd`` z layers lie below the base plane (the rest are their mirror images)."""
    lo: np.ndarray
    shape: np.ndarray
    nzd: int
    h: float

    @property
    def nodes(self):
        return int(np.prod(self.shape))


def _grid_geometry(X, h, radius):
    lo_xy = X[:, :2].min(axis=0) - PAD * h
    hi_xy = X[:, :2].max(axis=0) + PAD * h
    lo_xy = np.minimum(lo_xy, -radius - PAD * h)
    hi_xy = np.maximum(hi_xy, radius + PAD * h)
    n_xy = np.ceil((hi_xy - lo_xy) / h).astype(int) + 1
    # tiny irrational shift: no node on a vertex/edge of S, no tie in the ray casting
    lo_xy = lo_xy + h * np.array([1.23456789e-4 * np.sqrt(2), 0.98765432e-4 * np.sqrt(3)])
    nzd = int(np.ceil(max(-X[:, 2].min(), radius) / h + PAD))
    nz = nzd + MIRROR
    lo = np.array([lo_xy[0], lo_xy[1], -(nzd - 0.5) * h])
    return _Grid(lo=lo, shape=np.array([n_xy[0], n_xy[1], nz]), nzd=nzd, h=h)


def layers_below_base(lo, h):
    """Number of grid z layers below the base plane, from the grid origin (node layers sit at
    z = -(k + 1/2) h)."""
    return int(round(0.5 - float(lo[2]) / float(h)))


def _line_and_coord(idx, shape, axis):
    b, c = [a for a in range(3) if a != axis]
    return idx[:, b] * shape[c] + idx[:, c], idx[:, axis].astype(float)


def estimate_build_bytes(nodes, unknowns):
    """Peak memory of a frame build, bytes (the memory guard's estimate).

    Two phases peak: the assembly and multigrid setup (per unknown: matrix, hierarchy, link
    lists; per grid node: the domain mask) and the gradient interpolant (per grid node: f, its
    spline coefficients and their float32 copies).  Measured on the real LV within 20 % of the
    peak at 0.8 and 0.6 mm (tests/core/frame/test_memory.py: traced 0.99-1.00, resident 0.91-1.09).

    Parameters
    ----------
    nodes : int, grid nodes; unknowns : int (or estimate), nodes between S and H
    """
    solve = 2 * int(nodes) + BYTES_PER_UNKNOWN * int(unknowns)
    interpolant = BYTES_PER_GRID_NODE * int(nodes)
    return max(solve, interpolant) + BUILD_FIXED_BYTES


def estimate_unknowns(T, h, radius):
    """Nodes between the closed surface T (m, 3, 3) and H's half ball: their volumes / h^3."""
    a, b, c = T[:, 0], T[:, 1], T[:, 2]
    vol = abs(float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum())) / 6.0
    return max(vol - 2.0 / 3.0 * np.pi * radius ** 3, 0.0) / h ** 3


def grid_bytes(X, h, radius, F=None, loop=None):
    """Nodes of the field grid and the memory guard's estimate of a build's peak, bytes, before
    building (e.g. to plan a cohort).  X : (n, 3) S's vertices in the base frame, mm; with F
    (m, 3) and its boundary ``loop`` the unknowns come from the enclosed volume, without them
    from the fraction 0.45 of the grid (the real LV: 0.32-0.42)."""
    grid = _grid_geometry(np.asarray(X, float), h, radius)
    if F is None:
        unknowns = 0.45 * grid.nodes
    else:
        unknowns = estimate_unknowns(_closed_surface(np.asarray(X, float), F, loop)[0], h, radius)
    return grid.nodes, estimate_build_bytes(grid.nodes, unknowns)


def check_grid_memory(nodes, unknowns, h):
    """Refuse a grid that would not fit in memory, naming a voxel size that would."""
    need = estimate_build_bytes(nodes, unknowns)
    avail = available_memory() * MAX_GRID_BYTES_FRACTION
    if need > avail:
        fit = h * (need / avail) ** (1 / 3)
        fit = np.ceil(fit * 20) / 20
        raise InputError(f"a {h:g} mm grid for this surface has {nodes / 1e6:.1f} M nodes "
                         f"({unknowns / 1e6:.1f} M unknowns) and needs about {need / 2**30:.1f} GiB, more "
                         f"than the {avail / 2**30:.1f} GiB available; use voxel_size={fit:g} or larger")
    return need


def solve_field(V, F, loop, frame, h, radius, rtol=SOLVER_RTOL, progress=None, openings=()):
    """Solve Laplace's equation between S and H -> :class:`LaplaceField`.

    Parameters
    ----------
    V : (n, 3) float mm; F : (m, 3) int; loop : (b,) int boundary of S
    frame : :class:`core.frame.base.BaseFrame`; h : voxel size mm; radius : r_H mm
    progress : callable(fraction, message) or None (fractions 0..1 of this stage)
    openings : list of (k,) int, inner openings of S: closed by zero-flux caps like the base
    """
    report = progress or (lambda f, m: None)
    X = frame.to_local(V)
    grid = _grid_geometry(X, h, radius)
    T, is_dirichlet = _closed_surface(X, F, loop, openings)
    try:
        need = check_grid_memory(grid.nodes, estimate_unknowns(T, h, radius), h)
    except InputError:
        check_heart_size(V, "S")              # a surface in the wrong unit: say so, not the voxel size
        raise
    shape = grid.shape
    report(0.0, f"grid {shape[0]}x{shape[1]}x{shape[2]} at {h:g} mm")
    cross = [grid_line_crossings(T, grid.lo, h, shape, a) for a in range(3)]
    report(0.1, "inside test")
    domain = _inside_nodes(grid, cross[2])
    in_ball = _ball_nodes(grid, radius)
    domain &= ~in_ball
    system = _assemble(grid, domain, in_ball, cross, is_dirichlet, radius)
    del in_ball
    report(0.25, f"assembled {system.n} unknowns")
    n_dropped = _drop_pockets(system, domain)
    solver = LaplaceSolver(system.A, system.idx, rtol=rtol)
    system.A = None

    def sub(f, m):
        return report(0.25 + 0.6 * f, m)

    x, sinfo = solver.solve(system.rhs, progress=sub if progress else None)
    del solver
    report(0.85, "extending the field")
    f = _extended_solution(grid, system, x, domain)
    info = dict(unknowns=system.n, grid_shape=tuple(int(v) for v in shape), iterations=sinfo.iterations,
                relative_residual=float(sinfo.relative_residual), solve_seconds=sinfo.solve_seconds,
                setup_seconds=sinfo.setup_seconds, fallback_links=system.n_fallback,
                dropped_pockets=n_dropped, rim_deviation=frame.rim_deviation, memory_estimate=need)
    return LaplaceField(f=f, lo=grid.lo, h=h, domain=domain, radius=radius, nzd=grid.nzd, info=info)


def _closed_surface(X, F, loop, openings=()):
    """S closed by a fan over its boundary (the cap, a zero-flux face) and over each inner
    opening -> (T (m, 3, 3) local mm, is_dirichlet (m,) bool: True for the triangles of S, where
    f = -1)."""
    cap = np.stack([np.zeros((len(loop), 3)), X[loop], X[np.roll(loop, -1)]], axis=1)
    cap[:, 0] = X[loop].mean(axis=0) * np.array([1, 1, 0]) + np.array([0, 0, X[loop, 2].mean()])
    T = np.concatenate([X[F], cap, fan_caps(X, openings)])
    return T, np.arange(len(T)) < len(F)


def _inside_nodes(grid, zcross):
    """(nx, ny, nz) bool: nodes below the base plane inside the closed surface, by the parity of
    the crossings above each node on its z line (one byte per node: suffix XOR of toggles)."""
    nx, ny, nz = (int(v) for v in grid.shape)
    nzd = grid.nzd
    keys, coords, _ = zcross
    line = np.floor(keys / 2.0).astype(np.int64)
    # a crossing at coordinate c lies above the nodes k <= floor(c) (c is never an integer)
    top = np.floor(coords).astype(np.int64)
    use = top >= 0
    cell = line[use] * nzd + np.minimum(top[use], nzd - 1)
    cell, count = np.unique(cell, return_counts=True)
    toggle = np.zeros((nx, ny, nzd), np.uint8)
    toggle.reshape(-1)[cell[count % 2 == 1]] = 1
    inside = np.zeros((nx, ny, nz), bool)
    inside[:, :, :nzd] = np.bitwise_xor.accumulate(toggle[:, :, ::-1], axis=2)[:, :, ::-1].view(bool)
    return inside


def _ball_nodes(grid, radius):
    """(nx, ny, nz) bool: nodes inside H's ball, below the base plane (evaluated in its box only)."""
    lo, h, shape = grid.lo, grid.h, grid.shape
    in_ball = np.zeros(tuple(int(v) for v in shape), bool)
    i0 = np.clip(np.floor((-radius - lo) / h).astype(int) - 1, 0, shape)
    i1 = np.clip(np.ceil((radius - lo) / h).astype(int) + 2, 0, shape)
    i1[2] = min(i1[2], grid.nzd)
    gx = [lo[a] + h * np.arange(shape[a])[i0[a]:i1[a]] for a in range(3)]
    r2 = gx[0][:, None, None] ** 2 + gx[1][None, :, None] ** 2 + gx[2][None, None, :] ** 2
    in_ball[i0[0]:i1[0], i0[1]:i1[1], i0[2]:i1[2]] = r2 < radius ** 2
    return in_ball


@dataclass
class _System:
    """The assembled linear system: matrix (CSR), right-hand side, the grid index of each unknown,
    the ghost-layer data of the Dirichlet links and the number of fallback links."""
    A: sp.csr_matrix
    rhs: np.ndarray
    idx: np.ndarray
    ghosts: tuple
    n_fallback: int

    @property
    def n(self):
        return len(self.idx)


def _assemble(grid, domain, in_ball, cross, is_dirichlet, radius):
    """Gibou's symmetric 7-point system on the domain nodes -> :class:`_System`."""
    shape, nzd = grid.shape, grid.nzd
    idx = np.argwhere(domain)
    n = len(idx)
    if n == 0:
        raise InputError("no grid node lies between S and H: the surface is too small for this voxel "
                         "size or the hemisphere radius is too large")
    uid = np.full(tuple(int(v) for v in shape), -1, np.int32 if n < 2**31 - 1 else np.int64)
    uid[tuple(idx.T)] = np.arange(n)
    flat_p = np.ravel_multi_index(tuple(idx.T), shape)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    links, dirichlet_links, ghosts = {}, [], []
    n_fallback = 0
    for a in range(3):
        for s in (-1, 1):
            valid = (idx[:, a] + s >= 0) & (idx[:, a] + s < (nzd if a == 2 else shape[a]))
            # (a == 2, s == 1 from the top layer: the mirror link through the base plane, no flux)
            qf = flat_p + s * strides[a]
            qid = np.where(valid, uid.reshape(-1)[np.where(valid, qf, 0)], -1)
            inner = np.flatnonzero(qid >= 0)
            links[a, s] = (inner.astype(uid.dtype), qid[inner])
            bnd = np.flatnonzero(valid & (qid < 0))
            del valid, qid, inner
            if len(bnd):
                d, g, nf = _boundary_links(grid, idx, flat_p, bnd, qf[bnd], a, s, cross[a], is_dirichlet,
                                           in_ball, radius)
                dirichlet_links.append(d)
                ghosts.append(g)
                n_fallback += nf
    del uid, flat_p
    di, dw, dub = (np.concatenate(v) for v in zip(*dirichlet_links))
    degree = sum(np.bincount(r, minlength=n) for r, _ in links.values())
    diag = degree.astype(float) + np.bincount(di, weights=dw, minlength=n)
    rhs = np.bincount(di, weights=dw * dub, minlength=n)
    A = _csr_7point(n, links, diag, degree)
    ghosts = tuple(np.concatenate(v) for v in zip(*ghosts))
    return _System(A=A, rhs=rhs, idx=idx, ghosts=ghosts, n_fallback=n_fallback)


def _csr_7point(n, links, diag, degree, chunk=1 << 20):
    """The matrix -1 on every link, ``diag`` on the diagonal, written straight into CSR arrays
    (int32 indices where they fit; no COO copy).  The links come in the order -x, -y, -z,
    diagonal, +z, +y, +x, which is the column order within each row: a block of rows at a time,
    each row's seven candidate columns go into one (rows, 7) table whose present entries, read
    row by row, are the block's indices, sorted (one scatter per link instead of four)."""
    nnz = int(degree.sum()) + n
    itype = np.int32 if nnz < 2**31 - 1 else np.int64
    indptr = np.zeros(n + 1, itype)
    np.cumsum(degree + 1, out=indptr[1:])
    indices = np.empty(nnz, itype)
    data = np.empty(nnz)
    order = ((0, -1), (1, -1), (2, -1), None, (2, 1), (1, 1), (0, 1))
    parts = [None if p is None else links.pop(p) for p in order]
    table = np.empty((min(n, chunk), 7), itype)          # reused: no fresh pages per block
    for r0 in range(0, n, chunk):
        r1 = min(n, r0 + chunk)
        cols = table[:r1 - r0]
        cols.fill(-1)
        for j, part in enumerate(parts):
            if part is None:
                cols[:, j] = np.arange(r0, r1, dtype=itype)
            else:
                rows, cc = part                           # rows ascending
                a, b = np.searchsorted(rows, np.array((r0, r1), rows.dtype))   # (same dtype: no copy)
                cols[rows[a:b] - r0, j] = cc[a:b]
        present = cols >= 0
        i0, i1 = indptr[r0], indptr[r1]
        indices[i0:i1] = cols[present]
        seg = data[i0:i1]
        seg.fill(-1.0)
        seg[indptr[r0:r1] - i0 + np.count_nonzero(present[:, :3], axis=1)] = diag[r0:r1]   # after -x -y -z
    A = sp.csr_matrix((data, indices, indptr), shape=(n, n))
    A.has_sorted_indices = True
    return A


def _boundary_links(grid, idx, flat_p, bnd, qf, a, s, cross_a, is_dirichlet, in_ball, radius, theta_min=1e-6):
    """Links p -> q (along axis ``a``, direction ``s``) from a domain node to a node outside it:
    where they cross S or H (the nearer), the Dirichlet weight 1/theta and value, and the data
    of the ghost layer beyond.  Returns ((rows, weights, values), ghosts, fallback links)."""
    lo, h, shape = grid.lo, grid.h, grid.shape
    p = idx[bnd]
    P0 = lo + h * p
    # sphere crossing along the link (analytic)
    bq = 2 * P0[:, a] * (s * h)
    cq = (P0 ** 2).sum(1) - radius ** 2
    disc = bq ** 2 - 4 * h * h * cq
    with np.errstate(invalid="ignore"):
        tH = (-bq - np.sqrt(disc)) / (2 * h * h)
    tH = np.where((disc >= 0) & (tH >= 0) & (tH <= 1), tH, np.inf)
    # S / cap crossing along the link (ray casting keys)
    keys, coords, tri = cross_a
    ln, cp = _line_and_coord(p, shape, a)
    kp = grid_line_key(ln, cp, shape, a)
    if s > 0:
        j = np.searchsorted(keys, kp, side="right")
    else:
        j = np.searchsorted(keys, kp, side="left") - 1
    jc = j.clip(0, len(keys) - 1)
    same = (j >= 0) & (j < len(keys)) & (np.floor(keys[jc] / 2.0) == ln)
    tS = np.where(same, np.abs(coords[jc] - cp), np.inf)
    tS = np.where(tS <= 1.0, tS, np.inf)
    s_tag = is_dirichlet[tri[jc]]
    in_b = in_ball.reshape(-1)[qf]
    miss = ~np.isfinite(tS) & ~np.isfinite(tH)
    n_fallback = int(np.count_nonzero(miss & ~in_b))
    use_h = tH <= tS
    theta = np.where(use_h, tH, tS)
    theta = np.where(miss, 1.0, theta)
    dirichlet = use_h & np.isfinite(tH) | (~use_h & s_tag) | (miss & ~in_b)
    ub = np.where(use_h & np.isfinite(tH), 1.0, -1.0)
    theta = np.maximum(theta, theta_min)
    links = (bnd, np.where(dirichlet, 1.0 / theta, 0.0), ub)
    # ghost data: the node beyond the boundary, its boundary value and distance, and the
    # second node inside along the same axis (to extrapolate through the boundary value)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    ghosts = (qf[dirichlet], flat_p[bnd][dirichlet], (flat_p[bnd] - s * strides[a])[dirichlet],
              ((idx[bnd, a] - s >= 0) & (idx[bnd, a] - s < shape[a]))[dirichlet], theta[dirichlet],
              ub[dirichlet])
    return links, ghosts, n_fallback


def _drop_pockets(system, domain):
    """Drop pockets of the domain that touch no Dirichlet boundary (their solution is undefined);
    updates ``system`` and ``domain`` in place, returns the number of nodes dropped."""
    lab, ncomp = ndimage.label(domain)
    lab_u = lab[tuple(system.idx.T)]
    del lab
    has_d = np.zeros(ncomp + 1, bool)
    has_d[lab_u[system.rhs != 0]] = True
    keep = has_d[lab_u]
    n_dropped = int(system.n - keep.sum())
    if n_dropped:
        sel = np.flatnonzero(keep)
        system.A = system.A[sel][:, sel]
        system.rhs, system.idx = system.rhs[sel], system.idx[sel]
        domain[:] = False
        domain[tuple(system.idx.T)] = True
    return n_dropped


def _extended_solution(grid, system, x, domain):
    """f on the whole grid: the solution on the domain, the ghost layer through the exact boundary
    values, then linear extrapolation a few layers further and the mirror image above the base."""
    f = np.full(tuple(int(v) for v in grid.shape), np.nan)
    f[tuple(system.idx.T)] = x
    known = domain.copy()
    _ghost_layer(f, known, *system.ghosts)
    return extend_grid(f, known, grid.nzd, layers=EXTEND - 1, copy=False)


def _ghost_layer(f, known, q, p, p2, ok2, theta, ub):
    """First layer beyond the Dirichlet boundaries, through the exact boundary values.

    For a link p -> q crossing the boundary at distance theta (voxels) with value u_b, the line
    through the second node p2 inside and the boundary point gives
    u_q = u_b + (u_b - u_p2) (1 - theta) / (1 + theta); where p2 is not in the domain, the line
    through p: u_q = u_p + (u_b - u_p) / theta (only for theta >= 1/4, else the node is skipped).
    Each node takes the mean over its links.  Updates ``f`` and ``known`` in place.
    """
    ff, kf = f.reshape(-1), known.reshape(-1)
    use2 = ok2 & kf[np.where(ok2, p2, 0)]
    val = np.where(use2, ub + (ub - ff[np.where(use2, p2, 0)]) * (1 - theta) / (1 + theta),
                   ff[p] + (ub - ff[p]) / np.maximum(theta, 1e-12))
    good = (use2 | (theta >= 0.25)) & ~kf[q]
    q, val = q[good], val[good]
    new, inv = np.unique(q, return_inverse=True)          # per ghost node, not per grid node
    ff[new] = np.bincount(inv, weights=val) / np.bincount(inv)
    kf[new] = True


def extend_grid(f, known, nzd, layers=EXTEND, mirror=MIRROR, copy=True):
    """Extrapolate grid values beyond the ``known`` nodes, then mirror them above the base plane.

    Each pass gives every unknown node next to known ones the mean of the linear extrapolations
    (2 f1 - f2, or f1 where only one known neighbour lies on that axis) along the grid axes.
    Only the frontier is touched (the next one is the unknown neighbours of the nodes just
    extended), so a pass costs in proportion to the boundary, not the grid.

    Parameters
    ----------
    f : (nx, ny, nz) float; known : (nx, ny, nz) bool
    nzd : int, layers below the base plane (the ``mirror`` layers above are images of them)
    """
    if copy:
        f, known = f.copy(), known.copy()
    shape = f.shape
    known[:, :, nzd:] = False
    ff, kf = f.reshape(-1), known.reshape(-1)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    front = ndimage.binary_dilation(known, ndimage.generate_binary_structure(3, 1)) & ~known
    front[:, :, nzd:] = False
    cand = np.flatnonzero(front)
    del front
    for _ in range(layers):
        if not len(cand):
            break
        ijk = np.stack(np.unravel_index(cand, shape), axis=1)
        acc = np.zeros(len(cand))
        cnt = np.zeros(len(cand))
        for a in range(3):
            lim = nzd if a == 2 else shape[a]
            for s in (1, -1):
                ok1 = (ijk[:, a] - s >= 0) & (ijk[:, a] - s < lim)
                ok2 = (ijk[:, a] - 2 * s >= 0) & (ijk[:, a] - 2 * s < lim)
                n1 = np.where(ok1, cand - s * strides[a], 0)
                n2 = np.where(ok2, cand - 2 * s * strides[a], 0)
                k1 = ok1 & kf[n1]
                k2 = k1 & ok2 & kf[n2]
                acc += np.where(k2, 2 * ff[n1] - ff[n2], np.where(k1, ff[n1], 0.0))
                cnt += k1
        good = cnt > 0
        new, ijk = cand[good], ijk[good]
        ff[new] = acc[good] / cnt[good]
        kf[new] = True
        nxt = []
        for a in range(3):
            lim = nzd if a == 2 else shape[a]
            for s in (1, -1):
                nb = new[(ijk[:, a] + s >= 0) & (ijk[:, a] + s < lim)] + s * strides[a]
                nxt.append(nb[~kf[nb]])
        cand = np.unique(np.concatenate(nxt))
    # mirror above the base plane: layer nzd + k is the image of nzd - 1 - k
    if mirror:
        src = np.clip(nzd - 1 - np.arange(mirror), 0, None)     # (a grid shallower than the mirror: edge)
        f[:, :, nzd:nzd + mirror] = f[:, :, src]
    return f
