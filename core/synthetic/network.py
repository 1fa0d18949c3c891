"""Random trabecular networks inside S, and the detailed synthetic ventricle mesh M.

The network imitates what the paper maps (trabeculae, papillary muscles, false tendons):
thin curved strands hugging the wall at small depth, a few thick cone-like papillary muscles
rising from the wall towards the base, and a few thin false tendons crossing the cavity.
Every vertex produced is checked to lie inside S, below the base plane and outside the
hemisphere H; candidates that fail are discarded (deterministically, given the seed).
"""

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..common.checks import as_mesh as _as_mesh
from ..common.geometry import vertex_normals
from ..constants import DEFAULT_HEMISPHERE_RADIUS
from ..errors import InputError
from ._inside import _Region
from ._mesh import _closed_volume, _merge
from .tubes import _reference_direction, circumferential_tubes, longitudinal_tubes, tube_mesh

__all__ = ["Strand", "trabecular_network", "trabeculated_ventricle", "PART_LABELS"]

PART_LABELS = {"circumferential": 0, "longitudinal": 1, "trabecula": 2, "papillary": 3,
               "false_tendon": 4}
"""Integer label of each kind of structure (see ``trabeculated_ventricle(return_labels=True)``)."""

_SAMPLES = 32          # centreline points per strand before the tube resamples it


@dataclass
class Strand:
    """One structure of a trabecular network.

    Attributes
    ----------
    centreline : (k, 3) float64, mm
    radius : (k,) float64, mm
        Radius at each centreline point.
    kind : str
        ``"trabecula"``, ``"papillary"`` or ``"false_tendon"``.
    n_vertices : int
        Vertices of its tube in the network mesh (structures follow each other there).
    """

    centreline: np.ndarray
    radius: np.ndarray
    kind: str
    n_vertices: int = 0


def _range(value, name):
    lo, hi = (float(v) for v in np.broadcast_to(np.asarray(value, dtype=float), (2,)))
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
        raise InputError(f"{name} must be a positive (min, max) pair in mm, got {value!r}.")
    return lo, hi


class _Wall:
    """Random points on S with inward normals, and projection of curves onto the wall."""

    def __init__(self, V, F, region, rng, margin):
        self.V, self.region, self.rng = V, region, rng
        vn = vertex_normals(V, F)
        self.inward = -vn if _closed_volume(V, F, region.loop) > 0 else vn
        self.tree = cKDTree(V)
        cen = V[F].mean(1)
        ok = region.signed_base_distance(cen) < -(region.base_clearance + margin)
        ok &= np.linalg.norm(cen - region.centre, axis=1) > region.h_radius + margin
        if not ok.any():
            raise InputError("S has no wall far enough from its base plane and from H to hold "
                             "a trabecular network; use a deeper surface or smaller clearances.")
        area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]),
                                    axis=1) * ok
        self.F, self.p = F, area / area.sum()

    def sample(self, n):
        """(n, 3) points on S (area-uniform over the allowed wall) and their inward normals."""
        f = self.rng.choice(len(self.F), size=n, p=self.p)
        r1, r2 = np.sqrt(self.rng.random(n)), self.rng.random(n)
        w = np.column_stack([1 - r1, r1 * (1 - r2), r1 * r2])
        P = np.einsum("ij,ijk->ik", w, self.V[self.F[f]])
        N = np.einsum("ij,ijk->ik", w, self.inward[self.F[f]])
        return P, N / np.linalg.norm(N, axis=1, keepdims=True)

    def offset(self, C, depth):
        """Move curve points ``C`` (..., 3) onto the wall, then ``depth`` (...) mm inward."""
        shape = C.shape
        C = C.reshape(-1, 3)
        _, v = self.tree.query(C)
        n = -self.inward[v]
        q = C - np.einsum("ij,ij->i", C - self.V[v], n)[:, None] * n
        return (q - n * np.reshape(depth, -1)[:, None]).reshape(shape)


def _smooth(C, passes=3):
    """Moving average ``[1/4, 1/2, 1/4]`` along axis -2, end points fixed."""
    for _ in range(passes):
        C[..., 1:-1, :] = 0.25 * C[..., :-2, :] + 0.5 * C[..., 1:-1, :] + 0.25 * C[..., 2:, :]
    return C


