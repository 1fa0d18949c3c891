"""Mapping points from one heart's frame into another's (paper §3.5).

The source frame's forward map takes points to reference coordinates (x, y, d); the target
frame's inverse map takes them into the target's bounding surface.  The target can be any
other S of the same ventricle type: another heart, a smooth model heart, a hemisphere.
"""

import numpy as np

from ..errors import InputError
from ..common.progress import reporter
from .build import finish_mapping

__all__ = ["transfer"]


def transfer(points, source_frame, target_frame, return_flags=False, workers=1, progress=None,
             return_coords=False):
    """Map points (n, 3) mm inside the source's S to the corresponding points inside the target's S.

    Returns (n, 3) mm; with ``return_flags`` also the OR of both maps' flags (n,) int; with
    ``return_coords`` also (first) the reference coordinates (n, 3) the points passed through.
    ``workers``: processes for large point sets (see :meth:`core.Frame.forward`).
    ``progress(fraction, message)``, as in :func:`core.build_frame`: called several times a
    second (forward map 0-0.5, inverse map 0.5-1); raising from it stops with ``Cancelled``.
    Points the source cannot map (NaN input) come out NaN, flagged.
    """
    if source_frame.ventricle != target_frame.ventricle:
        raise InputError(f"cannot transfer from an {source_frame.ventricle} frame to an "
                         f"{target_frame.ventricle} frame: their planar domains differ (disk / half "
                         "disk); build the target frame with the same ventricle type")
    report = reporter(progress, "transfer")
    halves = (None, None) if progress is None else (lambda f, m: report(0.5 * f, m),
                                                    lambda f, m: report(0.5 + 0.5 * f, m))
    coords, f1 = source_frame.forward(points, return_flags=True, workers=workers,
                                      progress=halves[0])
    moved, f2 = target_frame.inverse(np.nan_to_num(coords, nan=0.0), return_flags=True,
                                     workers=workers, progress=halves[1])
    flags = f1 | f2
    bad = ~np.all(np.isfinite(coords), axis=1)
    moved[bad] = np.nan
    result = finish_mapping(moved, flags, return_flags, "transfer")
    if not return_coords:
        return result
    return (coords, *result) if return_flags else (coords, result)
