"""One detailed mesh onto every frame of a sequence of target surfaces (a beating heart).

:func:`transfer_sequence` maps the points of a mesh M, drawn inside a source heart's S, onto
each of K target frames (e.g. the phases of one cardiac cycle).  Two rules:

- **template** (the default where it applies): when the targets' surfaces share one template
  (the same number of vertices and identical faces, as a fitted model's phases do), M is
  transferred onto the first target as :func:`core.transfer` does (with the user's landmark
  pairs, if any), and from there *follows the template's motion*: each point's flat position
  in the first target's flat map is located in its triangle, and the same barycentric
  coordinates in the k-th target's flat map give its flat position there; the depth d is kept.
  This is the template's vertex correspondence made continuous: a vertex of the first target
  lands exactly on the same vertex of every other target, a point on a triangle on the same
  triangle with the same barycentric coordinates, and it is one-to-one wherever the flat maps
  are (they are fold-free, see :attr:`core.FrameReport.flattening`).
- **per frame**: an independent :func:`core.transfer` onto each target.  Each frame's own
  flattening distorts differently, so between frames the points slide along the wall by up to
  several mm (the template rule is measured against it in bench/bench_sequence.py).

The template rule was chosen over passing template vertices to :func:`core.transfer` as landmark
pairs (a fold-free warp exact at the pairs), measured in bench/README ("Transfer to a sequence"):
every interior vertex as a pair was twice as far from the template's motion on biv-me (that warp
is piecewise linear in the radially warped flat coordinates, the wall in the flat map's own, and
rim vertices cannot be pairs) and was refused on every later frame of the population model's
sequences (pairs around its collapsed apex cross); 64 spread pairs were 10-150x worse.  The
template rule needs no warp and no thinning rule, and never refuses frames of one template.
"""

import inspect
from dataclasses import dataclass, field

import numpy as np

from ..common.progress import reporter
from ..errors import InputError
from ..frame.align import radial_warp
from ..frame.build import finish_mapping
from ..frame.openings import check_same_openings
from .transfer import transfer

__all__ = ["transfer_sequence", "SequenceTransfer", "shared_template"]


@dataclass(eq=False)
class SequenceTransfer:
    """Result of :func:`transfer_sequence`.

    positions : (K, n, 3) float mm -- the points on each target frame, in order (NaN where a
        point could not be mapped)
    flags : (K, n) int -- per frame, the OR of the maps' flags (``core.constants.FLAG_*``)
    coords : (n, 3) float -- the source's reference coordinates of the points (x, y, d; before
        any landmark warp), as ``core.transfer(..., return_coords=True)`` gives them
    follows_template : bool -- the template rule was used (else one transfer per frame)
    notes : list of str -- why a rule was chosen, for reports
    """
    positions: np.ndarray
    flags: np.ndarray
    coords: np.ndarray
    follows_template: bool
    notes: list = field(default_factory=list)

    def __len__(self):
        return len(self.positions)


def shared_template(frames):
    """Do these frames' surfaces share one template? -> (bool, reason str; "" when they do).

    Shared: the same number of vertices, identical faces and identical flat meshes (the
    frames' flat maps then have the same triangles, vertex i <-> vertex i).
    """
    frames = list(frames)
    if not frames:
        raise InputError("shared_template needs at least one frame")
    f0 = frames[0]
    for k, f in enumerate(frames[1:], start=1):
        if len(f.vertices) != len(f0.vertices):
            return False, (f"target {k} has {len(f.vertices)} vertices and target 0 "
                           f"{len(f0.vertices)}")
        if f.faces.shape != f0.faces.shape or not np.array_equal(f.faces, f0.faces):
            return False, f"target {k} has the same number of vertices as target 0 but other faces"
        if (len(f.flat_vertices) != len(f0.flat_vertices) or f.flat_faces.shape != f0.flat_faces.shape
                or not np.array_equal(f.flat_faces, f0.flat_faces)):
            return False, f"target {k}'s flat map has other triangles than target 0's (other openings)"
    return True, ""


def _check_kwargs(transfer_kwargs):
    """Keywords for :func:`core.transfer` beyond the ones this function sets; unknown ones refused."""
    fixed = {"points", "source_frame", "target_frame", "return_flags", "workers", "landmarks",
             "progress", "return_coords"}
    accepted = set(inspect.signature(transfer).parameters) - fixed
    unknown = sorted(set(transfer_kwargs) - accepted)
    if unknown:
        raise InputError(f"transfer_sequence: core.transfer does not accept {unknown} "
                         f"(it accepts {sorted(accepted) or 'no further keywords'})")


