"""Fuzz suite (issue 19): generated broken input through the engine's entry points.

Every case must end either in a result or in one of the project's own errors (a
:class:`core.CardioMapError` subclass, with a message); any other exception fails the test.  Warnings
(MappingWarning, UserWarning) are allowed.  Seeds are fixed (numpy generators, one per case),
so a failing case is reproduced by its test id.

Targets and case counts (see ``N_*``):

- broken meshes through ``validate_surface`` / ``prepare_surface`` (``N_SURFACE``);
- broken meshes through ``build_frame`` and, where a frame is built, ``Frame.forward`` /
  ``Frame.inverse`` (``N_BUILD``; coarse voxels: a few builds reach the solver);
- random, non-finite, far and malformed points through ``forward`` / ``inverse`` of built
  frames (``N_MAP``);
- corrupt mesh files (truncated, random bytes, wrong headers, huge counts, bad indices, NaN)
  through ``check_mesh_file`` / ``read_mesh`` / ``read_vtk`` (``N_FILES``);
- corrupt frame files through ``load_frame`` (``N_FRAMES``);
- junk settings and landmarks through ``FrameSettings`` / ``from_dict`` / ``replace`` /
  ``cache_key`` (``N_SETTINGS``).
"""

import io
import json
import os
import warnings
import zipfile

import numpy as np
import pytest
from fuzz_meshes import DEGRADE, degrade, small_mesh
from test_surface_fuzz import CORRUPTIONS, base_mesh, corrupt

import core
from core import constants as C, synthetic
from core.mesh.holes import hole_reasons

N_SURFACE, N_BUILD, N_MAP, N_FILES, N_FRAMES, N_SETTINGS = 300, 150, 200, 350, 150, 100


def ours(fn, *args, **kwargs):
    """``fn(*args, **kwargs)``, or the CardioMapError it raised; any other exception propagates."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return fn(*args, **kwargs)
        except core.CardioMapError as exc:
            assert str(exc).strip(), f"{type(exc).__name__} without a message"
            return exc


def failed(x):
    return isinstance(x, core.CardioMapError)


def broken_mesh(rng):
    """A small mesh spoiled in 0-3 ways (heart-sized shapes or the validator's tiny ones)."""
    if rng.random() < 0.7:
        V, F = small_mesh(rng)
        for w in rng.choice(DEGRADE, int(rng.integers(0, 4))):
            V, F = degrade(V, F, str(w), rng)
    else:
        V, F = base_mesh(rng)
        V = V * 20.0
        for w in rng.choice(CORRUPTIONS, int(rng.integers(0, 4))):
            V, F = corrupt(V, F, str(w), rng)
    return V, F


# ------------------------------------------------------------------------------------------
# meshes: validate_surface / prepare_surface
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(N_SURFACE))
def test_fuzz_validate_and_prepare(seed):
    rng = np.random.default_rng(seed)
    V, F = broken_mesh(rng)
    V0, F0 = V.copy(), F.copy()
    r = ours(core.validate_surface, V, F)
    assert not failed(r) and isinstance(r.summary(), str)
    out = ours(core.prepare_surface, V, F, check_size=bool(rng.random() < 0.5))
    np.testing.assert_array_equal(V, V0)
    np.testing.assert_array_equal(F, F0)
    if failed(out):
        return
    V2, F2, rep = out
    probs = [p.code for p in core.validate_surface(V2, F2).problems if p.code != "boundary_loops"]
    assert probs == [], (probs, rep.summary())
    loops = core.boundary_loops(F2)
    assert len(loops) == len(rep.openings) + len(rep.holes_kept) >= 1
    why, _ = hole_reasons(V2, F2, loops)                  # openings by the rule, holes said so
    assert sum(w != "" for w in why) == len(rep.holes_kept), (why, rep.summary())
    assert not rep.holes_kept or any("could not fill" in c for c in rep.changes)


