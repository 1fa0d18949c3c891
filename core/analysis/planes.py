"""Plane-based Cerqueira partitions on the 3-D surface, and their agreement with the disk (§5.5.4).

Computed on the heart itself, for comparison with the disk partition (paper Fig. 22):

- ``method="equal"``: the long axis runs from the apex to the centre of the base (the
  arc-length centroid of ∂S); planes perpendicular to it cut S into equal thirds (basal, mid,
  apical) and the apex cap (within ``cap_fraction`` of the axis from the apex); basal and mid
  rings are cut into six 60 degree sectors by planes through the axis, the first through the
  mid septum (the bisector of the directions to the two RV insertions P_L, P_R), the apical
  ring into four by two orthogonal planes at 45 degrees to the mid septum.
- ``method="landmarks"``: the same rings (or ``ring_heights`` where the user knows the papillary
  muscle levels), basal and mid rings cut by the planes through the axis and P_R, P_L, and the
  mid septum (Cerqueira's landmark rule).

Numbering and names are the AHA ones (:data:`core.analysis.segments.AHA_NAMES`), anterior on
the side of P_R.
"""

import numpy as np

from .. import constants as C
from ..errors import InputError
from ..frame.align import boundary_centroid
from ..mesh.surface import boundary_loops
from .sampling import surface_samples
from .segments import aha_partition

__all__ = ["agreement", "cerqueira_segments", "disk_vs_planes", "long_axis", "septal_directions"]


def long_axis(frame):
    """(apex (3,) mm, unit axis apex -> base centre (3,), length mm) of the frame's S."""
    V = frame.vertices
    loop = boundary_loops(frame.faces)[0]
    apex = V[frame.landmarks.apex]
    axis = boundary_centroid(V, loop) - apex
    length = float(np.linalg.norm(axis))
    return apex, axis / length, length


def _radial(X, apex, axis):
    R = np.asarray(X, float) - apex
    return R - np.outer(R @ axis, axis)


def septal_directions(frame):
    """The heart's axes from its landmarks -> (apex, long axis, mid septum, anterior), unit (3,).

    The mid septum bisects the directions (perpendicular to the long axis) to P_L and P_R;
    anterior = long axis x mid septum, signed towards P_R (the anterior RV insertion).
    """
    apex, axis, _ = long_axis(frame)
    ins = _radial(frame.vertices[[frame.landmarks.left, frame.landmarks.right]], apex, axis)
    ins /= np.linalg.norm(ins, axis=1)[:, None]
    mid = ins.sum(axis=0)
    if np.linalg.norm(mid) < 1e-9:
        raise InputError("the septal landmarks are opposite each other about the long axis; the mid "
                         "septum is undefined: check P_L and P_R")
    mid /= np.linalg.norm(mid)
    ant = np.cross(axis, mid)
    return apex, axis, mid, (ant if ins[1] @ ant >= 0 else -ant)


def _axial_polar(frame, P):
    """Height fraction along the long axis (0 apex, 1 base) and azimuth from the mid septum."""
    apex, axis, length = long_axis(frame)
    _, _, e1, e2 = septal_directions(frame)
    r = _radial(frame.vertices[frame.landmarks.right], apex, axis)[0]
    half = float(np.arctan2(r @ e2, r @ e1))
    R = _radial(P, apex, axis)
    h = np.clip((np.asarray(P, float) - apex) @ axis / length, 0.0, 1.0)
    return h, np.arctan2(R @ e2, R @ e1), half


def cerqueira_segments(frame, points, method="equal", cap_fraction=C.CERQUEIRA_CAP_FRACTION,
                       ring_heights=None):
    """AHA labels (1..17) of points of the heart by Cerqueira's planes on the 3-D mesh.

    Parameters
    ----------
    frame : Frame (LV) -- gives S, its apex and the septal landmarks
    points : (n, 3) float, mm
    method : "equal" or "landmarks" (see the module docstring)
    cap_fraction : float, fraction of the long axis from the apex that is the apex cap (17)
    ring_heights : (2,) float or None, heights (fractions of the long axis from the apex) of the
        apical/mid and mid/basal planes; default (1/3, 2/3)

    Returns
    -------
    (n,) int64
    """
    if frame.ventricle != "LV":
        raise InputError("Cerqueira's 17 segments are defined for the LV")
    if method not in ("equal", "landmarks"):
        raise InputError(f"method must be 'equal' or 'landmarks', got {method!r}")
    r1, r2 = (1 / 3, 2 / 3) if ring_heights is None else ring_heights
    h, az, half = _axial_polar(frame, points)
    part = aha_partition(half, (cap_fraction, r1, r2), "equal" if method == "equal" else "landmarks")
    return part.labels(h[:, None] * np.column_stack([np.cos(az), np.sin(az)]))


def agreement(labels_a, labels_b, weights=None):
    """Fraction of the total weight (e.g. area) where two labelings agree -> float in [0, 1]."""
    a, b = np.asarray(labels_a), np.asarray(labels_b)
    w = np.ones(len(a)) if weights is None else np.asarray(weights, float)
    if a.shape != b.shape or w.shape != a.shape:
        raise InputError(f"labelings and weights must have one entry per element, got shapes "
                         f"{a.shape}, {b.shape}, {w.shape}")
    return float(w[a == b].sum() / w.sum())


def disk_vs_planes(frame, partition, level=C.SURFACE_SAMPLE_LEVEL, cap_fraction=C.CERQUEIRA_CAP_FRACTION):
    """Agreement of a disk partition with both Cerqueira partitions, as fractions of S's area.

    Returns a dict: ``equal``, ``landmarks`` (agreement fractions), ``per_segment`` (label ->
    (share of S's area on the disk, by equal planes, by landmark planes)).
    """
    s = surface_samples(frame, level)
    disk = partition.labels(s.xy)
    out = {"per_segment": {}}
    labs = {"disk": disk}
    for method in ("equal", "landmarks"):
        labs[method] = cerqueira_segments(frame, s.points, method, cap_fraction)
        out[method] = agreement(disk, labs[method], s.area)
    total = s.area.sum()
    for lab in sorted(partition.names):
        out["per_segment"][lab] = tuple(float(s.area[labs[k] == lab].sum() / total)
                                        for k in ("disk", "equal", "landmarks"))
    return out
