"""Trabeculation atlases of a mapped cohort: where trabecular material lies, how deep, per segment.

From each mapped heart's ``reference.ply`` (M in the reference frame, cleanly mapped points only):

- per (x, y) bin of the disk (half disk for an RV) and depth band: the fraction of hearts with
  trabecular material there (at least one point of M);
- per (x, y) bin: the trabecular depth extent of each heart (the largest depth of its material
  in the bin), its mean and sd over the hearts with material there;
- per segment and measure (``summary.json``): mean, sd and quantiles across hearts.

:meth:`Atlas.save` writes one ``.npz``; :func:`write_blender_meshes` a coloured flat mesh and a
voxel volume in the unit cylinder (PLY with vertex colours: Blender's PLY importer shows them;
the atlas values travel as extra vertex properties, read by :func:`core.read_mesh`);
:func:`plot_atlas` a PNG (matplotlib, optional).
"""

import csv
import json
import os
import warnings
from dataclasses import dataclass

import numpy as np

from ..constants import FLAG_OK, RV_CENTER_UV
from ..errors import InputError
from ..io import read_mesh, write_mesh
from ..io._common import open_npz
from ._regions import MEASURES, segment_labels_of

__all__ = ["Atlas", "AtlasMesh", "build_atlas", "load_atlas", "group_ratio", "atlas_meshes",
           "atlas_title", "write_blender_meshes", "DEPTH_BANDS", "QUANTILES"]

DEPTH_BANDS = (0.0, 0.05, 0.1, 0.2, 0.4, 1.0)
"""Default depth bands (normalized depth d: 0 on S, 1 on H)."""
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


@dataclass
class Atlas:
    """A cohort atlas (see the module docstring).

    Attributes
    ----------
    ventricle : str; ids : (h,) str, the hearts used
    xedges : (nx + 1,) float; yedges : (ny + 1,) float; bands : (nb + 1,) float
    in_domain : (nx, ny) bool, bin centres inside the flat domain
    fraction : (nx, ny, nb) float, share of hearts with material in each bin and band
    fraction_any : (nx, ny) float, share of hearts with material in the bin at any depth
    depth_mean, depth_sd : (nx, ny) float, trabecular depth extent (NaN: no heart has material)
    n_material : (nx, ny) int, hearts with material in the bin
    segments : (k,) int; measures : (q,) str
    per_heart : (h, k, q) float, each heart's segment measures
    apical : (h,) float, each heart's apical density (M's area share in the apical segments over
        S's; see :mod:`core.cohort._regions`)
    stats : (k, q, 2 + len(QUANTILES)) float, mean, sd and the quantiles across hearts
    """
    ventricle: str
    ids: np.ndarray
    xedges: np.ndarray
    yedges: np.ndarray
    bands: np.ndarray
    in_domain: np.ndarray
    fraction: np.ndarray
    fraction_any: np.ndarray
    depth_mean: np.ndarray
    depth_sd: np.ndarray
    n_material: np.ndarray
    segments: np.ndarray
    measures: np.ndarray
    per_heart: np.ndarray
    apical: np.ndarray
    stats: np.ndarray

    def save(self, path):
        """Write the atlas to one ``.npz`` (no pickle); :func:`load_atlas` reads it back."""
        arrays = {k: np.asarray(v) for k, v in self.__dict__.items()}
        arrays["ventricle"] = np.array(self.ventricle)
        arrays["quantiles"] = np.array(QUANTILES)
        tmp = f"{os.fspath(path)}.tmp-{os.getpid()}.npz"
        np.savez_compressed(tmp, **arrays)
        os.replace(tmp, path)


def load_atlas(path):
    """Read an atlas written by :meth:`Atlas.save`."""
    with open_npz(path, "atlas") as z:
        names = [f for f in Atlas.__dataclass_fields__]
        missing = [n for n in names if n not in z.files]
        if missing:
            raise InputError(f"{path} is not a CardioMap atlas (missing {', '.join(missing)})")
        kw = {n: z[n] for n in names}
    kw["ventricle"] = str(kw["ventricle"])
    return Atlas(**kw)


