"""Triangle-mesh files: PLY, OBJ, STL (and legacy VTK / VTK XML through :mod:`.vtk`).

``read_mesh(path)`` returns ``V`` (n, 3) float64 in mm and ``F`` (m, 3) int64; polygons are
fan-triangulated.  ``write_mesh(path, V, F, point_data=None)`` writes the format named by
the extension.  Parsing is vectorized (structured dtypes over the raw bytes for binary PLY /
STL, one token array for text formats).  A malformed file raises
:class:`core.errors.InputError` naming the file, the problem and what to do.

Examples
--------
>>> import os, tempfile
>>> from core.synthetic import hemisphere
>>> V, F = hemisphere(30.0, 3.0)
>>> tmp = tempfile.TemporaryDirectory()
>>> path = os.path.join(tmp.name, "cup.ply")
>>> write_mesh(path, V, F, point_data={"depth": -V[:, 2]})
>>> V2, F2, pd = read_mesh(path, return_point_data=True)
>>> V2.shape == V.shape, bool((F2 == F).all()), sorted(pd)
(True, True, ['depth'])
>>> tmp.cleanup()
"""

import os
import re
import struct
import warnings

import numpy as np

from ..errors import InputError
from ._common import (
    _as_float,
    _as_int,
    _check_faces,
    _fail,
    _fan_triangulate,
    _parse_guarded,
    _text_rows,
    _validate_arrays,
)
from .vtk import read_vtk, write_vtk, write_vtp

__all__ = ["read_mesh", "write_mesh", "check_mesh_file", "MESH_EXTENSIONS"]

MESH_EXTENSIONS = (".ply", ".obj", ".stl", ".vtk", ".vtp")

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_PLY_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort",
              "i4": "int", "u4": "uint", "f4": "float", "f8": "double"}
_FACE_LISTS = ("vertex_indices", "vertex_index")
_STRUCT_CODES = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "f4": "f", "f8": "d"}


# --------------------------------------------------------------------------------------------
# PLY
# --------------------------------------------------------------------------------------------
def _ply_header(data, path):
    m = re.search(rb"end_header[ \t]*\r?\n", data[:1 << 20])
    if not data.startswith(b"ply") or m is None:
        _fail(path, "is not a PLY file (no 'ply' magic line or no 'end_header')")
    fmt, elements = None, []
    for raw in data[:m.start()].decode("latin-1").splitlines()[1:]:
        parts = raw.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        if parts[0] == "format" and len(parts) >= 2:
            fmt = parts[1]
        elif parts[0] == "element" and len(parts) == 3:
            try:
                count = int(parts[2])
            except ValueError:
                count = -1
            if count < 0:
                _fail(path, f"header line {raw!r} has an invalid element count")
            elements.append([parts[1], count, []])
        elif parts[0] == "property" and elements:
            if len(parts) == 5 and parts[1] == "list" and parts[2] in _PLY_TYPES and parts[3] in _PLY_TYPES:
                elements[-1][2].append((parts[4], _PLY_TYPES[parts[2]], _PLY_TYPES[parts[3]]))
            elif len(parts) == 3 and parts[1] in _PLY_TYPES:
                elements[-1][2].append((parts[2], _PLY_TYPES[parts[1]], None))
            else:
                _fail(path, f"header line {raw!r} is not a property PLY understands")
        else:
            _fail(path, f"header line {raw!r} is not valid PLY")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        _fail(path, f"PLY format {fmt!r} is not ascii / binary_little_endian / binary_big_endian")
    return fmt, elements, m.end()


def _empty_element(props):
    """The parsed columns of an element with no rows."""
    return {p[0]: (np.zeros(0, np.int64), np.zeros(0, np.int64)) if p[2] is not None else np.zeros(0, p[1])
            for p in props}


