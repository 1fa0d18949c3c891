"""Segments of the flat domain and per-segment measures of one mapped heart (private).

The cohort tool's own minimal segmentation, used until :mod:`core.analysis` provides the
segments and measures; every segment is a polar box ``(r0, r1, t0, t1)`` about the domain's
centre, so labelling, areas and the bull's-eye share one table.

- LV (unit disk, septum centred on +x): the 17 segments of the AHA bull's-eye: basal 1-6 and
  mid 7-12 (60 degree sectors), apical 13-16 (90 degree sectors), apex 17; rings at
  rho = 0.25 / 0.5 / 0.75.
- RV (half disk about (1.25, 0), septal edge on x = 1.25): apical 1-3, mid 4-6, basal 7-9
  (60 degree sectors from -90 degrees), rings at rho = 1/3, 2/3.
"""

import numpy as np

from ..constants import FLAG_OK, LV_APEX_UV, RV_CENTER_UV

__all__ = []

_LV_RINGS = ((0.75, 1.0, 6), (0.5, 0.75, 6), (0.25, 0.5, 4))
_RV_RINGS = ((0.0, 1 / 3, 3), (1 / 3, 2 / 3, 3), (2 / 3, 1.0, 3))
APICAL = {"LV": (13, 14, 15, 16, 17), "RV": (1, 2, 3)}


def segment_table(ventricle):
    """(k, 5) float: label, r0, r1, t0, t1 (radians) of each segment of ``ventricle``'s domain."""
    rows = []
    if ventricle == "LV":
        for r0, r1, n in _LV_RINGS:
            w = 2 * np.pi / n
            for j in range(n):
                rows.append((len(rows) + 1, r0, r1, -w / 2 + j * w, w / 2 + j * w))
        rows.append((17, 0.0, 0.25, -np.pi, np.pi))
    else:
        for r0, r1, n in _RV_RINGS:
            w = np.pi / n
            for j in range(n):
                rows.append((len(rows) + 1, r0, r1, -np.pi / 2 + j * w, -np.pi / 2 + (j + 1) * w))
    return np.array(rows, float)


def _polar(ventricle, xy):
    c = LV_APEX_UV if ventricle == "LV" else RV_CENTER_UV
    d = np.asarray(xy, float)[:, :2] - c
    return np.hypot(d[:, 0], d[:, 1]), np.arctan2(d[:, 1], d[:, 0])


def segment_labels(ventricle, xy):
    """(n,) int16 segment of each flat position ``xy`` (n, 2); 0 where outside the domain or NaN."""
    rho, theta = _polar(ventricle, xy)
    table = segment_table(ventricle)
    out = np.zeros(len(rho), np.int16)
    rho = np.minimum(rho, 1.0)                     # the rim belongs to the outer ring
    for lab, r0, r1, t0, t1 in table:
        tt = (theta - t0) % (2 * np.pi)
        inside = (rho >= r0) & ((rho < r1) | (r1 == 1.0)) & (tt < t1 - t0) & (out == 0)
        out[inside] = int(lab)
    return out


def segment_area_shares(ventricle):
    """{label: share of the domain's area} of each segment."""
    table = segment_table(ventricle)
    area = 0.5 * (table[:, 2] ** 2 - table[:, 1] ** 2) * (table[:, 4] - table[:, 3])
    return dict(zip(table[:, 0].astype(int).tolist(), (area / area.sum()).tolist()))


MEASURES = ("points", "share", "density", "depth_mean", "depth_p90")
"""Per-segment measures: mapped points, their share of the heart's points, density (share over
the segment's share of the domain's area), mean depth and 90th percentile of depth."""


def segment_measures(ventricle, coords, flags, labels):
    """{label: {measure: value}} over the cleanly mapped points (flag 0) of one heart."""
    ok = (flags == FLAG_OK) & (labels > 0)
    total = max(int(np.count_nonzero(ok)), 1)
    shares = segment_area_shares(ventricle)
    out = {}
    for lab, area in shares.items():
        d = coords[ok & (labels == lab), 2]
        share = len(d) / total
        out[lab] = dict(points=int(len(d)), share=share, density=share / area,
                        depth_mean=float(d.mean()) if len(d) else float("nan"),
                        depth_p90=float(np.percentile(d, 90)) if len(d) else float("nan"))
    return out
