"""A synthetic cohort: many hearts of varying shape with trabecular networks and a planted difference.

Each heart is a bounding surface S (:func:`~core.synthetic.shapes.lv_ellipsoid` or
:func:`~core.synthetic.shapes.rv_crescent` with random semi-axes, then :func:`bumpy`) and a
detailed mesh M (a :func:`~core.synthetic.network.trabecular_network` with random strands,
papillary muscles and false tendons).  The hearts of the ``"dense"`` group get extra
trabeculae whose midpoints lie in the apical third of the long axis: a denser apical network,
the known truth an atlas must recover.  :func:`write_synthetic_cohort` writes the meshes and a
manifest for ``python -m core.cohort run``.
"""

import csv
import json
import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..io import write_mesh
from ..mesh.surface import boundary_loops
from ._mesh import _merge
from .network import trabecular_network
from .shapes import (
    bumpy,
    bumpy_limit,
    lv_ellipsoid,
    lv_ellipsoid_landmarks,
    rv_crescent,
    rv_crescent_landmarks,
)

__all__ = ["CohortHeart", "synthetic_cohort", "synthetic_heart", "write_synthetic_cohort",
           "APICAL_FRACTION", "GROUPS"]

APICAL_FRACTION = 1.0 / 3.0
"""The apical zone: points within this fraction of the apex-to-base distance from the apex."""

GROUPS = ("sparse", "dense")
"""Group names: ``"dense"`` hearts carry the planted extra apical trabeculae."""

_SHAPE_RANGES = {
    "LV": dict(a=(22.0, 28.0), b=(19.0, 25.0), c=(44.0, 56.0), base_height=(6.0, 14.0)),
    "RV": dict(a=(17.0, 23.0), b=(28.0, 36.0), c=(48.0, 60.0), base_height=(3.0, 8.0)),
}


@dataclass
class CohortHeart:
    """One synthetic heart.

    Attributes
    ----------
    id : str
    ventricle : "LV" or "RV"
    group : str, one of :data:`GROUPS`
    S : ((n, 3) float64 mm, (m, 3) int64), the bounding surface
    M : ((p, 3) float64 mm, (q, 3) int64), the detailed mesh
    septal : (int, int), septal landmarks of S; apex : int, apex vertex of S
    truth : dict
        ``shape`` (the generator's parameters), ``n_strands``, ``n_apical_extra``,
        ``apical_vertices`` (vertices of M in the apical zone) and ``apical_fraction``
        (their share of M's vertices).
    """
    id: str
    ventricle: str
    group: str
    S: tuple
    M: tuple
    septal: tuple
    apex: int
    truth: dict = field(default_factory=dict)


def _apical_height(V, apex, centre, points):
    """Height of ``points`` along apex -> base centre as a fraction of that distance."""
    axis = centre - V[apex]
    return (points - V[apex]) @ axis / float(axis @ axis)


