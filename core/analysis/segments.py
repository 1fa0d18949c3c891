"""Regions of the planar domain: AHA 17 segments, RV regions, user partitions (paper §5.5.4).

A partition labels flat points ``(x, y)`` of the frame's domain (after the radial warp) with
positive integers (0 = in no region).  Points of the heart get their label through the forward
map, S's vertices through ``frame.surface_uv``, mapped results through their stored (x, y).

AHA 17 segments on the LV disk (Cerqueira et al. 2002).  The disk has the septum on +x, the
septal landmarks at angles -a (P_L) and +a (P_R).  By the left/right convention of
:mod:`core.frame.autolandmarks` P_R is the *anterior* RV insertion and P_L the *inferior* one,
so the disk is the bull's-eye mirrored left-right (the bull's-eye is seen from the apex with
the septum on the left; :func:`to_bullseye` converts).  Rings by disk radius
(``constants.AHA_RING_RADII``: cap 0.2, rings of equal width), sectors by angle:

- ``sectors="landmarks"`` (default): basal and mid rings cut at P_R, at the mid septum (+x), at
  P_L and at the three opposite angles (the landmark rule of Cerqueira et al.: planes through
  the long axis and the RV insertions); the septal segments 2, 3, 8, 9 lie between P_L and P_R.
- ``sectors="equal"``: six 60 degree sectors from the mid septum.
- The apical ring always has four 90 degree sectors, the septal one centred on the mid septum.

RV half disk (``x >= 1.25``, septal edge on ``x = 1.25``, P_L at (1.25, -1), P_R at (1.25, 1),
apex at (1.75, 0)): 6 regions, ``inlet / apical / outlet x septal / free wall``; apical = within
``constants.RV_APICAL_RADIUS`` of the apex, inlet = the rest with y < 0 (P_L side, the tricuspid
inlet), outlet = y >= 0 (P_R side, the outflow tract); septal = the first
``constants.RV_SEPTAL_FRACTION`` of the way from the septal edge to the arc.
"""

from dataclasses import dataclass

import numpy as np

from .. import constants as C
from ..errors import InputError

__all__ = [
    "AHA_NAMES",
    "RV_NAMES",
    "Partition",
    "PolarPartition",
    "PolygonPartition",
    "RVPartition",
    "aha_partition",
    "aha_segments",
    "frame_partition",
    "label_points",
    "layers",
    "layers_mm",
    "polygon_partition",
    "ring_sector_partition",
    "rv_partition",
    "rv_segments",
    "septal_half_angle",
    "surface_labels",
    "to_bullseye",
]

AHA_NAMES = {1: "basal anterior", 2: "basal anteroseptal", 3: "basal inferoseptal",
             4: "basal inferior", 5: "basal inferolateral", 6: "basal anterolateral",
             7: "mid anterior", 8: "mid anteroseptal", 9: "mid inferoseptal", 10: "mid inferior",
             11: "mid inferolateral", 12: "mid anterolateral", 13: "apical anterior",
             14: "apical septal", 15: "apical inferior", 16: "apical lateral", 17: "apex"}
AHA_SEPTAL = (2, 3, 8, 9, 14)
RV_NAMES = {1: "inlet septal", 2: "inlet free wall", 3: "apical septal", 4: "apical free wall",
            5: "outlet septal", 6: "outlet free wall"}
_TWO_PI = 2.0 * np.pi


class Partition:
    """Regions of a planar domain: ``labels(xy) -> (n,) int`` (0 = none), ``names``."""

    ventricle = "LV"
    names: dict = None           # {label: name}, set by each partition

    def labels(self, xy):
        raise NotImplementedError

    def _xy(self, xy):
        xy = np.asarray(xy, float)
        if xy.ndim != 2 or xy.shape[1] < 2:
            raise InputError(f"flat points must be an (n, 2) array of (x, y) (or (n, 3) with depth), "
                             f"got shape {xy.shape}")
        return xy[:, :2]


