"""Mapping points from one heart's frame into another's (paper §3.5), optionally steered by landmarks.

The source frame's forward map takes points to reference coordinates (x, y, d); the target
frame's inverse map takes them into the target's bounding surface.  The target can be any
other S of the same ventricle type: another heart, a smooth model heart, a hemisphere.

With ``landmarks`` (pairs of corresponding vertices of the two surfaces, or ``"named"`` for
the frames' named landmarks), the flat domain is warped in between by a fold-free
piecewise-linear warp (:mod:`.flatwarp`) that puts every source landmark exactly onto its target
counterpart; for the LV the two septal landmarks are paired too (the rim is otherwise fixed).
"""

import numpy as np

from ..common.progress import reporter
from ..errors import InputError
from ..frame.align import radial_warp
from ..frame.build import finish_mapping
from ..frame.inputs import check_named_landmarks
from ..frame.openings import check_same_openings
from .flatwarp import landmark_warp, rim_parameter, rim_point
from .refine import cached, check_refinable, fit_warp, remember

__all__ = ["transfer", "refine_warp", "correspondence_warp", "landmark_pairs", "landmark_reference",
           "reference_warp"]


def transfer(points, source_frame, target_frame, return_flags=False, workers=1, landmarks=None,
             progress=None, return_coords=False, refine=False):
    """Map points (n, 3) mm inside the source's S to the corresponding points inside the target's S.

    Parameters
    ----------
    points : (n, 3) float, mm
    source_frame, target_frame : :class:`core.Frame` of the same ventricle type
    return_flags : also return the OR of both maps' flags (n,) int
    workers : processes for large point sets (see :meth:`core.Frame.forward`)
    landmarks : None (the plain map), a (k, 2) int array of matching landmark pairs (vertex of
        the source's S, vertex of the target's S), or ``"named"``: the named landmarks the two
        frames share (:attr:`core.Frame.named_landmarks`).  Each pair's source vertex lands
        exactly on its target vertex; see :func:`correspondence_warp`.
    progress : callable(fraction, message) or None, as in :func:`core.build_frame`: called
        several times a second (forward map 0-0.5, inverse map 0.5-1); raising from it stops
        with ``Cancelled``.
    return_coords : also return (first) the source's reference coordinates (n, 3) the points
        passed through (before any landmark warp).
    refine : False (default): the plain map, unchanged.  True: also warp the flat domain so
        that the two hearts' surfaces coincide (:func:`core.refine_warp`: automatic, fold-free,
        exactly invertible; the landmark pairs are its hard constraints).  ``"heights"`` (LV):
        the same, started from the consistent radial coordinate (corresponding heights at the
        same radius, see :func:`core.refine_warp`), the rule for one heart over the cycle.
        Computed once per pair of frames, landmark pairs and rule, then cached.

    Returns
    -------
    (n, 3) float mm; with ``return_flags`` also the flags (n,) int.  Points the source cannot
    map (NaN input) come out NaN, flagged.
    """
    if source_frame.ventricle != target_frame.ventricle:
        raise InputError(f"cannot transfer from an {source_frame.ventricle} frame to an "
                         f"{target_frame.ventricle} frame: their planar domains differ (disk / half "
                         "disk); build the target frame with the same ventricle type")
    check_same_openings(source_frame, target_frame)
    heights = isinstance(refine, str) and refine == "heights"
    if not (heights or isinstance(refine, (bool, np.bool_))):
        raise InputError(f"refine must be False, True or 'heights', got {refine!r}")
    if refine:
        warp = refine_warp(source_frame, target_frame, landmarks, heights=heights)
    else:
        warp = None if landmarks is None else correspondence_warp(source_frame, target_frame, landmarks)
    report = reporter(progress, "transfer")
    halves = (None, None) if progress is None else (lambda f, m: report(0.5 * f, m),
                                                    lambda f, m: report(0.5 + 0.5 * f, m))
    coords, f1 = source_frame.forward(points, return_flags=True, workers=workers,
                                      progress=halves[0])
    through = coords
    if warp is not None:
        ok = np.all(np.isfinite(coords), axis=1)
        through = coords.copy()
        coords[ok, :2] = warp(coords[ok, :2])
    moved, f2 = target_frame.inverse(np.nan_to_num(coords, nan=0.0), return_flags=True,
                                     workers=workers, progress=halves[1])
    flags = f1 | f2
    bad = ~np.all(np.isfinite(coords), axis=1)
    moved[bad] = np.nan
    result = finish_mapping(moved, flags, return_flags, "transfer")
    if not return_coords:
        return result
    return (through, *result) if return_flags else (through, result)


