"""VTK surface files: legacy ``.vtk`` (POLYDATA / UNSTRUCTURED_GRID) and VTK XML ``.vtp``.

Reads triangles, quads, polygons and triangle strips (fan/strip-triangulated) with their
POINT_DATA arrays; writes triangle surfaces with point data.  Legacy files: ASCII or BINARY
(big-endian), file versions up to 5.1 (OFFSETS/CONNECTIVITY).  XML PolyData: ascii, inline
base64 binary, appended raw or base64 data, UInt32/UInt64 headers, optional zlib compression.
Anything unreadable raises :class:`core.errors.InputError` naming the file and the problem.

Examples
--------
>>> import os, tempfile
>>> from core.synthetic import hemisphere
>>> V, F = hemisphere(30.0, 3.0)
>>> tmp = tempfile.TemporaryDirectory()
>>> path = os.path.join(tmp.name, "cup.vtp")
>>> write_vtp(path, V, F, {"depth": -V[:, 2]})
>>> mesh = read_vtk(path)                       # a legacy .vtk file reads the same way
>>> mesh.V.shape, mesh.F.shape, sorted(mesh.point_data)
((760, 3), (1446, 3), ['depth'])
>>> tmp.cleanup()
"""

import base64
import os
import re
import xml.etree.ElementTree as ET
import zlib
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ._common import _check_faces, _fail, _fan_triangulate, _parse_guarded, _text_rows, _validate_arrays

__all__ = ["VtkMesh", "read_vtk", "write_vtk", "write_vtp"]


@dataclass
class VtkMesh:
    """A triangle surface read from a VTK file.

    Attributes
    ----------
    V : (n, 3) float64, mm
    F : (m, 3) int64
    point_data : dict[str, (n,) or (n, k) ndarray]
        POINT_DATA arrays (scalars, vectors, normals, field arrays) in their file dtype.
    notes : list[str]
        What was read but not kept (cell data, vertex/line cells), one sentence each.
    """

    V: np.ndarray
    F: np.ndarray
    point_data: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


# --------------------------------------------------------------------------------------------
# cells
# --------------------------------------------------------------------------------------------
_SURFACE_CELLS = {5: "triangle", 6: "strip", 7: "polygon", 8: "pixel", 9: "quad"}
_SKIPPED_CELLS = {1: "vertex", 2: "poly-vertex", 3: "line", 4: "poly-line"}


def _strip_triangles(flat, counts, path):
    """Triangle strips (flat indices + counts) -> (k, 3) triangles with consistent orientation."""
    flat, counts = np.asarray(flat, np.int64), np.asarray(counts, np.int64)
    if counts.size == 0:
        return np.zeros((0, 3), np.int64)
    if np.any(counts < 3):
        _fail(path, "a triangle strip has fewer than 3 points")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ntri = counts - 2
    j = np.arange(int(ntri.sum())) - np.repeat(np.cumsum(ntri) - ntri, ntri)
    a = np.repeat(starts, ntri) + j
    odd = (j % 2) == 1
    t = np.stack([flat[a], flat[a + 1], flat[a + 2]], axis=1)
    t[odd, 0], t[odd, 1] = flat[a + 1][odd], flat[a][odd]
    return t


def _cells_from_legacy_array(arr, ncells, path, what):
    """Legacy cell array ``[n0, i.., n1, i.., ...]`` -> (flat indices, counts)."""
    arr = np.asarray(arr, np.int64)
    if ncells == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    k = int(arr[0]) if arr.size else -1
    if k >= 0 and arr.size == ncells * (k + 1) and np.all(arr[::k + 1] == k):
        rows = arr.reshape(ncells, k + 1)
        return rows[:, 1:].reshape(-1), np.full(ncells, k, np.int64)
    lst, starts, p = arr.tolist(), [], 0          # mixed sizes: one walk over the cells
    for _ in range(ncells):
        if p >= len(lst) or lst[p] < 0:
            _fail(path, f"{what} cell list is shorter than its {ncells} declared cells")
        starts.append(p)
        p += lst[p] + 1
    if p != len(lst):
        _fail(path, f"{what} cell list size {len(lst)} does not match its cells (sum {p})")
    starts = np.asarray(starts, np.int64)
    keep = np.ones(arr.size, bool)
    keep[starts] = False
    return arr[keep], arr[starts]


