"""Measures of a detailed mesh M per segment and transmural layer (paper §5.5.4; Captur 2013).

For each region (segment x layer, and each segment over all layers): vertex count, surface area
of M, trabeculated volume (where M is closed: every edge shared by two faces), the depth
distribution of M's vertices (mean, p95 = trabecular extent) and the fractal dimension of M's
surface inside the region by 3-D box counting.

A vertex takes the region of its mapped (x, y, d); a triangle the majority region of its
vertices (its area is split in thirds among them for the area column, so areas add up to M's).
Box counting samples M's surface uniformly (``constants.BOX_SAMPLES_PER_BOX`` samples per
smallest box edge), counts occupied boxes N(s) on a grid of each edge length s
(``constants.BOX_SIZES_MM``) and fits log N = -D log s + c by least squares: D is the fractal
dimension (2 for a smooth surface, up to 3 for a space-filling one).
"""

import csv
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy import ndimage
from scipy.sparse.csgraph import connected_components

from .. import constants as C
from ..common.geometry import points_inside_closed
from ..common.progress import reporter
from ..errors import InputError
from .sampling import triangle_areas
from .segments import band_edges, layers

__all__ = ["COLUMNS", "RegionTable", "box_counting_dimension", "is_closed_mesh", "segment_measures"]

COLUMNS = ("segment", "name", "layer", "vertices", "area_mm2", "volume_mm3", "depth_mean",
           "depth_p95", "fractal_dimension", "fd_r2")


@dataclass
class RegionTable:
    """Rows of per-region measures (dicts with :data:`COLUMNS`); layer 0 = all layers."""
    rows: list
    box_sizes: tuple
    notes: list = field(default_factory=list)

    def value(self, column, layer=0):
        """{segment: value} of one column for one layer (0 = all layers)."""
        return {r["segment"]: r[column] for r in self.rows if r["layer"] == layer}

    def to_csv(self, path):
        """Write the table as CSV (one row per segment and layer; NaN where not defined)."""
        with open(path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=COLUMNS)
            w.writeheader()
            for r in self.rows:
                w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})

    def summary(self, layer=0):
        """A fixed-width text table of one layer (what the add-on's panel shows)."""
        lines = [(f"{'seg':>3} {'name':<22} {'verts':>6} {'area mm2':>9} {'vol mm3':>8} "
                 f"{'d mean':>6} {'d p95':>6} {'FD':>5}")]
        for r in self.rows:
            if r["layer"] == layer:
                lines.append(f"{r['segment']:>3} {r['name']:<22} {r['vertices']:>6} {r['area_mm2']:>9.1f} "
                             f"{r['volume_mm3']:>8.1f} {r['depth_mean']:>6.3f} {r['depth_p95']:>6.3f} "
                             f"{r['fractal_dimension']:>5.2f}")
        return "\n".join(lines)


def is_closed_mesh(F):
    """True if every edge of the triangles F is shared by exactly two faces (M closes a volume)."""
    F = np.asarray(F, np.int64)
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return bool(len(counts)) and bool(np.all(counts == 2))


def _sample_surface(V, F, spacing, seed=0):
    """Uniform random samples of the surface, about one per spacing^2 -> (points, triangle index)."""
    area = triangle_areas(V, F)
    k = np.maximum(np.ceil(area / spacing ** 2).astype(np.int64), 1)
    tri = np.repeat(np.arange(len(F)), k)
    rng = np.random.default_rng(seed)
    u, v = rng.random(len(tri)), rng.random(len(tri))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    A, B, Cc = (V[F[tri, i]] for i in range(3))
    return A + u[:, None] * (B - A) + v[:, None] * (Cc - A), tri