def _ply_binary_element(data, pos, count, props, endian, path, name):
    """Parse ``count`` rows of one binary element; return (dict name -> array | (flat, counts)), new pos)."""
    if all(p[2] is None for p in props):
        dt = np.dtype([(p[0], endian + p[1]) for p in props])
        if pos + count * dt.itemsize > len(data):
            _fail(path, f"file ends inside element '{name}' ({count} rows of {dt.itemsize} bytes declared, "
                  f"{max(len(data) - pos, 0)} bytes left)")
        rows = np.frombuffer(data, dt, count, pos)
        return {p[0]: rows[p[0]] for p in props}, pos + count * dt.itemsize
    if count == 0:                     # an empty element (e.g. 'element face 0'): no rows to look at
        return _empty_element(props), pos
    # lists: assume every row has the list lengths of the first row (true for triangle meshes)
    fields, p0 = [], pos
    for pname, ctype, itype in props:
        cs = np.dtype(endian + ctype).itemsize
        if itype is None:
            fields.append((pname, endian + ctype))
            p0 += cs
            continue
        if p0 + cs > len(data):
            _fail(path, f"file ends inside element '{name}'")
        k = int(np.frombuffer(data, endian + ctype, 1, p0)[0])
        fields += [(pname + "#n", endian + ctype), (pname, endian + itype, (k,))]
        p0 += cs + k * np.dtype(itype).itemsize
    dt = np.dtype(fields)
    if count and pos + count * dt.itemsize <= len(data):
        rows = np.frombuffer(data, dt, count, pos)
        if all(np.all(rows[f[0]] == rows[f[0]][0]) for f in fields if f[0].endswith("#n")):
            out = {}
            for pname, _ctype, itype in props:
                if itype is None:
                    out[pname] = rows[pname]
                else:
                    flat = rows[pname].reshape(count, -1)
                    out[pname] = (flat.reshape(-1), np.full(count, flat.shape[1], np.int64))
            return out, pos + count * dt.itemsize
    return _ply_binary_varlists(data, pos, count, props, endian, path, name)


def _ply_binary_varlists(data, pos, count, props, endian, path, name):
    """Rows with varying list lengths (mixed polygons): sequential walk over the rows."""
    minrow = sum(np.dtype(p[1]).itemsize for p in props)
    if pos + count * minrow > len(data):
        _fail(path, f"file ends inside element '{name}' (declared {count} rows)")
    cols = {p[0]: [] for p in props}
    counts = {p[0]: [] for p in props if p[2] is not None}
    try:
        for _ in range(count):
            for pname, ctype, itype in props:
                st = struct.Struct(endian + _STRUCT_CODES[ctype])
                v = st.unpack_from(data, pos)[0]
                pos += st.size
                if itype is None:
                    cols[pname].append(v)
                else:
                    if v < 0:
                        _fail(path, f"element '{name}' has a list of negative length {v}")
                    ist = struct.Struct(f"{endian}{int(v)}{_STRUCT_CODES[itype]}")
                    cols[pname].extend(ist.unpack_from(data, pos))
                    counts[pname].append(int(v))
                    pos += ist.size
    except struct.error:
        _fail(path, f"file ends inside element '{name}' (declared {count} rows)")
    out = {}
    for pname, ctype, itype in props:
        if itype is None:
            out[pname] = np.asarray(cols[pname], dtype=ctype)
        else:
            out[pname] = (np.asarray(cols[pname], dtype=np.int64), np.asarray(counts[pname], np.int64))
    return out, pos


