"""One-step preparation of a ventricle mesh as segmentation tools export it.

:func:`prepare_surface` turns a raw triangle mesh (seams of duplicated vertices, duplicate and
degenerate faces, a few non-manifold spots, small holes, mis-wound patches, loose pieces) into
a valid bounding surface S whose boundary loops are the openings of the ventricle (valve
annuli, outflow tracts), and says what it changed, with counts and the share of the area.  It
refuses, naming what to do instead, where no local edit gives a valid S.

Openings and holes are told apart by the rule of :func:`core.mesh.holes.hole_reasons` (size
relative to S and to the longest loop, number of vertices, width; thresholds in
:mod:`core.constants`): a hole is filled with a fair patch (:mod:`.holes`), an opening is kept and
listed in ``report.openings``.  :func:`core.build_frame` applies the same rule and refuses holes.
"""

from dataclasses import dataclass, field

import numpy as np

from .. import constants as C
from ..common.checks import check_arrays, listed as _list, require_indices_in_range
from ..errors import InputError, Note, warning
from .holes import _MAX_HOLE_VERTICES, classify_loops, fill_hole
from .repair import (
    RepairLog,
    _compose,
    _drop_faces,
    keep_largest_component,
    make_winding_consistent,
    merge_duplicate_vertices,
    remove_degenerate_faces,
    remove_duplicate_faces,
    remove_unreferenced_vertices,
)
from .surface import (
    _group_rows,
    _repeated_index,
    _walk_boundary,
    face_areas,
    nonmanifold_elements,
    validate_surface,
)

__all__ = ["Opening", "PrepareReport", "prepare_surface", "check_heart_size"]

_EXTRACT_HINT = ("use Extract Bounding Surface instead (Python: core.bounding_surface(V, F)), which "
                 "wraps any detailed or broken mesh in a new valid S")


@dataclass
class Opening:
    """A boundary loop of S kept as an opening of the ventricle.

    Attributes
    ----------
    loop : (k,) int64
        Vertex indices (of the prepared S) in order, oriented like the faces' winding.
    perimeter : float, mm
    centre : (3,) float64, mm
        Mean of the loop's vertices.
    """

    loop: np.ndarray
    perimeter: float
    centre: np.ndarray

    @property
    def n_vertices(self):
        return len(self.loop)


@dataclass
class PrepareReport:
    """What :func:`prepare_surface` did.

    Attributes
    ----------
    area_kept : float
        Share (0...1) of the input's surface area (duplicate and degenerate faces counted once)
        still in S, on the input's own faces.
    area_added : float
        Area of the hole patches, as a share of the input's area.
    changes : list of str
        One line per change, with counts; the first says so when more than
        ``core.constants.AREA_CHANGE_NOTICE`` of the area was removed or added.
    openings : list of Opening
        The boundary loops kept that are openings, longest first (``loop`` indexes the output
        vertices).
    holes_filled : list of float
        Perimeter (mm) of each hole that was filled.
    holes_kept : list of Opening
        Boundary loops that are holes by the rule of :func:`core.mesh.holes.hole_reasons` but were
        not filled (``fill_holes=False``, or more than ``HOLE_MAX_VERTICES`` vertices): never
        listed as openings; :func:`core.build_frame` refuses them.
    vertex_map : (n_input,) int64
        Output index of each input vertex, ``-1`` if removed (merged ones map to their keeper).
    extent : float, mm
        Largest side of the input's bounding box.
    """

    area_kept: float
    area_added: float
    changes: list
    openings: list
    holes_filled: list
    vertex_map: np.ndarray
    extent: float
    n_vertices: int = 0
    n_faces: int = 0
    notes: list = field(default_factory=list)
    holes_kept: list = field(default_factory=list)

    @property
    def all_notes(self):
        """``changes`` then ``notes``, each a :class:`core.Note` (a removed or added area above
        ``AREA_CHANGE_NOTICE``: a warning; the rest information)."""
        return [Note.from_value(c) for c in self.changes + self.notes]

    def summary(self):
        """Human-readable text: the headline, then one line per change."""
        ops = ", ".join(f"{o.perimeter:.0f} mm" for o in self.openings) or "none"
        head = (f"prepared S: {self.n_vertices} vertices, {self.n_faces} faces, "
                f"{100 * self.area_kept:.2f} % of the area kept, {len(self.openings)} opening(s) "
                f"(perimeters {ops}), {len(self.holes_filled)} hole(s) filled"
                + (f", {len(self.holes_kept)} hole(s) kept" if self.holes_kept else ""))
        return "\n".join([head] + [f"- {c}" for c in self.changes] + self.notes)


