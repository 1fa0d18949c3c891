"""Tests of core.io.vtk: legacy VTK and VTK XML PolyData."""

import base64
import zlib

import numpy as np
import pytest

from core.errors import InputError
from core.io.meshio import read_mesh, write_mesh
from core.io.vtk import VtkMesh, read_vtk, write_vtk, write_vtp


def _mesh():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], float) * 5.0 + 0.1234567
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3], [1, 4, 2]])
    pd = {"thickness": np.linspace(0.5, 2.5, 5), "label": np.arange(5, dtype=np.int32),
          "fiber": np.arange(15, dtype=np.float32).reshape(5, 3), "mask": np.array([1, 0, 1, 1, 0], np.uint8)}
    return V, F, pd


def _same(mesh, V, F, pd):
    assert isinstance(mesh, VtkMesh)
    assert np.array_equal(mesh.V, V) and np.array_equal(mesh.F, F)
    assert set(mesh.point_data) == set(pd)
    for k in pd:
        assert mesh.point_data[k].shape == pd[k].shape, k
        assert np.array_equal(mesh.point_data[k], pd[k]), k


# ---------------------------------------------------------------------------- round trips ---
@pytest.mark.parametrize("binary", [True, False])
def test_legacy_round_trip(tmp_path, binary):
    V, F, pd = _mesh()
    p = tmp_path / "m.vtk"
    write_vtk(p, V, F, pd, binary=binary)
    m = read_vtk(p)
    _same(m, V, F, pd)
    assert m.point_data["label"].dtype == np.int32 and m.point_data["fiber"].dtype == np.float32


@pytest.mark.parametrize("binary,compress", [(True, True), (True, False), (False, False)])
def test_vtp_round_trip(tmp_path, binary, compress):
    V, F, pd = _mesh()
    pd["big"] = np.array([2**40, -1, 0, 1, 7], np.int64)
    p = tmp_path / "m.vtp"
    write_vtp(p, V, F, pd, binary=binary, compress=compress)
    m = read_vtk(p)
    _same(m, V, F, pd)
    assert m.point_data["big"].dtype == np.int64


def test_meshio_dispatch(tmp_path):
    V, F, pd = _mesh()
    for ext in (".vtk", ".vtp"):
        write_mesh(tmp_path / ("d" + ext), V, F, point_data=pd)
        V2, F2, pd2 = read_mesh(tmp_path / ("d" + ext), return_point_data=True)
        assert np.array_equal(V2, V) and np.array_equal(F2, F) and set(pd2) == set(pd)


# ---------------------------------------------------------------------------- legacy variants ---
HEAD = "# vtk DataFile Version 3.0\nhand written\nASCII\n"


def test_ascii_polydata_with_quads_strips_and_attributes(tmp_path):
    txt = HEAD + """DATASET POLYDATA
POINTS 6 float
0 0 0  1 0 0  1 1 0
0 1 0  2 0 0  2 1 0
POLYGONS 1 5
4 0 1 2 3
TRIANGLE_STRIPS 1 5
4 1 4 2 5
LINES 1 3
2 0 5
POINT_DATA 6
SCALARS temp%20C float 1
LOOKUP_TABLE default
1 2 3 4 5 6
VECTORS vel double
1 0 0 0 1 0 0 0 1 1 1 1 2 2 2 3 3 3
FIELD FieldData 2
ids 1 6 int
10 11 12 13 14 15
uv 2 6 float
0 0 1 0 1 1 0 1 2 0 2 1
CELL_DATA 3
SCALARS area float
LOOKUP_TABLE default
1 1 1
"""
    p = tmp_path / "a.vtk"
    p.write_text(txt)
    m = read_vtk(p)
    assert m.V.shape == (6, 3)
    assert m.F.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 2], [2, 4, 5]]
    assert np.array_equal(m.point_data["temp C"], [1, 2, 3, 4, 5, 6])
    assert m.point_data["vel"].shape == (6, 3) and m.point_data["uv"].shape == (6, 2)
    assert m.point_data["ids"].dtype == np.int32
    assert any("line" in n for n in m.notes) and any("area" in n for n in m.notes)
    # strip orientation: both strip triangles have the same normal direction (+z) as the quad
    P = m.V[m.F]
    assert np.all(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])[:, 2] > 0)