def _ply_ascii_element(lines, start, count, props, path, name):
    """Parse ``count`` text rows (one row a line) of one element."""
    if start + count > len(lines):
        _fail(path, f"element '{name}' declares {count} rows but only {len(lines) - start} lines follow")
    if count == 0:
        return _empty_element(props), start
    toks, ntok = _text_rows(lines[start:start + count], path)
    out = {}
    if all(p[2] is None for p in props):
        if np.any(ntok != len(props)):
            bad = int(np.flatnonzero(ntok != len(props))[0])
            _fail(path, f"row {bad} of element '{name}' has {ntok[bad]} values, expected {len(props)}")
        vals = _as_float(toks, path, f"rows of element '{name}'").reshape(count, len(props))
        return {p[0]: vals[:, i].astype(p[1]) for i, p in enumerate(props)}, start + count
    if props[0][2] is not None and all(p[2] is None for p in props[1:]):
        # the common layout: the list first, then (optionally) scalars
        vals = _as_float(toks, path, f"rows of element '{name}'")
        rowstart = np.concatenate([[0], np.cumsum(ntok)[:-1]])
        if count and np.any(ntok < 1):
            _fail(path, f"element '{name}' has an empty row")
        k = vals[rowstart].astype(np.int64) if count else np.zeros(0, np.int64)
        nscal = len(props) - 1
        if np.any(k < 0) or np.any(ntok != k + 1 + nscal):
            bad = int(np.flatnonzero((k < 0) | (ntok != k + 1 + nscal))[0])
            _fail(path, f"row {bad} of element '{name}' does not hold the {max(k[bad], 0)} indices it "
                        "declares")
        keep = np.ones(vals.size, bool)
        keep[rowstart] = False
        scal_mask = np.zeros(vals.size, bool)
        for j in range(nscal):
            scal_mask[rowstart + ntok - nscal + j] = True
        keep &= ~scal_mask
        flat = vals[keep]
        if np.any(flat != np.round(flat)):
            _fail(path, f"element '{name}' has non-integer vertex indices")
        out[props[0][0]] = (flat.astype(np.int64), k)
        for j, p in enumerate(props[1:]):
            out[p[0]] = vals[rowstart + ntok - nscal + j].astype(p[1])
        return out, start + count
    _fail(path, f"element '{name}' mixes list and scalar properties in a layout this reader does not handle",
          "re-export with the list property first")


def _read_ply(path, data):
    fmt, elements, pos = _ply_header(data, path)
    names = [e[0] for e in elements]
    if "vertex" not in names or "face" not in names:
        _fail(path, "PLY file has no 'vertex' or no 'face' element", "export the mesh with its faces")
    parsed = {}
    last = max(names.index("vertex"), names.index("face"))
    if fmt == "ascii":
        lines = [ln for ln in data[pos:].splitlines() if ln.strip()]     # one row a line
        at = 0
        for name, count, props in elements[:last + 1]:
            parsed[name], at = _ply_ascii_element(lines, at, count, props, path, name)
    else:
        endian = "<" if fmt == "binary_little_endian" else ">"
        for name, count, props in elements[:last + 1]:
            parsed[name], pos = _ply_binary_element(data, pos, count, props, endian, path, name)
    vert, face = parsed["vertex"], parsed["face"]
    if not all(c in vert for c in "xyz"):
        _fail(path, "the vertex element has no x, y, z properties")
    V = np.stack([np.asarray(vert[c], np.float64) for c in "xyz"], axis=1)
    lists = [k for k in _FACE_LISTS if k in face and isinstance(face[k], tuple)]
    if not lists:
        _fail(path, "the face element has no 'vertex_indices' list")
    F = _fan_triangulate(*face[lists[0]], path)
    pd = {k: np.asarray(v) for k, v in vert.items()
          if k not in ("x", "y", "z") and not isinstance(v, tuple)}
    return V, F, _group_components(pd)


def _group_components(pd):
    """Merge 'name_0', 'name_1', ... (k >= 2, in order) back into one (n, k) array."""
    out, keys, i = {}, list(pd), 0
    while i < len(keys):
        m = re.fullmatch(r"(.+)_0", keys[i])
        if m:
            base, k = m.group(1), 1
            while i + k < len(keys) and keys[i + k] == f"{base}_{k}":
                k += 1
            if k >= 2 and base not in pd:
                out[base] = np.stack([pd[keys[i + j]] for j in range(k)], axis=1)
                i += k
                continue
        out[keys[i]] = pd[keys[i]]
        i += 1
    return out