# ------------------------------------------------------------------------------------------
# meshes: build_frame, then forward / inverse of what was built
# ------------------------------------------------------------------------------------------
def _points(rng, V, n=40):
    fin = V[np.isfinite(V).all(axis=1)]
    c = fin.mean(axis=0)
    ext = float(np.ptp(fin, axis=0).max()) or 1.0
    P = np.concatenate([fin[rng.integers(0, len(fin), n // 2)] * 0.9 + 0.1 * c,
                        rng.normal(c, ext, (n // 2, 3)), [[np.nan, 0, 0], [np.inf, 1, 2], c, c + 1e9]])
    return P


@pytest.mark.parametrize("seed", range(N_BUILD))
def test_fuzz_build_frame(seed):
    rng = np.random.default_rng(10_000 + seed)
    V, F = broken_mesh(rng)
    if rng.random() < 0.7:
        out = ours(core.prepare_surface, V, F, check_size=False)
        if not failed(out):
            V, F = out[:2]
    loops = ours(core.boundary_loops, F) if F.size and F.min() >= 0 else []
    lp = loops[0] if not failed(loops) and loops else np.arange(2)
    septal = (int(lp[0]), int(lp[int(rng.integers(1, max(len(lp), 2)))]))
    if rng.random() < 0.1:
        septal = (septal[0] + float(rng.choice([0.5, -0.25])), septal[1])
    fin = np.isfinite(V).all(axis=1)
    ext = float(np.ptp(V[fin], axis=0).max()) if fin.any() else 1.0
    kw = dict(ventricle="RV" if rng.random() < 0.3 else "LV",
              voxel_size=max(ext / rng.uniform(5, 10), 1e-9),
              apex=int(rng.integers(len(V))) if len(V) and rng.random() < 0.2 else None)
    if rng.random() < 0.15:
        kw["hemisphere_radius"] = float(ext * rng.uniform(0.01, 2.0))
    V0, F0 = V.copy(), F.copy()
    fr = ours(core.build_frame, V, F, septal=septal, **kw)
    if failed(fr) and fr.fix == "swap_septal":         # a random pair is the wrong way round half the
        fr = ours(core.build_frame, V, F, septal=septal[::-1], **kw)    # time: what Swap Septal does
        assert not (failed(fr) and fr.fix in ("swap_septal", "mirror")), fr    # and it is then accepted
    np.testing.assert_array_equal(V, V0)
    np.testing.assert_array_equal(F, F0)
    if failed(fr):
        return
    P = _points(rng, fr.vertices)
    coords, flags = ours(fr.forward, P, return_flags=True)
    assert np.all(flags[-4:-2] & C.FLAG_NONFINITE) and np.all(np.isnan(coords[-4:-2]))
    back = ours(fr.inverse, coords, return_flags=True)
    assert not failed(back)


# ------------------------------------------------------------------------------------------
# points: forward / inverse of built frames
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def frames():
    V, F = synthetic.hemisphere(20.0, 3.0)
    il, ir, _ = synthetic.hemisphere_landmarks(V, F)
    lv = core.build_frame(V, F, "LV", (il, ir), voxel_size=3.0)
    V, F = synthetic.rv_crescent(edge_length=6.0)
    il, ir = synthetic.rv_crescent_landmarks(V, F)[:2]
    rv = core.build_frame(V, F, "RV", (il, ir), voxel_size=3.0)
    return lv, rv


def _bad_points(rng, fr, what):
    V = fr.vertices
    c, ext = V.mean(axis=0), float(np.ptp(V, axis=0).max())
    n = int(rng.integers(0, 60))
    if what == "random":
        return rng.normal(c, ext * rng.uniform(0.1, 3), (n, 3))
    if what == "nonfinite":
        P = rng.normal(c, ext, (n + 1, 3))
        P[rng.random(P.shape) < 0.3] = rng.choice([np.nan, np.inf, -np.inf])
        return P
    if what == "far":
        return rng.normal(c, 10.0 ** rng.uniform(3, 300), (n, 3))
    if what == "on_s":
        return V[rng.integers(0, len(V), n)]
    if what == "at_h":
        return fr.base.to_world(rng.normal(0, fr.hemisphere_radius * rng.uniform(0, 2), (n, 3)))
    if what == "integers":
        return np.round(rng.normal(c, ext, (n, 3))).astype(np.int64)
    if what == "list":
        return rng.normal(c, ext, (n, 3)).tolist()
    if what == "empty":
        return np.zeros((0, 3))
    if what == "shape":
        return rng.normal(size=tuple(int(k) for k in rng.integers(1, 5, int(rng.integers(0, 4)))))
    return "not points"


MAP_KINDS = ["random", "nonfinite", "far", "on_s", "at_h", "integers", "list", "empty", "shape", "junk"]


@pytest.mark.parametrize("seed", range(N_MAP))
def test_fuzz_forward_inverse(frames, seed):
    rng = np.random.default_rng(20_000 + seed)
    fr = frames[seed % 2]
    what = MAP_KINDS[seed % len(MAP_KINDS)]
    P = _bad_points(rng, fr, what)
    out = ours(fr.forward, P, return_flags=True)
    if failed(out):
        assert what in ("shape", "junk") and isinstance(out, core.InputError), out
        return
    coords, flags = out
    assert coords.shape == (len(P), 3) and flags.shape == (len(P),)
    ok = flags & C.FLAG_NONFINITE == 0
    assert np.all(np.isfinite(coords[ok])) and np.all((coords[ok, 2] >= 0) & (coords[ok, 2] <= 1))
    # inverse of those and of arbitrary coordinates (outside the disk, d outside [0, 1], NaN)
    Q = np.concatenate([coords, rng.normal(0, rng.uniform(0.1, 5), (len(P), 3))])
    Q[rng.random(Q.shape) < 0.05] = np.nan
    back = ours(fr.inverse, Q, return_flags=True)
    assert not failed(back) and back[0].shape == Q.shape


# ------------------------------------------------------------------------------------------
# mesh files: check_mesh_file / read_mesh / read_vtk
# ------------------------------------------------------------------------------------------
FILE_KINDS = [(".ply", True), (".ply", False), (".obj", False), (".stl", True), (".vtk", True),
              (".vtk", False), (".vtp", True), (".vtp", False)]
FILE_CORRUPTIONS = ["none", "truncate", "flip", "junk", "random", "empty", "huge_count", "negative_count",
                    "word_count", "bad_index", "nan", "header_only", "swap_format", "duplicate_tail"]


@pytest.fixture(scope="module")
def small_files(tmp_path_factory):
    V, F = synthetic.hemisphere(15.0, 5.0)
    d = tmp_path_factory.mktemp("meshes")
    out = {}
    for ext, binary in FILE_KINDS:
        p = d / f"good_{'b' if binary else 'a'}{ext}"
        core.write_mesh(p, V, F, point_data={"t": np.arange(len(V), dtype=float)} if ext != ".obj"
                        and ext != ".stl" else None, binary=binary)
        out[ext, binary] = p.read_bytes()
    return out, len(V)


def _spoil(data, what, rng, nv):
    b = bytearray(data)
    if what == "truncate":
        return bytes(b[: int(rng.integers(0, len(b)))])
    if what == "flip":
        for i in rng.integers(0, len(b), int(rng.integers(1, 20))):
            b[i] = int(rng.integers(0, 256))
        return bytes(b)
    if what == "junk":
        i = int(rng.integers(0, len(b)))
        return bytes(b[:i]) + rng.bytes(int(rng.integers(1, 200))) + bytes(b[i:])
    if what == "random":
        return rng.bytes(int(rng.integers(1, 4000)))
    if what == "empty":
        return b""
    text = bytes(b)
    count = {"huge_count": b"4000000000", "negative_count": b"-7", "word_count": b"many"}.get(what)
    if count is not None:                 # every count in the header / the first numbers of the file
        for key in (b"element vertex ", b"element face ", b"POINTS ", b"POLYGONS ", b'NumberOfPoints="',
                    b'NumberOfPolys="'):
            i = text.find(key)
            if i >= 0 and rng.random() < 0.7:
                j = i + len(key)
                k = j
                while k < len(text) and text[k:k + 1].isdigit():
                    k += 1
                text = text[:j] + count + text[k:]
        if len(text) >= 84 and not text[:5].lower().startswith(b"solid") and b"ply" not in text[:3] \
                and text[:1] not in (b"#", b"<", b"v"):
            text = text[:80] + np.uint32(4_000_000_000).tobytes() + text[84:]       # binary STL
        return text
    if what == "bad_index":
        for key in (b"\nf ", b"\n3 "):
            i = text.rfind(key)
            if i >= 0:
                j = text.find(b"\n", i + 1)
                return text[:i] + key + f"1 2 {nv + 10}".encode() + (text[j:] if j > 0 else b"")
        i = len(text) - 4 - int(rng.integers(0, 40))
        i = max(i, 0)
        return text[:i] + np.int32(nv + 10 ** int(rng.integers(1, 9))).tobytes() + text[i + 4:]
    if what == "nan":
        return text.replace(b"\nv ", b"\nv nan ", 1).replace(b" 0 ", b" nan ", 1) if b"\nv " in text \
            else text.replace(b"0", b"nan", 3)
    if what == "header_only":
        for key in (b"end_header\n", b"POINTS", b"<PolyData"):
            i = text.find(key)
            if i >= 0:
                return text[: i + len(key)]
        return text[:84]
    if what == "swap_format":
        return (text.replace(b"binary_little_endian", b"ascii", 1) if b"binary_little_endian" in text
                else text.replace(b"ascii", b"binary_little_endian", 1).replace(b"ASCII", b"BINARY", 1)
                .replace(b"BINARY", b"ASCII", 1))
    if what == "duplicate_tail":
        return text + text[len(text) // 2:]
    return text


@pytest.mark.parametrize("seed", range(N_FILES))
def test_fuzz_mesh_files(small_files, tmp_path, seed):
    rng = np.random.default_rng(30_000 + seed)
    files, nv = small_files
    ext, binary = FILE_KINDS[seed % len(FILE_KINDS)]
    what = FILE_CORRUPTIONS[(seed // len(FILE_KINDS)) % len(FILE_CORRUPTIONS)]
    p = tmp_path / f"m{ext}"
    p.write_bytes(_spoil(files[ext, binary], what, rng, nv))
    info = ours(core.check_mesh_file, p)
    got = ours(core.read_mesh, p, return_point_data=True)
    if ext in (".vtk", ".vtp"):
        ours(core.read_vtk, p)
    if what == "none":
        assert not failed(info) and not failed(got)
    if what in ("empty", "random", "huge_count") and ext == ".ply":
        assert failed(info)
    if failed(got):
        return
    V, F, pd = got
    assert V.ndim == 2 and V.shape[1] == 3 and F.ndim == 2 and F.shape[1] == 3 and len(F)
    assert F.min() >= 0 and F.max() < len(V)                  # never an index outside the vertices
    ours(core.validate_surface, V, F)


# ------------------------------------------------------------------------------------------
# frame files: load_frame
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def frame_bytes(frames, tmp_path_factory):
    p = tmp_path_factory.mktemp("frame") / "f.npz"
    frames[0].save(p)
    with zipfile.ZipFile(p) as z:
        members = {n: z.read(n) for n in z.namelist()}
    return p.read_bytes(), members


def _npy(arr):
    b = io.BytesIO()
    np.save(b, arr)
    return b.getvalue()


def _random_array(rng):
    shape = tuple(int(k) for k in rng.integers(0, 6, int(rng.integers(0, 4))))
    kind = rng.choice(["f8", "i8", "U3", "b1", "f4"])
    a = rng.normal(size=shape) * 10 ** rng.uniform(0, 10)
    if kind == "U3":
        return np.full(shape, "abc")
    a = a.astype(kind)
    if kind == "f8" and a.size and rng.random() < 0.3:
        a.flat[0] = np.nan
    return a


def _mutate_meta(meta, rng):
    meta = json.loads(json.dumps(meta))
    for _ in range(int(rng.integers(1, 4))):
        obj, keys = meta, []
        while isinstance(obj, dict) and obj and rng.random() < 0.6:
            k = list(obj)[int(rng.integers(len(obj)))]
            keys.append(k)
            if not isinstance(obj[k], dict):
                break
            obj = obj[k]
        if not keys:
            continue
        parent = meta
        for k in keys[:-1]:
            parent = parent[k]
        if rng.random() < 0.4:
            del parent[keys[-1]]
        else:
            parent[keys[-1]] = [None, "x", -1, 1e300, [], {}, 2.5, True][int(rng.integers(8))]
    return meta


FRAME_CORRUPTIONS = ["truncate", "flip", "random", "drop_member", "replace_member", "meta", "meta_text",
                     "swap_members"]


@pytest.mark.parametrize("seed", range(N_FRAMES))
def test_fuzz_frame_files(frame_bytes, frames, tmp_path, seed):
    rng = np.random.default_rng(40_000 + seed)
    data, members = frame_bytes
    what = FRAME_CORRUPTIONS[seed % len(FRAME_CORRUPTIONS)]
    p = tmp_path / "bad.npz"
    if what in ("truncate", "flip", "random"):
        p.write_bytes(_spoil(data, what, rng, 0))
    else:
        m = dict(members)
        names = sorted(m)
        pick = names[int(rng.integers(len(names)))]
        if what == "drop_member":
            del m[pick]
        elif what == "replace_member":
            m[pick] = _npy(_random_array(rng))
        elif what == "meta":
            meta = json.loads(str(np.load(io.BytesIO(m["meta.npy"]))))
            m["meta.npy"] = _npy(np.array(json.dumps(_mutate_meta(meta, rng))))
        elif what == "meta_text":
            m["meta.npy"] = _npy(np.array(["{", "[]", "null", "3", '"x"', "{'a': 1}"][int(rng.integers(6))]))
        else:
            a, b = rng.choice(names, 2, replace=False)
            m[a], m[b] = m[b], m[a]
        with zipfile.ZipFile(p, "w") as z:
            for k, v in m.items():
                z.writestr(k, v)
    fr = ours(core.load_frame, p)
    if failed(fr):
        assert isinstance(fr, core.InputError) and os.fspath(p) in str(fr) and "rebuild" in str(fr), fr
        return
    # a file that still loads maps points, or refuses them, with our errors only
    P = _points(rng, frames[0].vertices, 20)
    ours(fr.forward, P, return_flags=True)
    ours(fr.inverse, np.column_stack([rng.normal(0, 0.5, (20, 2)), rng.uniform(-0.2, 1.2, 20)]),
         return_flags=True)


def test_a_singular_landmark_spline_is_an_input_error():
    """A coarse hemisphere whose automatic apex lands on the rim of the flat map: the thin plate
    spline's system is singular (numpy.linalg.LinAlgError before); now the pinned harmonic map is
    tried and the failure is an InputError naming what to do."""
    rng = np.random.default_rng(19)
    V, F = small_mesh(rng)
    for w in rng.choice(DEGRADE, int(rng.integers(0, 3))):
        V, F = degrade(V, F, str(w), rng)
    V, F, _ = core.prepare_surface(V, F, check_size=False)
    lp = core.boundary_loops(F)[0]
    with pytest.raises(core.InputError, match="automatic apex .* too coarse or degenerate.*bounding_surface"):
        core.build_frame(V, F, "LV", (int(lp[len(lp) // 3]), int(lp[0])), voxel_size=5.0)


# ------------------------------------------------------------------------------------------
# settings and landmarks: FrameSettings, from_dict, replace, cache_key
# ------------------------------------------------------------------------------------------
JUNK = [0, -1, 0.0, -0.5, np.nan, np.inf, -np.inf, "x", "", None, True, False, 1e300, 1e-300, 0.5, 3,
        [1], {}, (1, 2), np.float32(2.0), np.int64(4), "LV", "RV", "lv", 2208.5, 10 ** 30, 10 ** 400]


@pytest.mark.parametrize("seed", range(N_SETTINGS))
def test_fuzz_settings_and_landmarks(seed):
    rng = np.random.default_rng(50_000 + seed)
    names = ["ventricle", "voxel_size", "hemisphere_radius", "radial_exponent", "h", "septal"]
    d = {str(k): JUNK[int(rng.integers(len(JUNK)))]
         for k in rng.choice(names, int(rng.integers(0, 5)), replace=False)}
    s = ours(core.FrameSettings.from_dict, d)
    ours(core.FrameSettings.from_dict, JUNK[int(rng.integers(len(JUNK)))])
    base = core.FrameSettings() if failed(s) else s
    ours(base.replace, **{str(rng.choice(names)): JUNK[int(rng.integers(len(JUNK)))]})
    V, F = synthetic.hemisphere(10.0, 5.0)
    septal = tuple(JUNK[int(k)] for k in rng.integers(0, len(JUNK), int(rng.integers(0, 4))))
    ours(base.cache_key, V, F, septal=septal, apex=JUNK[int(rng.integers(len(JUNK)))])
    ours(base.cache_key, V, F, septal=(1, 2), septal_vertex=JUNK[int(rng.integers(len(JUNK)))])