@dataclass(frozen=True)
class _Ring:
    r_in: float
    r_out: float
    edges: np.ndarray        # (k + 1,) increasing angles, edges[-1] = edges[0] + 2 pi
    labels: np.ndarray       # (k,) int


class PolarPartition(Partition):
    """Rings x angular sectors about ``centre``; each ring has its own sector edges and labels."""

    def __init__(self, rings, names=None, ventricle="LV", centre=(0.0, 0.0)):
        self.rings = []
        for r_in, r_out, edges, labels in rings:
            edges = np.asarray(edges, float)
            labels = np.asarray(labels, np.int64)
            if not (0 <= r_in < r_out) or len(edges) != len(labels) + 1 or np.any(np.diff(edges) <= 0) \
                    or abs(edges[-1] - edges[0] - _TWO_PI) > 1e-9:
                raise InputError(f"a ring needs 0 <= r_in < r_out and sector edges that increase "
                                 f"once around the circle (k + 1 angles for k labels), got r "
                                 f"{r_in}..{r_out}, {len(edges)} edges for {len(labels)} labels")
            self.rings.append(_Ring(float(r_in), float(r_out), edges, labels))
        self.names = dict(names or {int(v): f"region {int(v)}" for r in self.rings for v in r.labels})
        self.ventricle, self.centre = ventricle, np.asarray(centre, float)

    def polar(self, xy):
        d = self._xy(xy) - self.centre
        return np.hypot(d[:, 0], d[:, 1]), np.arctan2(d[:, 1], d[:, 0])

    def labels(self, xy):
        r, th = self.polar(xy)
        out = np.zeros(len(r), np.int64)
        last = max(ring.r_out for ring in self.rings)
        for ring in self.rings:
            inside = (r >= ring.r_in) & ((r < ring.r_out) | ((ring.r_out == last) & (r <= last * (1 + 1e-9))))
            t = np.mod(th[inside] - ring.edges[0], _TWO_PI) + ring.edges[0]
            k = np.clip(np.searchsorted(ring.edges, t, side="right") - 1, 0, len(ring.labels) - 1)
            out[inside] = ring.labels[k]
        return out


class PolygonPartition(Partition):
    """User polygons in disk coordinates; a point takes the label of the first polygon holding it."""

    def __init__(self, polygons, names=None, ventricle="LV"):
        self.polygons = []
        for label, poly in polygons:
            P = np.asarray(poly, float)
            if P.ndim != 2 or P.shape[1] != 2 or len(P) < 3 or int(label) <= 0:
                raise InputError(f"each polygon is (label > 0, (p >= 3, 2) vertices in disk "
                                 f"coordinates), got label {label!r}, shape {P.shape}")
            self.polygons.append((int(label), P))
        self.names = dict(names or {lab: f"region {lab}" for lab, _ in self.polygons})
        self.ventricle = ventricle

    def labels(self, xy):
        xy = self._xy(xy)
        out = np.zeros(len(xy), np.int64)
        x, y = xy[:, 0], xy[:, 1]
        for label, P in reversed(self.polygons):           # the first polygon wins
            inside = np.zeros(len(xy), bool)
            Q = np.roll(P, -1, axis=0)
            for (x0, y0), (x1, y1) in zip(P, Q):            # even-odd rule, vectorized over points
                cross = (y0 > y) != (y1 > y)
                with np.errstate(divide="ignore", invalid="ignore"):
                    xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
                inside ^= cross & (x < xc)
            out[inside] = label
        return out