def test_unstructured_grid_and_version_51(tmp_path):
    txt = HEAD + """DATASET UNSTRUCTURED_GRID
POINTS 5 double
0 0 0 1 0 0 1 1 0 0 1 0 2 0 0
CELLS 4 15
3 0 1 2
4 0 1 2 3
1 4
3 1 4 2
CELL_TYPES 4
5
9
1
5
"""
    p = tmp_path / "u.vtk"
    p.write_text(txt)
    m = read_vtk(p)
    assert m.F.tolist() == [[0, 1, 2], [0, 1, 2], [0, 2, 3], [1, 4, 2]]
    assert any("vertex/line" in n for n in m.notes)
    txt51 = """# vtk DataFile Version 5.1
v51
ASCII
DATASET POLYDATA
POINTS 4 float
0 0 0 1 0 0 1 1 0 0 1 0
METADATA
INFORMATION 0

POLYGONS 3 7
OFFSETS vtktypeint64
0 3 7
CONNECTIVITY vtktypeint64
0 1 2 0 1 2 3
"""
    p.write_text(txt51)
    assert read_vtk(p).F.tolist() == [[0, 1, 2], [0, 1, 2], [0, 2, 3]]


def test_volume_cells_refused(tmp_path):
    txt = HEAD + "DATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n0 0 0 1 0 0 0 1 0 0 0 1\n" \
                 "CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\n"
    p = tmp_path / "t.vtk"
    p.write_text(txt)
    with pytest.raises(InputError, match="Extract Surface"):
        read_vtk(p)


def test_binary_legacy_big_endian_by_hand(tmp_path):
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], ">f4")
    body = (b"# vtk DataFile Version 3.0\nb\nBINARY\nDATASET POLYDATA\nPOINTS 3 float\n" + V.tobytes()
            + b"\nPOLYGONS 1 4\n" + np.array([3, 0, 1, 2], ">i4").tobytes()
            + b"\nPOINT_DATA 3\nSCALARS s double 1\nLOOKUP_TABLE default\n"
            + np.array([0.5, 10.0, 32.0], ">f8").tobytes() + b"\n")
    p = tmp_path / "b.vtk"
    p.write_bytes(body)
    m = read_vtk(p)
    assert np.array_equal(m.V, V.astype(float)) and m.F.tolist() == [[0, 1, 2]]
    assert np.array_equal(m.point_data["s"], [0.5, 10.0, 32.0])
    # 32.0 as big-endian double begins with 0x40 0x40 ...; 10.0 with 0x40 0x24; the newline
    # / space bytes inside binary blocks must not confuse the reader
    q = np.array([[0, 0, 0], [32, 0, 0], [0, 10, 0]], ">f4")
    p.write_bytes(body.replace(V.tobytes(), q.tobytes()))
    assert np.array_equal(read_vtk(p).V, q.astype(float))


# ---------------------------------------------------------------------------- vtp variants ---
def _vtp(arrays_xml, appended=None, header="UInt32", compressor=None, encoding="raw"):
    comp = f' compressor="{compressor}"' if compressor else ""
    out = (f'<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian" '
           f'header_type="{header}"{comp}>\n<PolyData>\n{arrays_xml}</PolyData>\n').encode()
    if appended is not None:
        out += f'<AppendedData encoding="{encoding}">\n   _'.encode() + appended + b"\n</AppendedData>\n"
    return out + b"</VTKFile>\n"


def _piece(pts, conn, offs, pdata=""):
    return (f'<Piece NumberOfPoints="4" NumberOfPolys="2"><PointData>{pdata}</PointData>'
            f'<Points>{pts}</Points><Polys>{conn}{offs}</Polys></Piece>\n')