def check_heart_size(V, what="the surface"):
    """Refuse a mesh whose size is implausible for a heart in millimetres.

    Parameters
    ----------
    V : (n, 3) float, mm
    what : str
        Name used in the message.

    Returns
    -------
    extent : float, mm
        Largest side of the bounding box of the finite vertices.

    Raises
    ------
    InputError
        The extent lies outside ``core.constants.HEART_SIZE_MM``; the message names the unit
        the numbers most likely are in and the scale factor to mm.
    """
    V = np.asarray(V, np.float64)
    fin = V[np.isfinite(V).all(axis=1)]
    if len(fin) == 0:
        raise InputError(f"{what} has no finite vertex: nothing to measure")
    extent = float((fin.max(axis=0) - fin.min(axis=0)).max())
    lo, hi = C.HEART_SIZE_MM
    if lo <= extent <= hi:
        return extent
    guess = ("; check the unit of the mesh (in Blender: Mesh Unit in the CardioMap panel) or of the "
             "file it came from")
    for unit, factor in (("m", 1000.0), ("cm", 10.0), ("µm", 0.001)):
        if lo <= extent * factor <= hi:
            guess = (f"; the numbers look like {unit}: scale by {factor:g} to mm (in Blender set Mesh "
                     f"Unit to {unit} in the CardioMap panel)")
            break
    raise InputError(f"{what} is {extent:.4g} mm across, but a heart is {lo:g}-{hi:g} mm across: "
                     f"the mesh is not in millimetres{guess}")


def _start_log(n, m):
    return RepairLog([], n, m, n, m, np.arange(n), np.arange(m))


def _resolve_nonmanifold(V, F, log, changes):
    """Remove the faces at non-manifold edges and vertices until the mesh is manifold."""
    removed = 0
    for _ in range(C.PREPARE_MAX_NONMANIFOLD_ROUNDS):
        nm_e, nm_v = nonmanifold_elements(V, F)
        if not (len(nm_e) or len(nm_v)):
            break
        bad = np.zeros(len(V), bool)
        bad[nm_v] = True
        at_v = bad[F].any(axis=1)
        at_e = np.zeros(len(F), bool)
        if len(nm_e):
            n = len(V)
            keys = np.sort(nm_e, axis=1) @ np.array([n, 1])
            for a, b in ((0, 1), (1, 2), (2, 0)):
                e = np.sort(F[:, [a, b]], axis=1) @ np.array([n, 1])
                at_e |= np.isin(e, keys)
        remove = at_v | at_e
        V, F, step = _drop_faces("resolve_nonmanifold", V, F, remove, "")
        log = _compose(log, step)
        removed += int(remove.sum())
        if len(nm_e) or len(nm_v):
            changes.append(f"removed {int(remove.sum())} faces at {len(nm_e)} non-manifold edges and "
                           f"{len(nm_v)} non-manifold vertices (the holes left are filled below)")
    nm_e, nm_v = nonmanifold_elements(V, F)
    if len(nm_e) or len(nm_v):
        raise InputError(f"prepare_surface: the mesh stays non-manifold after removing the faces at "
                         f"its non-manifold spots {C.PREPARE_MAX_NONMANIFOLD_ROUNDS} times ({len(nm_e)} "
                         f"edges, {len(nm_v)} vertices left): it is not a surface with a few bad spots; "
                         + _EXTRACT_HINT)
    return V, F, log


def _step(fn, V, F, log, changes, count):
    V, F, s = fn(V, F)
    k = count(s)
    if k:
        changes.append(s.notes[0].split(": ", 1)[1])
    return V, F, _compose(log, s)


def _clean(V, F, tol, changes):
    """Seams, degenerate and duplicate faces, non-manifold spots, loose pieces, winding."""
    log = _start_log(len(V), len(F))
    V, F, s = merge_duplicate_vertices(V, F, tol)
    if len(s.merged_vertices):
        changes.append(f"merged {len(s.merged_vertices)} duplicated vertices (seams) into "
                       f"{len(np.unique(s.merged_vertices[:, 1]))}")
    log = _compose(log, s)
    V, F, log = _step(remove_degenerate_faces, V, F, log, changes,
                      lambda s: len(s.removed_faces))
    V, F, log = _step(remove_duplicate_faces, V, F, log, changes,
                      lambda s: len(s.removed_faces))
    V, F, log = _resolve_nonmanifold(V, F, log, changes)
    if len(F) == 0:
        raise InputError("prepare_surface: no face is left after removing the non-manifold ones; "
                         + _EXTRACT_HINT)
    V, F, log = _step(keep_largest_component, V, F, log, changes, lambda s: len(s.removed_faces))
    V, F, s = make_winding_consistent(V, F)
    if len(s.flipped_faces):
        changes.append(f"flipped {len(s.flipped_faces)} faces wound against their neighbours")
    log = _compose(log, s)
    return V, F, log


