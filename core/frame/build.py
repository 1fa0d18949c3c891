"""The reference frame of one ventricle: build once, map points forward and back (paper §2-3).

>>> from core.synthetic import hemisphere, hemisphere_landmarks
>>> V, F = hemisphere(30.0, 2.0)                   # S: a 30 mm cup, 2 mm edges
>>> i_left, i_right, _ = hemisphere_landmarks(V, F)
>>> frame = build_frame(V, F, ventricle="LV", septal=(i_left, i_right), voxel_size=2.0)
>>> points = np.array([[0.0, 5.0, -20.0], [20.0, 0.0, -10.0]])
>>> coords = frame.forward(points)        # (n, 3) -> (x, y, d)
>>> back = frame.inverse(coords)          # (n, 3) -> mm
>>> bool(np.abs(back - points).max() < 1e-3)
True

Forward: each point follows its gradient streamline to S (exact triangle hit -> barycentrics ->
flat position) and to H; d = arc length to S / (arc length to S + arc length to H).
Inverse: locate (x, y) in the flat mesh, lift to S by barycentrics, trace towards H to get the
streamline's length L, then trace again and stop exactly at arc length d * L.
"""

import json
import os
import time
import warnings
from dataclasses import dataclass, field as dc_field

import numpy as np
from scipy.spatial import cKDTree

from .. import constants as C
from ..common.geometry import InsideGrid, TriangleIndex3D, TriangleLocator2D
from ..common.nearest import nearest_on_surface
from ..common.parallel import map_in_processes
from ..common.progress import reporter
from ..errors import InputError, MappingWarning, Note, info, warning
from ..io._common import open_npz
from ..mesh.surface import boundary_loops
from .align import Landmarks, align_flat_map, domain_centre, radial_unwarp, radial_warp
from .base import BaseFrame, base_frame
from .chunked import map_in_chunks
from .depth import ArcLengthField, arc_length_to_h
from .field import solve_field
from .inputs import check_frame_inputs, check_named_landmarks
from .openings import (
    base_with_openings,
    beyond_openings,
    close_openings,
    fan_caps,
    flat_holes,
    move_out_of_holes,
    nudge_onto_flat_boundary,
    opening_geometry,
)
from .settings import FrameSettings
from .streamlines import STOP_H, STOP_LENGTH, STOP_PASSED, STOP_S, GradientField, trace

__all__ = ["Frame", "FrameReport", "SolvedField", "build_frame", "load_frame"]


@dataclass
class FrameReport:
    """What build_frame did: timings (s), solver numbers, flattening notes.

    ``notes`` are all remarks on the surface, each a :class:`core.Note` (a ``str`` with a
    ``level`` and a ``fix``); ``warnings`` are the texts of those of level ``"warning"``, that
    need the user's attention (a landmark moved, a basal rim off its plane by
    ``RIM_DEVIATION_WARN_REL`` of the apex depth or more); the others are information.
    """
    timings: dict = dc_field(default_factory=dict)
    field: dict = dc_field(default_factory=dict)
    flattening: dict = dc_field(default_factory=dict)
    notes: list = dc_field(default_factory=list)

    def __post_init__(self):
        self.notes = [Note.from_value(n) for n in self.notes]

    @property
    def warnings(self):
        """The notes that need attention (level ``"warning"``), in order."""
        return [n for n in self.notes if n.warning]

    def to_dict(self):
        """JSON-ready dict (``notes`` and ``warnings`` as plain strings, ``fixes`` beside them)."""
        return dict(timings=self.timings, field=self.field, flattening=self.flattening,
                    notes=[n.text for n in self.notes], warnings=[n.text for n in self.warnings],
                    fixes=[n.fix for n in self.notes])

    @classmethod
    def from_dict(cls, d):
        """Read :meth:`to_dict` back (files of earlier versions: no ``fixes``)."""
        attention = set(d.get("warnings", ()))
        fixes = d.get("fixes") or [""] * len(d.get("notes", ()))
        notes = [Note(t, "warning" if t in attention else "info", fx)
                 for t, fx in zip(d.get("notes", ()), fixes, strict=True)]
        return cls(timings=d.get("timings", {}), field=d.get("field", {}),
                   flattening=d.get("flattening", {}), notes=notes)

    def summary(self):
        t = ", ".join(f"{k} {v:.2f} s" for k, v in self.timings.items())
        f = self.field
        lines = [f"timings: {t}",
                 f"field: {f.get('unknowns', 0)} unknowns, {f.get('iterations', 0)} CG iterations, "
                 f"relative residual {f.get('relative_residual', float('nan')):.1e}",
                 f"flattening: {self.flattening.get('weights')} weights, "
                 f"{self.flattening.get('flipped', 0)} flipped triangles"]
        return "\n".join(lines + [n.text for n in self.notes])