class RVPartition(Partition):
    """The 6 RV regions of the half disk (see the module docstring)."""

    ventricle = "RV"

    def __init__(self, apical_radius=C.RV_APICAL_RADIUS, septal_fraction=C.RV_SEPTAL_FRACTION):
        if not (0 < apical_radius < 1 and 0 < septal_fraction < 1):
            raise InputError(f"apical_radius and septal_fraction must lie in (0, 1), got "
                             f"{apical_radius!r}, {septal_fraction!r}")
        self.apical_radius, self.septal_fraction = float(apical_radius), float(septal_fraction)
        self.names = dict(RV_NAMES)

    def labels(self, xy):
        xy = self._xy(xy)
        x, y = xy[:, 0] - C.RV_CENTER_UV[0], xy[:, 1]
        half_width = np.sqrt(np.clip(1.0 - y * y, 1e-12, None))
        free = x / half_width >= self.septal_fraction
        apical = np.hypot(xy[:, 0] - C.RV_APEX_UV[0], y) < self.apical_radius
        band = np.where(apical, 1, np.where(y < 0, 0, 2))
        out = 1 + 2 * band + free
        out[(x < -1e-9) | (np.hypot(x, y) > 1 + 1e-9)] = 0
        return out.astype(np.int64)


def _check_radii(radii, n):
    radii = tuple(float(r) for r in radii)
    if len(radii) != n or any(b <= a for a, b in zip((0.0,) + radii, radii + (1.0,))):
        raise InputError(f"ring radii must be {n} increasing numbers in (0, 1) (disk units), got {radii}")
    return radii


def septal_half_angle(frame):
    """Half the angle between P_L and P_R on the LV disk (radians; P_L at -a, P_R at +a)."""
    if frame.ventricle != "LV":
        raise InputError("AHA segments are defined on the LV disk; for an RV frame use rv_segments")
    uv = frame.surface_uv[[frame.landmarks.left, frame.landmarks.right]]
    ang = np.arctan2(uv[:, 1], uv[:, 0])
    return float(0.5 * (ang[1] - ang[0]))


def aha_partition(half_angle=np.pi / 3, radii=C.AHA_RING_RADII, sectors="landmarks"):
    """The AHA 17-segment partition of the LV disk -> :class:`PolarPartition`.

    Parameters
    ----------
    half_angle : float, radians
        Angle of P_R above the mid septum (+x); P_L sits at -half_angle.  Take it from a frame
        with :func:`septal_half_angle` (used only with ``sectors="landmarks"``).
    radii : 3 floats, disk units
        Outer radius of the apex cap (17), of the apical ring (13-16), of the mid ring (7-12);
        the basal ring (1-6) reaches the boundary.
    sectors : "landmarks" or "equal"
    """
    r0, r1, r2 = _check_radii(radii, 3)
    if sectors == "equal":
        a = np.pi / 3
    elif sectors == "landmarks":
        a = float(half_angle)
        if not 0 < a < np.pi / 2:
            raise InputError(f"the septal landmarks span {np.degrees(2 * a):.1f} degrees of the disk; "
                             "the septum must be shorter than half the base: check P_L and P_R")
    else:
        raise InputError(f"sectors must be 'landmarks' or 'equal', got {sectors!r}")
    # counter-clockwise on the disk from P_L: inferoseptal, anteroseptal, anterior, anterolateral,
    # inferolateral, inferior
    edges = np.array([-a, 0.0, a, np.pi - a, np.pi, np.pi + a, _TWO_PI - a])
    basal = np.array([3, 2, 1, 6, 5, 4])
    q = np.pi / 4
    apical_edges = np.array([-q, q, 3 * q, 5 * q, 7 * q])
    rings = [(r2, 1.0, edges, basal), (r1, r2, edges, basal + 6),
             (r0, r1, apical_edges, np.array([14, 13, 16, 15])),
             (0.0, r0, np.array([0.0, _TWO_PI]), np.array([17]))]
    return PolarPartition(rings, names=AHA_NAMES, ventricle="LV")