def refine_warp(source_frame, target_frame, landmarks=None, heights=False):
    """Automatic correspondence refinement: the warp :func:`transfer` applies with ``refine=True``
    (``heights=True``: with ``refine="heights"``).

    A fold-free, exactly invertible warp of the flat domain (piecewise linear on the source's
    flat mesh) fitted so that the source's surface lands on the target's; see
    :mod:`core.correspond.refine`.  ``landmarks`` as in :func:`transfer`: the pairs are hard
    constraints of the fit (each source vertex lands exactly on its target vertex) and are
    checked, and refused, before any work.  ``heights`` (LV only): start the fit from the
    consistent radial coordinate, the radius remapped so that a ring of the source at a given
    normalized height (apex 0, base 1) goes to the target's ring at that height; better for one
    heart over the cycle, worse between different people (bench/README).  Cached with the pair
    of frames, the pairs and the rule.

    Returns
    -------
    FlatWarp, with ``.refine_report`` (:class:`core.RefineReport`: how far apart the surfaces
    were before and after).
    """
    check_refinable(source_frame, target_frame, heights)
    pairs = (np.zeros((0, 2), np.int64) if landmarks is None
             else landmark_pairs(source_frame, target_frame, landmarks)[0])
    warp = cached(source_frame, target_frame, pairs, heights)
    if warp is None:
        start = correspondence_warp(source_frame, target_frame, pairs)   # checks; fold-free start
        warp = fit_warp(source_frame, target_frame, pairs, start, heights=bool(heights))
        remember(source_frame, target_frame, pairs, warp, heights)
    return warp


def landmark_pairs(source_frame, target_frame, landmarks):
    """Checked landmark pairs -> ((k, 2) int64 array, k labels for messages).

    ``landmarks``: a (k, 2) int array (source vertex, target vertex), or ``"named"`` (the names
    both frames carry, in the source's order).
    """
    ns, nt = len(source_frame.vertices), len(target_frame.vertices)
    if isinstance(landmarks, str):
        if landmarks != "named":
            raise InputError(f"landmarks must be a (k, 2) array of vertex pairs or 'named', "
                             f"got {landmarks!r}")
        a = check_named_landmarks(source_frame.named_landmarks, ns)
        b = check_named_landmarks(target_frame.named_landmarks, nt)
        common = [n for n in a if n in b]
        if not common:
            raise InputError("landmarks='named', but the two frames share no landmark name (source: "
                             f"{sorted(a) or 'none'}; target: {sorted(b) or 'none'}); name the same "
                             "points on both surfaces")
        return np.array([[a[n], b[n]] for n in common], np.int64), common
    arr = np.asarray(landmarks)
    if arr.size == 0:
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"landmarks must be a (k, 2) array of (source vertex, target vertex) pairs, "
                         f"got shape {arr.shape}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise InputError(f"landmarks must hold vertex indices (integers), got dtype {arr.dtype}")
    arr = arr.astype(np.int64)
    labels = [f"{k} ({i} -> {j})" for k, (i, j) in enumerate(arr.tolist())]
    for col, n, side in ((0, ns, "source"), (1, nt, "target")):
        out = np.flatnonzero((arr[:, col] < 0) | (arr[:, col] >= n))
        if len(out):
            raise InputError(f"landmark pair {labels[out[0]]}: {arr[out[0], col]} is not a vertex of the "
                             f"{side}'s S (it has {n} vertices, indices 0..{n - 1})")
        u, cnt = np.unique(arr[:, col], return_counts=True)
        if np.any(cnt > 1):
            v = u[cnt > 1][0]
            who = np.flatnonzero(arr[:, col] == v)
            raise InputError(f"landmark pairs {labels[who[0]]} and {labels[who[1]]} share the {side} "
                             f"vertex {v}; each vertex can be paired once")
    return arr, labels