def _start(array, what):
    """Common start of a mapping: (array, n, zero flags, NaN output, finite mask)."""
    try:
        A = np.asarray(array, float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what} of numbers, got {type(array).__name__} ({exc})") from None
    if A.ndim != 2 or A.shape[1] != 3:
        raise InputError(f"{what}, got shape {A.shape}")
    flags = np.zeros(len(A), np.int32)
    fin = np.all(np.isfinite(A) & (np.abs(A) <= C.MAX_COORDINATE), axis=1)   # else: flagged, NaN out
    flags[~fin] |= C.FLAG_NONFINITE
    return A, len(A), flags, np.full((len(A), 3), np.nan), fin


def finish_mapping(out, flags, return_flags, what, stacklevel=3):
    """Return ``(out, flags)``, or ``out`` with a :class:`MappingWarning` if any point is flagged."""
    if return_flags:
        return out, flags
    if np.any(flags):
        warnings.warn(f"{what}: {np.count_nonzero(flags)} of {len(flags)} points flagged "
                      f"({C.describe_flags(flags)}); call with return_flags=True to get them",
                      MappingWarning, stacklevel=stacklevel)
    return out


@dataclass(eq=False)
class SolvedField:
    """The solved Laplace field f on its voxel grid (base frame) and its gradient interpolant.

    values : (nx, ny, nz) float, f extended a few layers beyond the domain (NaN further out)
    lo : (3,) float, local position of node (0, 0, 0), mm; voxel_size : float, mm
    gradient : :class:`~core.frame.streamlines.GradientField` of ``values`` (built if not given)
    """
    values: np.ndarray
    lo: np.ndarray
    voxel_size: float
    gradient: GradientField = None

    def __post_init__(self):
        if self.gradient is None:
            self.gradient = GradientField(self.values, self.lo, self.voxel_size)


