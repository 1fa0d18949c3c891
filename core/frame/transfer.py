"""Mapping points from one heart's frame into another's (paper §3.5).

The source frame's forward map takes points to reference coordinates (x, y, d); the target
frame's inverse map takes them into the target's bounding surface.  The target can be any
other S of the same ventricle type: another heart, a smooth model heart, a hemisphere.
"""

import numpy as np

from ..errors import InputError
from .build import finish_mapping
from .openings import check_same_openings

__all__ = ["transfer"]


def transfer(points, source_frame, target_frame, return_flags=False, workers=1):
    """Map points (n, 3) mm inside the source's S to the corresponding points inside the target's S.

    Returns (n, 3) mm; with ``return_flags`` also the OR of both maps' flags (n,) int.
    ``workers``: processes for large point sets (see :meth:`core.Frame.forward`).
    """
    if source_frame.ventricle != target_frame.ventricle:
        raise InputError(f"cannot transfer from an {source_frame.ventricle} frame to an "
                         f"{target_frame.ventricle} frame: their planar domains differ (disk / half "
                         "disk); build the target frame with the same ventricle type")
    check_same_openings(source_frame, target_frame)
    coords, f1 = source_frame.forward(points, return_flags=True, workers=workers)
    moved, f2 = target_frame.inverse(np.nan_to_num(coords, nan=0.0), return_flags=True, workers=workers)
    flags = f1 | f2
    bad = ~np.all(np.isfinite(coords), axis=1)
    moved[bad] = np.nan
    return finish_mapping(moved, flags, return_flags, "transfer")