def ring_sector_partition(rings=3, sectors=6, radii=None, start_angle=0.0, ventricle="LV"):
    """A user partition of the disk: ``rings`` x ``sectors`` -> :class:`PolarPartition`.

    Labels ``ring * sectors + sector + 1``, ring 0 at the boundary (base), sectors counter-
    clockwise on the disk from ``start_angle`` (radians, 0 = mid septum for the LV).  ``radii``
    (rings - 1 increasing values in (0, 1)) defaults to rings of equal width.  RV: the half disk
    about (1.25, 0), sectors spanning its half circle from -90 degrees.
    """
    if int(rings) < 1 or int(sectors) < 1:
        raise InputError(f"rings and sectors must be positive integers, got {rings!r}, {sectors!r}")
    rings, sectors = int(rings), int(sectors)
    radii = _check_radii(radii if radii is not None else np.arange(1, rings) / rings, rings - 1)
    bounds = (0.0,) + radii + (1.0,)
    if ventricle == "RV":
        centre, span, start = C.RV_CENTER_UV, np.pi, -np.pi / 2
    else:
        centre, span, start = (0.0, 0.0), _TWO_PI, float(start_angle)
    edges = start + span * np.arange(sectors + 1) / sectors
    labels = np.arange(1, sectors + 1)
    if ventricle == "RV":                      # the rest of the circle (x < 1.25) is outside: label 0
        edges = np.append(edges, start + _TWO_PI)
        labels = np.append(labels, 0)
    ring_list = [(bounds[rings - 1 - k], bounds[rings - k], edges, labels + k * sectors * (labels > 0))
                 for k in range(rings)]
    return PolarPartition(ring_list, ventricle=ventricle, centre=centre)


def polygon_partition(polygons, names=None, ventricle="LV"):
    """A user partition by polygons in disk coordinates: ``[(label, (p, 2) vertices), ...]``."""
    return PolygonPartition(polygons, names, ventricle)


def rv_partition(apical_radius=C.RV_APICAL_RADIUS, septal_fraction=C.RV_SEPTAL_FRACTION):
    """The 6-region RV partition of the half disk -> :class:`RVPartition`."""
    return RVPartition(apical_radius, septal_fraction)


def frame_partition(frame, sectors="landmarks", radii=C.AHA_RING_RADII):
    """The standard partition of a frame's domain: AHA 17 segments (LV) or the 6 RV regions."""
    if frame.ventricle == "RV":
        return rv_partition()
    return aha_partition(septal_half_angle(frame), radii, sectors)


def _check_ventricle(frame, partition):
    if partition.ventricle != frame.ventricle:
        raise InputError(f"the partition is defined on the {partition.ventricle} domain but the frame "
                         f"is of an {frame.ventricle}: use aha_segments for an LV, rv_segments for an RV")


def label_points(frame, partition, points=None, coords=None, return_flags=False):
    """Labels of points of the heart (through ``frame.forward``) or of reference coordinates.

    Parameters
    ----------
    frame : Frame
    partition : Partition
    points : (n, 3) float, mm, or None
    coords : (n, 2) or (n, 3) float, reference (x, y[, d]), or None (exactly one of the two)
    return_flags : bool
        Also return the forward map's flags ((n,) int32, zeros for ``coords``).

    Returns
    -------
    (n,) int64 labels (0 = outside every region)
    """
    _check_ventricle(frame, partition)
    if (points is None) == (coords is None):
        raise InputError("pass either points (mm, mapped through the frame) or coords (reference x, y)")
    if points is not None:
        coords, flags = frame.forward(points, return_flags=True)
    else:
        coords = np.asarray(coords, float)
        flags = np.zeros(len(coords), np.int32)
    labels = partition.labels(coords)
    return (labels, flags) if return_flags else labels