def _cells_from_offsets(offsets, conn, path, what):
    """(VTK >= 5.1 / XML) offsets + connectivity -> (flat, counts)."""
    offsets, conn = np.asarray(offsets, np.int64), np.asarray(conn, np.int64)
    if offsets.size and offsets[0] != 0:          # XML offsets are the END of each cell
        offsets = np.concatenate([[0], offsets])
    counts = np.diff(offsets)
    if offsets.size and (np.any(counts < 0) or offsets[-1] != conn.size):
        _fail(path, f"{what} offsets do not match the connectivity array ({conn.size} entries)")
    return conn, counts


def _assemble(path, V, groups, types=None, notes=None):
    """Triangulate cell groups {kind: (flat, counts)} (kinds: 'poly', 'strip') -> F."""
    parts = []
    if types is not None:                         # unstructured grid: one group + a type per cell
        flat, counts = groups
        types = np.asarray(types, np.int64)
        if types.size != counts.size:
            _fail(path, f"CELL_TYPES lists {types.size} types for {counts.size} cells")
        bad = ~np.isin(types, list(_SURFACE_CELLS) + list(_SKIPPED_CELLS))
        if np.any(bad):
            _fail(path, f"{int(bad.sum())} cells are volume or higher-order cells (VTK type "
                  f"{int(types[bad][0])})", "extract the surface first (ParaView: Extract Surface, "
                  "then Triangulate) and save that")
        ends = np.cumsum(counts)
        cell_of = np.repeat(np.arange(counts.size), counts)
        pix = types == 8
        if np.any(pix):                           # pixel 0 1 2 3 -> quad 0 1 3 2
            st = (ends - counts)[pix]
            flat = flat.copy()
            flat[st[:, None] + np.array([2, 3])] = flat[st[:, None] + np.array([3, 2])]
        skipped = np.isin(types, list(_SKIPPED_CELLS))
        if np.any(skipped) and notes is not None:
            notes.append(f"{int(skipped.sum())} vertex/line cells were not read (not surface cells).")
        for kind, sel in (("poly", np.isin(types, [5, 7, 8, 9])), ("strip", types == 6)):
            if np.any(sel):
                parts.append((kind, flat[sel[cell_of]], counts[sel]))
    else:
        parts = [(k, f, c) for k, (f, c) in groups.items()]
    tris = [(_fan_triangulate if k == "poly" else _strip_triangles)(f, c, path) for k, f, c in parts]
    F = np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)
    if len(F) == 0:
        _fail(path, "holds no surface cells (polygons, triangles, quads or strips)",
              "save the surface, not only its points or lines")
    _check_faces(F, len(V), path)
    return F


# --------------------------------------------------------------------------------------------
# legacy .vtk
# --------------------------------------------------------------------------------------------
_LEGACY_TYPES = {
    "bit": None, "unsigned_char": "u1", "char": "i1", "unsigned_short": "u2", "short": "i2",
    "unsigned_int": "u4", "int": "i4", "unsigned_long": "u8", "long": "i8", "float": "f4",
    "double": "f8", "vtkidtype": "i4", "vtktypeint8": "i1", "vtktypeuint8": "u1",
    "vtktypeint16": "i2", "vtktypeuint16": "u2", "vtktypeint32": "i4", "vtktypeuint32": "u4",
    "vtktypeint64": "i8", "vtktypeuint64": "u8", "vtktypefloat32": "f4", "vtktypefloat64": "f8",
}
_LEGACY_NAMES = {"u1": "unsigned_char", "i1": "char", "u2": "unsigned_short", "i2": "short",
                 "u4": "unsigned_int", "i4": "int", "f4": "float", "f8": "double"}


def _legacy_dtype(name, path):
    code = _LEGACY_TYPES.get(str(name).lower(), "?")
    if code is None or code == "?":
        _fail(path, f"data type {name!r} is not supported", "save the arrays as float, double or int")
    return code