class Frame:
    """A built reference frame (see :func:`build_frame`); cheap to query many times."""

    def __init__(self, *, vertices, faces, flat_vertices, flat_faces, flat_uv, landmarks, base, field,
                 arc_length, report, settings, septal_vertex=None, named_landmarks=None):
        self.vertices, self.faces = vertices, faces
        self.flat_vertices, self.flat_faces, self.flat_uv = flat_vertices, flat_faces, flat_uv
        self.landmarks, self.septal_vertex, self.base = landmarks, septal_vertex, base
        self.named_landmarks = named_landmarks
        self.field, self.arc_length = field, arc_length
        self.report, self.settings = report, settings
        self.centre = domain_centre(self.ventricle)
        self._local = base.to_local(flat_vertices)
        self._locator = TriangleLocator2D(flat_uv, flat_faces)
        self._index = TriangleIndex3D(self._local, flat_faces)
        loop = self.boundary
        cap_c = self._local[loop].mean(axis=0)
        cap = np.stack([np.broadcast_to(cap_c, (len(loop), 3)), self._local[loop],
                        self._local[np.roll(loop, -1)]], axis=1)
        self._closed = np.concatenate([self._local[flat_faces], cap, fan_caps(self._local, self.openings)])
        self._opening_geo = opening_geometry(self._local, self.openings, self._local[np.unique(flat_faces)])

    # --- properties -------------------------------------------------------------------
    @property
    def ventricle(self):
        """"LV" or "RV" (``settings.ventricle``)."""
        return self.settings.ventricle

    @property
    def voxel_size(self):
        """Spacing of the Laplace grid, mm (``settings.voxel_size``)."""
        return self.settings.voxel_size

    @property
    def hemisphere_radius(self):
        """Radius of the inner hemisphere H, mm (``settings.hemisphere_radius``)."""
        return self.settings.hemisphere_radius

    @property
    def radial_exponent(self):
        """The radial exponent in effect (``settings.exponent``)."""
        return self.settings.exponent

    @property
    def named_landmarks(self):
        """dict name -> vertex of S: landmarks that :func:`core.transfer` matches by name."""
        return self._named_landmarks

    @named_landmarks.setter
    def named_landmarks(self, named):
        self._named_landmarks = check_named_landmarks(named, len(self.vertices))

    @property
    def boundary(self):
        """(b,) int, the ordered boundary loop of the flattened surface."""
        if not hasattr(self, "_loop"):
            self._split_loops()
        return self._loop

    @property
    def openings(self):
        """list of (k,) int: the inner openings of S, holes in the flat disk (empty for one opening)."""
        if not hasattr(self, "_inner"):
            self._split_loops()
        return self._inner

    def _split_loops(self):
        """The disk's boundary is the flat loop enclosing the largest area; the others are holes."""
        loops = boundary_loops(self.flat_faces)
        uv = self.flat_uv
        area = [abs(float(np.sum(uv[lp, 0] * np.roll(uv[lp, 1], -1) - np.roll(uv[lp, 0], -1) * uv[lp, 1])))
                for lp in loops]
        k = int(np.argmax(area))
        self._loop, self._inner = loops[k], [lp for j, lp in enumerate(loops) if j != k]

    @property
    def _inside(self):
        """Inside test against S closed by its cap (built on first use, voxel-sized cells)."""
        if not hasattr(self, "_inside_grid"):
            self._inside_grid = InsideGrid(self._closed, self.voxel_size)
        return self._inside_grid

    @property
    def surface_uv(self):
        """(len(vertices), 2) final flat position of each vertex of S (radial warp included)."""
        return radial_warp(self.flat_uv[: len(self.vertices)], self.radial_exponent, self.centre)

    # --- mapping ----------------------------------------------------------------------
    def _uv_of(self, tri, bary):
        uvt = self.flat_uv[self.flat_faces[tri]]
        return np.einsum("ij,ijk->ik", bary, uvt)

    def _nearest_on_s(self, X):
        """Nearest points of S to local points X -> (tri (k,), bary (k, 3), distance (k,) mm)."""
        Q, tri, bary = nearest_on_surface(self._local, self.flat_faces, X, index=self._index)
        return tri, bary, np.linalg.norm(Q - X, axis=1)

    def _nearer_an_opening(self, X):
        """(k,) bool: local points X nearer the rim of an inner opening than the basal rim.

        A streamline towards S that leaves S without crossing it (``STOP_PASSED``) is mapped to
        the nearest point of S: right where it slipped past the basal rim's edge (the base is a
        mirror plane of the field), but near an inner opening it passed that opening's edge or
        crossed its zero-flux cap, and the nearest point of S can be tens of mm from where the
        streamline would have ended (biv-me RV 000: 335 of 4185 points near the opening, up to
        43 mm round trip), so those are flagged ``FLAG_BEYOND_OPENING``.
        """
        if not hasattr(self, "_rim_tree"):
            rims = [self.boundary] + list(self.openings)
            self._rim_tree = cKDTree(self._local[np.concatenate(rims)])
            self._rim_label = np.concatenate([np.full(len(lp), k) for k, lp in enumerate(rims)])
        if len(X) == 0:
            return np.zeros(0, bool)
        return self._rim_label[self._rim_tree.query(X)[1]] > 0

    def _on_s(self, X):
        """Points within ``ON_SURFACE_EXACT_REL`` x voxel size of S -> (mask, tri, bary) of those."""
        tol = C.ON_SURFACE_EXACT_REL * self.voxel_size
        maybe = np.flatnonzero(~self._inside.farther_than(X, tol))     # S is part of the closed surface
        cand = maybe[self._index.maybe_within(X[maybe], tol)]
        mask = np.zeros(len(X), bool)
        if len(cand) == 0:
            return mask, np.zeros(0, np.int64), np.zeros((0, 3))
        tri, bary, dist = self._nearest_on_s(X[cand])
        ok = dist <= tol
        mask[cand[ok]] = True
        return mask, tri[ok], bary[ok]

    def forward(self, points, return_flags=False, workers=1, progress=None):
        """Map points (n, 3) mm to reference coordinates (n, 3): x, y (flat domain), d in [0, 1].

        d = 0 on S, 1 on H.  Points that cannot be mapped cleanly are flagged (bit field, see
        ``core.constants.FLAG_*``) and mapped sensibly: outside S -> nearest point of S, d = 0;
        inside H -> d = 1; beyond the base (above the rim's surface of closure z' = 0, see
        :mod:`core.frame.base`) -> projected onto it first; NaN/inf (or a coordinate beyond
        ``constants.MAX_COORDINATE``) -> NaN, flagged ``FLAG_NONFINITE``.
        With ``return_flags`` returns ``(coords, flags)``; otherwise flagged points raise a
        :class:`MappingWarning` saying how many and why.  ``workers`` > 1 maps large point sets
        in that many forked processes where that is safe (Linux, outside Blender; see
        :mod:`core.common.parallel`): the same result, faster. ``progress(fraction, message)``, as in
        :func:`build_frame`, is called several times a second (the points are mapped in chunks,
        with the same result, see :mod:`core.frame.chunked`); raising from it stops with
        :class:`core.Cancelled`.
        """
        if progress is not None:
            return self._chunked("forward", points, return_flags, workers, progress)
        P, n, flags, out, fin = _start(points, "points must be an (n, 3) array")
        par = map_in_processes(self, "forward", P, workers) if workers > 1 else None
        if par is not None:
            return finish_mapping(*par, return_flags, "forward map")
        X = self.base.to_local(np.where(fin[:, None], P, 0.0))
        above = fin & (X[:, 2] > 0)
        beyond = above & (X[:, 2] > C.ON_SURFACE_EXACT_REL * self.voxel_size)   # else on the rim
        flags[beyond] |= C.FLAG_ABOVE_BASE
        X[above, 2] = -1e-9 * self.voxel_size
        r = np.linalg.norm(X, axis=1)
        in_h = fin & (r < self.hemisphere_radius)
        flags[in_h] |= C.FLAG_INSIDE_H
        safe = np.where(r[:, None] > 1e-12, X, np.array([0.0, 0.0, -1.0]))
        unit = safe[in_h] / np.linalg.norm(safe[in_h], axis=1)[:, None]
        X[in_h] = unit * self.hemisphere_radius * (1 + 1e-12)
        inside = np.zeros(n, bool)
        inside[fin] = self._inside.contains(X[fin])
        outside = fin & ~inside & ~in_h
        flags[outside] |= C.FLAG_OUTSIDE_S
        tri = np.full(n, -1, np.int64)
        bary = np.full((n, 3), np.nan)
        d = np.full(n, np.nan)
        if outside.any():
            o = np.flatnonzero(outside)
            tri[o], bary[o], dist = self._nearest_on_s(X[o])
            d[o] = 0.0
            on_s = dist <= C.ON_SURFACE_TOL_REL * self.voxel_size
            flags[o[on_s]] &= ~C.FLAG_OUTSIDE_S             # on S (within rounding): d = 0, clean
            if self.openings:                               # beyond an inner opening: its own reason
                b = o[~on_s][beyond_openings(X[o[~on_s]], self._opening_geo)]
                flags[b] = (flags[b] & ~C.FLAG_OUTSIDE_S) | C.FLAG_BEYOND_OPENING
        m = np.flatnonzero(fin & ~outside)
        if len(m):                          # on S (within rounding): d = 0 at that point, not traced
            on, tri_on, bary_on = self._on_s(X[m])
            tri[m[on]], bary[m[on]], d[m[on]] = tri_on, bary_on, 0.0
            m = m[~on]
        if len(m):
            to_s = trace(self.field.gradient, X[m], -1, surface=self._index)   # S's index, built once
            hit = to_s.stop == STOP_S
            tri[m[hit]], bary[m[hit]] = to_s.tri[hit], to_s.bary[hit]
            miss = m[~hit]
            if len(miss):                   # passed S at its rim edge, or stalled: nearest point of S
                flags[m[(to_s.stop != STOP_S) & (to_s.stop != STOP_PASSED)]] |= C.FLAG_STALLED
                tri[miss], bary[miss] = self._nearest_on_s(to_s.point[~hit])[:2]
                if self.openings:           # past an inner opening's edge or through its cap: flagged
                    passed = np.flatnonzero(to_s.stop[~hit] == STOP_PASSED)
                    at = passed[self._nearer_an_opening(to_s.point[~hit][passed])]
                    flags[miss[at]] |= C.FLAG_BEYOND_OPENING
            regular = ~in_h[m]
            d[m[~regular]] = 1.0
            mr = m[regular]
            if len(mr):
                ls = to_s.length[regular]
                lh = self.arc_length.value(X[mr])
                with np.errstate(invalid="ignore", divide="ignore"):
                    d[mr] = np.where(ls + lh > 0, ls / (ls + lh), 0.0).clip(0.0, 1.0)
        uv = self._uv_of(tri[fin], bary[fin])
        out[fin, :2] = radial_warp(uv, self.radial_exponent, self.centre)
        out[fin, 2] = d[fin]
        return finish_mapping(out, flags, return_flags, "forward map")

    def _into_domain(self, uv):
        """Move flat points onto the planar domain (closest point); returns (uv, moved mask)."""
        uv = uv.copy()
        if self.ventricle == "LV":
            r = np.linalg.norm(uv, axis=1)
            moved = r > 1.0
            uv[moved] /= r[moved, None]
        else:
            c = C.RV_CENTER_UV
            moved = (uv[:, 0] < c[0]) | (np.linalg.norm(uv - c, axis=1) > 1.0)
            uv[:, 0] = np.maximum(uv[:, 0], c[0])
            dd = uv - c
            r = np.linalg.norm(dd, axis=1)
            far = r > 1.0
            uv[far] = c + dd[far] / r[far, None]
        return uv, moved

    def locate(self, xy):
        """Triangle of the flat mesh and barycentrics for flat points (k, 2) (after the radial warp).

        Returns ``(tri, bary, moved)``; ``moved``: the point was outside the planar domain.
        """
        return self._locate(xy)[:3]

    def _locate(self, xy):
        """:meth:`locate` and, 4th, the points that fell in a hole (an inner opening): moved to its edge."""
        uv = radial_unwarp(np.asarray(xy, float), self.radial_exponent, self.centre)
        uv, moved = self._into_domain(uv)
        in_hole = np.zeros(len(uv), bool)
        if self.openings:
            uv, in_hole = move_out_of_holes(uv, flat_holes(self.flat_uv, self.openings))
        tri, bary = self._locator.locate(uv, tol=1e-9)
        miss = tri < 0
        if miss.any():                      # on the very edge of the domain: nearest flat triangle
            shrink = self.centre + (uv[miss] - self.centre) * (1 - 1e-9)
            tri[miss], bary[miss] = self._locator.locate(shrink, tol=1e-6)
        miss = np.flatnonzero(tri < 0)
        if len(miss):                       # on the arc between two rim vertices: onto the flat rim
            q = nudge_onto_flat_boundary(uv[miss], self.flat_uv[self.boundary], self.centre,
                                         flat_holes(self.flat_uv, self.openings))
            tri[miss], bary[miss] = self._locator.locate(q, tol=1e-6)
        miss = np.flatnonzero(tri < 0)
        if len(miss):                       # still between the rim polygon and the circle
            tri[miss], bary[miss] = self._nearest_flat(uv[miss])
        bary = np.clip(bary, 0, None)
        bary /= bary.sum(axis=1)[:, None]
        return tri, bary, moved, in_hole

    def _nearest_flat(self, uv):
        """Nearest flat triangle and barycentrics of flat points (k, 2) outside the flat mesh."""
        if not hasattr(self, "_flat_index"):
            self._flat3 = np.column_stack([self.flat_uv, np.zeros(len(self.flat_uv))])
            self._flat_index = TriangleIndex3D(self._flat3, self.flat_faces)
        _, tri, bary = nearest_on_surface(self._flat3, self.flat_faces,
                                          np.column_stack([uv, np.zeros(len(uv))]), index=self._flat_index)
        return tri, bary

    def inverse(self, coords, return_flags=False, workers=1, progress=None):
        """Map reference coordinates (n, 3) (x, y, d) back to points (n, 3) mm inside S.

        (x, y) outside the planar domain are moved onto its edge and d outside [0, 1] is
        clamped; both are flagged (see :meth:`forward` for ``return_flags``, ``workers`` and
        ``progress``).
        """
        if progress is not None:
            return self._chunked("inverse", coords, return_flags, workers, progress)
        Cc, n, flags, out, fin = _start(coords, "coords must be an (n, 3) array of (x, y, d)")
        par = map_in_processes(self, "inverse", Cc, workers) if workers > 1 else None
        if par is not None:
            return finish_mapping(*par, return_flags, "inverse map")
        f = np.flatnonzero(fin)
        d = Cc[f, 2]
        clamp = (d < 0) | (d > 1)
        flags[f[clamp]] |= C.FLAG_DEPTH_CLAMPED
        d = d.clip(0, 1)
        tri, bary, moved, in_hole = self._locate(Cc[f, :2])
        flags[f[moved]] |= C.FLAG_OUTSIDE_DISK
        flags[f[in_hole]] |= C.FLAG_IN_OPENING
        S = np.einsum("ij,ijk->ik", bary, self._local[self.flat_faces[tri]])
        res = S.copy()
        deep = np.flatnonzero(d > 0)
        if len(deep):
            part = trace(self.field.gradient, S[deep], +1, radius=self.hemisphere_radius,
                         depth_stop=(d[deep], self.arc_length))
            res[deep] = part.point
            bad = (part.stop != STOP_LENGTH) & ~((part.stop == STOP_H) & (d[deep] > 1 - 1e-6))
            flags[f[deep[bad]]] |= C.FLAG_STALLED
        out[f] = self.base.to_world(res)
        return finish_mapping(out, flags, return_flags, "inverse map")

    def _chunked(self, method, A, return_flags, workers, progress):
        """``forward`` / ``inverse`` of A in chunks, reporting to ``progress`` after each one."""
        what = {"forward": "mapping to the reference frame",
                "inverse": "mapping back from the reference frame"}[method]
        report = reporter(progress, f"{method} map")
        par = map_in_processes(self, method, A, workers, progress=report) if workers > 1 else None
        if par is None:
            fn = getattr(self, method)
            par = map_in_chunks(lambda chunk: fn(chunk, return_flags=True), A, report, what)
        return finish_mapping(*par, return_flags, f"{method} map")

    # --- persistence ------------------------------------------------------------------
    def save(self, path):
        """Write the frame to one ``.npz`` file (no pickle; loads with allow_pickle=False)."""
        lm = self.landmarks
        meta = dict(format_version=C.FRAME_FORMAT_VERSION, settings=self.settings.to_dict(),
                    landmarks=dict(left=lm.left, right=lm.right, apex=lm.apex,
                                   apex_automatic=lm.apex_automatic,
                                   snap_distances=list(lm.snap_distances), septal_vertex=self.septal_vertex,
                                   named=self.named_landmarks),
                    report=self.report.to_dict())
        al = self.arc_length
        np.savez_compressed(path, meta=np.array(json.dumps(meta)), vertices=self.vertices, faces=self.faces,
                            flat_vertices=self.flat_vertices, flat_faces=self.flat_faces,
                            flat_uv=self.flat_uv, origin=self.base.origin, axes=self.base.axes,
                            rim_deviation=np.array(self.base.rim_deviation),
                            warp_ctrl=self.base.warp_ctrl, warp_coef=self.base.warp_coef,
                            warp_L=np.array(self.base.warp_L), lift_ctrl=self.base.lift_ctrl,
                            lift_coef=self.base.lift_coef, f=self.field.values, lo=self.field.lo,
                            l1=al.values, l1_lo=al.lo, l1_h=np.array(al.h),
                            l1_info=np.array(json.dumps(al.info)))