def correspondence_warp(source_frame, target_frame, landmarks):
    """The warp of the flat domain that :func:`transfer` applies for these landmark pairs -> FlatWarp.

    The warp is piecewise linear on the source's flat map (:func:`.flatwarp.mesh_warp`): its
    landmark vertices go exactly to the target vertices' flat positions, and no triangle of the
    flat map folds.  A pair on
    the base rim of one surface must be on the rim of the other (it slides along the rim).
    For the LV the septal landmarks P_L, P_R of the two frames are paired as well; for the RV
    they are the fixed corners of the half disk.  Raises InputError naming pairs that cross.
    """
    v = source_frame.ventricle
    pairs, labels = landmark_pairs(source_frame, target_frame, landmarks)
    rim_s = np.isin(pairs[:, 0], source_frame.boundary)
    rim_t = np.isin(pairs[:, 1], target_frame.boundary)
    mixed = np.flatnonzero(rim_s != rim_t)
    if len(mixed):
        k = mixed[0]
        on, off = ("source", "target") if rim_s[k] else ("target", "source")
        raise InputError(f"landmark pair {labels[k]}: the {on} vertex lies on the base rim of S and the "
                         f"{off} vertex does not; a rim point can only correspond to a rim point")
    if v == "LV":
        ls, lt = source_frame.landmarks, target_frame.landmarks
        septal = np.array([[ls.left, lt.left], [ls.right, lt.right]], np.int64)
        same = [np.all(pairs == p, axis=1) for p in septal]
        keep = ~np.logical_or.reduce(same) if len(pairs) else np.zeros(0, bool)
        pairs = np.vstack([septal, pairs[keep]])
        labels = ["P_L (septal)", "P_R (septal)"] + [lab for lab, k in zip(labels, keep) if k]
        rim_s = np.concatenate([[True, True], rim_s[keep]])
    flat = radial_warp(source_frame.flat_uv, source_frame.radial_exponent, source_frame.centre)
    src = flat[pairs[:, 0]]
    tgt = target_frame.surface_uv[pairs[:, 1]]
    if rim_s.any():                                  # exactly on the rim
        src[rim_s] = flat[pairs[rim_s, 0]] = rim_point(v, rim_parameter(v, src[rim_s]))
        tgt[rim_s] = rim_point(v, rim_parameter(v, tgt[rim_s]))
    return landmark_warp(v, src, tgt, names=labels, mesh=(flat, source_frame.flat_faces))


