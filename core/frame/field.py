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
conjugate gradients (:mod:`core.frame.solver`) to a stated relative residual.  f is then extended a
few layers beyond the domain (through S, into H) so that its interpolant is smooth across the
boundaries; the streamlines interpolate its gradient with quadratic B-splines (f itself: cubic),
see :class:`core.frame.streamlines.GradientField`.
"""

import os
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy import ndimage

from ..constants import BYTES_PER_GRID_NODE, MAX_GRID_BYTES_FRACTION, SOLVER_RTOL
from ..errors import InputError
from .solver import LaplaceSolver

__all__ = ["LaplaceField", "solve_field", "extend_grid", "available_memory", "grid_bytes"]

PAD = 4            # grid layers beyond S (extension + spline support)
MIRROR = 12        # layers mirrored above the base plane (spline filter edge effects decay 0.27^k)
EXTEND = 4         # layers of extrapolation beyond the domain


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
    return lo, np.array([n_xy[0], n_xy[1], nz]), nzd


def grid_bytes(X, h, radius):
    """Nodes of the field grid and the estimated bytes of a build (the guard of :func:`solve_field`).

    X : (n, 3) float, S's vertices in the base frame, mm; h : voxel size, mm; radius : r_H, mm
    """
    _, shape, _ = _grid_geometry(X, h, radius)
    nodes = int(np.prod(shape))
    return nodes, nodes * BYTES_PER_GRID_NODE


def _crossings(T, lo, h, shape, axis):
    """All crossings of grid lines parallel to ``axis`` with triangles T (m, 3, 3) (local mm).

    Returns sorted keys (2 * line + fraction along the line) and the crossing coordinates.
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
    key = 2.0 * line + (coord + 1.0) / (shape[axis] + 2.0)
    order = np.argsort(key)
    return key[order], coord[order], tri[order]


def _line_and_coord(idx, shape, axis):
    b, c = [a for a in range(3) if a != axis]
    return idx[:, b] * shape[c] + idx[:, c], idx[:, axis].astype(float)


def _frac_key(line, coord, shape, axis):
    return 2.0 * line + (coord + 1.0) / (shape[axis] + 2.0)