def _saved_settings(meta):
    """FrameSettings and septal-arc vertex of a file's metadata (format 2 kept them apart)."""
    if meta["format_version"] >= 3:
        return FrameSettings.from_dict(meta["settings"]), meta["landmarks"]["septal_vertex"]
    old = meta["settings"]
    return (FrameSettings(ventricle=meta["ventricle"], voxel_size=meta["h"], hemisphere_radius=meta["radius"],
                          radial_exponent=meta["radial_exponent"]), old.get("septal_vertex"))


# name -> (dtype kind, shape) of the arrays Frame.save writes, checked by load_frame before use
# (the rim warp's arrays are BaseFrame's business and not listed)
_FRAME_ARRAYS = {
    "vertices": ("f", (None, 3)), "faces": ("i", (None, 3)), "flat_vertices": ("f", (None, 3)),
    "flat_faces": ("i", (None, 3)), "flat_uv": ("f", (None, 2)), "origin": ("f", (3,)),
    "axes": ("f", (3, 3)), "f": ("f", (None, None, None)), "lo": ("f", (3,)),
    "l1": ("f", (None, None, None)), "l1_lo": ("f", (3,)), "l1_h": ("f", ()), "l1_info": ("U", ()),
}


def _check_frame_arrays(a):
    """Shapes, kinds and index ranges of a frame file's arrays; raises ValueError naming the first bad one."""
    for name, (kind, shape) in _FRAME_ARRAYS.items():
        if name not in a:
            raise KeyError(f"array {name!r} is missing")
        x = a[name]
        ok_kind = x.dtype.kind in ("iu" if kind == "i" else "fiu" if kind == "f" else "U")
        if not ok_kind or x.ndim != len(shape) or any(s not in (None, d) for s, d in zip(shape, x.shape)):
            raise ValueError(f"array {name!r} has dtype {x.dtype} and shape {x.shape}")
    n, k = len(a["vertices"]), len(a["flat_vertices"])
    for faces, count in (("faces", n), ("flat_faces", k)):
        F = a[faces]
        if not len(F) or F.min() < 0 or F.max() >= count:
            raise ValueError(f"{faces} index outside the {count} vertices (or no faces)")
    if len(a["flat_uv"]) != k or k < n:
        raise ValueError(f"flat_uv has {len(a['flat_uv'])} rows for {k} flat vertices ({n} vertices of S)")
    for name in ("vertices", "flat_vertices", "flat_uv", "origin", "axes", "lo", "l1_lo", "l1_h"):
        if not np.all(np.isfinite(a[name])):
            raise ValueError(f"array {name!r} holds NaN or inf")
    if min(a["f"].shape) < 4 or min(a["l1"].shape) < 4 or not float(a["l1_h"]) > 0:
        raise ValueError("the field grids are too small")