class _AsciiCursor:
    """Lines of an ASCII legacy body as one token array; numeric blocks are sliced out whole."""

    def __init__(self, body, path):
        self.path = path
        self.toks, counts = _text_rows(body.split(b"\n"), path)
        self.ls = np.concatenate([[0], np.cumsum(counts)])
        self.li = 0

    def _skip_blank(self):
        while self.li < len(self.ls) - 1 and self.ls[self.li] == self.ls[self.li + 1]:
            self.li += 1

    def peek(self):
        self._skip_blank()
        if self.li >= len(self.ls) - 1:
            return None
        return [t.decode("latin-1") for t in self.toks[self.ls[self.li]:self.ls[self.li + 1]]]

    def line(self):
        words = self.peek()
        if words is not None:
            self.li += 1
        return words

    def raw_line(self):
        if self.li >= len(self.ls) - 1:
            return None
        words = self.toks[self.ls[self.li]:self.ls[self.li + 1]]
        self.li += 1
        return [t.decode("latin-1") for t in words]

    def values(self, k, code, what):
        self._skip_blank()
        start = int(self.ls[min(self.li, len(self.ls) - 1)])
        if k < 0 or start + k > self.toks.size:
            _fail(self.path, f"file ends inside {what} ({k} values declared, "
                  f"{self.toks.size - start} left)")
        block = self.toks[start:start + k]
        self.li = int(np.searchsorted(self.ls, start + k, side="left"))
        try:
            return block.astype(np.float64).astype(code) if code[0] != "f" else block.astype(code)
        except (ValueError, OverflowError):
            _fail(self.path, f"{what} contain text that is not a number")


class _BinaryCursor:
    """Text keyword lines + big-endian binary blocks of a BINARY legacy body."""

    def __init__(self, data, pos, path):
        self.data, self.pos, self.path = data, pos, path

    def _next(self, skip_blank=True):
        p = self.pos
        if skip_blank:
            while p < len(self.data) and self.data[p] in b" \t\r\n":
                p += 1
        if p >= len(self.data):
            return None, p
        nl = self.data.find(b"\n", p)
        nl = len(self.data) if nl < 0 else nl
        return self.data[p:nl].decode("latin-1").split(), nl + 1

    def peek(self):
        return self._next()[0]

    def line(self):
        words, self.pos = self._next()
        return words

    def raw_line(self):
        words, self.pos = self._next(skip_blank=False)
        return words

    def values(self, k, code, what):
        dt = np.dtype(">" + code)
        if k < 0 or self.pos + k * dt.itemsize > len(self.data):
            _fail(self.path, f"file ends inside {what} ({k} values of {dt.itemsize} bytes declared, "
                  f"{len(self.data) - self.pos} bytes left)")
        out = np.frombuffer(self.data, dt, k, self.pos).astype(code)
        self.pos += k * dt.itemsize
        return out


def _int(word, path, line):
    try:
        v = int(word)
    except (TypeError, ValueError):
        v = -1
    if v < 0:
        _fail(path, f"line {' '.join(line)!r} needs a non-negative integer where it has {word!r}")
    return v


def _words(cur, n, path, what):
    words = cur.line()
    if words is None or len(words) < n:
        _fail(path, f"file ends or is malformed at {what} (line {words!r})")
    return words


def _skip_metadata(cur):
    while True:
        words = cur.raw_line()
        if not words:
            return


def _legacy_cells(cur, words, path):
    n, size = _int(words[1], path, words), _int(words[2], path, words)
    nxt = cur.peek()
    if nxt and nxt[0].upper() == "OFFSETS":       # file version 5.1
        cur.line()
        off = cur.values(n, _legacy_dtype(nxt[1] if len(nxt) > 1 else "?", path), f"{words[0]} offsets")
        w = _words(cur, 2, path, f"{words[0]} CONNECTIVITY")
        conn = cur.values(size, _legacy_dtype(w[1], path), f"{words[0]} connectivity")
        return _cells_from_offsets(off, conn, path, words[0])
    arr = cur.values(size, "i4", f"{words[0]} cell list")
    return _cells_from_legacy_array(arr, n, path, words[0])