def aha_segments(frame, points=None, coords=None, radii=C.AHA_RING_RADII, sectors="landmarks",
                 return_flags=False):
    """AHA 17-segment labels (1..17) of points in an LV (mm) or of reference coordinates.

    >>> from core import build_frame
    >>> from core.synthetic import hemisphere, hemisphere_landmarks
    >>> V, F = hemisphere(30.0, 2.0)
    >>> il, ir, ap = hemisphere_landmarks(V, F)
    >>> frame = build_frame(V, F, "LV", (il, ir), apex=ap, voxel_size=2.0)
    >>> points = np.array([[0.0, 5.0, -20.0], [0.0, 0.0, -25.0], [20.0, 0.0, -10.0]])
    >>> seg = aha_segments(frame, points)              # through the forward map
    >>> seg.tolist()                                   # the apex is segment 17
    [7, 17, 3]
    >>> xy = frame.forward(points)[:, :2]
    >>> bool((aha_segments(frame, coords=xy) == seg).all())   # flat (x, y) of the disk
    True

    See :func:`aha_partition` for ``radii`` and ``sectors`` and :func:`label_points` for the rest.
    """
    part = aha_partition(septal_half_angle(frame), radii, sectors)
    return label_points(frame, part, points, coords, return_flags)


def rv_segments(frame, points=None, coords=None, apical_radius=C.RV_APICAL_RADIUS,
                septal_fraction=C.RV_SEPTAL_FRACTION, return_flags=False):
    """RV region labels (1..6, :data:`RV_NAMES`) of points in an RV or of reference coordinates."""
    return label_points(frame, rv_partition(apical_radius, septal_fraction), points, coords, return_flags)


def surface_labels(frame, partition):
    """Labels of the vertices of S (from ``frame.surface_uv``) -> (len(frame.vertices),) int64."""
    _check_ventricle(frame, partition)
    return partition.labels(frame.surface_uv)


def to_bullseye(xy):
    """LV disk coordinates -> bull's-eye coordinates (seen from the apex: septum left, anterior up)."""
    xy = np.array(xy, float)
    xy[:, 0] *= -1.0
    return xy


def layers(depth, bands=C.LAYER_BANDS):
    """Transmural layer 1..k from depth d (layer 1 at S); ``bands`` an int (equal bands) or edges.

    ``bands=(0.2, 0.5)`` gives 3 layers: d < 0.2, 0.2 <= d < 0.5, d >= 0.5.  NaN depth -> 0.
    """
    d = np.asarray(depth, float)
    edges = band_edges(bands, "depth", upper=1.0)
    out = np.searchsorted(edges, d, side="right").astype(np.int64) + 1
    out[~np.isfinite(d)] = 0
    return out


def band_edges(bands, what, upper=None):
    if np.ndim(bands) == 0:
        k = int(bands)
        if k < 1 or upper is None:
            raise InputError(f"bands must be a positive number of equal {what} bands or increasing "
                             f"edges, got {bands!r}")
        return np.arange(1, k) / k * upper
    edges = np.asarray(bands, float)
    if edges.ndim != 1 or np.any(np.diff(edges) <= 0) or np.any(edges <= 0):
        raise InputError(f"{what} band edges must be positive and increasing, got {bands!r}")
    return edges


def layers_mm(frame, points, edges_mm):
    """Transmural layer 1..k by arc length from S along the streamline (mm).

    ``edges_mm`` increasing distances, e.g. ``(1, 2, 4)``: layer 1 is within 1 mm of S.
    The arc length to S is ``l_S = d / (1 - d) * l_H`` with ``l_H`` the frame's arc length to H.
    Returns ``(layers (n,) int64, l_S (n,) float mm)``.
    """
    P = np.asarray(points, float)
    coords, _ = frame.forward(P, return_flags=True)
    edges = band_edges(edges_mm, "mm")
    ls = arc_length_from_s(frame, P, coords[:, 2])
    out = np.searchsorted(edges, ls, side="right").astype(np.int64) + 1
    out[~np.isfinite(ls)] = 0
    return out, ls


def arc_length_from_s(frame, points, depth):
    """Arc length (mm) from S along the streamline of each point, given its depth d."""
    lh = frame.arc_length.value(frame.base.to_local(np.asarray(points, float)))
    d = np.asarray(depth, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(d < 1.0, d / (1.0 - d) * lh, np.inf)