def landmark_reference(frames, names=None):
    """Study reference positions of named landmarks: dict name -> (2,) flat position.

    For each name (default: every name carried by all ``frames``) the mean of its flat
    positions over the frames (rim landmarks: the mean position along the rim, so they stay on
    it).  Warping every heart onto these with :func:`reference_warp` puts each named landmark at
    the same place of the reference frame on every heart, keeping the frame patient independent.
    """
    frames = list(frames)
    if not frames:
        raise InputError("landmark_reference needs at least one frame")
    v = frames[0].ventricle
    if any(f.ventricle != v for f in frames):
        raise InputError("landmark_reference: the frames mix LV and RV; use frames of one ventricle type")
    named = [check_named_landmarks(f.named_landmarks, len(f.vertices)) for f in frames]
    if names is None:
        names = [n for n in named[0] if all(n in d for d in named[1:])]
    missing = [(n, k) for n in names for k, d in enumerate(named) if n not in d]
    if missing:
        n, k = missing[0]
        raise InputError(f"landmark {n!r} is not named on frame {k} of the study; name it on every "
                         "heart or leave it out of names=")
    if not names:
        raise InputError("the frames share no named landmark; name the same points on every heart")
    out = {}
    for n in names:
        xy = np.array([f.surface_uv[d[n]] for f, d in zip(frames, named)])
        rim = [np.isin(d[n], f.boundary) for f, d in zip(frames, named)]
        if all(rim):
            s = rim_parameter(v, xy)
            if v == "LV":                              # circular mean of the rim parameter
                ang = 2 * np.pi * s
                s = np.array([np.arctan2(np.sin(ang).mean(), np.cos(ang).mean()) / (2 * np.pi)])
            else:
                s = np.array([s.mean()])
            out[n] = rim_point(v, s)[0]
        elif any(rim):
            raise InputError(f"landmark {n!r} is on the base rim of some hearts and not of others; "
                             "a rim point can only correspond to a rim point")
        else:
            out[n] = xy.mean(axis=0)
    return out


def reference_warp(frame, reference):
    """Warp of ``frame``'s flat domain putting its named landmarks at the study ``reference``
    positions (dict name -> (x, y), e.g. from :func:`landmark_reference`) -> FlatWarp.

    >>> from core import build_frame
    >>> from core.synthetic import hemisphere, hemisphere_landmarks
    >>> V, F = hemisphere(30.0, 2.0)
    >>> il, ir, _ = hemisphere_landmarks(V, F)
    >>> frame = build_frame(V, F, "LV", (il, ir), voxel_size=2.0, named_landmarks={"pm": 40})
    >>> ref = landmark_reference([frame])                     # a study's mean positions...
    >>> ref["pm"] = ref["pm"] + [0.05, 0.0]                   # ...here a little further out
    >>> w = reference_warp(frame, ref)
    >>> P = np.array([[3.0, 4.0, -20.0]])
    >>> c = frame.forward(P); c[:, :2] = w(c[:, :2])          # study-normalized coordinates
    >>> c[:, :2] = w.inverse(c[:, :2]); P2 = frame.inverse(c)  # and back
    >>> bool(np.abs(P2 - P).max() < 1e-3)
    True

    Names the frame does not carry are ignored; the septal landmarks and the apex keep their
    places (they already sit at the frame's reference positions).
    """
    v = frame.ventricle
    named = check_named_landmarks(frame.named_landmarks, len(frame.vertices))
    names = [n for n in reference if n in named]
    if not names:
        raise InputError(f"the frame carries none of the reference landmarks ({sorted(reference)}); "
                         "name them on this heart")
    idx = np.array([named[n] for n in names], np.int64)
    flat = radial_warp(frame.flat_uv, frame.radial_exponent, frame.centre)
    src = flat[idx]
    tgt = np.array([np.asarray(reference[n], float).reshape(2) for n in names])
    if v == "LV":                                    # the septal landmarks stay where they are
        keep = ~np.isin(idx, [frame.landmarks.left, frame.landmarks.right])
        sept = np.array([frame.landmarks.left, frame.landmarks.right], np.int64)
        idx, tgt = np.concatenate([sept, idx[keep]]), np.vstack([flat[sept], tgt[keep]])
        names = ["P_L (septal)", "P_R (septal)"] + [n for n, k in zip(names, keep) if k]
        src = flat[idx]
    rim = np.isin(idx, frame.boundary)
    if rim.any():
        src[rim] = flat[idx[rim]] = rim_point(v, rim_parameter(v, src[rim]))
        tgt[rim] = rim_point(v, rim_parameter(v, tgt[rim]))
    return landmark_warp(v, src, tgt, names=names, mesh=(flat, frame.flat_faces))