def _apical_strands(V, F, seed, count, apex, septal, network):
    """``count`` extra trabeculae of M whose centreline midpoint lies in the apical zone."""
    if count == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    centre = V[boundary_loops(F)[0]].mean(0)
    got, need, rnd = [], count, 0
    while need > 0 and rnd < 6:
        NV, NF, strands = trabecular_network(V, F, n_strands=6 * need, seed=seed + 7919 * rnd,
                                             n_papillary=0, n_false_tendons=0, apex=apex,
                                             septal=septal, **network)
        ends = np.cumsum([s.n_vertices for s in strands])
        starts = ends - np.array([s.n_vertices for s in strands])
        mids = np.array([s.centreline[len(s.centreline) // 2] for s in strands])
        apical = np.flatnonzero(_apical_height(V, apex, centre, mids) < APICAL_FRACTION)[:need]
        for k in apical:
            keep = np.all((NF >= starts[k]) & (NF < ends[k]), axis=1)
            got.append((NV[starts[k]:ends[k]], NF[keep] - starts[k]))
        need -= len(apical)
        rnd += 1
    if need > 0:
        raise InputError(f"only {count - need} of {count} apical trabeculae fit inside this surface; "
                         "lower n_apical_extra or use a larger shape")
    return _merge(got)


def synthetic_heart(index, seed=0, ventricle="LV", group="sparse", n_strands=140,
                    n_apical_extra=50, edge_length=1.5, amplitude=(0.5, 2.5), **network):
    """One heart of a synthetic cohort (see :func:`synthetic_cohort`), reproducible from (seed, index).

    Parameters
    ----------
    index : int
        Position in the cohort (the heart's random stream is ``(seed, index)``).
    seed : int
    ventricle : "LV" or "RV"
    group : "sparse" or "dense"
        ``"dense"`` adds ``n_apical_extra`` trabeculae in the apical zone.
    n_strands : int
        Trabeculae of the base network (wall-uniform); with the defaults M has about 40-50 k
        vertices for an LV.
    n_apical_extra : int
    edge_length : float, mm
        Edge length of S.
    amplitude : (float, float), mm
        Range of the :func:`bumpy` deformation.
    **network
        Further keyword arguments of :func:`trabecular_network` (``radius``, ``length``, ...).

    Returns
    -------
    CohortHeart
    """
    if ventricle not in _SHAPE_RANGES:
        raise InputError(f"ventricle must be 'LV' or 'RV', got {ventricle!r}")
    if group not in GROUPS:
        raise InputError(f"group must be one of {GROUPS}, got {group!r}")
    rng = np.random.default_rng([int(seed), int(index)])
    shape = {k: float(rng.uniform(*r)) for k, r in _SHAPE_RANGES[ventricle].items()}
    make = lv_ellipsoid if ventricle == "LV" else rv_crescent
    V, F = make(**shape, edge_length=edge_length)
    shape["amplitude"] = float(rng.uniform(*amplitude))
    shape["bump_seed"] = int(rng.integers(2**31))
    # a few draws (2 hearts in 200) would fold this shape: those get 95 % of the largest safe one
    limit = bumpy_limit(V, F, seed=shape["bump_seed"])
    if shape["amplitude"] > limit:
        shape["amplitude"] = 0.95 * limit
    V = bumpy(V, F, amplitude=shape["amplitude"], seed=shape["bump_seed"])
    left, right, apex = (lv_ellipsoid_landmarks if ventricle == "LV" else rv_crescent_landmarks)(V, F)
    net_seed = int(rng.integers(2**31))
    NV, NF, _ = trabecular_network(V, F, n_strands=n_strands, seed=net_seed, apex=apex,
                                   septal=(left, right), **network)
    extra = int(n_apical_extra) if group == "dense" else 0
    parts = [(NV, NF), _apical_strands(V, F, net_seed + 1, extra, apex, (left, right), network)]
    MV, MF = _merge([p for p in parts if len(p[0])])
    h = _apical_height(V, apex, V[boundary_loops(F)[0]].mean(0), MV)
    n_apical = int(np.count_nonzero(h < APICAL_FRACTION))
    truth = dict(shape=shape, n_strands=int(n_strands), n_apical_extra=extra,
                 apical_vertices=n_apical, apical_fraction=n_apical / len(MV))
    return CohortHeart(id=f"heart{index:04d}", ventricle=ventricle, group=group, S=(V, F),
                       M=(MV, MF), septal=(int(left), int(right)), apex=int(apex), truth=truth)


def _groups(n_hearts, dense_fraction):
    """Dense hearts spread evenly through the cohort (0.5: sparse, dense, sparse, ...)."""
    i = np.arange(n_hearts)
    dense = np.floor((i + 1) * dense_fraction + 1e-9) > np.floor(i * dense_fraction + 1e-9)
    return [GROUPS[int(d)] for d in dense]


def _check_counts(n_hearts, dense_fraction):
    if int(n_hearts) != n_hearts or n_hearts < 1:
        raise InputError(f"n_hearts must be a positive integer, got {n_hearts!r}")
    if not 0.0 <= float(dense_fraction) <= 1.0:
        raise InputError(f"dense_fraction must lie in [0, 1], got {dense_fraction!r}")


def synthetic_cohort(n_hearts, seed=0, ventricle="LV", dense_fraction=0.5, **heart):
    """Generate ``n_hearts`` synthetic hearts; a share ``dense_fraction`` has a denser apical network.

    Dense hearts are spread evenly (0.5: sparse, dense, sparse, ...), so any prefix of the
    cohort is balanced.  Each heart depends only on ``(seed, index)``.

    Parameters
    ----------
    n_hearts : int
    seed : int
    ventricle : "LV" or "RV"
    dense_fraction : float in [0, 1]
    **heart
        Keyword arguments of :func:`synthetic_heart`.

    Yields
    ------
    CohortHeart
    """
    _check_counts(n_hearts, dense_fraction)
    for i, group in enumerate(_groups(int(n_hearts), dense_fraction)):
        yield synthetic_heart(i, seed=seed, ventricle=ventricle, group=group, **heart)


def _write_heart(out_dir, index, group, seed, ventricle, landmarks, heart):
    """Generate heart ``index`` and write its meshes -> (manifest row, truth)."""
    h = synthetic_heart(index, seed=seed, ventricle=ventricle, group=group, **heart)
    s_rel, m_rel = f"meshes/{h.id}_S.ply", f"meshes/{h.id}_M.ply"
    write_mesh(os.path.join(out_dir, s_rel), *h.S)
    write_mesh(os.path.join(out_dir, m_rel), *h.M)
    given = landmarks == "given"
    row = {"id": h.id, "detailed": m_rel, "surface": s_rel, "ventricle": h.ventricle,
           "septal": f"{h.septal[0]};{h.septal[1]}" if given else "",
           "apex": str(h.apex) if given else "", "group": h.group}
    return row, dict(h.truth, group=h.group)


def write_synthetic_cohort(out_dir, n_hearts, seed=0, ventricle="LV", dense_fraction=0.5,
                           landmarks="given", workers=1, **heart):
    """Write a synthetic cohort as meshes + ``manifest.csv`` + ``truth.json`` under ``out_dir``.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Created if missing; holds ``meshes/<id>_S.ply``, ``meshes/<id>_M.ply``.
    n_hearts, seed, ventricle, dense_fraction, **heart
        See :func:`synthetic_cohort`.
    landmarks : "given" or "auto"
        Write the generator's septal landmarks and apex into the manifest, or leave them empty
        (automatic landmarks: for an LV the +x rule of :mod:`core.cohort.heart`).
    workers : int
        Processes generating hearts (the result does not depend on it).

    Returns
    -------
    manifest : str
        Path of ``manifest.csv`` (columns ``id,detailed,surface,ventricle,septal,apex,group``).
    """
    if landmarks not in ("given", "auto"):
        raise InputError(f"landmarks must be 'given' or 'auto', got {landmarks!r}")
    _check_counts(n_hearts, dense_fraction)
    out_dir = os.fspath(out_dir)
    os.makedirs(os.path.join(out_dir, "meshes"), exist_ok=True)
    jobs = [(out_dir, i, g, seed, ventricle, landmarks, heart)
            for i, g in enumerate(_groups(int(n_hearts), dense_fraction))]
    if int(workers) > 1:
        import multiprocessing as mp
        with mp.get_context("spawn").Pool(int(workers)) as pool:
            results = pool.starmap(_write_heart, jobs)
    else:
        results = [_write_heart(*job) for job in jobs]
    rows = [r for r, _ in results]
    path = os.path.join(out_dir, "manifest.csv")
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(out_dir, "truth.json"), "w") as fh:
        json.dump({"seed": seed, "ventricle": ventricle, "apical_zone_fraction": APICAL_FRACTION,
                   "hearts": {r["id"]: t for r, t in results}}, fh, indent=1)
    return path
