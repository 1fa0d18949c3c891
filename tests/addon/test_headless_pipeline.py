"""Headless use: the CLI command's pipeline in-process and examples/transfer_headless.py."""

import os
import subprocess
import sys

import bpy
import numpy as np
import pytest

from conftest import FRAME, ROOT


@pytest.fixture
def mesh_files(heart_files):
    """S, M, T as PLY files in mm, and the landmark arguments."""
    paths, septal_s, septal_t, _, n_m = heart_files
    args = ["--detailed", paths["M"], "--surface", paths["S"], "--septal", septal_s,
            "--target", paths["T"], "--target-septal", septal_t, "--ventricle", "LV",
            "--voxel-size", str(FRAME["voxel_size"])]
    return args, paths, n_m


def test_cli_pipeline_writes_mesh_blend_and_png(addon, core, mesh_files, tmp_path, capsys):
    args, paths, n_m = mesh_files
    out, blend, png = tmp_path / "out" / "moved.ply", tmp_path / "out" / "s.blend", tmp_path / "r.png"
    code = addon.cardiomap_addon.headless.cli._command(
        ["transfer", *args, "--out", str(out), "--blend", str(blend), "--render", str(png),
         "--samples", "2", "--resolution", "96x72"])
    assert code == 0
    assert "mapped as an LV (unit disk, --ventricle)" in capsys.readouterr().out
    assert sorted(os.listdir(tmp_path / "out")) == ["moved.ply", "s.blend"]   # no partial files
    result = next(ob for ob in bpy.data.objects if ob.cardiomap.result == 'TRANSFER')
    V, F, pd = core.read_mesh(str(out), return_point_data=True)
    assert len(V) == n_m
    got = np.array([tuple(v.co) for v in result.data.vertices])
    np.testing.assert_allclose(V, got, atol=1e-4)                     # units: 1 unit = 1 mm
    for name in ("cardiomap_x", "cardiomap_y", "cardiomap_depth", "cardiomap_flag"):
        assert name in pd and len(pd[name]) == n_m, (name, sorted(pd))
    assert pd["cardiomap_flag"].dtype.kind == "i"                    # an int property, not float
    assert os.path.getsize(blend) > 0 and os.path.getsize(png) > 0
    image = bpy.data.images.load(str(png))
    assert image.size[:] == (96, 72)
    pixels = np.empty(len(image.pixels), dtype=np.float32)
    image.pixels.foreach_get(pixels)
    rgb = pixels.reshape(-1, 4)[:, :3]
    assert rgb.std(axis=0).max() > 0.02          # the camera sees the result, not just the world


def test_cli_rejects_bad_arguments(addon, mesh_files, tmp_path, capsys):
    args, paths, _ = mesh_files
    assert addon.cardiomap_addon.headless.cli._command([*args, "--out", str(tmp_path / "x.stl")]) == 1
    assert "use .ply" in capsys.readouterr().err
    assert addon.cardiomap_addon.headless.cli._command(["transfer", "--surface", paths["S"]]) == 1
    err = capsys.readouterr().err
    assert "required" in err and len(err.strip().splitlines()) == 1


def test_example_script_with_the_bpy_wheel(installed, mesh_files, tmp_path):
    args, _, n_m = mesh_files
    out = tmp_path / "example.ply"
    env = dict(os.environ)       # same user dir: the installed zip and its frame cache
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "transfer_headless.py"), "--",
                           *args, "--out", str(out)], env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "cardiomap: done" in proc.stdout
    assert out.is_file()