def _write_ply(path, V, F, pd, binary=True):
    cols = [("x", V[:, 0]), ("y", V[:, 1]), ("z", V[:, 2])]
    for name, arr in pd.items():
        if arr.ndim == 1:
            cols.append((name, arr))
        else:
            cols += [(f"{name}_{j}", arr[:, j]) for j in range(arr.shape[1])]
    vtypes = []
    for _name, arr in cols[3:]:
        code = np.dtype(arr.dtype).str[1:]
        if code not in _PLY_NAMES:     # int64 / float16 / ...: widen or narrow to a PLY type
            code = "f8" if np.issubdtype(arr.dtype, np.floating) else "i4"
            if code == "i4" and arr.size and (arr.min() < -2**31 or arr.max() >= 2**31):
                code = "f8"
        vtypes.append(code)
    vtypes = ["f8"] * 3 + vtypes
    head = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
            "comment written by CardioMap", f"element vertex {len(V)}"]
    head += [f"property {_PLY_NAMES[t]} {c[0]}" for t, c in zip(vtypes, cols)]
    head += [f"element face {len(F)}", "property list uchar int vertex_indices", "end_header"]
    with open(path, "wb") as fh:
        fh.write(("\n".join(head) + "\n").encode("ascii"))
        if binary:
            vrec = np.empty(len(V), np.dtype([(c[0], "<" + t) for t, c in zip(vtypes, cols)]))
            for _t, c in zip(vtypes, cols):
                vrec[c[0]] = c[1]
            frec = np.empty(len(F), np.dtype([("n", "u1"), ("i", "<i4", (3,))]))
            frec["n"], frec["i"] = 3, F
            fh.write(vrec.tobytes())
            fh.write(frec.tobytes())
        else:
            table = np.stack([c[1].astype(np.float64) for c in cols], axis=1)
            fmts = ["%.17g" if t[0] == "f" else "%d" for t in vtypes]
            np.savetxt(fh, table, fmt=fmts)
            np.savetxt(fh, np.column_stack([np.full(len(F), 3), F]), fmt="%d")


# --------------------------------------------------------------------------------------------
# OBJ
# --------------------------------------------------------------------------------------------
_OBJ_V = re.compile(rb"^[ \t]*v[ \t]+([^\r\n]*)", re.M)
_OBJ_F = re.compile(rb"^[ \t]*f[ \t]+([^\r\n]*)", re.M)
_OBJ_SLASH = re.compile(rb"/[^\s;]*")


def _read_obj(path, data):
    vlines = _OBJ_V.findall(data)
    flines = _OBJ_F.findall(data)
    if not vlines or not flines:
        _fail(path, f"OBJ file has {len(vlines)} 'v' and {len(flines)} 'f' lines",
              "export the mesh with vertices and faces")
    toks, nt = _text_rows(vlines, path)
    if np.any(nt < 3):
        _fail(path, f"vertex line {int(np.flatnonzero(nt < 3)[0]) + 1} has fewer than 3 coordinates")
    vals = _as_float(toks, path, "'v' lines")
    if np.all(nt == nt[0]):
        V = vals.reshape(len(vlines), -1)[:, :3].copy()
    else:
        starts = np.concatenate([[0], np.cumsum(nt)[:-1]])
        V = vals[starts[:, None] + np.arange(3)]
    toks, counts = _text_rows(flines, path, strip=_OBJ_SLASH)     # 'a/b/c' -> 'a'
    flat = _as_int(toks, path, "'f' lines")
    if np.any(flat == 0):
        _fail(path, "a face uses vertex index 0 (OBJ indices start at 1)")
    neg = flat < 0
    if np.any(neg):
        # relative index: counts back from the vertices defined before that face line
        vpos = np.fromiter((m.start() for m in _OBJ_V.finditer(data)), np.int64, len(vlines))
        fpos = np.fromiter((m.start() for m in _OBJ_F.finditer(data)), np.int64, len(flines))
        nbefore = np.repeat(np.searchsorted(vpos, fpos), counts)
        flat = np.where(neg, nbefore + flat, flat - 1)
    else:
        flat = flat - 1
    F = _fan_triangulate(flat, counts, path)
    return V, F, {}


