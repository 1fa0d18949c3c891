"""Which septal landmark is which: the handedness convention, and its check.

Convention (the one of :mod:`core.frame.autolandmarks`, :mod:`core.analysis.segments` and
:mod:`core.synthetic`), in right-handed coordinates: with ``a`` the long axis (apex to the centre
of the base) and ``s`` the direction across the septum from the LV towards the RV,

- **Septal Right** (P_R) is the **anterior** RV insertion, on the side of ``+(a x s)``;
- **Septal Left** (P_L) is the **inferior** (posterior) RV insertion, on the side of ``-(a x s)``.

Seen from the base looking towards the apex, the septal arc runs counter-clockwise from Left to
Right on the LV (clockwise on the RV, whose septum faces the other way); seen from the apex, as in
a short-axis image with the RV on the left, Right is the upper (anterior) insertion.

The check (:func:`septal_order`, :func:`check_septal_order`) measures no angle about a centre
(an RV's crescent-shaped base may hold its own centroid outside): the base loop, projected along
``a``, turns one way about the axis (the sign of its enclosed area); the septal arc is the arc from
P_L to P_R that the flat map takes for the septum (the shorter by arc length, as the LV's disk
and the RV's half disk place the boundary, or for the RV the arc holding ``septal_vertex``); that
arc running with or against the loop's turn is the pair's handedness. A pair within
``SEPTAL_ORDER_AMBIGUOUS_DEG`` of opposite on the flat map's boundary cannot be told (either arc
may be the septum). A mirror image of the heart (left-handed coordinates) flips the handedness
too; where S has an outflow opening (the aortic valve of the LV, the pulmonary valve of the RV,
both anterior), the opening's side tells a mirrored surface from a swapped pair.

Verdicts: a swapped pair and a mirrored surface are refused (:class:`~core.errors.InputError`,
fix ``swap_septal`` / ``mirror``), a pair the geometry cannot tell is a warning (fix ``septal``),
a pair that follows the convention an information note. The rule holds for every surface, a
hemisphere or a test shape too (each has a handedness): there is no switch to turn it off, as
swapping the two indices always satisfies it (a shape with an inner opening that is no outflow
valve may need its landmarks on the other side of that opening, or the mesh mirrored).
"""

from dataclasses import dataclass

import numpy as np

from .. import constants as C
from ..errors import InputError, info, warning
from .align import boundary_centroid

__all__ = ["SeptalOrder", "septal_order", "septal_angle", "outflow_side", "check_septal_order",
           "mirrored_error", "swapped_text", "unless_mirrored"]

_SIGN = {"LV": 1.0, "RV": -1.0}     # the turn of the septal arc Left -> Right about a, by the convention
_VALVE = {"LV": "aortic", "RV": "pulmonary"}


@dataclass(frozen=True)
class SeptalOrder:
    """What the geometry says about a septal pair (see :func:`septal_order`).

    Attributes
    ----------
    angle : float, degrees
        From P_L to P_R along the septal arc on the flat map's boundary (arc length x 360 over the
        base loop's length), signed by the arc's turn about ``a`` (> 0: counter-clockwise seen
        from the base; the convention's sign is + for the LV, - for the RV)
    outflow : float or None
        :func:`outflow_side` (None without an inner opening)
    verdict : "ok", "swapped", "mirrored" or "ambiguous"
    """

    angle: float
    outflow: float | None
    verdict: str

    @property
    def outflow_known(self):
        """True where an outflow opening lies clearly to one side of the septum."""
        return self.outflow is not None and abs(self.outflow) >= C.OUTFLOW_SIDE_MIN_REL


def _axis(fi):
    V = fi.vertices
    c = boundary_centroid(V, fi.loop)
    a = c - V[fi.apex]
    return c, a / max(np.linalg.norm(a), 1e-300)


def _arcs(fi, septal_vertex=None):
    """(septal arc, other arc, forward, fraction, told): the septal arc from P_L to P_R as loop
    vertices (``forward``: in the loop's order), the other arc from P_R back to P_L, the septal
    arc's share of the loop's length, and whether ``septal_vertex`` chose it."""
    V, loop = fi.vertices, np.asarray(fi.loop)
    b = len(loop)
    pos = {int(v): k for k, v in enumerate(loop)}
    kl, kr = pos[int(fi.septal[0])], pos[int(fi.septal[1])]
    fwd = loop[(kl + np.arange((kr - kl) % b + 1)) % b]
    bwd = loop[(kl - np.arange((kl - kr) % b + 1)) % b]

    def length(path):
        return float(np.linalg.norm(np.diff(V[path], axis=0), axis=1).sum())

    lf, lb = length(fwd), length(bwd)
    if septal_vertex is not None and int(septal_vertex) in pos:
        forward, told = int(septal_vertex) in set(fwd.tolist()), True
    else:
        forward, told = lf <= lb, False                     # as core.frame.flatten chooses it
    arc, other = (fwd, bwd[::-1]) if forward else (bwd, fwd[::-1])
    return arc, other, forward, (lf if forward else lb) / max(lf + lb, 1e-300), told


def _midpoint(V, path):
    """The point halfway along a polyline of vertices ``path`` (by arc length)."""
    P = V[path]
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    half = cum[-1] / 2
    k = min(int(np.searchsorted(cum, half, side="right")) - 1, len(seg) - 1)
    t = (half - cum[k]) / max(seg[k], 1e-300)
    return P[k] + t * (P[k + 1] - P[k])


def _turn(fi, a, c):
    """+1 when the base loop, in its stored order, turns counter-clockwise about ``a``, -1 when
    clockwise, 0 when its projection encloses (nearly) no area."""
    P = fi.vertices[fi.loop] - c
    P = P - np.outer(P @ a, a)
    area = 0.5 * float(np.cross(P, np.roll(P, -1, axis=0)).sum(axis=0) @ a)
    scale = float((P * P).sum(axis=1).mean())
    return 0.0 if abs(area) <= 1e-6 * scale else float(np.sign(area))