def _grid(ventricle, bins):
    if int(bins) != bins or bins < 2:
        raise InputError(f"bins must be an integer >= 2, got {bins!r}")
    bins = int(bins)
    if ventricle == "LV":
        xe = np.linspace(-1.0, 1.0, bins + 1)
    else:
        xe = np.linspace(RV_CENTER_UV[0], RV_CENTER_UV[0] + 1.0, bins // 2 + 1)
    ye = np.linspace(-1.0, 1.0, bins + 1)
    xc, yc = 0.5 * (xe[1:] + xe[:-1]), 0.5 * (ye[1:] + ye[:-1])
    X, Y = np.meshgrid(xc, yc, indexing="ij")
    cx = 0.0 if ventricle == "LV" else RV_CENTER_UV[0]
    return xe, ye, np.hypot(X - cx, Y) <= 1.0


def _heart_bins(path, xe, ye, bands):
    """Presence (nx, ny, nb) bool and depth extent (nx, ny) (NaN: none) of one heart."""
    V, _, pd = read_mesh(path, return_point_data=True)
    need = ("cardiomap_x", "cardiomap_y", "cardiomap_depth", "cardiomap_flag")
    if not all(k in pd for k in need):
        raise InputError(f"{path} lacks the cardiomap_* point data; it is not a cohort reference.ply")
    ok = pd["cardiomap_flag"].astype(np.int64) == FLAG_OK
    x, y, d = pd["cardiomap_x"][ok], pd["cardiomap_y"][ok], pd["cardiomap_depth"][ok]
    nx, ny, nb = len(xe) - 1, len(ye) - 1, len(bands) - 1
    i = np.clip(np.searchsorted(xe, x, side="right") - 1, 0, nx - 1)
    j = np.clip(np.searchsorted(ye, y, side="right") - 1, 0, ny - 1)
    k = np.clip(np.searchsorted(bands, d, side="right") - 1, 0, nb - 1)
    inside = (x >= xe[0]) & (x <= xe[-1]) & (y >= ye[0]) & (y <= ye[-1])
    i, j, k, d = i[inside], j[inside], k[inside], d[inside]
    presence = np.zeros(nx * ny * nb, bool)
    presence[(i * ny + j) * nb + k] = True
    extent = np.full(nx * ny, -np.inf)
    np.maximum.at(extent, i * ny + j, d)
    extent[~np.isfinite(extent)] = np.nan
    return presence.reshape(nx, ny, nb), extent.reshape(nx, ny)


def _select(run_dir, where):
    """Summaries of the ok hearts of a run (summary.csv order) matching ``where`` {column: value}."""
    hearts = os.path.join(os.fspath(run_dir), "hearts")
    if not os.path.exists(os.path.join(os.fspath(run_dir), "summary.csv")):
        raise InputError(f"{run_dir} holds no finished cohort run (no summary.csv); run "
                         "`python -m core.cohort run MANIFEST --out DIR` to the end first")
    try:
        with open(os.path.join(os.fspath(run_dir), "summary.csv"), newline="") as fh:
            rows = list(csv.DictReader(fh))
        out = []
        for r in rows:
            if r["status"] != "ok" or any(str(r.get(c, "")) != str(v) for c, v in (where or {}).items()):
                continue
            with open(os.path.join(hearts, r["id"], "summary.json")) as fh:
                out.append(json.load(fh))
    except (UnicodeDecodeError, csv.Error, KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{run_dir} holds a damaged cohort run ({type(exc).__name__}: {exc}); run "
                         "`python -m core.cohort run MANIFEST --out DIR` again") from None
    return out


def _segment_stats(summaries, segments):
    per = np.array([[[s["segments"][str(k)][m] for m in MEASURES] for k in segments]
                    for s in summaries], float)
    with warnings.catch_warnings():                  # segments without material stay NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        sd = np.nanstd(per, 0, ddof=1) if len(per) > 1 else np.full(per.shape[1:], np.nan)
        stats = np.concatenate([np.nanmean(per, 0)[..., None], sd[..., None],
                                np.moveaxis(np.nanquantile(per, QUANTILES, axis=0), 0, -1)], axis=-1)
    return per, stats


def build_atlas(run_dir, bins=32, bands=DEPTH_BANDS, where=None):
    """Build the atlas of a finished cohort run -> :class:`Atlas`.

    Parameters
    ----------
    run_dir : str, a folder written by :func:`core.cohort.run_cohort`
    bins : int, bins across the disk (an RV's half disk gets bins / 2 along x)
    bands : (nb + 1,) float, increasing depth band edges in [0, 1]
    where : dict, optional, keep only hearts whose summary.csv columns have these values
        (e.g. ``{"group": "dense"}``)
    """
    bands = np.asarray(bands, float)
    if bands.ndim != 1 or len(bands) < 2 or np.any(np.diff(bands) <= 0) or bands[0] < 0 or bands[-1] > 1:
        raise InputError(f"bands must be increasing depth edges within [0, 1], got {bands.tolist()}")
    summaries = _select(run_dir, where)
    if not summaries:
        raise InputError(f"no mapped heart of {run_dir} matches {where or 'the run'}; check --where")
    kinds = {s["ventricle"] for s in summaries}
    if len(kinds) > 1:
        raise InputError("the run mixes LV and RV hearts; build one atlas per ventricle with "
                         "--where ventricle=LV (or RV)")
    ventricle = kinds.pop()
    xe, ye, in_domain = _grid(ventricle, bins)
    pres, ext = [], []
    for s in summaries:
        ref = os.path.join(os.fspath(run_dir), "hearts", s["id"], "reference.ply")
        p, e = _heart_bins(ref, xe, ye, bands)
        pres.append(p)
        ext.append(e)
    pres, ext = np.array(pres), np.array(ext)
    n_mat = np.count_nonzero(np.isfinite(ext), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n_mat > 0, np.nansum(ext, 0) / np.maximum(n_mat, 1), np.nan)
        var = np.nansum((ext - mean) ** 2, 0) / np.maximum(n_mat - 1, 1)
    sd = np.where(n_mat > 1, np.sqrt(var), np.nan)
    segments = segment_labels_of(ventricle)
    per, stats = _segment_stats(summaries, segments)
    return Atlas(ventricle=ventricle, ids=np.array([s["id"] for s in summaries]), xedges=xe, yedges=ye,
                 bands=bands, in_domain=in_domain, fraction=pres.mean(0),
                 fraction_any=pres.any(axis=3).mean(0), depth_mean=mean, depth_sd=sd,
                 n_material=n_mat, segments=segments, measures=np.array(MEASURES), per_heart=per,
                 apical=np.array([s["apical_density"] for s in summaries], float),
                 stats=stats)


def group_ratio(values_a, values_b, n_boot=4000, level=0.95, seed=0):
    """Ratio of means mean(a) / mean(b) with a percentile bootstrap confidence interval.

    Returns
    -------
    ratio, low, high : float
    """
    a, b = np.asarray(values_a, float), np.asarray(values_b, float)
    if len(a) < 2 or len(b) < 2:
        raise InputError(f"each group needs at least 2 hearts, got {len(a)} and {len(b)}")
    rng = np.random.default_rng(seed)
    ra = a[rng.integers(0, len(a), (n_boot, len(a)))].mean(1)
    rb = b[rng.integers(0, len(b), (n_boot, len(b)))].mean(1)
    q = np.quantile(ra / rb, [(1 - level) / 2, (1 + level) / 2])
    return float(a.mean() / b.mean()), float(q[0]), float(q[1])


def _ramp(v):
    """(n, 3) uint8 colours of values in [0, 1]: dark blue -> teal -> yellow (NaN grey)."""
    stops = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], float)
    v = np.asarray(v, float)
    t = np.clip(np.nan_to_num(v, nan=0.0), 0, 1) * (len(stops) - 1)
    i = np.minimum(t.astype(int), len(stops) - 2)
    c = stops[i] + (stops[i + 1] - stops[i]) * (t - i)[:, None]
    c[~np.isfinite(v)] = 160
    return np.round(c).astype(np.uint8)


