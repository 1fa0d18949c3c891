"""Inside test for a bounding surface S closed by its base (private).

Ray parity: S plus a fan over its boundary loop is a closed surface; a point is inside if a
ray from it crosses that surface an odd number of times.  Triangles are bucketed on a 2-D grid
across the ray direction, so each point is tested against the few triangles of its cell
(vectorised over (point, triangle) pairs, in chunks).
"""

import numpy as np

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
        n = self.normal
        e1 = np.cross(n, [1.0, 0.0, 0.0])
        if np.linalg.norm(e1) < 0.5:
            e1 = np.cross(n, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        d = n + 0.0731 * e1 + 0.0419 * np.cross(n, e1)     # generic (tilted) ray direction
        d /= np.linalg.norm(d)
        u1 = np.cross(d, e1)
        u1 /= np.linalg.norm(u1)
        u2 = np.cross(d, u1)
        self._B = np.column_stack([u1, u2, d])
        # closed surface: S plus a fan over the boundary loop
        Vc = np.vstack([V, self.centre])
        cap = np.column_stack([self.loop, np.roll(self.loop, -1), np.full(len(self.loop), len(V))])
        Fc = np.vstack([F, cap])
        X = Vc @ self._B
        self._T = X[Fc]                                     # (m, 3, 3) in the ray frame
        lo, hi = self._T[:, :, :2].min(1), self._T[:, :, :2].max(1)
        self._h = max(0.5 * float(np.median((hi - lo).max(1))), 1e-9)
        self._x0 = lo.min(0)
        i0 = np.floor((lo - self._x0) / self._h).astype(np.int64)
        i1 = np.floor((hi - self._x0) / self._h).astype(np.int64)
        self._ny = int(i1[:, 1].max()) + 1
        ni, nj = i1[:, 0] - i0[:, 0] + 1, i1[:, 1] - i0[:, 1] + 1
        cnt = ni * nj
        tri = np.repeat(np.arange(len(Fc)), cnt)
        off = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        key = (i0[tri, 0] + off // nj[tri]) * self._ny + i0[tri, 1] + off % nj[tri]
        order = np.argsort(key, kind="stable")
        self._key, self._tri = key[order], tri[order]

    def signed_base_distance(self, P):
        """Signed distance to the base plane (negative on the cavity side), (k,) mm."""
        return (P - self.centre) @ self.normal

    def inside_S(self, P, chunk=20000):
        """(k,) bool: the points lie inside S closed by its base (ray parity)."""
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(P), bool)
        for s in range(0, len(P), chunk):
            out[s:s + chunk] = self._parity(P[s:s + chunk])
        return out

    def _parity(self, P):
        X = P @ self._B
        ij = np.floor((X[:, :2] - self._x0) / self._h).astype(np.int64)
        ok = (ij >= 0).all(1) & (ij[:, 1] < self._ny)
        key = np.where(ok, ij[:, 0] * self._ny + ij[:, 1], -1)
        lo = np.searchsorted(self._key, key, "left")
        hi = np.searchsorted(self._key, key, "right")
        cnt = np.where(ok, hi - lo, 0)
        pt = np.repeat(np.arange(len(P)), cnt)
        tri = self._tri[np.repeat(lo, cnt) + np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)]
        T = self._T[tri]
        q = X[pt]
        a, b, c = T[:, 0], T[:, 1], T[:, 2]

        def area(p, r, s):
            return (r[:, 0] - p[:, 0]) * (s[:, 1] - p[:, 1]) - (r[:, 1] - p[:, 1]) * (s[:, 0] - p[:, 0])
        w0, w1, w2 = area(q, b, c), area(q, c, a), area(q, a, b)
        inside = ((w0 >= 0) & (w1 >= 0) & (w2 >= 0)) | ((w0 <= 0) & (w1 <= 0) & (w2 <= 0))
        tot = w0 + w1 + w2
        inside &= tot != 0
        with np.errstate(invalid="ignore", divide="ignore"):
            zhit = (w0 * a[:, 2] + w1 * b[:, 2] + w2 * c[:, 2]) / tot
        hit = inside & (zhit > q[:, 2])
        return np.bincount(pt[hit], minlength=len(P)) % 2 == 1

    def allowed(self, P, margin=0.0):
        """(k,) bool: inside S, ``base_clearance + margin`` below the base, outside H + margin."""
        P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
        ok = self.signed_base_distance(P) <= -(self.base_clearance + margin)
        ok &= np.linalg.norm(P - self.centre, axis=1) > self.h_radius + margin
        idx = np.flatnonzero(ok)
        ok[idx] = self.inside_S(P[idx])
        return ok