def _trabeculae(wall, rng, n, depth, radius, length):
    """Candidate strands along the wall: (n, k, 3) centrelines and (n,) radii."""
    pool, _ = wall.sample(max(400, 30 * n))
    P0, _ = wall.sample(n)
    ell = rng.uniform(*length, n)
    D = np.linalg.norm(P0[:, None, :] - pool[None, :, :], axis=2)
    P1 = pool[np.argmin(np.abs(D - ell[:, None]), axis=1)]
    r = rng.uniform(*radius, n)
    d = rng.uniform(*depth, (n, 2))
    t = np.linspace(0.0, 1.0, _SAMPLES)
    chord = P1 - P0
    C = P0[:, None, :] + t[None, :, None] * chord[:, None, :]
    _, nmid = wall.tree.query(0.5 * (P0 + P1))
    side = np.cross(chord, wall.inward[nmid])
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-12)
    bulge = rng.uniform(-0.15, 0.15, n) * np.linalg.norm(chord, axis=1)
    C += (bulge[:, None] * np.sin(np.pi * t)[None, :])[:, :, None] * side[:, None, :]
    dep = d[:, :1] + (d[:, 1:] - d[:, :1]) * t[None, :] + r[:, None]
    C = _smooth(wall.offset(C, dep))
    return [Strand(c, np.full(_SAMPLES, ri), "trabecula") for c, ri in zip(C, r)]


def _papillary(wall, region, rng, n, want, tip, axis, length, septal):
    """``n`` candidate papillary muscles (cones from the free wall towards the base).

    The candidates cycle over the ``want`` target azimuths, so extra candidates (replacing
    ones that do not fit) keep the intended spread.
    """
    V = wall.V
    u = _reference_direction(axis)
    if septal is not None:                       # septum direction from its two landmarks
        m = 0.5 * (V[septal[0]] + V[septal[1]]) - region.centre
        m -= (m @ axis) * axis
        if np.linalg.norm(m) > 1e-6:
            u = m / np.linalg.norm(m)
    w = np.cross(axis, u)
    h = (V - tip) @ axis
    az = np.arctan2((V - tip) @ w, (V - tip) @ u)
    out = []
    spread = np.pi / 4 if want <= 2 else np.pi / 2
    for i in range(n):
        j = i % want
        target = np.pi + (spread * (2 * j / (want - 1) - 1) if want > 1 else 0.0)
        target += rng.uniform(-0.2, 0.2)
        frac = rng.uniform(0.3, 0.45)
        cost = np.abs(np.angle(np.exp(1j * (az - target)))) * 10 + np.abs(h - frac * length)
        v = int(np.argmin(cost))
        r_root, r_tip = rng.uniform(2.0, 3.0), rng.uniform(0.6, 1.0)
        root = V[v] + wall.inward[v] * (r_root + 0.5)
        hr = (root - tip) @ axis
        on_axis = tip + hr * axis
        end = root + 0.45 * (length - hr) * axis + 0.3 * (on_axis - root)
        t = np.linspace(0.0, 1.0, _SAMPLES)[:, None]
        mid = 0.5 * (root + end) + 0.1 * (on_axis - root)
        C = (1 - t) ** 2 * root + 2 * t * (1 - t) * mid + t ** 2 * end
        out.append(Strand(C, r_root + (r_tip - r_root) * t.ravel() ** 0.7, "papillary"))
    return out


def _false_tendons(wall, region, rng, n, tip, axis, radius):
    """Candidate false tendons: thin, slightly sagging strands across the cavity."""
    pool, pn = wall.sample(max(400, 30 * n))
    hp = (pool - tip) @ axis
    out = []
    for i in rng.permutation(len(pool))[:n]:
        near = np.flatnonzero(np.abs(hp - hp[i]) < 5.0)
        j = near[np.argmax(np.linalg.norm(pool[near] - pool[i], axis=1))]
        r = rng.uniform(*radius)
        a = pool[i] + pn[i] * (r + rng.uniform(0.5, 1.5))
        b = pool[j] + pn[j] * (r + rng.uniform(0.5, 1.5))
        t = np.linspace(0.0, 1.0, _SAMPLES)[:, None]
        sag = 0.03 * np.linalg.norm(b - a) * np.sin(np.pi * t)
        out.append(Strand((1 - t) * a + t * b - sag * axis, np.full(_SAMPLES, r),
                          "false_tendon"))
    return out