def box_counting_dimension(points, groups, box_sizes=C.BOX_SIZES_MM):
    """Box-counting dimension of point sets -> {group: (D, r^2, counts)}.

    Parameters
    ----------
    points : (k, 3) float, mm, dense samples of a surface
    groups : (k,) int, the set each sample belongs to
    box_sizes : increasing box edge lengths, mm (at least two)
    """
    s = np.asarray(box_sizes, float)
    if s.ndim != 1 or len(s) < 2 or np.any(s <= 0):
        raise InputError(f"box_sizes must be at least two positive edge lengths in mm, got {box_sizes!r}")
    P = np.asarray(points, float)
    g = np.asarray(groups, np.int64)
    lo = P.min(axis=0) if len(P) else np.zeros(3)
    ids, inv = np.unique(g, return_inverse=True)
    counts = np.zeros((len(ids), len(s)))
    for j, size in enumerate(s):
        I = np.floor((P - lo) / size).astype(np.int64)
        n = I.max(axis=0) + 1
        cells = int(n.prod())                         # one int64 key per (group, box)
        occ = np.unique(inv * cells + (I[:, 0] * n[1] + I[:, 1]) * n[2] + I[:, 2])
        counts[:, j] = np.bincount(occ // cells, minlength=len(ids))
    out = {}
    x = np.log(s)
    for i, gid in enumerate(ids):
        y = np.log(counts[i])
        slope, icpt = np.polyfit(x, y, 1)
        res = y - (slope * x + icpt)
        ss = np.sum((y - y.mean()) ** 2)
        out[int(gid)] = (float(-slope), float(1 - res @ res / ss) if ss > 0 else float("nan"), counts[i])
    return out


def _majority(L):
    a, b, c = L[:, 0], L[:, 1], L[:, 2]
    return np.where((a == b) | (a == c), a, np.where(b == c, b, a))


def _volumes(frame, V, F, partition, edges, voxel, groups_of):
    """Volume of the closed M per region, by voxel centres inside M mapped through the frame."""
    n = len(V)
    adj = sp.coo_matrix((np.ones(3 * len(F)), (np.repeat(F[:, 0], 3), F.ravel())), shape=(n, n))
    _, comp = connected_components(adj, directed=False)
    fcomp = comp[F[:, 0]]
    g0 = V.min(axis=0) - voxel
    shape = np.ceil((V.max(axis=0) + voxel - g0) / voxel).astype(np.int64) + 1
    S, _ = _sample_surface(V, F, voxel / 4)
    occ = np.zeros(shape, bool)
    occ[tuple(np.floor((S - g0) / voxel).astype(np.int64).T)] = True
    cand = np.argwhere(ndimage.binary_fill_holes(ndimage.binary_dilation(occ)))
    inside = np.zeros(len(cand), bool)
    for c in np.unique(fcomp):                        # components one by one: overlaps are a union
        T = V[F[fcomp == c]]
        lo, hi = (T.reshape(-1, 3).min(0) - g0) / voxel - 1, (T.reshape(-1, 3).max(0) - g0) / voxel
        near = np.flatnonzero(np.all((cand >= lo) & (cand <= hi), axis=1) & ~inside)
        if len(near):
            inside[near] = points_inside_closed(T, g0 + (cand[near] + 0.5) * voxel)
    if not inside.any():
        return {}
    X = g0 + (cand[inside] + 0.5) * voxel
    coords, _ = frame.forward(X, return_flags=True)
    g = groups_of(partition.labels(coords), layers(coords[:, 2], edges))
    return {k: float(v) * voxel ** 3 for k, v in zip(*np.unique(g, return_counts=True))}


def segment_measures(frame, V, F, partition, layer_bands=C.LAYER_BANDS, coords=None,
                     box_sizes=C.BOX_SIZES_MM, volume_voxel=C.VOLUME_VOXEL_MM, progress=None):
    """Per-segment and per-layer measures of a detailed mesh M -> :class:`RegionTable`.

    Parameters
    ----------
    frame : Frame of the bounding surface M lies in
    V : (n, 3) float, mm; F : (m, 3) int -- M
    partition : a :class:`core.analysis.segments.Partition` (e.g. ``aha_partition(...)``)
    layer_bands : int or increasing depth edges (see :func:`core.analysis.segments.layers`)
    coords : (n, 3) float or None, M's reference coordinates if already mapped
    box_sizes : box edge lengths of the fractal dimension, mm
    volume_voxel : voxel edge of the volume estimate, mm (volume only where M is closed)
    progress : callable(fraction, message) or None
    """
    report = reporter(progress, "segment_measures")
    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3 or len(F) == 0:
        raise InputError(f"M must be vertices (n, 3) and triangles (m, 3), got {V.shape}, {F.shape}")
    if F.min() < 0 or F.max() >= len(V):
        raise InputError(f"M's faces index vertices 0..{F.max()} but M has {len(V)} vertices")
    report(0.0, "mapping M")
    if coords is None:
        coords, _ = frame.forward(V, return_flags=True)
    seg = partition.labels(coords)
    edges = layer_bands
    lay = layers(coords[:, 2], edges)
    nl = len(band_edges(edges, "depth", upper=1.0)) + 1
    base = nl + 1

    def groups_of(s, la):
        return s * base + la

    table = {}
    varea = np.zeros(len(V))
    np.add.at(varea, F.ravel(), np.repeat(triangle_areas(V, F) / 3, 3))
    report(0.3, "box counting")
    P, tri = _sample_surface(V, F, min(box_sizes) / C.BOX_SAMPLES_PER_BOX)
    ts, tl = _majority(seg[F]), _majority(lay[F])
    sg, sl = ts[tri], tl[tri]
    fd = box_counting_dimension(np.concatenate([P, P]),
                                np.concatenate([groups_of(sg, sl), groups_of(sg, 0)]), box_sizes)
    notes = []
    vol = {}
    if is_closed_mesh(F):
        report(0.6, "volume")
        vol = _volumes(frame, V, F, partition, edges, volume_voxel, groups_of)
    else:
        notes.append("M is not closed (some edge is not shared by exactly two faces): no volumes")
    for s in sorted(partition.names):
        for la in range(nl + 1):
            m = (seg == s) & ((lay == la) | (la == 0))
            d = coords[m, 2]
            g = groups_of(s, la)
            vv = vol.get(g, 0.0) if la else sum(v for k, v in vol.items() if k // base == s)
            table[g] = {"segment": int(s), "name": partition.names[s], "layer": la, "vertices": int(m.sum()),
                            "area_mm2": float(varea[m].sum()),
                            "volume_mm3": float(vv) if vol else float("nan"),
                            "depth_mean": float(d.mean()) if len(d) else float("nan"),
                            "depth_p95": float(np.percentile(d, 95)) if len(d) else float("nan"),
                            "fractal_dimension": fd[g][0] if g in fd else float("nan"),
                            "fd_r2": fd[g][1] if g in fd else float("nan")}
    report(1.0, "measures ready")
    return RegionTable(rows=list(table.values()), box_sizes=tuple(float(b) for b in box_sizes), notes=notes)
