"""The one validator: the array, mesh and length checks the rooms' public functions run first.

Each check raises :class:`~core.errors.InputError` naming the problem and the fix; those that
return give the checked value in the form the engine computes with (new arrays: the caller's are
never modified).  The rooms' own checks (a valid bounding surface, frame inputs, settings) are
built from these.

- :func:`check_arrays`              shapes and dtypes of ``V`` (n, 3) / ``F`` (m, 3) -> float64 / int64
- :func:`require_indices_in_range`  faces that point past the vertex array, listed
- :func:`require_finite_vertices`   vertices with NaN/inf coordinates, listed
- :func:`as_mesh`                   all three on a non-empty mesh
- :func:`unit_vector`, :func:`finite_point`  a direction / a point given as a 3-vector
- :func:`positive_mm`               a length in mm (a finite real number > 0, not a bool)
- :func:`listed`                    indices for a message ("1, 2, ... (40 in all)")
"""

import math
from numbers import Real

import numpy as np

from ..errors import InputError

__all__ = ["check_arrays", "require_indices_in_range", "require_finite_vertices", "as_mesh",
           "unit_vector", "finite_point", "finite_real", "positive_mm", "listed", "MAX_LISTED"]

MAX_LISTED = 10   # indices quoted in a message before "..."


def _prefix(what):
    return f"{what}: " if what else ""


def listed(idx, n=MAX_LISTED):
    """Indices (k,) or index pairs (k, 2) for a message: the first ``n``, then "... (k in all)"."""
    idx = np.asarray(idx)
    if idx.ndim == 2:
        items = [f"({a}, {b})" for a, b in idx[:n].tolist()]
    else:
        items = [str(v) for v in idx[:n].tolist()]
    more = f", ... ({len(idx)} in all)" if len(idx) > n else ""
    return ", ".join(items) + more


def check_arrays(V, F):
    """Check shapes and dtypes of a mesh and return it as ``float64`` / ``int64`` arrays.

    Parameters
    ----------
    V : (n, 3) array_like of float, mm
        Vertex positions.  An empty array (any shape of size 0) means no vertices.
    F : (m, 3) array_like of int
        Triangles as vertex indices.  An empty array means no faces.

    Returns
    -------
    V : (n, 3) float64, C-contiguous
        A new array (the caller's array is never modified).
    F : (m, 3) int64, C-contiguous
        A new array.

    Raises
    ------
    InputError
        Wrong shape or dtype; the message quotes the shapes.  Values (NaN, out-of-range
        indices) are *not* checked here.
    """
    V = np.asarray(V)
    F = np.asarray(F)
    if V.size == 0:
        V = np.zeros((0, 3))
    if F.size == 0:
        F = np.zeros((0, 3), dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3:
        raise InputError(f"vertices must be an (n, 3) array of positions in mm, got shape "
                         f"{V.shape}; pass one row (x, y, z) per vertex")
    if F.ndim != 2 or F.shape[1] != 3:
        raise InputError(f"faces must be an (m, 3) array of vertex indices (triangles), got "
                         f"shape {F.shape}; triangulate the mesh first (Blender: Face > "
                         f"Triangulate Faces)")
    if not (np.issubdtype(V.dtype, np.floating) or np.issubdtype(V.dtype, np.integer)):
        raise InputError(f"vertices must be numbers, got dtype {V.dtype} (shape {V.shape})")
    if not np.issubdtype(F.dtype, np.integer):
        raise InputError(f"faces must be integer vertex indices, got dtype {F.dtype} (shape "
                         f"{F.shape}); convert with F.astype(np.int64)")
    return (np.ascontiguousarray(V, dtype=np.float64).copy(),
            np.ascontiguousarray(F, dtype=np.int64).copy())


def require_indices_in_range(V, F, fix="re-export the mesh", what=None):
    """Raise InputError naming the faces whose indices fall outside ``[0, len(V))``.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    fix : str
        What the user should do, appended to the message.
    what : str or None
        The mesh's name, put first in the message (``"M: 2 faces use ..."``).
    """
    bad = np.flatnonzero(((F < 0) | (F >= len(V))).any(axis=1))
    if len(bad):
        raise InputError(f"{_prefix(what)}{len(bad)} faces use vertex indices outside [0, {len(V)}) (faces "
                         f"{listed(bad)}): the faces do not belong to these vertices; {fix}")


def require_finite_vertices(V, fix, what=None):
    """Raise InputError listing the vertices of ``V`` (n, 3) with NaN/inf coordinates; ``fix`` ends it."""
    nonfinite = np.flatnonzero(~np.isfinite(V).all(axis=1))
    if len(nonfinite):
        raise InputError(f"{_prefix(what)}{len(nonfinite)} vertices have NaN/inf coordinates (vertices "
                         f"{listed(nonfinite)}); {fix}")


def as_mesh(V, F, name="S"):
    """Checked, non-empty ``V``, ``F``: ``V`` as (n, 3) float64, ``F`` as (m, 3) int64; else InputError."""
    V, F = check_arrays(V, F)
    if len(V) < 3 or len(F) < 1:
        raise InputError(f"{name} is empty ({len(V)} vertices, {len(F)} faces); pass a "
                         "triangle mesh with at least one face.")
    require_indices_in_range(V, F, "remove faces that point past the vertex array", what=name)
    require_finite_vertices(V, "remove or fix those vertices", what=name)
    return V, F


def unit_vector(v, name):
    """A direction given as a finite, non-zero 3-vector -> unit (3,) float64; else InputError."""
    n = np.asarray(v, dtype=np.float64).reshape(-1)
    if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
        raise InputError(f"{name} must be a finite non-zero 3-vector, got {np.asarray(v).tolist()}")
    return n / np.linalg.norm(n)


def finite_point(p, name):
    """A point given as a finite 3-vector (mm) -> (3,) float64; else InputError."""
    o = np.asarray(p, dtype=np.float64).reshape(-1)
    if o.shape != (3,) or not np.all(np.isfinite(o)):
        raise InputError(f"{name} must be a finite 3-vector (mm), got {np.asarray(p).tolist()}")
    return o


def finite_real(val):
    """A real number (not a bool) of finite value (an int too large for a float is not)."""
    try:
        return isinstance(val, Real) and not isinstance(val, bool) and math.isfinite(val)
    except OverflowError:
        return False


def positive_mm(name, val):
    """A length in mm: a finite real number > 0 -> float; else InputError naming ``name``."""
    if not (finite_real(val) and val > 0):
        raise InputError(f"{name} must be a positive number of millimetres, got {val!r}")
    return float(val)
