"""Where synthetic structures may go: inside S, below its base, outside H (private).

The inside test is ray parity (:func:`core.common.geometry.points_inside_closed`) against S closed
by a fan over its boundary loop, cast along a slightly tilted direction (coordinates are
rotated first) so that rays do not run along the base cap or through mesh edges.
"""

import numpy as np

from ..common.geometry import points_inside_closed
from ..frame.base import base_frame
from ._mesh import _base_plane, _boundary_loop

__all__ = []


class _Region:
    """Where synthetic structures may go: inside S, below the base, away from H.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
        Bounding surface S, one boundary loop.
    apex : int or None
        Apex vertex (default: the vertex farthest from the base plane).
    base_clearance : float, mm
        Allowed points lie at least this far below the base plane.
    h_radius : float, mm
        Allowed points lie farther than this from the centroid of the boundary loop.
    """

    def __init__(self, V, F, apex=None, base_clearance=1.0, h_radius=5.0):
        self.V, self.F = V, F
        self.loop = _boundary_loop(F)
        self.centre, self.normal, self.apex = _base_plane(V, self.loop, apex)
        self.base_clearance, self.h_radius = float(base_clearance), float(h_radius)
        # the frame's own base: real rims are not planar, and the field's basal boundary is the
        # warped plane z' = 0 of core.frame.base (the identity for a planar rim)
        self._base = base_frame(V, self.loop, self.apex)
        n = self.normal
        e1 = np.cross(n, [1.0, 0.0, 0.0])
        if np.linalg.norm(e1) < 0.5:
            e1 = np.cross(n, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        d = n + 0.0731 * e1 + 0.0419 * np.cross(n, e1)     # generic (tilted) ray direction
        d /= np.linalg.norm(d)
        u1 = np.cross(d, e1)
        u1 /= np.linalg.norm(u1)
        self._B = np.column_stack([u1, np.cross(d, u1), d])   # rotation: ray -> +z
        Vc = np.vstack([V, self.centre])
        cap = np.column_stack([self.loop, np.roll(self.loop, -1), np.full(len(self.loop), len(V))])
        self._T = (Vc @ self._B)[np.vstack([F, cap])]        # closed S, (m, 3, 3)
        ext = self._T[:, :, :2].max(1) - self._T[:, :, :2].min(1)
        self._cell = 0.5 * float(np.median(ext.max(1)))

    def signed_base_distance(self, P):
        """Signed height above the base (negative on the cavity side), (k,) mm.

        The height z' of :class:`core.frame.base.BaseFrame`: the distance to the base plane for a planar
        rim, else the height above the smooth surface through the rim that bounds the field."""
        return self._base.to_local(np.asarray(P, dtype=np.float64).reshape(-1, 3))[:, 2]

    def inside_S(self, P, chunk=100000):
        """(k,) bool: the points lie inside S closed by its base (ray parity)."""
        X = np.asarray(P, dtype=np.float64).reshape(-1, 3) @ self._B
        out = np.zeros(len(X), bool)
        for s in range(0, len(X), chunk):
            out[s:s + chunk] = points_inside_closed(self._T, X[s:s + chunk], cell=self._cell)
        return out

    def allowed(self, P, margin=0.0):
        """(k,) bool: inside S, ``base_clearance + margin`` below the base, outside H + margin."""
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        ok = self.signed_base_distance(P) <= -(self.base_clearance + margin)
        ok &= np.linalg.norm(P - self.centre, axis=1) > self.h_radius + margin
        idx = np.flatnonzero(ok)
        ok[idx] = self.inside_S(P[idx])
        return ok