def _legacy_attribute(cur, words, n, path):
    """Read one attribute section (SCALARS, VECTORS, FIELD, ...); return {name: (n,)|(n,k)}."""
    kw, name = words[0].upper(), (words[1].replace("%20", " ") if len(words) > 1 else "")
    if kw == "SCALARS":
        w = words if len(words) >= 3 else _fail(path, f"line {' '.join(words)!r} misses the data type")
        ncomp = _int(w[3], path, w) if len(w) > 3 else 1
        code = _legacy_dtype(w[2], path)
        nxt = cur.peek()
        if nxt and nxt[0].upper() == "LOOKUP_TABLE":
            cur.line()
        return {name: _shape(cur.values(n * ncomp, code, f"SCALARS {name}"), n, ncomp)}
    if kw in ("VECTORS", "NORMALS"):
        _words_ok(words, 3, path)
        return {name: _shape(cur.values(3 * n, _legacy_dtype(words[2], path), f"{kw} {name}"), n, 3)}
    if kw == "TENSORS":
        _words_ok(words, 3, path)
        return {name: _shape(cur.values(9 * n, _legacy_dtype(words[2], path), f"TENSORS {name}"), n, 9)}
    if kw == "TEXTURE_COORDINATES":
        _words_ok(words, 4, path)
        dim = _int(words[2], path, words)
        return {name: _shape(cur.values(dim * n, _legacy_dtype(words[3], path), f"{kw} {name}"), n, dim)}
    if kw == "COLOR_SCALARS":
        _words_ok(words, 3, path)
        ncomp = _int(words[2], path, words)
        code = "u1" if isinstance(cur, _BinaryCursor) else "f4"
        return {name: _shape(cur.values(n * ncomp, code, f"COLOR_SCALARS {name}"), n, ncomp)}
    if kw == "LOOKUP_TABLE":
        _words_ok(words, 3, path)
        size = _int(words[2], path, words)
        cur.values(4 * size, "u1" if isinstance(cur, _BinaryCursor) else "f4", f"LOOKUP_TABLE {name}")
        return {}
    if kw == "FIELD":
        _words_ok(words, 3, path)
        out = {}
        for _ in range(_int(words[2], path, words)):
            w = _words(cur, 4, path, f"FIELD {name} array")
            ncomp, ntup = _int(w[1], path, w), _int(w[2], path, w)
            if ntup != n:
                _fail(path, f"field array {w[0]!r} has {ntup} tuples but the section has {n}")
            out[w[0].replace("%20", " ")] = _shape(cur.values(ncomp * ntup, _legacy_dtype(w[3], path),
                                                              f"field array {w[0]}"), n, ncomp)
            nxt = cur.peek()
            if nxt and nxt[0].upper() == "METADATA":
                cur.line()
                _skip_metadata(cur)
        return out
    _fail(path, f"unknown section {words[0]!r}", "save the file as VTK polydata with point data only")


def _words_ok(words, n, path):
    if len(words) < n:
        _fail(path, f"line {' '.join(words)!r} is incomplete")


def _shape(arr, n, ncomp):
    return arr if ncomp == 1 else arr.reshape(n, ncomp)


def _read_legacy(path, data):
    head = data[:4096].split(b"\n", 3)
    if len(head) < 4 or not head[0].lstrip().lower().startswith(b"# vtk datafile"):
        _fail(path, "is not a legacy VTK file (first line is not '# vtk DataFile Version ...')")
    enc = head[2].strip().upper()
    pos = len(head[0]) + len(head[1]) + len(head[2]) + 3
    if enc == b"ASCII":
        cur = _AsciiCursor(data[pos:], path)
    elif enc == b"BINARY":
        cur = _BinaryCursor(data, pos, path)
    else:
        _fail(path, f"third line must be ASCII or BINARY, found {head[2][:40]!r}")
    words = cur.line()
    if not words or words[0].upper() != "DATASET" or len(words) < 2:
        _fail(path, "has no DATASET line")
    kind = words[1].upper()
    if kind not in ("POLYDATA", "UNSTRUCTURED_GRID"):
        _fail(path, f"dataset type {words[1]} is not a surface", "save it as POLYDATA (ParaView: "
              "Extract Surface) or UNSTRUCTURED_GRID")
    V, groups, cells, types, notes, pd, section, nsec = None, {}, None, None, [], {}, None, 0
    while (words := cur.line()) is not None:
        kw = words[0].upper()
        if kw == "POINTS":
            _words_ok(words, 3, path)
            n = _int(words[1], path, words)
            V = cur.values(3 * n, _legacy_dtype(words[2], path), "POINTS").astype(np.float64).reshape(n, 3)
        elif kw == "METADATA":
            _skip_metadata(cur)
        elif kw in ("POLYGONS", "TRIANGLE_STRIPS", "VERTICES", "LINES") and kind == "POLYDATA":
            _words_ok(words, 3, path)
            fc = _legacy_cells(cur, words, path)
            if kw in ("VERTICES", "LINES"):
                notes.append(f"{len(fc[1])} {kw.lower()} cells were not read (not surface cells).")
            else:
                groups["poly" if kw == "POLYGONS" else "strip"] = fc
        elif kw == "CELLS" and kind == "UNSTRUCTURED_GRID":
            _words_ok(words, 3, path)
            cells = _legacy_cells(cur, words, path)
        elif kw == "CELL_TYPES":
            _words_ok(words, 2, path)
            types = cur.values(_int(words[1], path, words), "i4", "CELL_TYPES")
        elif kw in ("POINT_DATA", "CELL_DATA"):
            _words_ok(words, 2, path)
            section, nsec = kw, _int(words[1], path, words)
            if kw == "POINT_DATA" and V is not None and nsec != len(V):
                _fail(path, f"POINT_DATA has {nsec} values but there are {len(V)} points")
        elif kw == "FIELD" and section is None:     # dataset-level field data (e.g. TIME)
            _words_ok(words, 3, path)
            for _ in range(_int(words[2], path, words)):
                w = _words(cur, 4, path, "FIELD array")
                cur.values(_int(w[1], path, w) * _int(w[2], path, w), _legacy_dtype(w[3], path), w[0])
        elif section is not None:
            arrays = _legacy_attribute(cur, words, nsec, path)
            if section == "POINT_DATA":
                pd.update(arrays)
            elif arrays:
                notes.append(f"cell data {', '.join(arrays)} were not read (only point data is kept).")
        else:
            _fail(path, f"unexpected line {' '.join(words)[:60]!r}")
    if V is None:
        _fail(path, "has no POINTS")
    if kind == "UNSTRUCTURED_GRID":
        if cells is None or types is None:
            _fail(path, "unstructured grid without CELLS or CELL_TYPES")
        F = _assemble(path, V, cells, types, notes)
    else:
        F = _assemble(path, V, groups)
    return VtkMesh(V, F, pd, notes)


