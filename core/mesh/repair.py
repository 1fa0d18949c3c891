"""Safe, explicit repairs of triangle meshes, each saying exactly what it changed.

Every repair takes ``(V, F)`` and returns ``(V2, F2, log)`` with new arrays (the caller's
arrays are never modified) and a :class:`RepairLog`: counts, the indices touched and the
old -> new index maps, so that attributes and selections can follow the repair.

Safe repairs: :func:`merge_duplicate_vertices`, :func:`remove_degenerate_faces`,
:func:`remove_duplicate_faces`, :func:`keep_largest_component`,
:func:`make_winding_consistent`, :func:`remove_unreferenced_vertices`;
:func:`repair_surface` applies a chosen list.  Non-manifold meshes are refused by
:func:`make_winding_consistent` and :func:`repair_surface` with an
:class:`~core.errors.InputError` naming the offending vertices / edges (``err.indices``,
``err.element``), because no automatic edit of those is safe.
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components as _cc
from scipy.spatial import cKDTree

from ..common.checks import check_arrays, listed as _list, require_indices_in_range
from ..constants import REPAIR_MERGE_TOLERANCE
from ..errors import InputError
from .surface import (
    _group_rows,
    _orientation_flips,
    connected_components,
    degenerate_and_zero_area,
    nonmanifold_elements,
)

__all__ = ["RepairLog", "merge_duplicate_vertices", "remove_degenerate_faces",
           "remove_duplicate_faces", "keep_largest_component", "make_winding_consistent",
           "remove_unreferenced_vertices", "repair_surface", "REPAIR_STEPS", "DEFAULT_STEPS"]


@dataclass
class RepairLog:
    """What one or more repairs changed; indices refer to the mesh *before* the repair.

    Attributes
    ----------
    steps : list of str
        Names of the repairs applied, in order.
    n_vertices_before, n_faces_before, n_vertices_after, n_faces_after : int
    vertex_map : (n_vertices_before,) int64
        New index of each old vertex, ``-1`` if it was removed.  A merged vertex maps to the
        new index of the vertex it was merged into.
    face_map : (n_faces_before,) int64
        New index of each old face, ``-1`` if it was removed.
    removed_vertices : (k,) int64
        Old vertices removed without a replacement (``vertex_map == -1``).
    removed_faces : (k,) int64
        Old faces removed (``face_map == -1``).
    merged_vertices : (k, 2) int64
        ``(old vertex, old vertex it was merged into)``.
    flipped_faces : (k,) int64
        Old faces whose winding was reversed.
    notes : list of str
        One human-readable line per step.
    """

    steps: list
    n_vertices_before: int
    n_faces_before: int
    n_vertices_after: int
    n_faces_after: int
    vertex_map: np.ndarray
    face_map: np.ndarray
    merged_vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    flipped_faces: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    notes: list = field(default_factory=list)

    @property
    def removed_vertices(self):
        return np.flatnonzero(self.vertex_map < 0)

    @property
    def removed_faces(self):
        return np.flatnonzero(self.face_map < 0)

    @property
    def changed(self):
        """bool: whether anything at all was changed."""
        return bool(len(self.removed_vertices) or len(self.removed_faces)
                    or len(self.merged_vertices) or len(self.flipped_faces))

    def summary(self):
        """Human-readable text, one line per step."""
        return "\n".join(self.notes) if self.notes else "nothing repaired"


def _identity_log(name, n, m, note):
    return RepairLog([name], n, m, n, m, np.arange(n), np.arange(m), notes=[note])


def _chain(first, second):
    """Index map ``old -> new`` of applying map ``first`` then ``second`` (-1: removed)."""
    out = np.full(len(first), -1, np.int64)
    ok = first >= 0
    out[ok] = second[first[ok]]
    return out


def _compose(a, b):
    """Log of applying ``a`` then ``b`` (indices of ``b`` refer to ``a``'s output)."""
    vm, fm = _chain(a.vertex_map, b.vertex_map), _chain(a.face_map, b.face_map)
    # old index of each of a's output vertices / faces (merged vertices map to their keeper)
    v_old = np.full(a.n_vertices_after, -1, np.int64)
    keep = (a.vertex_map >= 0)
    keep[a.merged_vertices[:, 0]] = False
    v_old[a.vertex_map[keep]] = np.flatnonzero(keep)
    f_old = np.full(a.n_faces_after, -1, np.int64)
    f_old[a.face_map[a.face_map >= 0]] = np.flatnonzero(a.face_map >= 0)
    merged = np.concatenate([a.merged_vertices, v_old[b.merged_vertices]])
    flipped = np.union1d(a.flipped_faces, f_old[b.flipped_faces])
    return RepairLog(a.steps + b.steps, a.n_vertices_before, a.n_faces_before,
                     b.n_vertices_after, b.n_faces_after, vm, fm, merged, flipped,
                     a.notes + b.notes)


def _prepare(V, F):
    V, F = check_arrays(V, F)
    require_indices_in_range(V, F, "they cannot be repaired: re-export the mesh")
    return V, F


def _drop_faces(name, V, F, remove, note, extra_vertices=None):
    """Remove faces (bool mask), then vertices this left unused (and ``extra_vertices``)."""
    n, m = len(V), len(F)
    used_before = np.zeros(n, bool)
    used_before[F.reshape(-1)] = True
    Fk = F[~remove]
    used = np.zeros(n, bool)
    used[Fk.reshape(-1)] = True
    drop_v = used_before & ~used
    if extra_vertices is not None:
        drop_v |= extra_vertices
    vm = np.full(n, -1, np.int64)
    vm[~drop_v] = np.arange(np.count_nonzero(~drop_v))
    fm = np.full(m, -1, np.int64)
    fm[~remove] = np.arange(len(Fk))
    nv = np.count_nonzero(drop_v)
    note = note + (f"; removed {nv} vertices left without a face" if nv else "")
    log = RepairLog([name], n, m, n - nv, len(Fk), vm, fm, notes=[note])
    return V[~drop_v].copy(), vm[Fk], log


def merge_duplicate_vertices(V, F, tolerance=0.0):
    """Merge vertices at the same position (within ``tolerance``) into one.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    tolerance : float, mm
        Vertices closer than this (chains included) become one; ``0`` merges only identical
        positions.  The kept vertex is the one of smallest index, at its own position.
        Non-finite vertices are never merged.

    Returns
    -------
    V2 : (n2, 3) float64, mm
    F2 : (m, 3) int64
        Same faces, renumbered; faces may become degenerate (listed in the log's note;
        remove them with :func:`remove_degenerate_faces`).
    log : RepairLog
        ``merged_vertices`` pairs ``(removed, kept)``.
    """
    V, F = _prepare(V, F)
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise InputError(f"tolerance must be a distance >= 0 in mm, got {tolerance!r}")
    n = len(V)
    fin = np.flatnonzero(np.isfinite(V).all(axis=1))
    rep = np.arange(n)
    if tolerance > 0 and len(fin) > 1:
        pairs = cKDTree(V[fin]).query_pairs(float(tolerance), output_type="ndarray")
        g = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                          shape=(len(fin), len(fin)))
        _, lab = _cc(g, directed=False)
        first = np.full(lab.max() + 1, len(fin), np.int64)
        np.minimum.at(first, lab, np.arange(len(fin)))
        rep[fin] = fin[first[lab]]
    elif len(fin) > 1:
        group, first = _group_rows(V[fin])
        rep[fin] = fin[first[group]]
    merged = np.flatnonzero(rep != np.arange(n))
    keep = rep == np.arange(n)
    new = np.cumsum(keep) - 1
    vm = new[rep]
    F2 = vm[F]
    V2 = V[keep].copy()
    ndeg = int(np.count_nonzero(degenerate_and_zero_area(V2, F2)[0]))
    note = (f"merge_duplicate_vertices: merged {len(merged)} vertices into "
            f"{len(np.unique(rep[merged]))}" + (f" (tolerance {tolerance} mm)" if tolerance else "")
            + (f"; {ndeg} faces became degenerate (remove_degenerate_faces removes them)"
               if ndeg else ""))
    log = RepairLog(["merge_duplicate_vertices"], n, len(F), int(keep.sum()), len(F), vm,
                    np.arange(len(F)), np.stack([merged, rep[merged]], axis=1), notes=[note])
    return V2, F2, log