def load_frame(path):
    """Read a frame written by :meth:`Frame.save` -> :class:`Frame` (bit-identical results).

    Raises
    ------
    InputError
        The file cannot be read, is not a frame file, has another format version, or is corrupt
        (truncated, bad zip data, missing or malformed arrays or metadata); the message names
        the file and says to rebuild the frame; ``__cause__`` is the original error.
    """
    try:
        return _load_frame(path)
    except InputError as exc:
        if os.fspath(path) in str(exc):
            raise
        raise InputError(f"{os.fspath(path)} is not a valid CardioMap frame file ({exc}); delete it and "
                         f"{_REBUILD}") from exc
    except Exception as exc:            # any low-level failure of a corrupt file (zip, zlib, json, shapes)
        raise InputError(f"{os.fspath(path)} is not a readable CardioMap frame file: it is corrupt or "
                         f"incomplete ({type(exc).__name__}: {exc}); delete it and {_REBUILD}") from exc


_REBUILD = "rebuild the frame (build_frame, then Frame.save)"


def _load_frame(path):
    with open_npz(path, "frame file", _REBUILD) as z:
        if "meta" not in z.files:
            raise InputError(f"{os.fspath(path)} is not a CardioMap frame file (no metadata): {_REBUILD}")
        meta = json.loads(str(z["meta"]))
        if not isinstance(meta, dict):
            raise TypeError(f"the metadata is a JSON {type(meta).__name__}, not an object")
        if meta.get("format_version") not in C.FRAME_FORMATS_READ:
            raise InputError(f"{os.fspath(path)} has frame format version {meta.get('format_version')}, "
                             f"this CardioMap reads version {C.FRAME_FORMAT_VERSION}: {_REBUILD}")
        a = {k: z[k] for k in z.files if k != "meta"}
    _check_frame_arrays(a)
    if meta["format_version"] < 4 and len(a["warp_ctrl"]):
        raise InputError(f"{path} was built by an older CardioMap whose rim warp (a thin plate spline "
                         f"through the rim heights) overshoots inside a non-planar basal rim and misplaces "
                         f"H and the base: rebuild the frame", fix="build_frame")
    lm = meta["landmarks"]
    settings, septal_vertex = _saved_settings(meta)
    return Frame(vertices=a["vertices"], faces=a["faces"], flat_vertices=a["flat_vertices"],
                 flat_faces=a["flat_faces"], flat_uv=a["flat_uv"],
                 landmarks=Landmarks(lm["left"], lm["right"], lm["apex"], lm["apex_automatic"],
                                     tuple(lm["snap_distances"])),
                 base=BaseFrame(a["origin"], a["axes"], float(a["rim_deviation"]), a["warp_ctrl"],
                                a["warp_coef"], float(a["warp_L"]), a.get("lift_ctrl"), a.get("lift_coef")),
                 field=SolvedField(a["f"], a["lo"], settings.voxel_size),
                 arc_length=ArcLengthField(a["l1"], a["l1_lo"], float(a["l1_h"]),
                                           json.loads(str(a["l1_info"])), settings.hemisphere_radius),
                 report=FrameReport.from_dict(meta["report"]), settings=settings, septal_vertex=septal_vertex,
                 named_landmarks=lm.get("named"))


