"""Which septal landmark is which: the handedness convention, and its check.

Convention (the one of :mod:`core.frame.autolandmarks`, :mod:`core.analysis.segments` and
:mod:`core.synthetic`), in right-handed coordinates: with ``a`` the long axis (apex to the centre
of the base) and ``s`` the direction across the septum from the LV towards the RV,

- **Septal Right** (P_R) is the **anterior** RV insertion, on the side of ``+(a x s)``;
- **Septal Left** (P_L) is the **inferior** (posterior) RV insertion, on the side of ``-(a x s)``.

Seen from the base looking towards the apex, the septal arc runs counter-clockwise from Left to
Right on the LV (clockwise on the RV, whose septum faces the other way); seen from the apex, as in
a short-axis image with the RV on the left, Right is the upper (anterior) insertion.

:func:`check_septal_order` measures the angle from P_L to P_R about ``a`` over the septal arc
(the shorter one, as the flat map takes it): its sign tells a swapped pair. A mirror image of the
heart (left-handed coordinates) flips that sign too; where S has an outflow opening (the aortic
valve of the LV, the pulmonary valve of the RV, both anterior), the opening's side tells a mirrored
surface from a swapped pair.
"""

import numpy as np

from .. import constants as C
from ..errors import info, warning
from .align import boundary_centroid

__all__ = ["septal_angle", "outflow_side", "check_septal_order"]

_SIGN = {"LV": 1.0, "RV": -1.0}     # sign of the Left -> Right angle about a, by the convention


def _axis(fi):
    V = fi.vertices
    c = boundary_centroid(V, fi.loop)
    a = c - V[fi.apex]
    return c, a / max(np.linalg.norm(a), 1e-300)


def septal_angle(fi):
    """Signed angle (degrees, -180..180) from P_L to P_R about the long axis (apex -> base), seen
    against it, for :class:`~core.frame.inputs.FrameInputs` ``fi`` with both septal landmarks."""
    c, a = _axis(fi)
    u = [fi.vertices[i] - c for i in fi.septal]
    u = [x - (x @ a) * a for x in u]
    return float(np.degrees(np.arctan2(np.cross(u[0], u[1]) @ a, u[0] @ u[1])))


def outflow_side(fi):
    """Where the largest inner opening (an outflow valve) lies across the septum: its offset along
    ``a x s`` over the base loop's mean radius (> 0: on the P_R side for the LV), or None without
    inner openings."""
    if not fi.openings:
        return None
    V = fi.vertices
    c, a = _axis(fi)
    u = [V[i] - c for i in fi.septal]
    u = [x - (x @ a) * a for x in u]
    s = u[0] / np.linalg.norm(u[0]) + u[1] / np.linalg.norm(u[1])
    if np.linalg.norm(s) < 1e-9:
        return None
    s /= np.linalg.norm(s)
    biggest = max(fi.openings, key=len)
    radius = float(np.linalg.norm(V[fi.loop] - c, axis=1).mean())
    return float((V[biggest].mean(axis=0) - c) @ np.cross(a, s)) / max(radius, 1e-300)


def check_septal_order(fi, ventricle):
    """Check that P_L / P_R follow the convention -> notes (never silent about a doubt).

    A pair within ``SEPTAL_ORDER_AMBIGUOUS_DEG`` of opposite is reported (the geometry cannot tell
    which arc is the septum); a surface whose outflow opening lies on the inferior side (by more
    than ``OUTFLOW_SIDE_MIN_REL`` of the base radius) is reported as mirrored (fix ``mirror``); a
    pair running the wrong way round as swapped (fix ``swap_septal``). These are warnings, not
    refusals: the side of the outflow opening is measured from the landmarks' own septal
    direction, and frames of non-anatomical surfaces (a hemisphere, test shapes) take any order.
    """
    theta = septal_angle(fi)
    left, right = fi.septal
    if abs(theta) > 180.0 - C.SEPTAL_ORDER_AMBIGUOUS_DEG:
        return [warning(f"the septal landmarks (vertices {left}, {right}) are {abs(theta):.0f} degrees apart "
                        f"around the long axis, nearly opposite: which arc is the septum, and so whether "
                        f"Left and Right are swapped, cannot be told; check that Left is the inferior and "
                        f"Right the anterior RV insertion", fix="septal")]
    side = outflow_side(fi)
    sign = _SIGN[ventricle]
    valve = "aortic" if ventricle == "LV" else "pulmonary"
    if side is not None and abs(side) >= C.OUTFLOW_SIDE_MIN_REL and side * sign < 0:
        return [warning(f"S looks mirrored (left-handed coordinates): its outflow opening (the {valve} "
                        f"valve, the largest inner opening) lies on the inferior side of the septum, where "
                        f"a heart has none; mirror the mesh back (scale one axis by -1) before picking "
                        f"landmarks and building frames", fix="mirror")]
    if theta * sign < 0:
        known = side is not None and abs(side) >= C.OUTFLOW_SIDE_MIN_REL
        unless = ("" if known else "; unless the mesh is mirrored (left-handed coordinates), which S "
                  "without an outflow opening cannot tell: then mirror it back instead")
        return [warning(f"the septal landmarks look swapped: Left (vertex {left}) must be the inferior and "
                        f"Right (vertex {right}) the anterior RV insertion (seen from the base, the septum "
                        f"runs {'counter-' if sign > 0 else ''}clockwise from Left to Right on the "
                        f"{ventricle}); swap them{unless}", fix="swap_septal")]
    if side is not None and abs(side) >= C.OUTFLOW_SIDE_MIN_REL:
        return [info(f"septal order checked: Left inferior, Right anterior, the {valve} opening "
                     f"on the anterior side")]
    return [info("septal order checked by the convention's handedness; without an outflow opening "
                 "S cannot show whether its coordinates are mirrored")]
