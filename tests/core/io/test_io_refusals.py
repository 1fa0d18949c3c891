"""Corrupt and degenerate mesh files: a bad face index, a header declaring 4e9 vertices (refused
from the header alone by core.check_mesh_file), an empty mesh (write_mesh refuses it)."""

from pathlib import Path

import numpy as np
import pytest

import core
from core.io.meshio import _HEADER_BYTES

DATA = Path(__file__).resolve().parents[3] / "data"


def _mesh():
    return core.read_mesh(DATA / "bivme_patient1/patient1_LV_ENDOCARDIAL_000.obj")


def _ply_head(fmt, nv, nf):
    return (f"ply\nformat {fmt} 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {nf}\nproperty list uchar int vertex_indices\n"
            "end_header\n").encode()


@pytest.mark.parametrize("name, binary", [("m.ply", True), ("m.ply", False), ("m.obj", False)])
def test_one_bad_face_index_is_refused(tmp_path, name, binary):
    V, F = _mesh()
    p = tmp_path / name
    core.write_mesh(p, V, F, binary=binary)
    data = bytearray(p.read_bytes())
    if name.endswith(".obj"):
        lines = data.decode().splitlines()
        k = [i for i, ln in enumerate(lines) if ln.startswith("f ")][7]
        lines[k] = f"f 1 2 {len(V) + 5}"
        p.write_text("\n".join(lines) + "\n")
    elif binary:
        # the last face's last index: 4 bytes before the end
        data[-4:] = np.int32(len(V) + 5).tobytes()
        p.write_bytes(bytes(data))
    else:
        lines = data.decode().splitlines()
        lines[-1] = f"3 0 1 {len(V) + 5}"
        p.write_text("\n".join(lines) + "\n")
    assert core.check_mesh_file(p)["bytes"] == p.stat().st_size       # the header alone is fine
    with pytest.raises(core.InputError, match=r"1 face index\(es\) point outside"):
        core.check_mesh_file(p, full=True)                              # the whole file is not
    with pytest.raises(core.InputError, match=r"1 face index\(es\) point outside the 1572 vertices.*"
                                              r"re-export"):
        core.read_mesh(p)


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian", "ascii"])
@pytest.mark.parametrize("which", ["vertex", "face"])
def test_a_header_declaring_4e9_rows_is_refused_from_the_header(tmp_path, fmt, which):
    nv, nf = (4_000_000_000, 1) if which == "vertex" else (3, 4_000_000_000)
    p = tmp_path / "huge.ply"
    body = b"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n" if fmt == "ascii" else b"\0" * 60
    p.write_bytes(_ply_head(fmt, nv, nf) + body)
    with pytest.raises(core.InputError, match=r"declares .*4000000000 .* but the file has \d+ bytes.*export"):
        core.check_mesh_file(p)
    with pytest.raises(core.InputError, match="huge.ply"):
        core.read_mesh(p)


def test_check_mesh_file_reads_only_the_header(tmp_path, monkeypatch):
    V, F = _mesh()
    p = tmp_path / "m.ply"
    core.write_mesh(p, np.tile(V, (60, 1)), np.concatenate([F + k * len(V) for k in range(60)]))
    assert p.stat().st_size > 2 * _HEADER_BYTES
    reads = []
    real_open = open

    class Counting:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *a):
            self.fh.close()

        def read(self, n=-1):
            reads.append(n)
            return self.fh.read(n)

    monkeypatch.setattr("builtins.open", lambda *a, **k: Counting(real_open(*a, **k)))
    info = core.check_mesh_file(p)
    monkeypatch.undo()
    assert reads == [_HEADER_BYTES]
    assert info == dict(format="ply binary_little_endian", vertices=60 * len(V), faces=60 * len(F),
                        bytes=p.stat().st_size)


@pytest.mark.parametrize("ext", core.MESH_EXTENSIONS)
def test_check_mesh_file_on_good_and_wrong_files(tmp_path, ext):
    V, F = _mesh()
    p = tmp_path / ("m" + ext)
    core.write_mesh(p, V, F)
    info = core.check_mesh_file(p)
    if ext == ".ply":
        assert (info["vertices"], info["faces"]) == (len(V), len(F))
    if ext == ".stl":
        assert info == dict(format="stl binary", vertices=None, faces=len(F), bytes=84 + 50 * len(F))
    full = core.check_mesh_file(p, full=True)
    assert (full["vertices"], full["faces"]) == (len(V), len(F)) and full["format"] == info["format"]
    q = tmp_path / ("junk" + ext)
    q.write_bytes(bytes(np.random.default_rng(0).integers(0, 256, 3000, dtype=np.uint8)))
    with pytest.raises(core.InputError, match="junk"):
        core.check_mesh_file(q)
    (tmp_path / ("e" + ext)).write_bytes(b"")
    with pytest.raises(core.InputError, match="is empty"):
        core.check_mesh_file(tmp_path / ("e" + ext))
    with pytest.raises(core.InputError, match="cannot be opened"):
        core.check_mesh_file(tmp_path / ("missing" + ext))


@pytest.mark.parametrize("ext", core.MESH_EXTENSIONS)
def test_write_mesh_refuses_an_empty_mesh(tmp_path, ext):
    p = tmp_path / ("e" + ext)
    for V in (np.zeros((0, 3)), np.eye(3)):
        with pytest.raises(core.InputError, match="no faces, so there is nothing to write"):
            core.write_mesh(p, V, np.zeros((0, 3), int))
        assert not p.exists()


@pytest.mark.parametrize("fmt", ["binary_little_endian", "ascii"])
def test_a_ply_without_faces_reads_as_such(tmp_path, fmt):
    """'element face 0' is read (no 'file ends inside' error) and refused for what it is."""
    p = tmp_path / "nofaces.ply"
    body = b"0 0 0\n1 0 0\n0 1 0\n" if fmt == "ascii" else np.zeros(9, "<f4").tobytes()
    p.write_bytes(_ply_head(fmt, 3, 0) + body)
    with pytest.raises(core.InputError, match="holds 3 vertices and 0 faces; a triangle surface is needed"):
        core.read_mesh(p)
    with pytest.raises(core.InputError, match="declares 3 vertices and 0 faces"):
        core.check_mesh_file(p)