V4 = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], "<f4")
CONN = np.array([0, 1, 2, 0, 2, 3], "<i8")
OFFS = np.array([3, 6], "<i8")
SC = np.array([1.5, 2.5, 3.5, 4.5], "<f8")


def _inline_b64(arr, header, compressed, separate):
    """Encode one array as VTK does in format="binary" (independently of core.io.vtk)."""
    raw = arr.tobytes()
    h = np.dtype("<u4" if header == "UInt32" else "<u8")
    if compressed:
        c = zlib.compress(raw)
        head = np.array([1, len(raw), len(raw), len(c)], h).tobytes()
        return (base64.b64encode(head) + base64.b64encode(c)).decode()
    head = np.array([len(raw)], h).tobytes()
    if separate:
        return (base64.b64encode(head) + base64.b64encode(raw)).decode()
    return base64.b64encode(head + raw).decode()


@pytest.mark.parametrize("header", ["UInt32", "UInt64"])
@pytest.mark.parametrize("compressed,separate", [(False, False), (False, True), (True, True)])
def test_vtp_inline_base64(tmp_path, header, compressed, separate):
    def da(arr, t, name=None, nc=1):
        nm = f' Name="{name}"' if name else ""
        return (f'<DataArray type="{t}"{nm} NumberOfComponents="{nc}" format="binary">\n  '
                f'{_inline_b64(arr, header, compressed, separate)}\n</DataArray>')
    xml = _piece(da(V4, "Float32", nc=3), da(CONN, "Int64", "connectivity"), da(OFFS, "Int64", "offsets"),
                 da(SC, "Float64", "s"))
    p = tmp_path / "i.vtp"
    p.write_bytes(_vtp(xml, header=header, compressor="vtkZLibDataCompressor" if compressed else None))
    m = read_vtk(p)
    assert np.array_equal(m.V, V4) and m.F.tolist() == [[0, 1, 2], [0, 2, 3]]
    assert np.array_equal(m.point_data["s"], SC)


@pytest.mark.parametrize("encoding", ["raw", "base64"])
def test_vtp_appended(tmp_path, encoding):
    blobs, xml_arrays, off = [], [], 0
    for arr, t, name, nc in ((V4, "Float32", None, 3), (CONN, "Int64", "connectivity", 1),
                             (OFFS, "Int64", "offsets", 1), (SC, "Float64", "s", 1)):
        raw = np.array([arr.nbytes], "<u4").tobytes() + arr.tobytes()
        blob = raw if encoding == "raw" else base64.b64encode(raw)
        nm = f' Name="{name}"' if name else ""
        xml_arrays.append(f'<DataArray type="{t}"{nm} NumberOfComponents="{nc}" format="appended" '
                          f'offset="{off}"/>')
        blobs.append(blob)
        off += len(blob)
    p = tmp_path / "a.vtp"
    p.write_bytes(_vtp(_piece(*xml_arrays), b"".join(blobs), encoding=encoding))
    m = read_vtk(p)
    assert np.array_equal(m.V, V4) and m.F.tolist() == [[0, 1, 2], [0, 2, 3]]
    assert np.array_equal(m.point_data["s"], SC)


# ---------------------------------------------------------------------------- malformed ---
def _bad(p, match=None):
    with pytest.raises(InputError) as ei:
        read_vtk(p)
    assert str(p) in str(ei.value)
    if match:
        assert match in str(ei.value), str(ei.value)


def test_malformed_legacy(tmp_path):
    p = tmp_path / "x.vtk"
    p.write_text(HEAD + "DATASET POLYDATA\nPOINTS 4 float\n0 0 0 1 0 0\n")
    _bad(p, "ends inside POINTS")
    p.write_text(HEAD + "DATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 5\n")
    _bad(p, "outside the 3 vertices")
    p.write_text(HEAD + "DATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 2 4\n3 0 1 2\n")
    _bad(p)
    p.write_text(HEAD + "DATASET STRUCTURED_POINTS\nDIMENSIONS 2 2 2\n")
    _bad(p, "not a surface")
    p.write_text(HEAD + "DATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\n")
    _bad(p, "no surface cells")
    p.write_text(HEAD + "DATASET POLYDATA\nPOINTS 3 float\n0 0 x 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 2\n")
    _bad(p, "not a number")
    p.write_text("hello\n")
    _bad(p, "not a legacy VTK")
    p.write_text(HEAD + "DATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 2\n"
                 "POINT_DATA 3\nSCALARS s float\nLOOKUP_TABLE default\n1 2\n")
    _bad(p, "ends inside SCALARS")