def remove_degenerate_faces(V, F):
    """Remove faces that repeat a vertex index or have zero area.

    Zero area: area at most ``core.constants.ZERO_AREA_REL * (mean edge length)^2`` (the
    test of :func:`core.validate_surface`), applied until no such face is left.
    Vertices that no longer belong to any face are removed too.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int

    Returns
    -------
    V2 : (n2, 3) float64, mm
    F2 : (m2, 3) int64
    log : RepairLog
    """
    V, F = _prepare(V, F)
    remove = np.zeros(len(F), bool)
    ndeg = nzero = 0
    while True:
        idx = np.flatnonzero(~remove)
        degen, zero = degenerate_and_zero_area(V, F[idx])
        if not (degen.any() or zero.any()):
            break
        ndeg += int(degen.sum())
        nzero += int(zero.sum())
        remove[idx[degen | zero]] = True
    note = (f"remove_degenerate_faces: removed {ndeg} faces with a repeated vertex and "
            f"{nzero} of zero area")
    return _drop_faces("remove_degenerate_faces", V, F, remove, note)


def remove_duplicate_faces(V, F):
    """Remove faces with the same three vertices as an earlier face (any order or winding).

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int

    Returns
    -------
    V2 : (n, 3) float64, mm
        Unchanged positions (removing a duplicate never leaves a vertex unused).
    F2 : (m2, 3) int64
        The first occurrence of each face is kept.
    log : RepairLog
    """
    V, F = _prepare(V, F)
    group, first = _group_rows(np.sort(F, axis=1))
    remove = first[group] != np.arange(len(F))
    note = f"remove_duplicate_faces: removed {int(remove.sum())} duplicate faces"
    return _drop_faces("remove_duplicate_faces", V, F, remove, note)