def transfer_sequence(points, source_frame, target_frames, landmarks=None, follow_template=None,
                      progress=None, workers=1, return_flags=True, **transfer_kwargs):
    """Map points (n, 3) mm inside the source's S onto every frame of ``target_frames``.

    Parameters
    ----------
    points : (n, 3) float, mm
    source_frame : :class:`core.Frame`
    target_frames : sequence of K :class:`core.Frame` of the source's ventricle type, in the
        order of the sequence (e.g. the phases of a cardiac cycle)
    landmarks : None, (k, 2) int pairs (source vertex, target vertex) or ``"named"``, as in
        :func:`core.transfer`: they steer the transfer onto the first target (template rule) or
        onto every target (per-frame rule; the target indices must then exist on each)
    follow_template : None (the template rule where the targets share one template, else one
        transfer per frame), True (the template rule; InputError if the targets do not share a
        template, saying how they differ) or False (one transfer per frame)
    progress : callable(fraction, message) or None, over the whole sequence; raising from it
        stops with ``Cancelled``
    workers : processes for large point sets (see :meth:`core.Frame.forward`)
    return_flags : keep flagged points silent (their flags are in the result); False warns
        (MappingWarning) when any point of any frame is flagged
    **transfer_kwargs : further keywords of :func:`core.transfer` (for example a refinement
        option where core.transfer has one), passed on unchanged; unknown ones are refused

    Returns
    -------
    SequenceTransfer (positions (K, n, 3), flags (K, n), coords (n, 3), follows_template, notes)
    """
    targets = list(target_frames) if not isinstance(target_frames, (str, bytes)) else None
    if not targets:
        raise InputError("transfer_sequence needs at least one target frame (got an empty list); "
                         "give the frames of the sequence in order")
    v = source_frame.ventricle
    mixed = [k for k, t in enumerate(targets) if t.ventricle != v]
    if mixed:
        k = mixed[0]
        raise InputError(f"target {k} is an {targets[k].ventricle} frame and the source an {v} frame: "
                         f"a sequence takes one ventricle type; build every target frame as {v}")
    if follow_template not in (None, True, False):
        raise InputError(f"follow_template must be None, True or False, got {follow_template!r}")
    _check_kwargs(transfer_kwargs)
    P = np.asarray(points, float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise InputError(f"points must be an (n, 3) array, got shape {P.shape}")
    shared, why = shared_template(targets)
    if follow_template and not shared:
        raise InputError(f"follow_template=True, but the target surfaces do not share one template: {why}; "
                         "give surfaces of one fitted template (same vertices and faces), or pass "
                         "follow_template=None to transfer onto each frame on its own")
    for t in targets:
        check_same_openings(source_frame, t)
    use_template = shared and follow_template is not False and len(targets) > 1
    notes = []
    if use_template:
        notes.append(f"the {len(targets)} targets share one template ({len(targets[0].vertices)} vertices): "
                     "the points follow its motion from target 0")
    elif follow_template is False:
        notes.append("one transfer per frame (follow_template=False)")
    elif len(targets) > 1:
        notes.append(f"one transfer per frame: the targets do not share a template ({why})")
    report = reporter(progress, "sequence transfer")
    K, n = len(targets), len(P)
    out = np.full((K, n, 3), np.nan)
    flags = np.zeros((K, n), np.int32)
    if use_template:
        through = _follow(P, source_frame, targets, landmarks, workers, transfer_kwargs, report, out,
                          flags)
    else:
        for k, t in enumerate(targets):
            sub = _stage(report, k, K, f"frame {k + 1} of {K}")
            res = transfer(P, source_frame, t, landmarks=landmarks, return_flags=True, workers=workers,
                           progress=sub, return_coords=k == 0, **transfer_kwargs)
            if k == 0:
                through, out[k], flags[k] = res
            else:
                out[k], flags[k] = res
        report(1.0, "done")
    finish_mapping(out.reshape(-1, 3), flags.reshape(-1), return_flags, "sequence transfer")
    return SequenceTransfer(out, flags, through, use_template, notes)


def _stage(report, start, total, label):
    """A progress callback for the part [start, start + 1) of ``total`` equal parts."""
    return lambda f, m: report((start + f) / total, f"{label}: {m}")


def _follow(P, source, targets, landmarks, workers, kw, report, out, flags):
    """The template rule (see the module docstring); fills ``out`` and ``flags`` in place and
    returns the source's reference coordinates of the points."""
    t0, K = targets[0], len(targets)
    plain = landmarks is None and not kw
    parts = K + (1 if plain else 2)                      # transfer = 2 parts, round trip 1, frames 1 each
    res = transfer(P, source, t0, landmarks=landmarks, return_flags=True, workers=workers,
                   progress=lambda f, m: report(2 * f / parts, f"frame 1 of {K}: {m}"),
                   return_coords=True, **kw)
    through, out[0], flags[0] = res
    coords = through                # no warp: the source's coordinates are target 0's
    if not plain:                   # a warp in between: target 0's coordinates of the result
        ok0 = np.all(np.isfinite(out[0]), axis=1)
        coords, fb = t0.forward(np.where(ok0[:, None], out[0], 0.0), return_flags=True, workers=workers,
                                progress=_stage(report, 2, parts, "locating on frame 1"))
        coords[~ok0] = np.nan
        flags[0] |= np.where(ok0, fb, 0)
    ok = np.all(np.isfinite(coords), axis=1)
    tri, bary = t0.locate(coords[ok, :2])[:2]
    for k in range(1, K):
        t = targets[k]
        uv = np.einsum("ij,ijk->ik", bary, t.flat_uv[t.flat_faces[tri]])
        ck = np.zeros((len(P), 3))
        ck[ok, :2] = radial_warp(uv, t.radial_exponent, t.centre)
        ck[ok, 2] = coords[ok, 2]
        moved, fk = t.inverse(ck, return_flags=True, workers=workers,
                              progress=_stage(report, parts - K + k, parts, f"frame {k + 1} of {K}"))
        moved[~ok] = np.nan
        out[k] = moved
        flags[k] = flags[0] | np.where(ok, fk, 0)
    report(1.0, "done")
    return through