def write_vtk(path, V, F, point_data=None, binary=True):
    """Write a triangle surface as legacy VTK POLYDATA (file version 4.2).

    Parameters
    ----------
    path : str or os.PathLike
    V : (n, 3) float, mm
    F : (m, 3) int
    point_data : dict[str, (n,) or (n, k) array], optional
        Written as FIELD arrays of POINT_DATA (read by VTK and ParaView as point arrays). int64
        arrays are written as int when they fit (else double), bool as unsigned_char.
    binary : bool, optional
        BINARY (big-endian, default) or ASCII.
    """
    V, F, pd = _validate_arrays(V, F, point_data, os.fspath(path), spaces=True)
    n = len(V)

    def block(arr, code):
        if binary:
            return np.ascontiguousarray(arr, ">" + code).tobytes() + b"\n"
        fmt = "%.17g" if code[0] == "f" else "%d"
        a = np.asarray(arr).reshape(len(arr), -1) if np.ndim(arr) > 1 else np.asarray(arr)[:, None]
        return "\n".join(" ".join(fmt % x for x in row) for row in a.tolist()).encode() + b"\n"

    out = [b"# vtk DataFile Version 4.2\nwritten by CardioMap\n",
           b"BINARY\n" if binary else b"ASCII\n", b"DATASET POLYDATA\n",
           f"POINTS {n} double\n".encode(), block(V, "f8"),
           f"POLYGONS {len(F)} {4 * len(F)}\n".encode(),
           block(np.column_stack([np.full(len(F), 3), F]), "i4")]
    if pd:
        # every array as a FIELD array: VTK's legacy readers keep only the first SCALARS by default
        out.append(f"POINT_DATA {n}\nFIELD FieldData {len(pd)}\n".encode())
        for name, arr in pd.items():
            code = _vtk_code(arr)
            ncomp = 1 if arr.ndim == 1 else arr.shape[1]
            out += [f"{name.replace(' ', '%20')} {ncomp} {n} {_LEGACY_NAMES[code]}\n".encode(),
                    block(arr, code)]
    _write_bytes(path, b"".join(out))


def _vtk_code(arr):
    code = arr.dtype.str[1:]
    if code in _LEGACY_NAMES:
        return code
    if np.issubdtype(arr.dtype, np.floating):
        return "f8"
    if arr.size == 0 or (arr.min() >= -2**31 and arr.max() < 2**31):
        return "i4"
    return "f8"