def _settings_of(settings, keywords):
    """One FrameSettings from ``settings=`` or the convenience keywords (not both)."""
    given = {k: v for k, v in keywords.items() if v is not None}
    if settings is None:
        return FrameSettings(**given)
    if not isinstance(settings, FrameSettings):
        raise InputError(f"settings must be a core.FrameSettings, got {type(settings).__name__}; "
                         "build it with FrameSettings(...) or FrameSettings.from_dict(d)")
    if given:
        raise InputError(f"pass the frame settings either as settings= or as keywords, not both "
                         f"(got settings= and {', '.join(sorted(given))}); use "
                         f"settings.replace({next(iter(sorted(given)))}=...) to change one")
    return settings


def _clearance_fix(clearance, radius, h):
    """What to change when H plus one voxel reaches S: the radius, the voxel size or both."""
    fixes = []
    if h < 0.5 * clearance:            # a voxel this size leaves room for a hemisphere
        fixes.append(f"a smaller hemisphere_radius (< {clearance - h:.2f} mm)")
    if radius < clearance:
        fixes.append(f"a smaller voxel_size (< {clearance - radius:.2f} mm; the default is "
                     f"{C.DEFAULT_VOXEL_SIZE:g} mm)")
    if not fixes:
        fixes.append(f"a smaller hemisphere_radius and voxel_size (together < {clearance:.2f} mm; the "
                     f"defaults are {C.DEFAULT_HEMISPHERE_RADIUS:g} and {C.DEFAULT_VOXEL_SIZE:g} mm)")
    return "use " + " or ".join(fixes)


