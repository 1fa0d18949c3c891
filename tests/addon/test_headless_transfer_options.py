"""Headless transfer options --refine and --landmark / --target-landmark (issues 20, 23).

The CLI's result equals the direct engine call on the same files; bad options are refused before
any work (one line, exit 1, nothing imported or written).
"""

import os

import bpy
import numpy as np
import pytest

from conftest import FRAME


def _as_blender(V):
    """Vertices as Blender holds them (float32): what the CLI's imported meshes carry."""
    return np.asarray(V, np.float32).astype(np.float64)


def _near(V, point):
    return int(np.argmin(np.linalg.norm(V - point, axis=1)))


@pytest.fixture
def named_files(core, heart_files):
    """S, M, T as files, the base arguments, and one named landmark pair (mid lateral wall)."""
    paths, septal_s, septal_t, _, _ = heart_files
    (VS, FS), (VT, FT) = core.read_mesh(paths["S"]), core.read_mesh(paths["T"])
    VS, VT = _as_blender(VS), _as_blender(VT)
    i = _near(VS, (VS[:, 0].max(), 0.0, 0.5 * VS[:, 2].min()))
    j = _near(VT, (VT[:, 0].max(), 0.0, 0.5 * VT[:, 2].min()))
    args = ["transfer", "--detailed", paths["M"], "--surface", paths["S"], "--septal", septal_s,
            "--target", paths["T"], "--target-septal", septal_t, "--ventricle", "LV",
            "--voxel-size", str(FRAME["voxel_size"])]
    frames = [core.build_frame(VS, FS, "LV", tuple(int(k) for k in septal_s.split(",")), None,
                               voxel_size=FRAME["voxel_size"]),
              core.build_frame(VT, FT, "LV", tuple(int(k) for k in septal_t.split(",")), None,
                               voxel_size=FRAME["voxel_size"])]
    return args, paths, (i, j), frames


@pytest.mark.parametrize("refine", [False, True])
def test_cli_named_landmarks_and_refine_equal_the_python_call(addon, core, named_files, tmp_path,
                                                              refine, capsys):
    args, paths, (i, j), (src, tgt) = named_files
    out = tmp_path / "moved.ply"
    extra = ["--refine"] if refine else []          # a flag without a value, before an option
    code = addon.cardiomap_addon.headless.cli._command(
        [*args, *extra, "--landmark", f"wall={i}", "--target-landmark", f"wall={j}", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "named landmarks matched by name: wall" in text
    assert ("mm apart before refinement" in text) == refine
    VM = _as_blender(core.read_mesh(paths["M"])[0])
    want, flags = core.transfer(VM, src, tgt, landmarks=np.array([[i, j]]), refine=refine,
                                return_flags=True)
    result = next(ob for ob in bpy.data.objects if ob.cardiomap.result == 'TRANSFER')
    got = np.array([tuple(v.co) for v in result.data.vertices])        # 1 unit = 1 mm here
    ok = np.all(np.isfinite(want), axis=1)
    np.testing.assert_allclose(got[ok], want[ok], atol=1e-3)
    read = addon.cardiomap_addon.blender.bridge.read_point_attribute
    np.testing.assert_array_equal(read(result.data, "cardiomap_flag"), flags)
    V, _ = core.read_mesh(str(out))
    assert len(V) == len(VM)
    plain = core.transfer(VM, src, tgt, return_flags=True)[0]
    assert np.abs(want[ok] - plain[ok]).max() > 0.05     # the options changed the result
    assert bpy.context.scene.cardiomap.refine_correspondence is refine


@pytest.mark.parametrize("bad, words", [
    (["--landmark", "wall=3"], ["--landmark wall=3", "no --target-landmark", "wall=INDEX"]),
    (["--target-landmark", "wall=3"], ["--target-landmark wall=3", "no --landmark"]),
    (["--landmark", "=3", "--target-landmark", "a=1"], ["NAME=INDEX"]),
    (["--landmark", "wall=x", "--target-landmark", "wall=1"], ["NAME=INDEX"]),
    (["--landmark", "a=1", "--landmark", "a=2", "--target-landmark", "a=1"], ["a is given twice"]),
    (["--landmark", "a=999999", "--target-landmark", "a=1"], ["a=999999", "vertices (0 to"]),
    (["--refine=yes"], ["--refine"]),
])
def test_bad_named_landmarks_are_refused_before_any_work(addon, named_files, tmp_path, capsys, bad,
                                                         words):
    args = named_files[0]
    out = tmp_path / "moved.ply"
    objects = sorted(bpy.data.objects.keys())
    assert addon.cardiomap_addon.headless.cli._command([*args, *bad, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    for word in words:
        assert word in err, (word, err)
    assert not os.path.exists(out) and sorted(bpy.data.objects.keys()) == objects


def test_check_takes_the_new_options_without_any_work(addon, named_files, tmp_path):
    args, _, (i, j), _ = named_files
    headless = addon.cardiomap_addon.headless.pipeline
    parsed, counts = headless.check([*args, "--refine", "--landmark", f"a={i}", "--target-landmark",
                                     f"a={j}", "--out", str(tmp_path / "x.ply")])
    assert parsed.refine is True and parsed.landmark == [("a", i)] and parsed.target_landmark == [("a", j)]
    assert not os.path.exists(tmp_path / "x.ply")
    parsed, _ = headless.check([*args, "--out", str(tmp_path / "x.ply")])
    assert parsed.refine is False and parsed.landmark == [] and parsed.target_landmark == []