def solve_field(V, F, loop, frame, h, radius, rtol=SOLVER_RTOL, progress=None):
    """Solve Laplace's equation between S and H -> :class:`LaplaceField`.

    Parameters
    ----------
    V : (n, 3) float mm; F : (m, 3) int; loop : (b,) int boundary of S
    frame : :class:`core.frame.base.BaseFrame`; h : voxel size mm; radius : r_H mm
    progress : callable(fraction, message) or None (fractions 0..1 of this stage)
    """
    report = progress or (lambda f, m: None)
    X = frame.to_local(V)
    lo, shape, nzd = _grid_geometry(X, h, radius)
    nodes, need = grid_bytes(X, h, radius)
    avail = available_memory() * MAX_GRID_BYTES_FRACTION
    if need > avail:
        fit = h * (need / avail) ** (1 / 3)
        fit = np.ceil(fit * 20) / 20
        raise InputError(f"a {h:g} mm grid for this surface has {nodes / 1e6:.1f} M nodes and needs about "
                         f"{need / 2**30:.1f} GiB, more than the {avail / 2**30:.1f} GiB available; "
                         f"use voxel_size={fit:g} or larger")
    report(0.0, f"grid {shape[0]}x{shape[1]}x{shape[2]} at {h:g} mm")
    # close S with a fan over its boundary (the cap, a Neumann face)
    cap = np.stack([np.zeros((len(loop), 3)), X[loop], X[np.roll(loop, -1)]], axis=1)
    cap[:, 0] = X[loop].mean(axis=0) * np.array([1, 1, 0]) + np.array([0, 0, X[loop, 2].mean()])
    T = np.concatenate([X[F], cap])
    n_s = len(F)
    # inside test: parity of crossings above each node on its z line
    cross = [_crossings(T, lo, h, shape, a) for a in range(3)]
    is_s = [cr[2] < n_s for cr in cross]          # crossings of S itself (not of the cap)
    report(0.1, "inside test")
    I, J, K = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), np.arange(nzd), indexing="ij")
    zkey = cross[2][0]
    line = (I * shape[1] + J).ravel()
    key_node = _frac_key(line, K.ravel().astype(float), shape, 2)
    above = np.searchsorted(zkey, 2.0 * line + 1.0) - np.searchsorted(zkey, key_node, side="right")
    inside = np.zeros(shape, bool)
    inside[:, :, :nzd] = (above % 2 == 1).reshape(I.shape)
    grid_x = [lo[a] + h * np.arange(shape[a]) for a in range(3)]
    r2 = (grid_x[0][:, None, None] ** 2 + grid_x[1][None, :, None] ** 2 + grid_x[2][None, None, :] ** 2)
    in_ball = r2 < radius ** 2
    in_ball[:, :, nzd:] = False
    domain = inside & ~in_ball
    uid = -np.ones(shape, np.int64)
    idx = np.argwhere(domain)
    n = len(idx)
    if n == 0:
        raise InputError("no grid node lies between S and H: the surface is too small for this voxel "
                         "size or the hemisphere radius is too large")
    uid[tuple(idx.T)] = np.arange(n)
    rows, cols = [], []
    d_idx, d_w, d_ub = [], [], []
    g_q, g_p, g_p2, g_ok2, g_th, g_ub = [], [], [], [], [], []
    n_fallback = 0
    theta_min = 1e-6
    flat_p = np.ravel_multi_index(tuple(idx.T), shape)
    uid_flat = uid.reshape(-1)
    in_ball_flat = in_ball.reshape(-1)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    for a in range(3):
        for s in (-1, 1):
            valid = (idx[:, a] + s >= 0) & (idx[:, a] + s < (nzd if a == 2 else shape[a]))
            # (a == 2, s == 1 from the top layer: the mirror link through the base plane, no flux)
            qf = flat_p + s * strides[a]
            qid = np.where(valid, uid_flat[np.where(valid, qf, 0)], -1)
            inner = np.flatnonzero(qid >= 0)
            rows.append(inner)
            cols.append(qid[inner])
            bnd = np.flatnonzero(valid & (qid < 0))
            if not len(bnd):
                continue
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
            keys, coords, _ = cross[a]
            ln, cp = _line_and_coord(p, shape, a)
            kp = _frac_key(ln, cp, shape, a)
            if s > 0:
                j = np.searchsorted(keys, kp, side="right")
            else:
                j = np.searchsorted(keys, kp, side="left") - 1
            jc = j.clip(0, len(keys) - 1)
            same = (j >= 0) & (j < len(keys)) & (np.floor(keys[jc] / 2.0) == ln)
            tS = np.where(same, np.abs(coords[jc] - cp), np.inf)
            tS = np.where(tS <= 1.0, tS, np.inf)
            s_tag = is_s[a][jc]
            in_b = in_ball_flat[qf[bnd]]
            miss = ~np.isfinite(tS) & ~np.isfinite(tH)
            n_fallback += int(np.count_nonzero(miss & ~in_b))
            use_h = tH <= tS
            theta = np.where(use_h, tH, tS)
            theta = np.where(miss, 1.0, theta)
            dirichlet = use_h & np.isfinite(tH) | (~use_h & s_tag) | (miss & ~in_b)
            ub = np.where(use_h & np.isfinite(tH), 1.0, -1.0)
            theta = np.maximum(theta, theta_min)
            d_idx.append(bnd)
            d_w.append(np.where(dirichlet, 1.0 / theta, 0.0))
            d_ub.append(ub)
            # ghost data: the node beyond the boundary, its boundary value and distance, and the
            # second node inside along the same axis (to extrapolate through the boundary value)
            g_q.append(qf[bnd][dirichlet])
            g_p.append(flat_p[bnd][dirichlet])
            g_p2.append((flat_p[bnd] - s * strides[a])[dirichlet])
            g_ok2.append(((idx[bnd, a] - s >= 0) & (idx[bnd, a] - s < shape[a]))[dirichlet])
            g_th.append(theta[dirichlet])
            g_ub.append(ub[dirichlet])
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    di, dw, dub = np.concatenate(d_idx), np.concatenate(d_w), np.concatenate(d_ub)
    diag = np.bincount(r, minlength=n).astype(float) + np.bincount(di, weights=dw, minlength=n)
    rhs = np.bincount(di, weights=dw * dub, minlength=n)
    report(0.25, f"assembled {n} unknowns")
    off = sp.csr_matrix((np.full(len(r), -1.0), (r, c)), shape=(n, n))
    # drop pockets of the domain that touch no Dirichlet boundary (their solution is undefined)
    lab, ncomp = ndimage.label(domain)
    lab_u = lab[tuple(idx.T)]
    has_d = np.zeros(ncomp + 1, bool)
    has_d[lab_u[rhs != 0]] = True
    keep = has_d[lab_u]
    n_dropped = int(n - keep.sum())
    if n_dropped:
        sel = np.flatnonzero(keep)
        off = off[sel][:, sel]
        diag, rhs, idx = diag[sel], rhs[sel], idx[sel]
        domain[:] = False
        domain[tuple(idx.T)] = True
        n = len(sel)
    A = (off + sp.diags(diag)).tocsr()
    solver = LaplaceSolver(A, idx, rtol=rtol)

    def sub(f, m):
        return report(0.25 + 0.6 * f, m)

    x, sinfo = solver.solve(rhs, progress=sub if progress else None)
    report(0.85, "extending the field")
    f = np.full(shape, np.nan)
    f[tuple(idx.T)] = x
    known = domain.copy()
    _ghost_layer(f, known, *(np.concatenate(v) for v in (g_q, g_p, g_p2, g_ok2, g_th, g_ub)))
    f = extend_grid(f, known, nzd, layers=EXTEND - 1)
    info = dict(unknowns=n, grid_shape=tuple(int(v) for v in shape), iterations=sinfo.iterations,
                relative_residual=float(sinfo.relative_residual), solve_seconds=sinfo.solve_seconds,
                setup_seconds=sinfo.setup_seconds, fallback_links=n_fallback, dropped_pockets=n_dropped,
                rim_deviation=frame.rim_deviation)
    return LaplaceField(f=f, lo=lo, h=h, domain=domain, radius=radius, nzd=nzd, info=info)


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
    acc = np.bincount(q, weights=val, minlength=ff.size)
    cnt = np.bincount(q, minlength=ff.size)
    new = np.flatnonzero(cnt)
    ff[new] = acc[new] / cnt[new]
    kf[new] = True