def _write_obj(path, V, F):
    with open(path, "wb") as fh:
        fh.write(b"# written by CardioMap\n")
        np.savetxt(fh, V, fmt="v %.17g %.17g %.17g")
        np.savetxt(fh, F + 1, fmt="f %d %d %d")


# --------------------------------------------------------------------------------------------
# STL
# --------------------------------------------------------------------------------------------
_STL_REC = np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])
_STL_VERTEX = re.compile(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)")


def _merge_identical(P, path):
    """Triangle soup P (m, 3, 3) -> (V, F) with identical points merged, first-appearance order."""
    pts = P.reshape(-1, 3)
    if pts.size == 0:
        _fail(path, "STL file holds no triangles", "export the mesh with its faces")
    uniq, first, inv = np.unique(pts, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    return uniq[order].astype(np.float64), rank[np.asarray(inv).reshape(-1)].reshape(-1, 3)


def _read_stl(path, data):
    if len(data) >= 84:
        n = int(np.frombuffer(data, "<u4", 1, 80)[0])
        if len(data) == 84 + 50 * n:
            recs = np.frombuffer(data, _STL_REC, n, 84)
            return (*_merge_identical(recs["v"].astype(np.float64), path), {})
    if data.lstrip()[:5].lower() == b"solid":
        pts = _STL_VERTEX.findall(data)
        if len(pts) % 3 or not pts:
            _fail(path, f"ASCII STL has {len(pts)} 'vertex' lines, not a positive multiple of 3")
        toks = np.array(pts).reshape(-1)
        P = _as_float(toks, path, "'vertex' lines").reshape(-1, 3, 3)
        return (*_merge_identical(P, path), {})
    if len(data) >= 84:
        _fail(path, f"binary STL declares {n} triangles ({84 + 50 * n} bytes) but the file has "
              f"{len(data)} bytes")
    _fail(path, "is neither a binary STL (too short) nor an ASCII STL (no 'solid' line)")


def _write_stl(path, V, F):
    P = V[F]
    nrm = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    ln = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.divide(nrm, ln, out=np.zeros_like(nrm), where=ln > 0)
    rec = np.zeros(len(F), _STL_REC)
    rec["n"], rec["v"] = nrm, P
    with open(path, "wb") as fh:
        fh.write(b"binary STL written by CardioMap".ljust(80, b" "))
        fh.write(np.uint32(len(F)).tobytes())
        fh.write(rec.tobytes())


# --------------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------------
def _extension(path):
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in MESH_EXTENSIONS:
        raise InputError(f"{os.fspath(path)}: unknown mesh file extension {ext!r}; use one of "
                         f"{', '.join(MESH_EXTENSIONS)}.")
    return ext


def read_mesh(path, return_point_data=False):
    """Read a triangle mesh from a PLY, OBJ, STL, VTK or VTP file.

    Parameters
    ----------
    path : str or os.PathLike
        File name; the format is chosen by the extension (``.ply``, ``.obj``, ``.stl``,
        ``.vtk``, ``.vtp``).
    return_point_data : bool, optional
        Also return the per-vertex arrays of the file (PLY extra vertex properties, VTK
        POINT_DATA). OBJ and STL carry none (empty dict).

    Returns
    -------
    V : (n, 3) float64, mm
        Vertex positions (the file's units are taken to be mm).
    F : (m, 3) int64
        Triangles (polygons are fan-triangulated), indices into ``V``.
    point_data : dict[str, (n,) or (n, k) ndarray]
        Only if ``return_point_data``.

    Raises
    ------
    InputError
        If the file cannot be read or is malformed; the message names the file and the problem.

    Warns
    -----
    UserWarning
        For VTK files holding what a triangle mesh cannot carry (cell data, line or vertex
        cells): the warning says what was not read.

    Notes
    -----
    STL vertices that coincide exactly are merged.
    """
    ext = _extension(path)
    if ext in (".vtk", ".vtp"):
        mesh = read_vtk(path)
        V, F, pd = mesh.V, mesh.F, mesh.point_data
        if mesh.notes:                             # what the file held but a mesh cannot carry
            warnings.warn(f"{os.fspath(path)}: " + " ".join(mesh.notes), stacklevel=2)
    else:
        try:
            with open(path, "rb") as fh:
                data = fh.read()
        except OSError as exc:
            raise InputError(f"{os.fspath(path)}: cannot be opened ({exc.strerror}); "
                             "check the path.") from None
        reader = {".ply": _read_ply, ".obj": _read_obj, ".stl": _read_stl}[ext]
        V, F, pd = _parse_guarded(path, reader, data)
        V = np.ascontiguousarray(V, dtype=np.float64)
        F = np.ascontiguousarray(F, dtype=np.int64)
        if len(V) == 0 or len(F) == 0:
            _fail(path, f"holds {len(V)} vertices and {len(F)} faces", "a triangle surface is needed")
        _check_faces(F, len(V), path)
    return (V, F, pd) if return_point_data else (V, F)


def write_mesh(path, V, F, point_data=None, binary=True):
    """Write a triangle mesh; the format is chosen by the extension of ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        ``.ply``, ``.obj``, ``.stl``, ``.vtk`` or ``.vtp``.
    V : (n, 3) float, mm
    F : (m, 3) int
    point_data : dict[str, (n,) or (n, k) array], optional
        Per-vertex arrays; PLY writes them as extra vertex properties (an (n, k) array as
        ``name_0 .. name_{k-1}``, read back as one array), VTK/VTP as POINT_DATA. OBJ and STL
        cannot carry them: giving point_data for those raises InputError (nothing is dropped
        silently).
    binary : bool, optional
        Binary (default) or ASCII encoding for PLY / VTK / VTP; OBJ is text and STL binary.

    Raises
    ------
    InputError
        Bad array shapes, indices out of range, a mesh without faces (nothing is written: no
        reader takes such a file), or point data for a format that cannot hold it.
    """
    ext = _extension(path)
    V, F, pd = _validate_arrays(V, F, point_data, os.fspath(path))
    if len(F) == 0:
        raise InputError(f"{os.fspath(path)}: the mesh has {len(V)} vertices and no faces, so there is "
                         f"nothing to write (read_mesh refuses a file without faces); give a triangle "
                         f"mesh with at least one face.")
    if ext in (".vtk", ".vtp"):
        (write_vtk if ext == ".vtk" else write_vtp)(path, V, F, pd, binary=binary)
        return
    if pd and ext in (".obj", ".stl"):
        raise InputError(f"{os.fspath(path)}: {ext} files cannot hold point data "
                         f"({', '.join(pd)}); write .ply, .vtk or .vtp instead.")
    try:
        if ext == ".ply":
            _write_ply(path, V, F, pd, binary=binary)
        elif ext == ".obj":
            _write_obj(path, V, F)
        else:
            _write_stl(path, V, F)
    except OSError as exc:
        raise InputError(f"{os.fspath(path)}: cannot be written ({exc.strerror}); "
                         f"check the folder exists and is writable.") from None


_HEADER_BYTES = 1 << 20            # check_mesh_file reads at most this much of a file


def _ply_min_bytes(fmt, elements, names):
    """Fewest bytes the body of a PLY file with these elements can have (up to vertex and face)."""
    last = max(names.index("vertex"), names.index("face"))
    total = 0
    for name, count, props in elements[:last + 1]:
        if fmt == "ascii":      # a value is at least one character and one separator
            per = sum(2 if itype is None else 2 * (1 + (3 if name == "face" else 0))
                      for _, _, itype in props)
        else:
            per = 0
            for _, ctype, itype in props:
                per += np.dtype(ctype).itemsize
                if itype is not None and name == "face":       # a triangle at least
                    per += 3 * np.dtype(itype).itemsize
        total += count * per
    return total


def check_mesh_file(path, full=False):
    """Check a mesh file before reading it (or before handing it to another program's importer).

    By default cheap: reads at most the first MiB and the file's size, never the body; the format
    must be what the extension says, and for PLY and binary STL the counts the header declares
    must fit in the file (a header declaring 4e9 vertices in a small file is refused before
    anything is allocated).  With ``full``, the file is then read with :func:`read_mesh` (every
    row parsed, every face index in range: an importer that drops a bad face silently is never
    given such a file).

    Parameters
    ----------
    path : str or os.PathLike
        ``.ply``, ``.obj``, ``.stl``, ``.vtk`` or ``.vtp``.
    full : bool
        Also read the whole file (its ``vertices`` and ``faces`` are then the counts read).

    Returns
    -------
    dict
        ``format`` (e.g. ``"ply binary_little_endian"``, ``"obj"``, ``"stl binary"``),
        ``vertices`` and ``faces`` as declared (None where the format declares none), ``bytes``
        (the file's size).

    Raises
    ------
    InputError
        The file cannot be opened, is empty, is not of its extension's format, or declares more
        than it holds; the message names the file, the problem and the fix.
    """
    ext = _extension(path)
    try:
        size = os.path.getsize(path)
        with open(path, "rb") as fh:
            head = fh.read(_HEADER_BYTES)
    except OSError as exc:
        raise InputError(f"{os.fspath(path)}: cannot be opened ({exc.strerror}); check the path.") from None
    if size == 0:
        _fail(path, "is empty (0 bytes)", "export the mesh again")
    info = dict(format=ext[1:], vertices=None, faces=None, bytes=int(size))
    if ext == ".ply":
        fmt, elements, pos = _ply_header(head, path)
        names = [e[0] for e in elements]
        if "vertex" not in names or "face" not in names:
            _fail(path, "PLY file has no 'vertex' or no 'face' element", "export the mesh with its faces")
        nv, nf = (elements[names.index(k)][1] for k in ("vertex", "face"))
        if nv == 0 or nf == 0:
            _fail(path, f"declares {nv} vertices and {nf} faces", "a triangle surface is needed")
        need = _ply_min_bytes(fmt, elements, names)
        if pos + need > size:
            _fail(path, f"the header declares {nv} vertices and {nf} faces, at least {pos + need} bytes, "
                  f"but the file has {size} bytes", "the file is truncated or its header is corrupt; "
                  "export the mesh again")
        info.update(format=f"ply {fmt}", vertices=nv, faces=nf)
    elif ext == ".stl":
        n = int(np.frombuffer(head, "<u4", 1, 80)[0]) if len(head) >= 84 else -1
        if size == 84 + 50 * n and n > 0:
            info.update(format="stl binary", faces=n)
        elif head.lstrip()[:5].lower() == b"solid":
            info.update(format="stl ascii")
        elif n >= 0:
            _fail(path, f"binary STL declares {n} triangles ({84 + 50 * n} bytes) but the file has "
                  f"{size} bytes", "the file is truncated or corrupt; export the mesh again")
        else:
            _fail(path, "is neither a binary STL (too short) nor an ASCII STL (no 'solid' line)")
    elif ext == ".obj":
        if not re.search(rb"^[ \t]*(v|f|o|g|vn|vt|mtllib|#)[ \t]", head, re.M):
            _fail(path, "holds no OBJ line ('v', 'f', ...) in its first MiB, so it is not a text OBJ file",
                  "export the mesh as OBJ again")
    else:
        start = head[:512].lstrip()
        if ext == ".vtk" and not start.startswith(b"# vtk DataFile"):
            _fail(path, "has no '# vtk DataFile' header line, so it is not a legacy VTK file")
        if ext == ".vtp" and not (start.startswith(b"<?xml") or start.startswith(b"<VTKFile")):
            _fail(path, "does not start with '<?xml' or '<VTKFile', so it is not a VTK XML file")
    if full:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")          # what a VTK file holds besides the mesh: not an error
            V, F = read_mesh(path)
        info.update(vertices=len(V), faces=len(F))
    return info