def keep_largest_component(V, F):
    """Keep only the connected component with the most faces; remove all other vertices.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int

    Returns
    -------
    V2 : (n2, 3) float64, mm
    F2 : (m2, 3) int64
    log : RepairLog
        Vertices used by no face are removed as well.
    """
    V, F = _prepare(V, F)
    k, labels = connected_components(F, len(V))
    remove = labels[F[:, 0]] != 0 if len(F) else np.zeros(0, bool)
    nunused = int(np.count_nonzero(labels < 0))
    note = (f"keep_largest_component: kept 1 of {k} components, removed {int(remove.sum())} "
            f"faces" + (f" and {nunused} vertices that belonged to no face" if nunused else ""))
    return _drop_faces("keep_largest_component", V, F, remove, note,
                       extra_vertices=labels != 0)


def remove_unreferenced_vertices(V, F):
    """Remove vertices that belong to no face.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int

    Returns
    -------
    V2 : (n2, 3) float64, mm
    F2 : (m, 3) int64
        Renumbered.
    log : RepairLog
    """
    V, F = _prepare(V, F)
    unused = np.ones(len(V), bool)
    unused[F.reshape(-1)] = False
    note = f"remove_unreferenced_vertices: removed {int(unused.sum())} vertices"
    return _drop_faces("remove_unreferenced_vertices", V, F, np.zeros(len(F), bool), note,
                       extra_vertices=unused)


def _refuse_nonmanifold(V, F, what, log=None):
    """Raise InputError if (V, F) is not manifold; indices are translated back through
    ``log`` (a RepairLog ending at this mesh) to the caller's numbering when given."""
    nm_e, nm_v = nonmanifold_elements(V, F)
    if len(nm_e) or len(nm_v):
        if log is not None:
            old = np.full(len(V), -1, np.int64)
            kept = np.flatnonzero(log.vertex_map >= 0)[::-1]
            old[log.vertex_map[kept]] = kept            # smallest old index wins
            nm_v, nm_e = old[nm_v], np.sort(old[nm_e], axis=1)
        parts = []
        if len(nm_e):
            parts.append(f"{len(nm_e)} edges shared by more than two faces "
                         f"(edges {_list(nm_e)})")
        if len(nm_v):
            parts.append(f"{len(nm_v)} non-manifold vertices (vertices {_list(nm_v)})")
        err = InputError(f"{what}: the mesh is not manifold: " + " and ".join(parts)
                         + "; no automatic repair is safe there: delete or split the faces "
                         "at those elements (in Blender they are selected in Edit Mode)")
        err.indices, err.element, err.edges = nm_v, "vertex", nm_e
        raise err


