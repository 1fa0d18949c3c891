"""Which regions and measures of :mod:`core.analysis` the cohort tool records per heart (private).

Segments: the AHA 17 segments of the LV disk with sectors at the heart's own septal landmarks
(:func:`core.analysis.aha_partition`), the 6 RV regions (:func:`core.analysis.rv_partition`).
Measures per segment (all transmural layers together): those of
:func:`core.analysis.segment_measures` plus ``density``: the segment's share of M's surface
area over its share of S's area (1 = as much trabecular surface as the average wall).
"""

import numpy as np

from ..analysis import aha_partition, area_shares, frame_partition, rv_partition, segment_measures

__all__ = []

APICAL = {"LV": (13, 14, 15, 16, 17), "RV": (3, 4)}
"""Apical segments of each ventricle (AHA apical ring + apex; RV apical septal / free wall)."""

MEASURES = ("vertices", "area_mm2", "volume_mm3", "depth_mean", "depth_p95", "fractal_dimension",
            "density")


def partition(ventricle, frame=None):
    """The heart's partition (LV sectors at its landmarks), or the standard one (no frame)."""
    if frame is not None:
        return frame_partition(frame)
    return rv_partition() if ventricle == "RV" else aha_partition(sectors="equal")


def heart_measures(frame, MV, MF, coords):
    """-> ({segment: {measure: value}}, labels (n,), the full RegionTable, S's area shares)."""
    part = partition(frame.ventricle, frame)
    table = segment_measures(frame, MV, MF, part, coords=coords)
    shares = area_shares(frame, part)
    rows = {r["segment"]: r for r in table.rows if r["layer"] == 0}
    total = sum(r["area_mm2"] for r in rows.values()) or 1.0
    out = {}
    for seg, r in rows.items():
        m = {k: r[k] for k in MEASURES if k != "density"}
        m["density"] = (r["area_mm2"] / total) / shares[seg] if shares.get(seg) else float("nan")
        out[int(seg)] = m
    return out, part.labels(coords), table, shares


def apical_density(ventricle, measures, shares):
    """Share of M's area in the apical segments over their share of S's area (one heart)."""
    apical = APICAL[ventricle]
    area = {int(k): v["area_mm2"] for k, v in measures.items()}
    total = sum(area.values()) or 1.0
    s_share = sum(shares[k] for k in apical)
    return float(sum(area[k] for k in apical) / total / s_share) if s_share else float("nan")


def segment_labels_of(ventricle):
    """(k,) int, the segment labels of a ventricle's partition."""
    return np.array(sorted(partition(ventricle).names), int)
