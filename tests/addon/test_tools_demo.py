"""tools/demo.py: its pipeline at --quick settings on a lighter M, so that the demo cannot rot.

The same chain as ``python tools/demo.py`` (real Cobiveco LV, biv-me target, the add-on's
operators, PLY/PNG/.blend output), with fewer tubes and strands and stamp-sized renders.
"""

import importlib.util
import os

import bpy
import numpy as np
import pytest

from conftest import ROOT

LIGHT_M = dict(n_planes=4, angle_step=60.0, n_strands=12)
PIXELS = (64, 48)


def _demo():
    spec = importlib.util.spec_from_file_location("cardiomap_demo", ROOT / "tools" / "demo.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_demo_pipeline_quick(addon, core, tmp_path):
    demo = _demo()
    lines = []
    res = demo.run_demo(tmp_path / "demo", voxel_size=demo.QUICK_VOXEL, samples=1,
                        resolution=PIXELS, detail=LIGHT_M, echo=lines.append)
    files, obs = res["files"], res["objects"]
    for key in ("S", "M", "T", "flat", "reference", "transferred", "blend", "timings",
                "source_png", "reference_png", "target_png", "composite_png"):
        assert os.path.getsize(files[key]) > 0, key
    for view in demo.VIEWS:
        assert tuple(bpy.data.images.load(files[f"{view}_png"]).size) == PIXELS
    assert tuple(bpy.data.images.load(files["composite_png"]).size) == (3 * PIXELS[0], PIXELS[1])
    assert "frame of" in res["table"] and "total" in res["table"] and len(lines) >= 8

    VM = core.read_mesh(files["M"])[0]
    VS = core.read_mesh(files["S"])[0]
    VT = core.read_mesh(files["T"])[0]
    assert len(VM) == len(obs["M"].data.vertices) > 1000
    assert not np.allclose(VS.mean(0), VT.mean(0), atol=5.0)        # a different heart
    assert all(n > 1000 for n in res["unknowns"].values())
    for key in ("reference", "transferred"):
        V, _, pd = core.read_mesh(files[key], return_point_data=True)
        assert len(V) == len(VM)
        flags = pd["cardiomap_flag"]
        assert int(np.count_nonzero(flags)) == res["flagged"][key]
        assert res["flagged"][key] < 0.05 * len(V)
    # the reference result: (x, y, depth) drawn at the reference size
    V, _, pd = core.read_mesh(files["reference"], return_point_data=True)
    xyd = np.column_stack([pd["cardiomap_x"], pd["cardiomap_y"], pd["cardiomap_depth"]])
    np.testing.assert_allclose(V, xyd * demo.REFERENCE_SIZE, atol=1e-3)
    clean = pd["cardiomap_flag"] == 0
    assert np.all((xyd[clean, 2] >= 0) & (xyd[clean, 2] <= 1))

    # the transferred result is the engine's transfer between the two frames the operators built
    cache = addon.cardiomap_addon.jobs.cache
    fS, fT = (cache.MEMORY[obs[k].cardiomap.frame_key] for k in ("S", "T"))
    moved = core.read_mesh(files["transferred"])[0]
    some = np.arange(0, len(VM), max(1, len(VM) // 300))
    direct, flags = core.transfer(VM[some], fS, fT, return_flags=True)
    np.testing.assert_array_equal(flags, core.read_mesh(files["transferred"], return_point_data=True)
                                  [2]["cardiomap_flag"][some])
    ok = np.all(np.isfinite(direct), axis=1)
    assert ok.mean() > 0.95
    np.testing.assert_allclose(moved[some][ok], direct[ok], atol=1e-3)
    lo, hi = VT.min(0) - 1.0, VT.max(0) + 1.0
    assert np.all((moved[some][ok] >= lo) & (moved[some][ok] <= hi))


def test_demo_options():
    demo = _demo()
    assert demo.parse_args([]).voxel_size == demo.DEFAULT_VOXEL
    assert demo.parse_args(["--quick"]).voxel_size == demo.QUICK_VOXEL
    assert demo.parse_args(["--quick", "--voxel-size", "0.8"]).voxel_size == 0.8
    assert demo.parse_args(["--resolution", "320x240"]).resolution == (320, 240)
    for bad in (["--resolution", "big"], ["--voxel-size", "-1"], ["--samples", "0"]):
        with pytest.raises(SystemExit):
            demo.parse_args(bad)