def _accept(region, candidates, want, sides):
    """Tubes of the first ``want`` candidates whose every vertex is in the allowed region."""
    meshes = [tube_mesh(s.centreline, s.radius, closed=False, sides=sides) for s in candidates]
    if not meshes:
        return [], []
    ok = region.allowed(np.concatenate([m[0] for m in meshes]))
    split = np.cumsum([len(m[0]) for m in meshes])[:-1]
    good = [i for i, o in enumerate(np.split(ok, split)) if o.all()][:want]
    for i in good:
        candidates[i].n_vertices = len(meshes[i][0])
    return [candidates[i] for i in good], [meshes[i] for i in good]


def trabecular_network(V, F, n_strands=60, seed=0, depth=(0.5, 3.0), radius=(0.3, 1.0),
                       length=(6.0, 25.0), n_papillary=2, n_false_tendons=3,
                       tendon_radius=(0.3, 0.5), apex=None, septal=None, sides=8,
                       base_clearance=1.0, h_radius=DEFAULT_HEMISPHERE_RADIUS):
    """Random trabecular network inside a bounding surface S.

    * ``n_strands`` trabeculae: between two random wall points ``length`` mm apart, bowed
      sideways by up to 15 % of their length, following the wall at ``depth`` mm (the gap
      between S and the strand's surface, varying linearly along it), radius from
      ``radius``.
    * ``n_papillary`` papillary muscles: cones (root radius 2-3 mm, tip 0.6-1 mm) from the
      free wall (azimuth 180 +- 45 degrees from the septum, 30-45 % of the way up from the
      apex) rising towards the base and the axis.  The septum is the direction of the
      midpoint of ``septal`` (if given), else +x (the convention of the generated shapes).
    * ``n_false_tendons`` false tendons: thin straight strands (radius ``tendon_radius``),
      sagging 3 % towards the apex, across the cavity between walls at similar heights.

    Every vertex lies inside S, at least ``base_clearance`` below the base plane (fitted to
    the boundary loop) and farther than ``h_radius`` from the centroid of the boundary loop
    (the hemisphere H).  Candidates that would break this are discarded; if fewer than
    asked for survive after several rounds a ``UserWarning`` says how many were made.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
        Bounding surface S (one boundary loop, any base plane).
    n_strands, n_papillary, n_false_tendons : int
    seed : int
        Same seed, same network.
    depth, radius, length, tendon_radius : (float, float), mm
        Ranges (min, max) of uniform random values.
    apex : int, optional
        Apex vertex of S; default the vertex farthest from the base plane.
    septal : (int, int), optional
        The septal landmarks ``(i_left, i_right)`` of S (vertex indices), to place the
        papillary muscles on the free wall.
    sides : int
        Vertices per tube ring.
    base_clearance, h_radius : float, mm

    Returns
    -------
    NV : (p, 3) float64, mm
    NF : (q, 3) int64
        All structures merged (one watertight component each).
    strands : list of Strand
        Centreline, radius profile and kind of each structure, in the order of ``NV``.
    """
    V, F = _as_mesh(V, F)
    for name, val in (("n_strands", n_strands), ("n_papillary", n_papillary),
                      ("n_false_tendons", n_false_tendons)):
        if int(val) != val or val < 0:
            raise InputError(f"{name} must be a non-negative integer, got {val!r}.")
    depth, radius = _range(depth, "depth"), _range(radius, "radius")
    length, tendon_radius = _range(length, "length"), _range(tendon_radius, "tendon_radius")
    if apex is not None and not (0 <= int(apex) < len(V)):
        raise InputError(f"apex must be a vertex index in [0, {len(V) - 1}], got {apex!r}.")
    if septal is not None:
        septal = tuple(int(i) for i in np.asarray(septal).reshape(-1))
        if len(septal) != 2 or not all(0 <= i < len(V) for i in septal):
            raise InputError(f"septal must be two vertex indices (i_left, i_right) in "
                             f"[0, {len(V) - 1}], got {septal!r}.")
    region = _Region(V, F, apex, base_clearance, h_radius)
    rng = np.random.default_rng(seed)
    wall = _Wall(V, F, region, rng, margin=depth[1] + radius[1] + 1.0)
    tip = V[region.apex]
    axis = region.centre - tip
    L = float(np.linalg.norm(axis))
    axis /= L
    makers = [("trabecula", int(n_strands), lambda k: _trabeculae(wall, rng, k, depth, radius,
                                                                   length)),
              ("papillary", int(n_papillary), lambda k: _papillary(wall, region, rng, k,
                                                                   int(n_papillary), tip, axis,
                                                                   L, septal)),
              ("false_tendon", int(n_false_tendons),
               lambda k: _false_tendons(wall, region, rng, k, tip, axis, tendon_radius))]
    strands, meshes = [], []
    for kind, want, make in makers:
        got_s, got_m = [], []
        for _ in range(4):
            if len(got_s) >= want:
                break
            need = want - len(got_s)
            s, m = _accept(region, make(max(need, 2 * need)), need, sides)
            got_s += s
            got_m += m
        if len(got_s) < want:
            warnings.warn(f"trabecular_network: only {len(got_s)} of {want} {kind} structures "
                          "fit inside S away from the base and H; the others were not made.",
                          UserWarning, stacklevel=2)
        strands += got_s
        meshes += got_m
    NV, NF = _merge(meshes)
    return NV, NF, strands


