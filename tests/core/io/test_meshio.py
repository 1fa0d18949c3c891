"""Tests of core.io.meshio: PLY / OBJ / STL reading and writing."""

import os
import struct

import numpy as np
import pytest

from core.errors import InputError
from core.io.meshio import read_mesh, write_mesh

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "data")


def _tet():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) * 10.0
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return V, F


# ---------------------------------------------------------------------------- real data ---
@pytest.mark.parametrize("name,nv,nf", [
    ("cobiveco_geo2/heart_endo_lv.ply", 6309, 12479),
    ("cobiveco_geo2/heart_endo_rv.ply", 5859, 11533),
] + [(f"bivme_patient1/patient1_{c}_ENDOCARDIAL_{t}.obj", nv, nf)
     for c, nv, nf in (("LV", 1572, 3072), ("RV", 1956, 3680)) for t in ("000", "005", "010")])
def test_real_data_counts(name, nv, nf):
    V, F = read_mesh(os.path.join(DATA, name))
    assert V.shape == (nv, 3) and V.dtype == np.float64
    assert F.shape == (nf, 3) and F.dtype == np.int64
    assert F.min() == 0 and F.max() == nv - 1
    assert np.all(np.isfinite(V))
    # mm-scale hearts: extent of several centimetres
    assert 20 < np.ptp(V, axis=0).max() < 200


def test_bivme_frames_share_topology():
    F0 = read_mesh(os.path.join(DATA, "bivme_patient1/patient1_LV_ENDOCARDIAL_000.obj"))[1]
    V5, F5 = read_mesh(os.path.join(DATA, "bivme_patient1/patient1_LV_ENDOCARDIAL_005.obj"))
    assert np.array_equal(F0, F5)


# ---------------------------------------------------------------------------- round trips ---
@pytest.mark.parametrize("ext,binary", [(".ply", True), (".ply", False), (".obj", True), (".stl", True)])
def test_round_trip(tmp_path, ext, binary):
    V, F = _tet()
    V = V + np.array([0.123456789012, -3.5, 7.25])
    p = tmp_path / ("m" + ext)
    write_mesh(p, V, F, binary=binary)
    V2, F2 = read_mesh(p)
    tol = 1e-5 if ext == ".stl" else 0.0          # STL stores float32
    assert np.allclose(V2[F2], V[F], atol=tol, rtol=0)


def test_ply_point_data_round_trip(tmp_path):
    V, F = _tet()
    pd = {"thickness": np.array([1.5, 2.5, 3.5, 4.5]), "label": np.array([1, 2, 3, 4], np.int32),
          "normal": np.eye(4)[:, :3].astype(np.float32)}
    for binary in (True, False):
        p = tmp_path / f"pd{binary}.ply"
        write_mesh(p, V, F, point_data=pd, binary=binary)
        V2, F2, pd2 = read_mesh(p, return_point_data=True)
        assert set(pd2) == set(pd)
        for k in pd:
            assert pd2[k].shape == pd[k].shape
            assert np.allclose(pd2[k], pd[k])
        assert pd2["label"].dtype == np.int32


def test_obj_stl_refuse_point_data(tmp_path):
    V, F = _tet()
    for ext in (".obj", ".stl"):
        with pytest.raises(InputError, match="cannot hold point data"):
            write_mesh(tmp_path / ("x" + ext), V, F, point_data={"a": np.zeros(4)})


# ---------------------------------------------------------------------------- PLY variants ---
def _ply_bytes(endian, V, polys, extra=False):
    fmt = {"<": "binary_little_endian", ">": "binary_big_endian"}[endian]
    head = ["ply", f"format {fmt} 1.0", "comment VTK generated PLY File", f"element vertex {len(V)}",
            "property float x", "property float y", "property float z"]
    if extra:
        head += ["property uchar red", "property uchar green", "property uchar blue"]
    head += [f"element face {len(polys)}", "property list uchar int vertex_indices", "end_header"]
    out = ("\n".join(head) + "\n").encode()
    for i, v in enumerate(V):
        out += struct.pack(endian + "3f", *v)
        if extra:
            out += struct.pack("3B", i, 2 * i, 3 * i)
    for p in polys:
        out += struct.pack(f"{endian}B{len(p)}i", len(p), *p)
    return out