def septal_angle(fi, septal_vertex=None):
    """Signed angle (degrees) from P_L to P_R along the septal arc (see :class:`SeptalOrder`),
    for :class:`~core.frame.inputs.FrameInputs` ``fi`` with both septal landmarks."""
    c, a = _axis(fi)
    _, _, forward, fraction, _ = _arcs(fi, septal_vertex)
    return (1.0 if forward else -1.0) * _turn(fi, a, c) * 360.0 * fraction


def outflow_side(fi, septal_vertex=None):
    """Where the largest inner opening (an outflow valve) lies across the septum: its offset
    along ``a x d`` over the base loop's mean radius, with ``d`` from the middle of the other arc
    to the middle of the septal arc (towards the septum: ``s`` for the LV, ``-s`` for the RV), so
    > 0 on the LV's anterior side and < 0 on the RV's; None without inner openings. It does not
    depend on the pair's order."""
    if not fi.openings:
        return None
    V = fi.vertices
    c, a = _axis(fi)
    arc, other, _, _, _ = _arcs(fi, septal_vertex)
    d = _midpoint(V, arc) - _midpoint(V, other)
    d -= (d @ a) * a
    if np.linalg.norm(d) < 1e-9:
        return None
    d /= np.linalg.norm(d)
    biggest = max(fi.openings, key=len)
    radius = float(np.linalg.norm(V[fi.loop] - c, axis=1).mean())
    return float((V[biggest].mean(axis=0) - c) @ np.cross(a, d)) / max(radius, 1e-300)


def septal_order(fi, ventricle, septal_vertex=None):
    """The geometry's verdict on the septal pair of ``fi`` for ``ventricle`` -> :class:`SeptalOrder`
    (the rule of the module docstring; nothing raised)."""
    c, a = _axis(fi)
    _, _, forward, fraction, told = _arcs(fi, septal_vertex)
    turn = (1.0 if forward else -1.0) * _turn(fi, a, c)
    angle = turn * 360.0 * fraction
    sign = _SIGN[ventricle]
    if turn == 0.0 or (not told and 360.0 * fraction > 180.0 - C.SEPTAL_ORDER_AMBIGUOUS_DEG):
        return SeptalOrder(angle, None, "ambiguous")
    side = outflow_side(fi, septal_vertex)
    order = SeptalOrder(angle, side, "ok")
    if order.outflow_known and side * sign < 0:
        return SeptalOrder(angle, side, "mirrored")
    if turn * sign < 0:
        return SeptalOrder(angle, side, "swapped")
    return order


def mirrored_error(ventricle, what="S"):
    """The refusal of surface ``what`` whose outflow opening shows it mirrored (fix ``mirror``)."""
    return InputError(f"{what} looks mirrored (left-handed coordinates): its outflow opening (the "
                      f"{_VALVE[ventricle]} valve, the largest inner opening) lies on the inferior side "
                      f"of the septum, where a heart has none; mirror the mesh back (scale one axis by "
                      f"-1) before picking landmarks and building frames (unless the septal landmarks "
                      f"are not at the RV insertions at all: both lie where the septum meets the free "
                      f"wall)", fix="mirror")


def unless_mirrored(order):
    """The clause a swapped pair's message ends with where S cannot show a mirror image."""
    return ("" if order.outflow_known else
            "; unless the mesh is mirrored (left-handed coordinates), which S without an outflow "
            "opening cannot tell: then mirror it back instead")


def swapped_text(left, right, ventricle):
    """What is wrong with a swapped pair (vertices ``left``, ``right`` as given)."""
    turn = "counter-clockwise" if ventricle == "LV" else "clockwise"
    return (f"the septal landmarks are swapped: Left (vertex {left}) must be the inferior and Right "
            f"(vertex {right}) the anterior RV insertion (seen from the base, the septum runs {turn} "
            f"from Left to Right on the {ventricle}; these run the other way)")


def check_septal_order(fi, ventricle, septal_vertex=None):
    """Check that P_L / P_R of ``fi`` follow the convention -> notes; raise where they do not.

    Raises :class:`~core.errors.InputError` for a mirrored surface (an outflow opening on the
    inferior side by more than ``OUTFLOW_SIDE_MIN_REL`` of the base radius; fix ``mirror``) and
    for a pair running the wrong way round (fix ``swap_septal``). Returns a warning (fix
    ``septal``) for a pair within ``SEPTAL_ORDER_AMBIGUOUS_DEG`` of opposite, whose order the
    geometry cannot tell, else an information note.
    """
    left, right = fi.septal
    order = septal_order(fi, ventricle, septal_vertex)
    if order.verdict == "ambiguous":
        return [warning(f"the septal landmarks (vertices {left}, {right}) are {abs(order.angle):.0f} degrees "
                        f"apart along the base edge, nearly opposite: which arc is the septum, and so "
                        f"whether Left and Right are swapped, cannot be told; check that Left is the "
                        f"inferior and Right the anterior RV insertion", fix="septal")]
    if order.verdict == "mirrored":
        raise mirrored_error(ventricle)
    if order.verdict == "swapped":
        raise InputError(swapped_text(left, right, ventricle) + "; swap them" + unless_mirrored(order),
                         fix="swap_septal")
    if order.outflow_known:
        return [info(f"septal order checked: Left inferior, Right anterior, the {_VALVE[ventricle]} "
                     f"opening on the anterior side")]
    return [info("septal order checked by the convention's handedness; without an outflow opening "
                 "S cannot show whether its coordinates are mirrored")]
