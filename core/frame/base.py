"""The base of the ventricle: the plane of the basal rim and the frame the field is solved in.

Local coordinates put the centroid of the boundary loop ∂S at the origin and the normal of the
best-fitting base plane on +z, pointing out of the cavity (the cavity is z < 0).  Real basal rims
are rarely planar (the Cobiveco LV rim spans 8 mm in z).  So that the zero-flux condition
through the basal opening stays exact (a mirror plane of the grid), space is warped smoothly
along z,

    z' = z - c(x, y) * exp(-(z / L)^2),

with c a thin plate spline through the rim heights (chosen so that every rim vertex lands on
z' = 0) and L large enough that z -> z' is strictly increasing.  The warp is the identity for a
planar rim, fades out with depth, and is inverted exactly (Newton).  Laplace's equation and the
streamlines live in the warped space; the flat map of S does not depend on it.
"""

from dataclasses import dataclass

import numpy as np
from .align import boundary_centroid
from .tps import thin_plate_spline_fit, thin_plate_spline_eval
from ..constants import RIM_PLANAR_TOL as PLANAR_TOL

__all__ = ["BaseFrame", "base_frame"]


@dataclass
class BaseFrame:
    """Rigid base frame plus the rim warp.

    local = warp((world - origin) @ axes.T).  The warp's c(x, y) is a thin plate spline with
    control points ``warp_ctrl`` (r, 2) and coefficients ``warp_coef`` (r + 3, 1), evaluated
    exactly (so every rim vertex lands on z' = 0 to rounding); empty for a planar rim.
    ``warp_L`` is the fade length, mm.
    """
    origin: np.ndarray
    axes: np.ndarray
    rim_deviation: float
    warp_ctrl: np.ndarray = None
    warp_coef: np.ndarray = None
    warp_L: float = 1.0

    def __post_init__(self):
        self.warp_ctrl = np.zeros((0, 2)) if self.warp_ctrl is None else np.asarray(self.warp_ctrl, float)
        self.warp_coef = np.zeros((0, 1)) if self.warp_coef is None else np.asarray(self.warp_coef, float)

    @property
    def warped(self):
        return len(self.warp_ctrl) > 0

    def _c(self, xy):
        return thin_plate_spline_eval(self.warp_ctrl, self.warp_coef, xy)[:, 0]

    def to_local(self, P):
        """World points (k, 3) mm -> local (warped) coordinates (k, 3) mm."""
        X = (np.asarray(P, float) - self.origin) @ self.axes.T
        if self.warped:
            c = self._c(X[:, :2])
            X[:, 2] = X[:, 2] - c * np.exp(-(X[:, 2] / self.warp_L) ** 2)
        return X

    def to_world(self, X):
        """Local (warped) coordinates (k, 3) -> world points (k, 3) mm."""
        X = np.array(X, float, copy=True)
        if self.warped:
            c = self._c(X[:, :2])
            zp = X[:, 2].copy()
            z = zp + c * np.exp(-(zp / self.warp_L) ** 2)
            act = np.arange(len(z))                   # points not converged yet
            for _ in range(60):                       # Newton on z - c e^{-(z/L)^2} = z'
                za, ca = z[act], c[act]
                e = np.exp(-(za / self.warp_L) ** 2)
                dz = (za - ca * e - zp[act]) / (1.0 + ca * e * 2.0 * za / self.warp_L ** 2)
                z[act] = za - dz
                # each point stops on its own step: its result never depends on the others
                act = act[np.abs(dz) > 1e-14 * (1.0 + np.abs(z[act]))]
                if len(act) == 0:
                    break
            X[:, 2] = z
        return X @ self.axes + self.origin


def base_frame(V, loop, apex, openings=(), clearance=0.0):
    """Base frame of S from its boundary loop and apex -> :class:`BaseFrame`.

    Parameters
    ----------
    V : (n, 3) float mm; loop : (b,) int ordered boundary; apex : int vertex index
    openings : list of (k,) int, inner openings of S: the warp also brings their vertices to
        at least ``clearance`` mm below the base plane (they stay inside the field's domain)
    """
    c = boundary_centroid(V, loop)
    P = V[loop] - c
    _, _, vt = np.linalg.svd(P, full_matrices=False)
    e1, e3 = vt[0], vt[2]
    if np.dot(V[apex] - c, e3) > 0:
        e3 = -e3
    e2 = np.cross(e3, e1)
    e1 = np.cross(e2, e3)
    axes = np.stack([e1, e2, e3])
    X = (V - c) @ axes.T
    zr = X[loop, 2]
    dev = float(np.abs(zr).max())
    inner = (np.concatenate([np.asarray(lp, np.int64) for lp in openings]) if len(openings)
             else np.zeros(0, np.int64))
    zi = X[inner, 2]
    lift = np.minimum(zi, -clearance)                # target heights of the inner openings
    if dev <= PLANAR_TOL and np.all(zi <= -clearance):
        return BaseFrame(origin=c, axes=axes, rim_deviation=dev)
    L = max(15.0, 2.0 * max(dev, float(np.abs(zi - lift).max()) if len(zi) else 0.0))
    cr = zr / np.exp(-(zr / L) ** 2)                 # so that each rim vertex lands on z' = 0
    ci = (zi - lift) / np.exp(-(zi / L) ** 2)        # and each inner-opening vertex on its target
    cr, ctrl = np.concatenate([cr, ci]), np.concatenate([X[loop, :2], X[inner, :2]])
    coef = thin_plate_spline_fit(ctrl, cr[:, None])
    return BaseFrame(origin=c, axes=axes, rim_deviation=dev, warp_ctrl=ctrl, warp_coef=coef, warp_L=L)
