"""The base of the ventricle: the plane of the basal rim, its surface of closure and the frame the
field is solved in.

Local coordinates put the arc-length centroid of the basal rim (the boundary loop ∂S) at the
origin and the normal of the best-fitting base plane on +z, pointing out of the cavity (the
cavity is z < 0).  Real basal rims are rarely planar (the Cobiveco LV rim spans 8 mm in z).  So
that the zero-flux condition through the basal opening stays exact (a mirror plane of the grid),
space is warped smoothly along z,

    z' = z - c(x, y) * exp(-(z / L)^2),    c(x, y) = u(x, y) exp((u / L)^2),

so that the rim's *surface of closure* z' = 0 is exactly the graph z = u(x, y).

u is the rim interpolant of the rim heights (:func:`rim_interpolant`): at each point of the
plane the average of the rim's heights (linear along each rim edge) weighted by 1 / distance^2
along the rim, i.e. by the angle each edge subtends over its distance.  For a circular rim that
is exactly the Poisson integral (the harmonic extension); for any rim it is a convex combination
of the rim's own heights, so it cannot overshoot anywhere in the plane (min <= u <= max, inside
the rim and outside it), it takes the rim's height along every rim edge (every rim vertex lands
on z' = 0 to rounding) and it is smooth (real-analytic) off the rim, continuous across it.
Inner openings of S (and other parts of S that must stay below the base, see
:func:`~core.frame.openings.base_with_openings`) that the rim's closure leaves too high are
lowered by a thin plate spline of the extra lowering, zero on every rim vertex and at the base
centre, cut at zero: each of their vertices lands exactly on its target and the closure never
dips below the rim's own (continuous, not smooth, where the cut sets in).  With L at least
twice the largest height |u| has to carry (so |c| <= 0.64 L without openings), z -> z' is
strictly increasing (dz'/dz >= 0.45).  The warp is the identity for a planar rim, fades out
with depth, and is inverted exactly (Newton).  Laplace's equation and the streamlines live in
the warped space; the flat map of S does not depend on it.

The *base centre* is the point of the surface of closure above the rim's centroid: world
``origin + u(0, 0) axes[2]``, the local origin (0, 0, 0).  H is centred there.
"""

from dataclasses import dataclass

import numpy as np

from ..common.parallel import thread_map
from ..constants import RIM_PLANAR_TOL as PLANAR_TOL
from .align import boundary_centroid
from .tps import thin_plate_spline_eval, thin_plate_spline_fit

__all__ = ["BaseFrame", "base_frame", "rim_interpolant"]

_TINY = 1e-200          # floor of distances: a query on a rim vertex or point gets its value exactly


def rim_interpolant(ctrl, coef, q, chunk=512):
    """The rim interpolant c at plane points q (k, 2) -> (k,).

    ``ctrl`` (r, 2): the rim polygon's vertices in order (those with ``coef[:, 1] == 0``),
    then isolated points; ``coef`` (r, 2): the value at each, and 0 for a rim vertex or the
    weight length (mm) of an isolated point.  c(q) = (sum_e int_e c ds / |q - s|^2 + sum_i
    w_i c_i / |q - p_i|^2) / (same with c = 1): a convex combination of the values.
    Each point's result depends on its own coordinates only (not on the chunks or threads).
    """
    ctrl = np.asarray(ctrl, float)
    q = np.asarray(q, float).reshape(-1, 2)
    rim = coef[:, 1] == 0
    P, cv = ctrl[rim], coef[rim, 0]
    Pi, ci, wi = ctrl[~rim], coef[~rim, 0], coef[~rim, 1]
    ell = np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1)
    if np.any(ell == 0):                               # repeated rim vertices: drop the empty edges
        keep = ell > 0
        P, cv = P[keep], cv[keep]
        ell = np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1)
    Pc = np.vstack([P, P[:1]])                         # closed polygon: edge j is Pc[j] -> Pc[j + 1]
    T = (Pc[1:] - Pc[:-1]) / ell[:, None]
    g = (np.roll(cv, -1) - cv) / ell                   # slope of the value along each edge
    out = np.empty(len(q))

    def block(s):
        x = q[s:s + chunk]
        Dx = Pc[:, 0] - x[:, 0:1]                      # vertex - q, (k, b + 1)
        Dy = Pc[:, 1] - x[:, 1:2]
        n = np.maximum(np.hypot(Dx, Dy), _TINY)
        Ax, Ay, Bx, By, nA, nB = Dx[:, :-1], Dy[:, :-1], Dx[:, 1:], Dy[:, 1:], n[:, :-1], n[:, 1:]
        w1 = np.log(n)
        w1 = w1[:, 1:] - w1[:, :-1]                    # int_e tau ds / |q - s|^2, tau from q's foot
        qs = np.abs(Ax * By - Ay * Bx)
        qs += 1e-20 * (nA * nB)                        # |A x B| > 0: the right limit on the edge's line
        w0 = np.arctan2(qs, Ax * Bx + Ay * By)         # angle the edge subtends at q, [0, pi]
        w0 *= ell
        w0 /= qs                                       # int_e ds / |q - s|^2
        a = Ax * T[:, 0] + Ay * T[:, 1]                # -(arc position of q's foot from the edge's start)
        # int_e c ds / |q - s|^2 with c = c_j + g_j t, t = tau - a along the edge
        num = (w0 * (cv - a * g)).sum(axis=1) + (w1 * g).sum(axis=1)
        den = w0.sum(axis=1)
        if len(Pi):
            d2 = (x[:, 0:1] - Pi[:, 0]) ** 2 + (x[:, 1:2] - Pi[:, 1]) ** 2
            wp = wi / np.maximum(d2, _TINY)
            num += (wp * ci).sum(axis=1)
            den += wp.sum(axis=1)
        out[s:s + chunk] = num / den
    thread_map(block, range(0, len(q), chunk))
    return out


