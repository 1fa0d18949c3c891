"""Helpers shared by the mesh-file readers and writers (:mod:`.meshio`, :mod:`.vtk`).

Every failure is an :class:`core.errors.InputError` naming the file, the problem and the fix.
"""

import os
import re
import struct
import zipfile

import numpy as np

from ..errors import InputError

_MAX_TOKEN = 256                  # longest word a text mesh file may hold


def _fail(path, problem, fix="check that the file is complete and was written by a mesh exporter"):
    raise InputError(f"{os.fspath(path)!s}: {problem}; {fix}.")


def _fan_triangulate(flat, counts, path):
    """Fan-triangulate polygons given as one flat index array and per-polygon vertex counts.

    Parameters
    ----------
    flat : (sum(counts),) int
        Vertex indices of all polygons, one after the other.
    counts : (k,) int
        Number of vertices of each polygon (each >= 3).
    path : str
        File name used in error messages.

    Returns
    -------
    F : (sum(counts - 2), 3) int64
    """
    flat = np.asarray(flat, dtype=np.int64)
    counts = np.asarray(counts, dtype=np.int64)
    if counts.size == 0:
        return np.zeros((0, 3), np.int64)
    if np.any(counts < 3):
        bad = np.flatnonzero(counts < 3)
        _fail(path, f"{bad.size} polygon(s) have fewer than 3 vertices (first: polygon {bad[0]} "
              f"with {counts[bad[0]]})", "remove points/lines from the file or export faces only")
    if int(counts.sum()) != flat.size:
        _fail(path, f"polygon list holds {flat.size} indices but the counts add up to {int(counts.sum())}")
    if np.all(counts == 3):
        return flat.reshape(-1, 3)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ntri = counts - 2
    first = np.repeat(starts, ntri)
    # j = 1 .. c-2 within each polygon
    offs = np.arange(int(ntri.sum())) - np.repeat(np.cumsum(ntri) - ntri, ntri) + 1
    return np.stack([flat[first], flat[first + offs], flat[first + offs + 1]], axis=1)


def _parse_guarded(path, parser, data):
    """Run ``parser(path, data)``; low-level errors of a corrupt file become InputError."""
    try:
        return parser(path, data)
    except InputError:
        raise
    except (IndexError, ValueError, TypeError, KeyError, struct.error, OverflowError, MemoryError) as exc:
        raise InputError(f"{os.fspath(path)}: is malformed ({type(exc).__name__}: {exc}); "
                         f"check that the file is complete and re-export it.") from None


def _check_faces(F, n, path):
    """Raise InputError unless every index of ``F`` is in ``[0, n)``."""
    if F.size and (F.min() < 0 or F.max() >= n):
        bad = int(np.count_nonzero((F < 0) | (F >= n)))
        _fail(path, f"{bad} face index(es) point outside the {n} vertices "
              f"(range found {int(F.min())}..{int(F.max())})",
              "the vertex count or the face list is corrupt; re-export the mesh")


def _text_rows(lines, path, strip=None):
    """Tokens of a list of byte lines as one array plus the token count of each line.

    ``strip``: optional compiled regex whose matches are removed first (e.g. OBJ's ``/vt/vn``).
    """
    if not lines:
        return np.zeros(0, "S1"), np.zeros(0, np.int64)
    joined = b" ; ".join(lines) + b" ;"
    if strip is not None:
        joined = strip.sub(b"", joined)
    toks = np.array(joined.split())
    if toks.dtype.itemsize > _MAX_TOKEN:
        _fail(path, f"a text line holds a word of {toks.dtype.itemsize} characters, so this is not "
              f"a text mesh file (binary data in a text section?)")
    sep = np.flatnonzero(toks == b";")
    counts = np.diff(np.concatenate([[-1], sep])) - 1
    return toks[toks != b";"], counts


def _as_float(toks, path, what):
    try:
        return toks.astype(np.float64)
    except ValueError:
        _fail(path, f"{what} contain text that is not a number")


def _as_int(toks, path, what):
    try:
        return toks.astype(np.int64)
    except ValueError:
        _fail(path, f"{what} contain text that is not an integer")


def _validate_arrays(V, F, point_data, path, spaces=False):
    """Check arrays given to a writer; return (V float64 (n,3), F int64 (m,3), point_data dict)."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F)
    if V.ndim != 2 or V.shape[1] != 3:
        raise InputError(f"{path}: V must have shape (n, 3), got {V.shape}; pass vertex positions in mm.")
    if F.ndim != 2 or F.shape[1] != 3 or (F.size and not np.issubdtype(F.dtype, np.integer)):
        raise InputError(f"{path}: F must be an integer array of shape (m, 3), got {F.shape} "
                         f"{F.dtype}; triangulate the mesh first.")
    F = F.astype(np.int64)
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise InputError(f"{path}: F refers to vertex {int(F.max()) if F.max() >= len(V) else int(F.min())} "
                         f"but V has {len(V)} vertices; fix the face indices.")
    pd = {}
    for name, arr in (point_data or {}).items():
        arr = np.asarray(arr)
        if arr.shape[:1] != (len(V),) or arr.ndim > 2:
            raise InputError(f"{path}: point_data[{name!r}] has shape {arr.shape}; it needs one value "
                             f"(or one row) per vertex, i.e. shape ({len(V)},) or ({len(V)}, k).")
        if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
            raise InputError(f"{path}: point_data[{name!r}] has dtype {arr.dtype}; only numbers can be "
                             "written.")
        word = r"[A-Za-z_][A-Za-z0-9_.\-]*"
        if not re.fullmatch(rf"{word}( {word})*" if spaces else word, str(name)):
            raise InputError(f"{path}: point_data name {name!r} must be one word of letters, digits, "
                             f"'_', '.', '-'{' (single spaces allowed)' if spaces else ''}; "
                             f"rename the array.")
        pd[str(name)] = arr.astype(np.uint8) if arr.dtype == bool else arr
    return V, F, pd


# --------------------------------------------------------------------------------------------
# PLY


def open_npz(path, what, fix=""):
    """``np.load`` of a CardioMap ``.npz`` file (no pickles), or InputError naming ``what`` and ``fix``.

    The original error is the InputError's ``__cause__``.
    """
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"cannot read {what} {os.fspath(path)}: {exc}" + (f"; {fix}" if fix else "")) \
            from exc