def _boxes(lo, hi):
    """Unshared cubes (8 vertices, 12 triangles each) spanning lo..hi (n, 3)."""
    corner = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    V = lo[:, None, :] + corner[None] * (hi - lo)[:, None, :]
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    tri = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    F = (np.arange(len(lo))[:, None, None] * 8 + tri[None]).reshape(-1, 3)
    return V.reshape(-1, 3), F


@dataclass(frozen=True)
class AtlasMesh:
    """One mesh of an atlas (:func:`atlas_meshes`), in the reference frame's coordinates.

    Attributes
    ----------
    name : str, ``"flat"`` or ``"volume"``
    V : (n, 3) float, x, y on the unit disk (half disk for an RV), z = depth d
    F : (m, 3) int
    point_data : dict {name: (n,) array}, the atlas values per vertex and its colour
        (``red``, ``green``, ``blue``, uint8)
    legend : tuple of str, what the colour and each value mean (one line each)
    """
    name: str
    V: np.ndarray
    F: np.ndarray
    point_data: dict
    legend: tuple


RAMP_TEXT = "0 dark blue, 0.5 teal, 1 yellow (grey: no value)"
"""The colours of :func:`_ramp` in words (for legends)."""


def atlas_title(atlas):
    """One line naming the atlas: ventricle, hearts, bins and depth bands."""
    bands = ", ".join(f"[{a:g}, {b:g})" for a, b in zip(atlas.bands[:-1], atlas.bands[1:]))
    return (f"{atlas.ventricle} atlas of {len(atlas.ids)} hearts, {len(atlas.xedges) - 1} x "
            f"{len(atlas.yedges) - 1} bins, depth bands d in {bands}")