@pytest.mark.parametrize("endian", ["<", ">"])
def test_ply_binary_endianness_and_extra_props(tmp_path, endian):
    V, F = _tet()
    p = tmp_path / "e.ply"
    p.write_bytes(_ply_bytes(endian, V, F, extra=True))
    V2, F2, pd = read_mesh(p, return_point_data=True)
    assert np.array_equal(V2, V) and np.array_equal(F2, F)
    assert np.array_equal(pd["green"], [0, 2, 4, 6])
    assert np.array_equal(read_mesh(p)[1], F)        # extra props ignored without the flag


def test_ply_polygons_fan_triangulated(tmp_path):
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]], float)
    polys = [[0, 1, 2, 3], [1, 4, 5, 2]]
    p = tmp_path / "q.ply"
    p.write_bytes(_ply_bytes("<", V, polys))
    F = read_mesh(p)[1]
    assert F.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]]
    mixed = [[0, 1, 2, 3], [1, 4, 2], [4, 5, 2]]                 # varying list lengths
    p.write_bytes(_ply_bytes(">", V, mixed))
    assert read_mesh(p)[1].tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 2], [4, 5, 2]]
    txt = ("ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\n"
           "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
           + "".join(f"{a} {b} {c}\n" for a, b, c in V) + "4 0 1 2 3\n3 1 4 2\n")
    p.write_text(txt)
    assert read_mesh(p)[1].tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 2]]


# ---------------------------------------------------------------------------- OBJ variants ---
def test_obj_index_forms_and_negative(tmp_path):
    txt = """# test
o thing
v 0 0 0
v 1 0 0
v 1 1 0 1.0
v 0 1 0
vt 0 0
vn 0 0 1
f 1/1/1 2/1/1 3/1/1
f 1//1 3//1 4//1
f -4 -2 -1
v 2 0 0
f 2/1 5/1 3/1
f -1 -4 -3 -2
"""
    p = tmp_path / "t.obj"
    p.write_text(txt)
    V, F = read_mesh(p)
    assert V.shape == (5, 3) and np.array_equal(V[2], [1, 1, 0])
    assert F.tolist() == [[0, 1, 2], [0, 2, 3], [0, 2, 3], [1, 4, 2], [4, 1, 2], [4, 2, 3]]


def test_stl_ascii_merges_vertices(tmp_path):
    V, F = _tet()
    lines = ["solid t"]
    for f in F:
        lines += ["facet normal 0 0 0", " outer loop"] + [f"  vertex {x} {y} {z}" for x, y, z in V[f]] \
            + [" endloop", "endfacet"]
    p = tmp_path / "a.stl"
    p.write_text("\n".join(lines + ["endsolid t"]))
    V2, F2 = read_mesh(p)
    assert V2.shape == (4, 3) and np.allclose(V2[F2], V[F])


def test_binary_stl_starting_with_solid(tmp_path):
    V, F = _tet()
    p = tmp_path / "b.stl"
    write_mesh(p, V, F)
    raw = bytearray(p.read_bytes())
    raw[:5] = b"solid"                     # some exporters do this
    p.write_bytes(bytes(raw))
    V2, F2 = read_mesh(p)
    assert len(V2) == 4 and np.allclose(V2[F2], V[F])


# ---------------------------------------------------------------------------- malformed ---
def _expect_input_error(p, match=None):
    with pytest.raises(InputError) as ei:
        read_mesh(p)
    assert str(p) in str(ei.value)
    if match:
        assert match in str(ei.value)