@dataclass
class BaseFrame:
    """Rigid base frame plus the rim warp.

    local = warp((world - origin) @ axes.T).  The warp's c(x, y) is :func:`rim_interpolant` of
    ``warp_ctrl`` (r, 2) and ``warp_coef`` (r, 2), evaluated exactly (every rim vertex lands on
    z' = 0 to rounding); empty for a planar rim.  ``warp_L`` is the fade length, mm.
    ``lift_ctrl`` (r, 2) / ``lift_coef`` (r + 3, 1): the thin plate spline of the inner openings'
    extra lowering (added to c where positive); empty without inner openings.
    """
    origin: np.ndarray
    axes: np.ndarray
    rim_deviation: float
    warp_ctrl: np.ndarray = None
    warp_coef: np.ndarray = None
    warp_L: float = 1.0
    lift_ctrl: np.ndarray = None
    lift_coef: np.ndarray = None

    def __post_init__(self):
        self.warp_ctrl = np.zeros((0, 2)) if self.warp_ctrl is None else np.asarray(self.warp_ctrl, float)
        self.warp_coef = np.zeros((0, 2)) if self.warp_coef is None else np.asarray(self.warp_coef, float)
        self.lift_ctrl = np.zeros((0, 2)) if self.lift_ctrl is None else np.asarray(self.lift_ctrl, float)
        self.lift_coef = np.zeros((0, 1)) if self.lift_coef is None else np.asarray(self.lift_coef, float)

    @property
    def warped(self):
        return len(self.warp_ctrl) > 0

    def _c(self, xy):
        u = rim_interpolant(self.warp_ctrl, self.warp_coef, xy)      # height of the closure
        c = u * np.exp((u / self.warp_L) ** 2)                        # so that z = u lands on z' = 0
        if len(self.lift_ctrl):                   # inner openings lowered; never raised (>= 0)
            c += np.maximum(thin_plate_spline_eval(self.lift_ctrl, self.lift_coef, xy)[:, 0], 0.0)
        return c

    def closure_height(self, xy):
        """Height z (local, before the warp) of the rim's surface of closure z' = 0 over plane
        points xy (k, 2) -> (k,) mm (0 for a planar rim)."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        return self.to_world_z(np.column_stack([xy, np.zeros(len(xy))]))

    def to_world_z(self, X):
        """Local (warped) points (k, 3) -> their unwarped local z (k,), mm."""
        X = np.asarray(X, float)
        if not self.warped:
            return X[:, 2].copy()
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
        return z

    @property
    def centre(self):
        """The base centre, world (3,) mm: the surface of closure above the rim's centroid (H's centre)."""
        return self.to_world(np.zeros((1, 3)))[0]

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
            X[:, 2] = self.to_world_z(X)
        return X @ self.axes + self.origin


def base_frame(V, loop, apex, openings=(), clearance=0.0):
    """Base frame of S from its boundary loop and apex -> :class:`BaseFrame`.

    Parameters
    ----------
    V : (n, 3) float mm; loop : (b,) int ordered boundary; apex : int vertex index
    openings : list of (k,) int, inner openings of S: the warp also brings their vertices to
        at least ``clearance`` mm below the base plane (they stay inside the field's domain);
        those the rim's warp already puts that low keep the height it gives them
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
    inner = (np.unique(np.concatenate([np.asarray(lp, np.int64) for lp in openings])) if len(openings)
             else np.zeros(0, np.int64))
    inner = np.setdiff1d(inner, loop)
    zi = X[inner, 2]
    if dev <= PLANAR_TOL and np.all(zi <= -clearance):
        return BaseFrame(origin=c, axes=axes, rim_deviation=dev)
    rise = float(np.max(zi + clearance, initial=0.0))
    L = max(15.0, 2.0 * max(dev, rise))
    ctrl = X[loop, :2]
    coef = np.column_stack([zr, np.zeros(len(loop))])        # the closure passes through the rim
    lift_ctrl = lift_coef = None
    if len(inner):
        Q = X[inner, :2]
        ui = rim_interpolant(ctrl, coef, Q)                  # the rim's own closure there
        e = np.exp(-(zi / L) ** 2)
        lift = np.maximum(zi + clearance - ui * np.exp((ui / L) ** 2) * e, 0.0) / e   # extra c needed
        if np.any(lift > 0):
            # the extra lowering: a thin plate spline, zero on the rim vertices and at the base
            # centre, through the lowering of each inner vertex (each lands exactly on its target),
            # cut at zero where it would dip (the closure never goes below the rim's own)
            lift_ctrl = np.concatenate([ctrl, Q, np.zeros((1, 2))])
            vals = np.concatenate([np.zeros(len(loop)), lift, [0.0]])
            lift_coef = thin_plate_spline_fit(lift_ctrl, vals[:, None])
    return BaseFrame(origin=c, axes=axes, rim_deviation=dev, warp_ctrl=ctrl, warp_coef=coef, warp_L=L,
                     lift_ctrl=lift_ctrl, lift_coef=lift_coef)