def extend_grid(f, known, nzd, layers=EXTEND, mirror=MIRROR):
    """Extrapolate grid values beyond the ``known`` nodes, then mirror them above the base plane.

    Each pass gives every unknown node next to known ones the mean of the linear extrapolations
    (2 f1 - f2, or f1 where only one known neighbour lies on that axis) along the grid axes.
    Only the frontier is touched, so a pass costs in proportion to the boundary, not the grid.

    Parameters
    ----------
    f : (nx, ny, nz) float; known : (nx, ny, nz) bool
    nzd : int, layers below the base plane (the ``mirror`` layers above are images of them)
    """
    f = f.copy()
    shape = f.shape
    known = known.copy()
    known[:, :, nzd:] = False
    ff, kf = f.reshape(-1), known.reshape(-1)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    cross6 = ndimage.generate_binary_structure(3, 1)
    for _ in range(layers):
        front = ndimage.binary_dilation(known, cross6) & ~known
        front[:, :, nzd:] = False
        cand = np.flatnonzero(front)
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
        ff[cand[good]] = acc[good] / cnt[good]
        kf[cand[good]] = True
    # mirror above the base plane: layer nzd + k is the image of nzd - 1 - k
    if mirror:
        src = np.clip(nzd - 1 - np.arange(mirror), 0, None)     # (a grid shallower than the mirror: edge)
        f[:, :, nzd:nzd + mirror] = f[:, :, src]
    return f
