"""Wrong or silent results of build_frame / load_frame turned into clear errors: fractional
landmark indices, the advice for a voxel too coarse for H, corrupt frame files (issue 19)."""

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

import core
from core import synthetic

DATA = Path(__file__).resolve().parents[3] / "data"


@pytest.fixture(scope="module")
def lv():
    V, F = core.read_mesh(DATA / "cobiveco_geo2/heart_endo_lv.ply")
    loop = core.boundary_loops(F)[0]
    return V, F, (int(loop[0]), int(loop[len(loop) // 4]))


@pytest.fixture(scope="module")
def small_frame_file(tmp_path_factory):
    V, F = synthetic.hemisphere(20.0, 3.0)
    il, ir, _ = synthetic.hemisphere_landmarks(V, F)
    fr = core.build_frame(V, F, "LV", (il, ir), voxel_size=3.0)
    p = tmp_path_factory.mktemp("frame") / "frame.npz"
    fr.save(p)
    return p, fr


BAD_LANDMARKS = {
    "half": lambda s: ((s[0] + 0.5, s[1]), None),
    "2208.5": lambda s: ((2208.5, s[1]), None),
    "numpy float": lambda s: ((s[0], np.float64(s[1]) + 0.25), None),
    "string": lambda s: ((str(s[0]), s[1]), None),
    "one": lambda s: ((s[0],), None),
    "three": lambda s: ((s[0], s[1], 3), None),
    "nan": lambda s: ((np.nan, s[1]), None),
    "bool": lambda s: ((True, s[1]), None),
    "apex half": lambda s: (s, 7.5),
    "apex string": lambda s: (s, "apex"),
}


@pytest.mark.parametrize("case", sorted(BAD_LANDMARKS))
def test_landmark_indices_must_be_integers(lv, case):
    V, F, sep = lv
    septal, apex = BAD_LANDMARKS[case](sep)
    with pytest.raises(core.InputError, match="integer"):
        core.build_frame(V, F, "LV", septal, apex=apex, voxel_size=3.0)


def test_integral_floats_are_the_same_landmarks(lv):
    from core.frame.align import resolve_landmarks
    V, F, sep = lv
    loop = core.boundary_loops(F)[0]
    a = resolve_landmarks(V, loop, sep)
    b = resolve_landmarks(V, loop, (float(sep[0]), np.float32(sep[1])))
    assert a == b and isinstance(b.left, int)
    with pytest.raises(core.InputError, match="integers"):
        resolve_landmarks(V, loop, (sep[0] + 0.5, sep[1]))


def test_landmarks_out_of_range_on_several_openings_are_an_input_error():
    V, F = core.read_mesh(DATA / "bivme_patient1/patient1_LV_ENDOCARDIAL_000.obj")
    V, F, _ = core.prepare_surface(V, F)
    assert len(core.boundary_loops(F)) == 2
    with pytest.raises(core.InputError, match="is not a vertex of S"):
        core.build_frame(V, F, "LV", (10 ** 6, 0), voxel_size=3.0)
    with pytest.raises(core.InputError, match="integers"):
        core.build_frame(V, F, "LV", (0.5, 3), voxel_size=3.0)


def test_a_voxel_too_coarse_for_h_gets_advice_that_works(lv):
    V, F, sep = lv
    with pytest.raises(core.InputError, match=r"use a smaller voxel_size \(< ([\d.]+) mm") as e:
        core.build_frame(V, F, "LV", sep, voxel_size=50.0)
    msg = str(e.value)
    assert "< 0.00" not in msg and "hemisphere_radius (<" not in msg   # no impossible hemisphere advice
    limit = float(msg.split("smaller voxel_size (< ")[1].split(" mm")[0])
    core.build_frame(V, F, "LV", sep, voxel_size=0.9 * limit)          # the advice is enough
    # both too large: both named, with the room there is
    with pytest.raises(core.InputError, match=r"smaller hemisphere_radius and voxel_size \(together <"):
        core.build_frame(V, F, "LV", sep, voxel_size=30.0, hemisphere_radius=60.0)
    # H alone too large: the radius is named (with the voxel size, both work)
    with pytest.raises(core.InputError, match=r"use a smaller hemisphere_radius \(< ([\d.]+) mm\)") as e:
        core.build_frame(V, F, "LV", sep, voxel_size=3.0, hemisphere_radius=38.0)
    limit = float(str(e.value).split("hemisphere_radius (< ")[1].split(" mm")[0])
    core.build_frame(V, F, "LV", sep, voxel_size=3.0, hemisphere_radius=0.8 * limit)


def _rewrite(src, dst, change):
    """Copy the zip ``src`` to ``dst`` with ``change(name, bytes) -> bytes or None (dropped)``."""
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for item in zi.infolist():
            out = change(item.filename, zi.read(item.filename))
            if out is not None:
                zo.writestr(item.filename, out)


def _meta(b, name, text):
    return _npy(np.array(text)) if name == "meta.npy" else b


def _npy(arr):
    import io
    b = io.BytesIO()
    np.save(b, arr)
    return b.getvalue()


CORRUPT = {
    "truncated": lambda p, q: q.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]),
    "random bytes": lambda p, q: q.write_bytes(np.random.default_rng(0).bytes(5000)),
    "empty": lambda p, q: q.write_bytes(b""),
    "zip magic then junk": lambda p, q: q.write_bytes(b"PK\x03\x04" + b"\x00" * 300),
    "bad CRC": lambda p, q: q.write_bytes(_flip(p.read_bytes())),
    "no faces array": lambda p, q: _rewrite(p, q, lambda n, b: None if n == "faces.npy" else b),
    "meta not JSON": lambda p, q: _rewrite(p, q, lambda n, b: _meta(b, n, "{oops")),
    "meta of no version": lambda p, q: _rewrite(p, q, lambda n, b: _meta(b, n, "{}")),
    "meta without landmarks": lambda p, q: _rewrite(
        p, q, lambda n, b: _npy(np.array(json.dumps({"format_version": 3}))) if n == "meta.npy" else b),
    "meta a list": lambda p, q: _rewrite(p, q, lambda n, b: _meta(b, n, "[1, 2]")),
    "bad settings": lambda p, q: _rewrite(p, q, lambda n, b: _npy(np.array(json.dumps(
        dict(json.loads(str(np.load(p)["meta"])), settings={"voxel_size": -1})))) if n == "meta.npy" else b),
    "faces out of range": lambda p, q: _rewrite(
        p, q, lambda n, b: _npy(np.load(p)["faces"] + 10 ** 6) if n == "faces.npy" else b),
    "uv wrong shape": lambda p, q: _rewrite(
        p, q, lambda n, b: _npy(np.load(p)["flat_uv"][:, :1]) if n == "flat_uv.npy" else b),
    "axes NaN": lambda p, q: _rewrite(p, q, lambda n, b: _npy(np.full((3, 3), np.nan)) if n == "axes.npy"
                                      else b),
    "field a string": lambda p, q: _rewrite(p, q, lambda n, b: _npy(np.array("f")) if n == "f.npy" else b),
    "bad npy header": lambda p, q: _rewrite(p, q, lambda n, b: b[:20] + b"~" + b[21:] if n == "lo.npy"
                                            else b),
}


def _flip(data):
    b = bytearray(data)
    b[len(b) // 3] ^= 0xFF
    return bytes(b)


@pytest.mark.parametrize("how", sorted(CORRUPT))
def test_corrupt_frame_files_are_input_errors_naming_the_file_and_the_fix(small_frame_file, tmp_path, how):
    p, _ = small_frame_file
    q = tmp_path / "bad.npz"
    CORRUPT[how](p, q)
    with pytest.raises(core.InputError, match="rebuild the frame") as e:
        core.load_frame(q)
    assert str(q) in str(e.value)
    if "format version" not in str(e.value):             # else: our own check, no other error
        assert e.value.__cause__ is not None            # the original error is kept


def test_a_good_frame_file_still_loads_bit_identically(small_frame_file):
    p, fr = small_frame_file
    fr2 = core.load_frame(p)
    X = fr.vertices * 0.8 + 0.2 * fr.vertices.mean(axis=0)
    np.testing.assert_array_equal(fr.forward(X, return_flags=True)[0], fr2.forward(X, return_flags=True)[0])


def test_a_missing_frame_file(tmp_path):
    with pytest.raises(core.InputError, match="rebuild the frame"):
        core.load_frame(tmp_path / "none.npz")


def test_cache_key_takes_the_landmarks_build_frame_takes():
    V, F = synthetic.hemisphere(10.0, 5.0)
    s = core.FrameSettings()
    assert s.cache_key(V, F, (3, 7), apex=9) == s.cache_key(V, F, (3.0, np.int32(7)), apex=np.float64(9.0))
    for bad in [((3.5, 7), None), ((3, 7), 2208.5), ((True, 7), None), ((3, 7, 1), None), ("37", None)]:
        with pytest.raises(core.InputError, match="septal must be|vertex index"):
            s.cache_key(V, F, bad[0], apex=bad[1])
    with pytest.raises(core.InputError, match="voxel_size must be a positive number"):
        core.FrameSettings(voxel_size=10 ** 400)