def test_malformed_vtp(tmp_path):
    p = tmp_path / "x.vtp"
    p.write_bytes(b"<?xml version='1.0'?><VTKFile type='PolyData'><PolyData><Piece")
    _bad(p, "XML")
    p.write_bytes(_vtp("", None).replace(b"PolyData", b"UnstructuredGrid", 1))
    _bad(p, "PolyData")
    V, F, pd = _mesh()
    write_vtp(p, V, F, pd)
    raw = p.read_bytes()
    p.write_bytes(raw[: len(raw) - 60])
    _bad(p)
    p.write_bytes(raw.replace(b'format="appended"', b'format="binary"', 1))
    _bad(p, "point data")


def test_fuzz_truncated_and_garbled_files_never_crash(tmp_path):
    rng = np.random.default_rng(1)
    V, F, pd = _mesh()
    sources = []
    for name, kw in (("a.vtk", dict(binary=True)), ("b.vtk", dict(binary=False)),
                     ("c.vtp", dict(binary=True)), ("d.vtp", dict(binary=True, compress=False)),
                     ("e.vtp", dict(binary=False))):
        q = tmp_path / name
        (write_vtp if name.endswith("vtp") else write_vtk)(q, V, F, pd, **kw)
        sources.append((q.suffix, q.read_bytes()))
    n_ok = 0
    for suffix, raw in sources:
        for trial in range(50):
            b = bytearray(raw)
            if trial % 2 == 0:
                b = b[: rng.integers(0, len(b))]
            for i in rng.integers(0, max(len(b), 1), rng.integers(1, 4)):
                if i < len(b):
                    b[i] = rng.integers(0, 256)
            p = tmp_path / ("f" + suffix)
            p.write_bytes(bytes(b))
            try:
                m = read_vtk(p)
            except InputError:
                continue
            n_ok += 1
            assert m.V.shape[1] == 3 and m.F.shape[1] == 3
            assert m.F.min() >= 0 and m.F.max() < len(m.V)
            for arr in m.point_data.values():
                assert len(arr) == len(m.V)
    assert n_ok < 250          # corruption is noticed most of the time


def test_write_refuses_bad_point_data(tmp_path):
    V, F, _ = _mesh()
    with pytest.raises(InputError, match="one value"):
        write_vtk(tmp_path / "a.vtk", V, F, {"a": np.zeros(3)})
    with pytest.raises(InputError, match="one word"):
        write_vtp(tmp_path / "a.vtp", V, F, {"a<b": np.zeros(5)})


def test_read_mesh_warns_about_what_it_did_not_read(tmp_path):
    p = tmp_path / "l.vtk"
    p.write_text(HEAD + "DATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 2\n"
                 "LINES 1 3\n2 0 1\nCELL_DATA 1\nSCALARS q float\nLOOKUP_TABLE default\n7\n")
    with pytest.warns(UserWarning, match="line.*cell data q|cell data q"):
        V, F = read_mesh(p)
    assert F.tolist() == [[0, 1, 2]]


def test_names_with_spaces_round_trip(tmp_path):
    V, F, _ = _mesh()
    pd = {"wall thickness": np.arange(5.0)}
    for fun, name in ((write_vtk, "s.vtk"), (write_vtp, "s.vtp")):
        fun(tmp_path / name, V, F, pd)
        assert np.array_equal(read_vtk(tmp_path / name).point_data["wall thickness"], pd["wall thickness"])
    with pytest.raises(InputError, match="one word"):
        write_mesh(tmp_path / "s.ply", V, F, point_data=pd)          # PLY property names are words