def make_winding_consistent(V, F):
    """Flip faces so that every interior edge is used once in each direction.

    Each component is oriented by a breadth-first walk over the face adjacency graph
    (:func:`scipy.sparse.csgraph.breadth_first_order`); the flip parity of each face is
    accumulated along the tree by pointer jumping (vectorized).  A closed component is
    oriented with outward normals (positive enclosed volume), an open one so that most of
    its faces keep their original winding.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int

    Returns
    -------
    V2 : (n, 3) float64, mm
        Unchanged.
    F2 : (m, 3) int64
        Flipped faces have two indices swapped (``(a, b, c) -> (a, c, b)``).
    log : RepairLog
        ``flipped_faces``.

    Raises
    ------
    InputError
        Non-manifold mesh (offending indices in ``err.indices``), duplicate faces present
        (remove them first), or a non-orientable component (a Moebius strip).
    """
    V, F = _prepare(V, F)
    group, first = _group_rows(np.sort(F, axis=1))
    dup = np.flatnonzero(first[group] != np.arange(len(F)))
    if len(dup):
        raise InputError(f"make_winding_consistent refused: {len(dup)} duplicate faces (faces "
                         f"{_list(dup)}); remove them first (repair_surface does)", fix="repair_surface")
    _refuse_nonmanifold(V, F, "make_winding_consistent refused")
    m = len(F)
    flip = np.zeros(m, bool)
    if m:
        flip = _orientation_flips(V, F)
    F2 = F.copy()
    F2[flip] = F2[flip][:, [0, 2, 1]]
    log = _identity_log("make_winding_consistent", len(V), m,
                        f"make_winding_consistent: flipped {int(flip.sum())} faces")
    log.flipped_faces = np.flatnonzero(flip)
    return V.copy(), F2, log


REPAIR_STEPS = {
    "merge_duplicate_vertices": merge_duplicate_vertices,
    "remove_degenerate_faces": remove_degenerate_faces,
    "remove_duplicate_faces": remove_duplicate_faces,
    "keep_largest_component": keep_largest_component,
    "make_winding_consistent": make_winding_consistent,
    "remove_unreferenced_vertices": remove_unreferenced_vertices,
}
_MAY_BREAK_MANIFOLD = {"merge_duplicate_vertices", "remove_degenerate_faces"}
DEFAULT_STEPS = ("merge_duplicate_vertices", "remove_degenerate_faces",
                 "remove_duplicate_faces", "keep_largest_component", "make_winding_consistent",
                 "remove_unreferenced_vertices")


def repair_surface(V, F, steps=DEFAULT_STEPS, tolerance=REPAIR_MERGE_TOLERANCE):
    """Apply the chosen safe repairs in order and report what changed.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    steps : sequence of str
        Names from :data:`REPAIR_STEPS`, applied in the given order.
    tolerance : float, mm
        For ``"merge_duplicate_vertices"``.

    Returns
    -------
    V2 : (n2, 3) float64, mm
    F2 : (m2, 3) int64
    log : RepairLog
        All steps together; indices refer to the input mesh.

    Raises
    ------
    InputError
        Unknown step name; non-manifold input, or a step that made the mesh non-manifold
        (e.g. removing zero-area faces that held a fan together): offending vertex indices of
        the *input* mesh in ``err.indices``, edges in ``err.edges``; faces with out-of-range
        indices.
    """
    unknown = [s for s in steps if s not in REPAIR_STEPS]
    if unknown:
        raise InputError(f"unknown repair step(s) {unknown}; choose from "
                         f"{list(REPAIR_STEPS)}")
    V, F = _prepare(V, F)
    _refuse_nonmanifold(V, F, "repair_surface refused")
    log = RepairLog([], len(V), len(F), len(V), len(F), np.arange(len(V)), np.arange(len(F)))
    for name in steps:
        if name == "merge_duplicate_vertices":
            V, F, step = merge_duplicate_vertices(V, F, tolerance)
        else:
            V, F, step = REPAIR_STEPS[name](V, F)
        log = _compose(log, step)
        if name in _MAY_BREAK_MANIFOLD:
            _refuse_nonmanifold(V, F, f"repair_surface stopped after {name}", log)
    return V, F, log