def atlas_meshes(atlas, min_fraction=0.05):
    """The atlas as meshes -> [:class:`AtlasMesh`] (flat, then volume when a cell qualifies).

    * flat: one quad per bin of the domain at z = 0 (unit disk / half disk), coloured by the
      fraction of hearts with material at any depth; vertex properties ``fraction_any``,
      ``depth_mean``, ``depth_sd``, ``n_material`` and ``fraction_band<k>``;
    * volume: one box per (bin, depth band) with ``fraction >= min_fraction``, in the unit
      cylinder (z = depth), coloured by that fraction; vertex property ``fraction``.
    """
    xe, ye, b = atlas.xedges, atlas.yedges, atlas.bands
    I, J = np.nonzero(atlas.in_domain)
    lo = np.column_stack([xe[I], ye[J], np.zeros(len(I))])
    hi = np.column_stack([xe[I + 1], ye[J + 1], np.zeros(len(I))])
    corner = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    V = (lo[:, None, :2] + corner[None] * (hi - lo)[:, None, :2]).reshape(-1, 2)
    V = np.column_stack([V, np.zeros(len(V))])
    F = (np.arange(len(I))[:, None, None] * 4 + np.array([[0, 1, 2], [0, 2, 3]])[None]).reshape(-1, 3)
    cells = dict(fraction_any=atlas.fraction_any[I, J], depth_mean=atlas.depth_mean[I, J],
                 depth_sd=atlas.depth_sd[I, J], n_material=atlas.n_material[I, J].astype(np.int32))
    cells.update({f"fraction_band{k}": atlas.fraction[I, J, k] for k in range(len(b) - 1)})
    col = _ramp(cells["fraction_any"])
    pd = {k: np.repeat(v, 4) for k, v in cells.items()}
    pd.update(red=np.repeat(col[:, 0], 4), green=np.repeat(col[:, 1], 4), blue=np.repeat(col[:, 2], 4))
    bands = [f"fraction_band{k}: share of hearts with material at d in [{b[k]:g}, {b[k + 1]:g})"
             for k in range(len(b) - 1)]
    out = [AtlasMesh("flat", V, F, pd, (
        f"flat: one square per bin of the {'disk' if atlas.ventricle == 'LV' else 'half disk'}; "
        f"colour = share of hearts with trabecular material at any depth: {RAMP_TEXT}",
        "fraction_any: that share; n_material: hearts with material in the bin",
        "depth_mean, depth_sd: the depth extent d of the material (mean, sd over those hearts)",
        *bands))]
    I, J, K = np.nonzero((atlas.fraction >= min_fraction) & atlas.in_domain[:, :, None])
    if len(I):
        BV, BF = _boxes(np.column_stack([xe[I], ye[J], b[K]]),
                        np.column_stack([xe[I + 1], ye[J + 1], b[K + 1]]))
        frac = atlas.fraction[I, J, K]
        col = np.repeat(_ramp(frac), 8, axis=0)
        out.append(AtlasMesh("volume", BV, BF, dict(fraction=np.repeat(frac, 8), red=col[:, 0],
                                                    green=col[:, 1], blue=col[:, 2]), (
            f"volume: one box per bin and depth band (z = d) where at least {min_fraction:g} of the "
            f"hearts have material; colour = that share: {RAMP_TEXT}",
            "fraction: that share")))
    return out


def write_blender_meshes(atlas, prefix, min_fraction=0.05):
    """Write ``<prefix>_flat.ply`` and ``<prefix>_volume.ply`` (importable into Blender): the
    meshes of :func:`atlas_meshes`, their values as extra vertex properties.

    Returns
    -------
    (flat_path, volume_path) : str (volume_path None when no cell reaches ``min_fraction``)
    """
    paths = {"flat": f"{os.fspath(prefix)}_flat.ply", "volume": None}
    for mesh in atlas_meshes(atlas, min_fraction):
        paths[mesh.name] = f"{os.fspath(prefix)}_{mesh.name}.ply"
        write_mesh(paths[mesh.name], mesh.V, mesh.F, point_data=mesh.point_data)
    return paths["flat"], paths["volume"]