def _write_bytes(path, payload):
    try:
        with open(path, "wb") as fh:
            fh.write(payload)
    except OSError as exc:
        raise InputError(f"{os.fspath(path)}: cannot be written ({exc.strerror}); "
                         f"check the folder exists and is writable.") from None


# --------------------------------------------------------------------------------------------
# VTK XML PolyData (.vtp)
# --------------------------------------------------------------------------------------------
_XML_TYPES = {"Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2", "Int32": "i4",
              "UInt32": "u4", "Int64": "i8", "UInt64": "u8", "Float32": "f4", "Float64": "f8"}
_XML_NAMES = {v: k for k, v in _XML_TYPES.items()}


def _b64_chars(nbytes):
    return 4 * ((nbytes + 2) // 3)


class _XmlArrays:
    """Decodes the DataArray elements of one VTKFile (inline or appended, raw/base64, zlib)."""

    def __init__(self, root, appended, encoding, path):
        self.path, self.appended, self.encoding = path, appended, encoding
        self.order = "<" if root.get("byte_order", "LittleEndian") == "LittleEndian" else ">"
        self.header = self.order + _XML_TYPES.get(root.get("header_type", "UInt32"), "u4")
        if root.get("header_type", "UInt32") not in ("UInt32", "UInt64"):
            _fail(path, f"header_type {root.get('header_type')!r} is not UInt32 or UInt64")
        comp = root.get("compressor", "")
        if comp and comp != "vtkZLibDataCompressor":
            _fail(path, f"compressor {comp} is not supported", "re-save with zlib or no compression")
        self.zlib = bool(comp)

    def _b64(self, text, what):
        try:
            return base64.b64decode(text, validate=True)
        except (ValueError, TypeError):
            _fail(self.path, f"{what}: base64 data are corrupt")

    def _payload(self, blob, what, is_b64):
        """Bytes of one array from its (header + data) blob."""
        hs = np.dtype(self.header).itemsize
        if is_b64:
            blob = re.sub(rb"\s+", b"", blob)
        if not self.zlib:
            if is_b64:
                hc = _b64_chars(hs)
                first = self._b64(blob[:hc], what)
                if len(first) < hs:
                    _fail(self.path, f"{what}: data block is truncated")
                nbytes = int(np.frombuffer(first, self.header, 1)[0])
                if blob[hc - 1:hc] == b"=":            # header encoded on its own
                    body = self._b64(blob[hc:hc + _b64_chars(nbytes)], what)
                else:
                    body = self._b64(blob[:_b64_chars(hs + nbytes)], what)[hs:]
            else:
                if len(blob) < hs:
                    _fail(self.path, f"{what}: data block is truncated")
                nbytes = int(np.frombuffer(blob, self.header, 1)[0])
                body = blob[hs:hs + nbytes]
            if len(body) < nbytes:
                _fail(self.path, f"{what}: data block declares {nbytes} bytes, has {len(body)}")
            return body[:nbytes]
        first = self._b64(blob[:_b64_chars(hs)], what)[:hs] if is_b64 else blob[:hs]
        if len(first) < hs:
            _fail(self.path, f"{what}: compressed block header is truncated")
        nblocks = int(np.frombuffer(first, self.header, 1)[0])
        hbytes = (3 + nblocks) * hs
        if hbytes > len(blob):
            _fail(self.path, f"{what}: compressed block header declares {nblocks} blocks, "
                  f"more than the data can hold")
        if is_b64:
            hc = _b64_chars(hbytes)
            head = self._b64(blob[:hc], what)
        else:
            head = blob[:hbytes]
        if len(head) < hbytes:
            _fail(self.path, f"{what}: compressed block header is truncated")
        sizes = np.frombuffer(head, self.header, 3 + nblocks)[3:].astype(np.int64)
        total = int(sizes.sum())
        body = self._b64(blob[hc:hc + _b64_chars(total)], what) if is_b64 else blob[hbytes:hbytes + total]
        if total > len(body):
            _fail(self.path, f"{what}: compressed data are truncated")
        ends = np.cumsum(sizes)
        try:
            return b"".join(zlib.decompress(body[e - s:e]) for s, e in zip(sizes.tolist(), ends.tolist()))
        except zlib.error:
            _fail(self.path, f"{what}: zlib data are corrupt")

    def read(self, el, what):
        code = _XML_TYPES.get(el.get("type", ""))
        if code is None:
            _fail(self.path, f"{what}: DataArray type {el.get('type')!r} is not supported")
        fmt = el.get("format", "ascii")
        if fmt == "ascii":
            toks = np.array((el.text or "").split())
            try:
                vals = toks.astype(np.float64).astype(code) if code[0] != "f" else toks.astype(code)
            except (ValueError, OverflowError):
                _fail(self.path, f"{what}: ascii data contain text that is not a number")
        elif fmt in ("binary", "appended"):
            if fmt == "binary":
                raw = self._payload((el.text or "").encode("latin-1"), what, True)
            else:
                if self.appended is None:
                    _fail(self.path, f"{what}: refers to appended data but the file has none")
                off = _int(el.get("offset", "0"), self.path, [what, "offset"])
                if off > len(self.appended):
                    _fail(self.path, f"{what}: offset {off} lies beyond the appended data")
                raw = self._payload(self.appended[off:], what, self.encoding == "base64")
            dt = np.dtype(self.order + code)
            if len(raw) % dt.itemsize:
                _fail(self.path, f"{what}: {len(raw)} bytes are not a whole number of {el.get('type')}")
            vals = np.frombuffer(raw, dt).astype(code)
        else:
            _fail(self.path, f"{what}: format {fmt!r} is not ascii, binary or appended")
        ncomp = _int(el.get("NumberOfComponents", "1"), self.path, [what, "NumberOfComponents"])
        if ncomp == 0 or vals.size % ncomp:
            _fail(self.path, f"{what}: {vals.size} values are not a multiple of {ncomp} components")
        return vals if ncomp == 1 else vals.reshape(-1, ncomp)


def _read_vtp(path, data):
    m = re.search(rb"<AppendedData[^>]*>", data)
    appended, encoding, xml_bytes = None, None, data
    if m:
        enc = re.search(rb'encoding\s*=\s*"(\w+)"', m.group(0))
        encoding = enc.group(1).decode() if enc else "raw"
        us = data.find(b"_", m.end())
        end = data.rfind(b"</AppendedData>")
        if us < 0 or end < us:
            _fail(path, "appended data section is truncated (no '_' start or no closing tag)")
        appended = data[us + 1:end]
        if encoding == "base64":
            appended = appended.rstrip()
        xml_bytes = data[:m.start()] + b"</VTKFile>"
    try:
        root = ET.fromstring(xml_bytes)
    except ET.ParseError as exc:
        _fail(path, f"is not well-formed XML ({exc})")
    if root.tag != "VTKFile" or root.get("type") != "PolyData":
        _fail(path, f"is not VTK XML PolyData (VTKFile type={root.get('type')!r})",
              "save the surface as .vtp (PolyData)")
    piece = root.find("PolyData/Piece")
    if piece is None:
        _fail(path, "has no PolyData/Piece element")
    arrs = _XmlArrays(root, appended, encoding, path)
    n = _int(piece.get("NumberOfPoints", "-1"), path, ["NumberOfPoints"])
    pts = piece.find("Points/DataArray")
    if pts is None:
        _fail(path, "has no Points array")
    V = arrs.read(pts, "Points").astype(np.float64)
    if V.ndim != 2 or V.shape != (n, 3):
        _fail(path, f"Points array has shape {V.shape}, expected ({n}, 3)")
    groups, notes = {}, []
    for tag, kind in (("Polys", "poly"), ("Strips", "strip"), ("Verts", None), ("Lines", None)):
        cell = piece.find(tag)
        if cell is None:
            continue
        das = {d.get("Name"): d for d in cell.findall("DataArray")}
        if "connectivity" not in das or "offsets" not in das:
            _fail(path, f"{tag} needs 'connectivity' and 'offsets' arrays")
        fc = _cells_from_offsets(arrs.read(das["offsets"], f"{tag} offsets"),
                                 arrs.read(das["connectivity"], f"{tag} connectivity"), path, tag)
        if kind is None:
            if len(fc[1]):
                notes.append(f"{len(fc[1])} {tag.lower()} cells were not read (not surface cells).")
        else:
            groups[kind] = fc
    F = _assemble(path, V, groups)
    pd = {}
    for da in piece.findall("PointData/DataArray"):
        name = da.get("Name") or f"array{len(pd)}"
        arr = arrs.read(da, f"point data {name!r}")
        if len(arr) != n:
            _fail(path, f"point data {name!r} has {len(arr)} tuples for {n} points")
        pd[name] = arr
    cd = [da.get("Name") for da in piece.findall("CellData/DataArray")]
    if cd:
        notes.append(f"cell data {', '.join(map(str, cd))} were not read (only point data is kept).")
    return VtkMesh(V, F, pd, notes)


def write_vtp(path, V, F, point_data=None, binary=True, compress=True):
    """Write a triangle surface as VTK XML PolyData (``.vtp``).

    Parameters
    ----------
    path : str or os.PathLike
    V : (n, 3) float, mm
    F : (m, 3) int
    point_data : dict[str, (n,) or (n, k) array], optional
        Written as PointData DataArrays in their own dtype (bool as UInt8).
    binary : bool, optional
        Appended raw binary with UInt64 headers (default) or ascii.
    compress : bool, optional
        zlib-compress the binary arrays (ignored for ascii).
    """
    V, F, pd = _validate_arrays(V, F, point_data, os.fspath(path), spaces=True)
    zl = binary and compress
    appended, offset = [], 0

    def data_array(arr, name=None):
        nonlocal offset
        arr = np.ascontiguousarray(arr)
        code = arr.dtype.str[1:]
        code = code if code in _XML_NAMES else ("f8" if arr.dtype.kind == "f" else "i8")
        arr = arr.astype("<" + code)
        attrs = f'type="{_XML_NAMES[code]}"' + (f' Name="{name}"' if name else "")
        attrs += f' NumberOfComponents="{arr.shape[1] if arr.ndim > 1 else 1}"'
        if not binary:
            fmt = "%.17g" if code[0] == "f" else "%d"
            text = " ".join(fmt % x for x in arr.reshape(-1).tolist())
            return f'<DataArray {attrs} format="ascii">{text}</DataArray>'
        raw = arr.tobytes()
        if zl:
            comp = zlib.compress(raw)
            blob = np.array([1, len(raw), len(raw), len(comp)], "<u8").tobytes() + comp
        else:
            blob = np.uint64(len(raw)).astype("<u8").tobytes() + raw
        appended.append(blob)
        el = f'<DataArray {attrs} format="appended" offset="{offset}"/>'
        offset += len(blob)
        return el

    pdx = "".join(data_array(a, k) for k, a in pd.items())
    body = (f'<Piece NumberOfPoints="{len(V)}" NumberOfVerts="0" NumberOfLines="0" '
            f'NumberOfStrips="0" NumberOfPolys="{len(F)}">\n'
            f"<PointData>{pdx}</PointData>\n<Points>{data_array(V)}</Points>\n"
            f"<Polys>{data_array(F.reshape(-1), 'connectivity')}"
            f"{data_array(np.arange(3, 3 * len(F) + 1, 3, dtype=np.int64), 'offsets')}</Polys>\n</Piece>\n")
    head = ('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian"'
            ' header_type="UInt64"' + (' compressor="vtkZLibDataCompressor"' if zl else "") + ">\n")
    out = (head + "<PolyData>\n" + body + "</PolyData>\n").encode()
    if binary:
        out += b'<AppendedData encoding="raw">\n_' + b"".join(appended) + b"\n</AppendedData>\n"
    _write_bytes(path, out + b"</VTKFile>\n")


# --------------------------------------------------------------------------------------------
def read_vtk(path):
    """Read a surface from a legacy ``.vtk`` or an XML ``.vtp`` file.

    Parameters
    ----------
    path : str or os.PathLike
        The content decides the format (legacy header or ``<VTKFile``).

    Returns
    -------
    VtkMesh
        ``V`` (n, 3) float64 mm, ``F`` (m, 3) int64 (polygons fan-, strips strip-triangulated),
        ``point_data`` {name: (n,) or (n, k) array}, ``notes`` on what was not kept.

    Raises
    ------
    InputError
        Unreadable, truncated or malformed file, volume cells, no surface cells; the message
        names the file, the problem and the fix.
    """
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise InputError(f"{os.fspath(path)}: cannot be opened ({exc.strerror}); check the path.") from None
    start = data[:512].lstrip()
    xml = start.startswith(b"<?xml") or start.startswith(b"<VTKFile")
    mesh = _parse_guarded(path, _read_vtp if xml else _read_legacy, data)
    mesh.V = np.ascontiguousarray(mesh.V, np.float64)
    mesh.F = np.ascontiguousarray(mesh.F, np.int64)
    return mesh