def test_truncated_binary_ply(tmp_path):
    V, F = _tet()
    raw = _ply_bytes("<", V, F)
    p = tmp_path / "t.ply"
    for cut in (len(raw) - 3, len(raw) - 40, raw.index(b"end_header") + 20):
        p.write_bytes(raw[:cut])
        _expect_input_error(p, "ends inside")


def test_ply_wrong_counts_and_garbage(tmp_path):
    V, F = _tet()
    p = tmp_path / "w.ply"
    p.write_bytes(_ply_bytes("<", V, F).replace(b"element face 4", b"element face 9"))
    _expect_input_error(p, "ends inside")
    p.write_bytes(_ply_bytes("<", V, F).replace(b"element vertex 4", b"element vertex 2"))
    _expect_input_error(p)                                   # indices out of range / misparse
    txt = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
           "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
           "0 0 0\n1 0 0\n")
    p.write_text(txt)
    _expect_input_error(p, "declares")
    p.write_text(txt + "0 1 0\n3 0 1 7\n")
    _expect_input_error(p, "outside the 3 vertices")
    p.write_text(txt + "0 1 zz\n3 0 1 2\n")
    _expect_input_error(p, "not a number")
    p.write_bytes(b"\x00\xff garbage" * 50)
    _expect_input_error(p, "not a PLY")
    p.write_text("ply\nformat weird 1.0\nend_header\n")
    _expect_input_error(p, "format")


def test_malformed_obj_stl(tmp_path):
    p = tmp_path / "x.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nf 1 2 3\n")
    _expect_input_error(p, "outside")
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n")
    _expect_input_error(p, "fewer than 3")
    p.write_text("v 0 0 a\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    _expect_input_error(p, "not a number")
    p.write_text("v 0 0 0\n")
    _expect_input_error(p, "'f' lines")
    s = tmp_path / "x.stl"
    V, F = _tet()
    write_mesh(s, V, F)
    s.write_bytes(s.read_bytes()[:-7])
    _expect_input_error(s, "declares 4 triangles")
    s.write_bytes(b"abc")
    _expect_input_error(s)
    s.write_text("solid x\nfacet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\n")
    _expect_input_error(s, "multiple of 3")


def test_bad_paths_and_arrays(tmp_path):
    with pytest.raises(InputError, match="extension"):
        read_mesh(tmp_path / "a.xyz")
    with pytest.raises(InputError, match="cannot be opened"):
        read_mesh(tmp_path / "missing.ply")
    V, F = _tet()
    with pytest.raises(InputError, match="shape"):
        write_mesh(tmp_path / "a.ply", V[:, :2], F)
    with pytest.raises(InputError, match="vertex"):
        write_mesh(tmp_path / "a.ply", V, F + 1)
    with pytest.raises(InputError, match="point_data"):
        write_mesh(tmp_path / "a.ply", V, F, point_data={"a": np.zeros(3)})


def test_random_byte_corruption_never_crashes(tmp_path):
    """Flip / drop random bytes of a real file: either it reads or raises InputError."""
    rng = np.random.default_rng(0)
    V, F = _tet()
    srcs = {}
    for ext, binary in ((".ply", True), (".ply", False), (".obj", True), (".stl", True)):
        q = tmp_path / f"src{binary}{ext}"
        write_mesh(q, V, F, binary=binary)
        srcs[q] = q.read_bytes()
    for q, raw in srcs.items():
        for _ in range(60):
            b = bytearray(raw)
            if rng.random() < 0.5:
                b = b[:rng.integers(0, len(b))]
            for i in rng.integers(0, max(len(b), 1), 3):
                if i < len(b):
                    b[i] = rng.integers(0, 256)
            p = tmp_path / ("c" + q.suffix)
            p.write_bytes(bytes(b))
            try:
                V2, F2 = read_mesh(p)
            except InputError:
                continue
            assert V2.ndim == 2 and V2.shape[1] == 3 and F2.shape[1] == 3
            assert F2.min() >= 0 and F2.max() < len(V2)
