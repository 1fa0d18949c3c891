"""Normalised depth d (paper eq. 10): arc lengths along the streamline to S and to H.

d = l_S / (l_S + l_H).  l_S is traced for every point (it also gives the hit point on S).
l_H, the arc length from a point to H, is a smooth function of position, so it is computed once
per frame on a coarse grid (spacing ~2.5 mm, an odd multiple of the voxel so that it shares the
base-plane mirror symmetry) and interpolated with cubic B-splines: every node follows its
streamline for a short arc length towards H, and

    L1(node) = arc length travelled + L1(foot of the trace)

is iterated to convergence (semi-Lagrangian), exact where the trace reaches H.  The forward map
then traces only towards S, and the inverse map stops exactly where s / (s + L1(x)) = d on
the same interpolant, so forward and inverse are consistent by construction.
"""

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..constants import FIELD_EXTEND as EXTEND, L1_COARSE_SPACING as COARSE_SPACING, L1_TOL
from ..errors import ComputationError
from .field import extend_grid, layers_below_base
from .streamlines import STOP_H, STOP_LENGTH, spline_values, trace

__all__ = ["ArcLengthField", "arc_length_to_h"]


@dataclass
class ArcLengthField:
    """L1 (arc length to H, mm) in the base frame: |x| - r_H plus a cubic B-spline of the rest.

    Near H streamlines are radial, so the excess R = L1 - (|x| - r_H) is small and smooth and
    vanishes on H: interpolating R instead of L1 keeps L1 exact at the hemisphere.
    """
    values: np.ndarray      # (nx, ny, nz) node values of R, mm
    lo: np.ndarray          # (3,) position of node (0,0,0), mm
    h: float                # spacing, mm
    info: dict
    radius: float = 5.0     # r_H, mm

    def __post_init__(self):
        self.coef = ndimage.spline_filter(self.values, order=3, mode="nearest")

    def value(self, X):
        """L1 at local points X (k, 3) -> (k,) mm."""
        X = np.asarray(X, float)
        idx = np.empty((3, len(X)))                  # C-contiguous, as map_coordinates reads it
        np.subtract(X.T, self.lo[:, None], out=idx)
        idx /= self.h
        return spline_values(self.coef, idx, 3) + np.linalg.norm(X, axis=1) - self.radius


def arc_length_to_h(field, radius, progress=None):
    """Compute L1 on a coarse grid -> :class:`ArcLengthField`.

    Parameters
    ----------
    field : :class:`core.frame.SolvedField` (its ``values`` extended f with NaN where undefined,
        ``lo``, ``voxel_size`` and ``gradient``)
    radius : r_H, mm
    """
    gfield, f, lo, h = field.gradient, field.values, np.asarray(field.lo, float), float(field.voxel_size)
    nzd = layers_below_base(lo, h)
    s = max(1, int(np.ceil(COARSE_SPACING / h)))
    s += (s + 1) % 2                                   # odd: coarse layers at -(K + 1/2) s h
    H = s * h
    nx, ny = (f.shape[0] - 1) // s + 1, (f.shape[1] - 1) // s + 1
    kz = np.arange(nzd - 1 - (s - 1) // 2, -1, -s)[::-1]         # fine z index of coarse layers
    nzc = len(kz)
    mirror = 10
    # nodes at most one layer beyond the domain: a trace from one reads f's nodes up to 2.5
    # voxels away (the splines' local supports), all of them within the extension, whose
    # outer layers border the far fill (a node there may trace away from H, and the iteration
    # would not converge)
    fin = ndimage.binary_erosion(np.isfinite(f), ndimage.generate_binary_structure(3, 1),
                                 iterations=EXTEND - 1, border_value=1)
    known_f = fin[::s, ::s][:, :, kz]
    del fin
    lo_c = np.array([lo[0], lo[1], lo[2] + kz[0] * h])
    gx = [lo_c[a] + H * np.arange(n) for a, n in enumerate((nx, ny, nzc + mirror))]
    X = np.stack(np.meshgrid(*gx, indexing="ij"), axis=-1)
    r = np.linalg.norm(X, axis=-1)
    shape = (nx, ny, nzc + mirror)
    known = np.zeros(shape, bool)
    known[:, :, :nzc] = known_f
    in_ball = (r < radius)
    in_ball[:, :, nzc:] = False
    R = np.zeros(shape)                                # excess over |x| - r_H; 0 inside H
    nodes = np.argwhere(known & ~in_ball)
    P = X[tuple(nodes.T)]
    step = 2.0 * H
    res = trace(gfield, P, +1, radius=radius, max_length=np.full(len(P), step))
    fixed = res.stop == STOP_H
    free = res.stop == STOP_LENGTH
    stalled = ~(fixed | free)
    R[tuple(nodes[fixed].T)] = res.length[fixed] - (r[tuple(nodes[fixed].T)] - radius)
    foot = res.point[free]
    fn = tuple(nodes[free].T)
    base_known = known | in_ball

    def step_map(values):
        """One semi-Lagrangian sweep: L1 at each free node from L1 at its foot."""
        R[fn] = values
        Rg = extend_grid(np.where(base_known, R, np.nan), base_known, nzc, layers=4, mirror=mirror)
        Rg = np.where(np.isfinite(Rg), Rg, 0.0)
        coef = ndimage.spline_filter(Rg, order=3, mode="nearest")
        l_foot = spline_values(coef, ((foot - lo_c) / H).T, 3) + np.linalg.norm(foot, axis=1) - radius
        return step + l_foot - r_free

    # fixed-point iteration with Anderson acceleration (depth 6)
    r_free = r[fn] - radius
    x = R[fn].copy()
    xs, gs = [], []
    change = np.inf
    it = 0
    for it in range(1, 300):
        tx = step_map(x)
        g = tx - x
        change = float(np.abs(g).max()) if len(g) else 0.0
        if progress is not None:
            progress(min(it / 30.0, 0.99), f"arc lengths to H: iteration {it}, change {change:.1e} mm")
        if change <= L1_TOL:
            x = tx
            break
        xs.append(x)
        gs.append(g)
        xs, gs = xs[-7:], gs[-7:]
        if len(gs) > 1:
            dG = np.stack([gs[k + 1] - gs[k] for k in range(len(gs) - 1)], axis=1)
            dX = np.stack([xs[k + 1] - xs[k] for k in range(len(xs) - 1)], axis=1)
            gamma = np.linalg.lstsq(dG, g, rcond=None)[0]
            x = x + g - (dX + dG) @ gamma
        else:
            x = tx
    else:
        raise ComputationError(f"the arc-length field did not converge (change {change:.2e} mm after "
                               f"{it} iterations)")
    R[fn] = x
    Rg = extend_grid(np.where(base_known, R, np.nan), base_known, nzc, layers=4, mirror=mirror)
    Rg = np.where(np.isfinite(Rg), Rg, 0.0)
    info = dict(spacing=H, nodes=int(len(P)), iterations=it, stalled=int(stalled.sum()))
    return ArcLengthField(values=Rg, lo=lo_c, h=H, info=info, radius=radius)