def trabeculated_ventricle(V, F, seed=0, n_planes=8, angle_step=30.0, n_strands=60,
                           scale=0.85, radius=0.7, apex=None, sides=8, base_clearance=1.0,
                           h_radius=DEFAULT_HEMISPHERE_RADIUS, return_labels=False, **network):
    """The detailed synthetic mesh M: §4.1 tubes plus a random trabecular network.

    Circumferential tubes (:func:`~core.synthetic.tubes.circumferential_tubes`),
    longitudinal tubes (:func:`~core.synthetic.tubes.longitudinal_tubes`) and a
    :func:`trabecular_network`, merged into one triangle mesh (one watertight component per
    structure; structures may overlap).

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
        Bounding surface S.
    seed : int
        Seed of the network (the tubes are deterministic).
    n_planes, angle_step, scale, radius
        Tube settings (paper: 0.7 mm radius, 30 degree steps).
    n_strands : int
        Trabeculae of the network.
    apex : int, optional
        Apex vertex of S.
    sides : int
        Vertices per tube ring.
    base_clearance, h_radius : float, mm
        Every vertex lies this far below the base plane and outside H (all structures).
    return_labels : bool
        Also return the kind of structure of each vertex (:data:`PART_LABELS`).
    **network
        Further keyword arguments of :func:`trabecular_network`.

    Returns
    -------
    MV : (p, 3) float64, mm
    MF : (q, 3) int64
    labels : (p,) int8
        Only if ``return_labels``.
    """
    common = dict(apex=apex, sides=sides, base_clearance=base_clearance, h_radius=h_radius)
    CV, CF, _ = circumferential_tubes(V, F, n_planes, scale, radius, **common)
    LV, LF, _ = longitudinal_tubes(V, F, angle_step, scale, radius, **common)
    NV, NF, strands = trabecular_network(V, F, n_strands=n_strands, seed=seed, **common,
                                         **network)
    MV, MF = _merge([(CV, CF), (LV, LF), (NV, NF)])
    if not return_labels:
        return MV, MF
    kinds = ["circumferential", "longitudinal"] + [st.kind for st in strands]
    counts = [len(CV), len(LV)] + [st.n_vertices for st in strands]
    labels = np.repeat(np.array([PART_LABELS[k] for k in kinds], dtype=np.int8), counts)
    return MV, MF, labels