def _fill_small_holes(V, F, max_perimeter, changes):
    """Fill every boundary loop that is a hole (:func:`~core.mesh.holes.classify_loops`; with
    ``max_perimeter`` mm given: every loop shorter than that); returns (V, F, filled perimeters)."""
    loops, bad = _walk_boundary(F, len(V))
    if len(bad):
        raise InputError(f"prepare_surface: {len(bad)} boundary vertices are pinch points (vertices "
                         f"{_list(bad)}); " + _EXTRACT_HINT)
    is_open, per = classify_loops(V, F, loops, max_perimeter)
    filled, too_big = [], 0
    n_faces_before = len(F)
    for lp, p, opening in zip(loops, per, is_open, strict=True):
        if not opening:
            if len(lp) > _MAX_HOLE_VERTICES:
                too_big += 1
                continue
            V, F, _ = fill_hole(V, F, lp)
            filled.append(p)
    if filled:
        changes.append(f"filled {len(filled)} holes (perimeters "
                       f"{', '.join(f'{p:.1f}' for p in filled)} mm) with {len(F) - n_faces_before} "
                       f"faces (fair patches)")
    if too_big:
        changes.append(f"could not fill {too_big} hole(s) of more than {_MAX_HOLE_VERTICES} vertices")
    return V, F, filled


def _input_area(V, F):
    """Area of the input counting each distinct non-degenerate face once (mm^2)."""
    fin = np.isfinite(V).all(axis=1)
    ok = ~_repeated_index(F) & fin[F].all(axis=1)
    Fk = F[ok]
    if len(Fk) == 0:
        return 0.0
    group, first = _group_rows(np.sort(Fk, axis=1))
    Fk = Fk[first]
    return float(face_areas(V, Fk).sum())


