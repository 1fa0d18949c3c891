"""Cut each opening of a ventricle on its own: one plane per annulus (paper Fig. 20).

Where the valve annuli of an uncut ventricle (mitral and aortic; tricuspid and pulmonary) are
not to be kept as openings of S (``build_frame`` keeps them: paper §5.5.3), each can be cut off
by its own plane, placed from that opening: the plane fits the annulus (least squares), its
normal points out of the ventricle, and it lies ``margin`` mm below the annulus point deepest
along that normal.  Every cut reports what it removed (:class:`~core.mesh.cut.CutInfo`).
"""

import numpy as np

from ..errors import InputError
from .cut import _checked, cut_by_plane
from .holes import classify_loops
from .surface import _walk_boundary

__all__ = ["propose_annulus_planes", "cut_openings"]


def _fit_plane(P):
    c = P.mean(axis=0)
    _, _, vt = np.linalg.svd(P - c, full_matrices=False)
    return c, vt[2]


def propose_annulus_planes(V, F, margin=2.0, max_hole_perimeter=None):
    """One cutting plane per opening of the surface (holes left out).

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    margin : float, mm
        Distance of each plane below (into the ventricle from) the deepest point of its annulus.
    max_hole_perimeter : float, mm, optional
        Loops shorter than this are holes (no plane); default
        :func:`core.mesh.holes.hole_perimeter_limit`.

    Returns
    -------
    planes : list of (origin (3,) float64 mm, normal (3,) float64, loop (k,) int64)
        Longest opening first; ``normal`` points out of the ventricle through the opening (the
        side :func:`core.cut_by_plane` removes).

    Raises
    ------
    InputError
        No opening (a closed surface).
    """
    V, F = _checked(V, F)
    loops, _ = _walk_boundary(F, len(V))
    if not loops:
        raise InputError("the surface is closed: it has no opening to cut")
    is_open, _ = classify_loops(V, F, loops, max_hole_perimeter)
    used = np.unique(F)
    planes = []
    for lp in (lp for lp, o in zip(loops, is_open, strict=True) if o):
        c, nrm = _fit_plane(V[lp])
        # out of the ventricle: most of the surface lies on the other side
        if np.mean((V[used] - c) @ nrm > 0) > 0.5:
            nrm = -nrm
        low = float(((V[lp] - c) @ nrm).min())
        planes.append((c + (low - float(margin)) * nrm, nrm, lp))
    return planes


def cut_openings(V, F, apex=None, margin=2.0, planes=None):
    """Cut off every opening with its own plane, keeping the piece with the apex.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    apex : int or (3,) float, optional
        Vertex index or position of the apex (the piece kept); default: the vertex farthest
        from the openings' centroid.
    margin : float, mm
        For :func:`propose_annulus_planes`.
    planes : list of (origin, normal) or (origin, normal, loop), optional
        The planes to cut with (default: :func:`propose_annulus_planes`).  With a loop (vertex
        indices of the input), the cut is local: only what lies beyond the plane at that loop
        is removed.

    Returns
    -------
    V2 : (n2, 3) float64, mm
    F2 : (m2, 3) int64
    infos : list of CutInfo
        One per cut, in order; ``info.summary()`` starts with what that cut removed (its
        ``notes`` warn above ``CUT_REMOVED_WARN`` of the area).
    """
    V, F = _checked(V, F)
    if planes is None:
        planes = propose_annulus_planes(V, F, margin)
    if apex is None:
        loops, _ = _walk_boundary(F, len(V))
        ring = np.concatenate(loops) if loops else np.unique(F)
        used = np.unique(F)
        apex_pos = V[used[np.argmax(np.linalg.norm(V[used] - V[ring].mean(axis=0), axis=1))]]
    elif np.ndim(apex) == 0:
        apex_pos = V[int(apex)]
    else:
        apex_pos = np.asarray(apex, float).reshape(3)
    infos = []
    cur = np.arange(len(V))                 # current index of each input vertex (-1: cut away)
    for origin, normal, *loop in planes:
        region = None
        if loop:                            # a local cut: only beyond the plane at this opening
            region = cur[np.asarray(loop[0], np.int64)]
            region = region[region >= 0]
        V, F, info = cut_by_plane(V, F, origin, normal, keep_point=apex_pos, region=region)
        ok = cur >= 0
        cur[ok] = info.vertex_map[cur[ok]]
        infos.append(info)
    return V, F, infos