def build_frame(vertices, faces, ventricle=None, septal=None, apex=None, voxel_size=None,
                hemisphere_radius=None, radial_exponent=None, progress=None, septal_vertex=None, *,
                settings=None, base_loop=None, named_landmarks=None):
    """Build the reference frame of a bounding surface S.

    Parameters
    ----------
    vertices : (n, 3) float, mm -- S, open: one boundary loop (the base), or several (paper §5.5.3):
        one is the base (the disk's boundary), the others stay holes in the flat disk and are
        zero-flux caps of the field like the base
    faces : (m, 3) int
    base_loop : int or None, index into ``core.boundary_loops(faces)`` of the base loop; default
        the loop holding both septal landmarks
    septal : (i_left, i_right) vertex indices of P_L, P_R (snapped to the boundary if needed)
    apex : vertex index or None (automatic: furthest from the centroid of the boundary)
    settings : :class:`FrameSettings` (ventricle, voxel size, hemisphere radius, radial exponent);
        default ``FrameSettings()`` -- or, as a convenience, its fields as keywords:
    ventricle : "LV" (unit disk) or "RV" (half disk); voxel_size : float, mm;
    hemisphere_radius : float, mm; radial_exponent : float or None (LV 1/3, RV 1)
    progress : callable(fraction, message) or None; raising from it cancels (core.Cancelled)
    septal_vertex : RV only: any boundary vertex on the septal arc (default: the shorter arc)
    named_landmarks : dict name -> vertex of S, or None: extra landmarks (papillary roots, RV
        insertions...) that :func:`core.transfer` pairs by name with another frame's (saved with it)

    Returns
    -------
    Frame, with ``frame.settings`` the :class:`FrameSettings` used
    """
    report = reporter(progress, "build_frame")
    settings = _settings_of(settings, dict(ventricle=ventricle, voxel_size=voxel_size,
                                           hemisphere_radius=hemisphere_radius,
                                           radial_exponent=radial_exponent))
    ventricle, h, radius = settings.ventricle, settings.voxel_size, settings.hemisphere_radius
    if septal is None:
        raise InputError("septal landmarks are missing: pass septal=(i_left, i_right), two boundary "
                         "vertices of S where the septum meets the free wall")
    t0 = time.perf_counter()
    timings = {}
    report(0.0, "checking the bounding surface")
    fi = check_frame_inputs(vertices, faces, septal, apex, settings, base_loop=base_loop,
                            septal_vertex=septal_vertex)
    if fi.landmarks is None:
        raise InputError("septal landmarks are missing: pass septal=(i_left, i_right), two boundary "
                         "vertices of S where the septum meets the free wall", fix="septal")
    V, F, lm, k_base, loop, inner = fi.vertices, fi.faces, fi.landmarks, fi.base_loop, fi.loop, fi.openings
    loops = fi.loops
    notes = list(fi.notes)
    report(0.02, "flattening S")
    Vc, Fc, n_fan = close_openings(V, F, inner)        # inner openings closed for the harmonic map
    am = align_flat_map(Vc, Fc, loop, ventricle, lm, septal_vertex)
    notes += [info(n) for n in am.notes]
    fan = ((am.flat.F >= len(V)) & (am.flat.F < len(Vc))).any(axis=1)   # faces at a centre vertex
    flat_F = am.flat.F[~fan]
    if inner:
        notes.append(info(f"S has {len(inner)} inner opening(s) ({', '.join(str(len(lp)) for lp in inner)} "
                          f"vertices): holes in the flat disk, zero-flux caps of the field like the base"))
    timings["flatten"] = time.perf_counter() - t0
    base = base_with_openings(V, loops, k_base, lm.apex, h) if inner else base_frame(V, loop, lm.apex)
    Xl = base.to_local(V)
    if base.warped:
        rim = (f"the basal rim deviates up to {base.rim_deviation:.2f} mm from its best-fitting "
               f"plane: the field is solved in space warped smoothly along the long axis "
               f"(fade length {base.warp_L:.1f} mm) so that the rim is planar"
               + (" and the inner openings lie below it" if inner else ""))
        if base.rim_deviation >= C.RIM_DEVIATION_WARN_REL * abs(Xl[lm.apex, 2]):
            notes.append(warning(rim + f"; a rim this uneven (over {C.RIM_DEVIATION_WARN_REL:.0%} of the "
                                 "ventricle's length) suggests a ragged base cut: check it, or cut the "
                                 "base again below the valve rings", fix="cut_by_plane"))
        else:
            notes.append(info(rim))
    clearance = np.linalg.norm(Xl, axis=1).min()
    if clearance <= radius + h:
        raise InputError(f"the hemisphere H (radius {radius:g} mm, centred on the base's surface of closure "
                         f"above the centroid of the rim) and one voxel ({h:g} mm) reach S, whose nearest "
                         f"vertex is {clearance:.2f} mm from that centre; "
                         + _clearance_fix(clearance, radius, h),
                         fix="hemisphere_radius")
    t1 = time.perf_counter()
    fld = solve_field(V, F, loop, base, h, radius, progress=lambda f, m: report(0.05 + 0.75 * f, m),
                      openings=inner)
    timings["field"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    report(0.80, "preparing the streamline field")
    field = SolvedField(fld.f, fld.lo, h)
    l1 = arc_length_to_h(field, radius, progress=lambda f, m: report(0.82 + 0.16 * f, m))
    timings["depth"] = time.perf_counter() - t2
    t2 = time.perf_counter()
    frame = Frame(vertices=V, faces=F, flat_vertices=am.flat.V, flat_faces=flat_F, flat_uv=am.uv,
                  landmarks=lm, base=base, field=field, arc_length=l1, settings=settings,
                  septal_vertex=None if septal_vertex is None else int(septal_vertex),
                  named_landmarks=named_landmarks,
                  report=FrameReport(timings=timings, field=dict(fld.info, depth=l1.info),
                                     flattening=dict(weights=am.flat.weights, flipped=am.flat.n_flipped,
                                                     degenerate=am.flat.n_degenerate,
                                                     reflected=am.reflected),
                                     notes=notes))
    timings["interpolant"] = time.perf_counter() - t2
    timings["total"] = time.perf_counter() - t0
    report(1.0, "frame ready")
    return frame