def prepare_surface(V, F, max_hole_perimeter=None, fill_holes=True, check_size=True,
                    max_area_removed=C.PREPARE_MAX_AREA_REMOVED):
    """Make a valid bounding surface S of a ventricle mesh as segmentation tools export it.

    In order: merge duplicated vertices (seams; tolerance ``PREPARE_MERGE_TOL_REL`` x the
    bounding-box diagonal), drop degenerate and duplicate faces, remove the faces at
    non-manifold edges and vertices, keep the largest piece, make the winding consistent,
    fill the small holes (Liepa's fair hole filling) and keep the large loops as openings.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    max_hole_perimeter : float, mm, optional
        Loops shorter than this are holes and get filled; default: the rule of
        :func:`core.mesh.holes.hole_reasons` (``HOLE_MAX_PERIMETER_REL`` x sqrt(area of the mesh),
        ``HOLE_MAX_PERIMETER_LOOP_REL`` x the longest loop, ``OPENING_MIN_VERTICES``,
        ``OPENING_MIN_WIDTH_EDGES``).
    fill_holes : bool
        ``False`` keeps every loop; the holes among them are listed in ``report.holes_kept``
        (not as openings) and said in ``report.changes``.
    check_size : bool
        Refuse a mesh whose size is implausible for a heart in mm (see :func:`check_heart_size`).
    max_area_removed : float
        Refuse when more than this share of the area would be removed.

    Returns
    -------
    V2 : (n2, 3) float64, mm
    F2 : (m2, 3) int64
        A valid S (one manifold, consistently wound piece) whose boundary loops are the
        openings; give it to :func:`core.build_frame` (several openings are supported) or cut
        it with :func:`core.cut_by_plane`.
    report : PrepareReport
        ``area_kept``, ``changes``, ``openings``; ``report.summary()`` for a user.

    Raises
    ------
    InputError
        Empty mesh, faces with out-of-range indices, an implausible size (units), more than
        ``max_area_removed`` of the area removed, a mesh that stays non-manifold, or a closed
        result (no opening); the message says what to do (e.g. Extract Bounding Surface).

    Examples
    --------
    >>> from core.synthetic import hemisphere
    >>> V, F = hemisphere(30.0, 3.0)
    >>> V2, F2, report = prepare_surface(V, F)
    >>> print(report.summary())
    prepared S: 760 vertices, 1446 faces, 100.00 % of the area kept, 1 opening(s)
    (perimeters 188 mm), 0 hole(s) filled
    - nothing to change: the mesh was already a valid S
    """
    V, F = check_arrays(V, F)
    if len(F) == 0 or len(V) < 3:
        raise InputError(f"the mesh is empty ({len(V)} vertices, {len(F)} faces): select the "
                         f"ventricle's mesh (a triangle mesh with faces) and try again")
    require_indices_in_range(V, F, "the faces do not belong to these vertices: re-export the mesh")
    n_in, m_in = len(V), len(F)
    fin = np.isfinite(V).all(axis=1)
    if not fin.any():
        raise InputError(f"the mesh has no vertex with finite coordinates (all {len(V)} hold NaN or inf): "
                         f"re-export the mesh")
    extent = check_heart_size(V) if check_size else float(np.ptp(V[fin], axis=0).max())
    changes = []
    area_in = _input_area(V, F)
    bad_v = ~np.isfinite(V).all(axis=1)
    pre = _start_log(n_in, m_in)
    if bad_v.any():
        V, F, pre = _drop_faces("nonfinite", V, F, bad_v[F].any(axis=1), "", extra_vertices=bad_v)
        changes.append(f"removed {int(bad_v.sum())} vertices with NaN/inf coordinates and their "
                       f"{len(pre.removed_faces)} faces")
        V[~np.isfinite(V)] = 0.0
    diag = float(np.linalg.norm(np.ptp(V, axis=0))) if len(V) else 0.0
    V, F, log = _clean(V, F, C.PREPARE_MERGE_TOL_REL * diag, changes)
    log = _compose(pre, log)
    area_kept = float(face_areas(V, F).sum()) / area_in if area_in > 0 else 0.0
    if 1.0 - area_kept > max_area_removed:
        raise InputError(f"prepare_surface refused: cleaning would remove {100 * (1 - area_kept):.1f} % "
                         f"of the area (more than {100 * max_area_removed:g} %): "
                         + "; ".join(changes) + "; " + _EXTRACT_HINT)
    filled = []
    if fill_holes:
        m_clean = len(F)
        V, F, filled = _fill_small_holes(V, F, max_hole_perimeter, changes)
        area_added = float(face_areas(V, F[m_clean:]).sum()) / area_in if area_in > 0 else 0.0
    else:
        area_added = 0.0
    V, F, s = remove_unreferenced_vertices(V, F)
    if len(s.removed_vertices):
        changes.append(f"removed {len(s.removed_vertices)} vertices that belonged to no face")
    log = _compose(log, s)
    loops, _ = _walk_boundary(F, len(V))
    if not loops:
        raise InputError("prepare_surface: the surface is closed (no opening left): cut it at the base "
                         "(propose_base_plane proposes the plane, cut_by_plane cuts)"
                         + (f"; {len(filled)} small holes were filled, pass fill_holes=False to keep "
                            f"them" if filled else ""), fix="cut_by_plane")
    openings, holes = _openings_and_holes(V, F, loops, max_hole_perimeter, fill_holes, changes)
    _final_check(V, F)
    changed = max(1.0 - area_kept, area_added)
    if changed > C.AREA_CHANGE_NOTICE:
        changes.insert(0, warning(f"{100 * (1 - area_kept):.1f} % of the area was removed and "
                                  f"{100 * area_added:.1f} % added (more than "
                                  f"{100 * C.AREA_CHANGE_NOTICE:g} %): check the result",
                                  fix="max_area_removed"))
    if not changes:
        changes.append("nothing to change: the mesh was already a valid S")
    changes = [Note.from_value(c) for c in changes]         # the others are information
    rep = PrepareReport(area_kept=area_kept, area_added=area_added, changes=changes, openings=openings,
                        holes_filled=filled, vertex_map=log.vertex_map[:n_in], extent=extent,
                        n_vertices=len(V), n_faces=len(F), holes_kept=holes)
    return V, F, rep


def _openings_and_holes(V, F, loops, max_hole_perimeter, fill_holes, changes):
    """The boundary loops left, as (openings, holes) lists of :class:`Opening`; holes are said in
    ``changes`` and never reported as openings (build_frame refuses them)."""
    is_open, per = classify_loops(V, F, loops, max_hole_perimeter)
    kept = [(Opening(lp, p, V[lp].mean(axis=0)), o) for lp, p, o in zip(loops, per, is_open, strict=True)]
    openings, holes = [k for k, o in kept if o], [k for k, o in kept if not o]
    if holes:
        changes.append(warning(f"kept {len(holes)} hole(s) unfilled (perimeters "
                               f"{', '.join(f'{h.perimeter:.1f}' for h in holes)} mm"
                               + (", fill_holes=False" if not fill_holes else "") + "): they are holes, "
                               "not openings, and build_frame refuses them; fill them (fill_holes=True) "
                               "or cut them off", fix="prepare_surface"))
    return openings, holes


def _final_check(V, F):
    r = validate_surface(V, F)
    probs = [p for p in r.problems if p.code != "boundary_loops"]
    if probs:
        raise InputError("prepare_surface could not make a valid S: "
                         + "; ".join(p.message for p in probs) + "; " + _EXTRACT_HINT)
