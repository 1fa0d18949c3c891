"""Headless cut-rule options --cut valves|fraction|annulus, --cut-fraction, --cut-depth (issue 23).

On the biv-me patient's uncut LV (mitral and aortic openings, data/bivme_patient1), with landmarks
given on the uncut files: the CLI's result equals the Python calls (``core.propose_base_plane``
with the rule, ``core.cut_by_plane``, ``core.landmarks_after_cut``, ``core.build_frame``,
``core.transfer`` / ``Frame.forward``) on the same files; bad options are refused before any work.
"""

import os

import bpy
import numpy as np
import pytest

from conftest import FRAME, ROOT

DATA = ROOT / "data" / "bivme_patient1"


def _as_blender(V):
    """Vertices as Blender holds them (float32): what the CLI's imported meshes carry."""
    return np.asarray(V, np.float32).astype(np.float64)


def _septal(core, V, F, V2, F2, info):
    """Two vertices of the uncut base about 110 degrees apart around the axis, in the order the
    engine takes as (Left, Right) once they are on the cut's rim."""
    n = info.normal
    ring = np.concatenate(core.boundary_loops(F))
    e1 = np.cross(n, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    ang = np.degrees(np.arctan2((V[ring] - V[ring].mean(0)) @ e2, (V[ring] - V[ring].mean(0)) @ e1))
    i = int(ring[np.argmin(np.abs(ang))])
    j = int(ring[np.argmin(np.abs((ang - 110 + 180) % 360 - 180))])
    for pair in ((i, j), (j, i)):
        placed = core.landmarks_after_cut(V, info, V2, pair)[0]
        if not any("swapped" in str(note) for note in core.check_frame_inputs(V2, F2, placed).notes):
            return pair
    raise AssertionError("no septal order the engine takes")


@pytest.fixture
def uncut(core, tmp_path):
    """S = LV frame 000, T = LV frame 005 (both uncut), M inside S's fraction cut, as PLY files."""
    files, hearts = {}, {}
    for key, frame in (("S", "000"), ("T", "005")):
        V, F = core.read_mesh(str(DATA / f"patient1_LV_ENDOCARDIAL_{frame}.obj"))
        files[key] = str(tmp_path / f"{key}.ply")
        core.write_mesh(files[key], V, F)
        V = _as_blender(V)
        o, n = core.propose_base_plane(V, F, rule="fraction", fraction=0.7)
        V2, F2, info = core.cut_by_plane(V, F, o, n)
        hearts[key] = (V, F, _septal(core, V, F, V2, F2, info), o, n)
    V2, F2, _ = core.cut_by_plane(*hearts["S"][:2], *hearts["S"][3:])
    files["M"] = str(tmp_path / "M.ply")
    core.write_mesh(files["M"], V2.mean(0) + 0.85 * (V2 - V2.mean(0)), F2)   # inside S, a lighter M
    return files, hearts


def _base(files, hearts, verb="transfer"):
    (_, _, (i, j), _, _), (_, _, (k, m), _, _) = hearts["S"], hearts["T"]
    args = [verb, "--detailed", files["M"], "--surface", files["S"], "--septal", f"{i},{j}",
            "--ventricle", "LV", "--voxel-size", str(FRAME["voxel_size"])]
    if verb == "transfer":
        args += ["--target", files["T"], "--target-septal", f"{k},{m}"]
    return args


def _python(core, V, F, septal, named, rule, **kw):
    """The Python calls: rule plane, cut, landmarks on the cut, frame (on float32 like Blender)."""
    o, n = core.propose_base_plane(V, F, rule=rule, **kw)
    V2, F2, info = core.cut_by_plane(V, F, o, n)
    septal2, apex2, named2 = core.landmarks_after_cut(V, info, V2, septal, named=named)
    frame = core.build_frame(_as_blender(V2), F2, "LV", septal2, apex2, voxel_size=FRAME["voxel_size"])
    return frame, named2, len(V2)


def test_cli_fraction_cut_with_named_landmarks_equals_the_python_calls(addon, core, uncut, tmp_path,
                                                                      capsys):
    files, hearts = uncut
    VS, FS, septal_s = hearts["S"][:3]
    VT, FT, septal_t = hearts["T"][:3]
    a = int(np.argmin(VS @ hearts["S"][4]))            # the lowest vertex of each (near the apex)
    b = int(np.argmin(VT @ hearts["T"][4]))
    out = tmp_path / "moved.ply"
    code = addon.cardiomap_addon.cli._command(
        [*_base(files, hearts), "--cut", "fraction", "--cut-fraction", "0.7", "--landmark", f"low={a}",
         "--target-landmark", f"low={b}", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "--surface" in text and "cut (--cut fraction --cut-fraction 0.7)" in text
    assert "on the new base edge" in text and "named landmarks matched by name: low" in text
    src, named_s, n_s = _python(core, VS, FS, septal_s, {"low": a}, "fraction", fraction=0.7)
    tgt, named_t, n_t = _python(core, VT, FT, septal_t, {"low": b}, "fraction", fraction=0.7)
    S = next(ob for ob in bpy.data.objects if ob.cardiomap.role == 'SURFACE'
             and ob is not bpy.context.scene.cardiomap.target)
    T = bpy.context.scene.cardiomap.target
    assert (len(S.data.vertices), len(T.data.vertices)) == (n_s, n_t)       # the cut surfaces
    assert (S.cardiomap.septal_left, S.cardiomap.septal_right) == (src.landmarks.left, src.landmarks.right)
    assert S.cardiomap.named_landmarks[0].vertex == named_s["low"]
    VM = _as_blender(core.read_mesh(files["M"])[0])
    want, flags = core.transfer(VM, src, tgt, landmarks=np.array([[named_s["low"], named_t["low"]]]),
                                return_flags=True)
    result = next(ob for ob in bpy.data.objects if ob.cardiomap.result == 'TRANSFER')
    got = np.array([tuple(v.co) for v in result.data.vertices])
    ok = np.all(np.isfinite(want), axis=1)
    assert ok.mean() > 0.95
    np.testing.assert_allclose(got[ok], want[ok], atol=2e-3)
    read = addon.cardiomap_addon.blender.bridge.read_point_attribute
    np.testing.assert_array_equal(read(result.data, "cardiomap_flag"), flags)
    V, _, pd = core.read_mesh(str(out), return_point_data=True)
    assert len(V) == len(VM) and pd["cardiomap_flag"].dtype.kind == "i"


def test_cli_annulus_cut_equals_the_python_calls(addon, core, uncut, tmp_path, capsys):
    files, hearts = uncut
    VS, FS, septal_s = hearts["S"][:3]
    out = tmp_path / "ref.ply"
    code = addon.cardiomap_addon.cli._command(
        [*_base(files, hearts, "reference"), "--cut", "annulus", "--cut-depth", "25", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    frame, _, n = _python(core, VS, FS, septal_s, None, "annulus", depth=25.0)
    S = next(ob for ob in bpy.data.objects if ob.cardiomap.role == 'SURFACE')
    assert len(S.data.vertices) == n
    VM = _as_blender(core.read_mesh(files["M"])[0])
    want, flags = frame.forward(VM, return_flags=True)
    _, _, pd = core.read_mesh(str(out), return_point_data=True)
    got = np.column_stack([pd["cardiomap_x"], pd["cardiomap_y"], pd["cardiomap_depth"]])
    ok = flags == 0
    assert ok.mean() > 0.9
    np.testing.assert_allclose(got[ok], want[ok], atol=1e-4)
    np.testing.assert_array_equal(pd["cardiomap_flag"], flags)


@pytest.mark.parametrize("bad, words", [
    (["--cut-fraction", "0.7"], ["--cut-fraction 0.7 is the value of --cut fraction", "give --cut fraction"]),
    (["--cut", "annulus", "--cut-fraction", "0.7"], ["not of --cut annulus"]),
    (["--cut", "fraction", "--cut-depth", "20"], ["--cut-depth 20 is the value of --cut annulus"]),
    (["--cut-margin", "1"], ["--cut-margin 1 needs a --cut rule"]),
    (["--cut", "fraction", "--cut-fraction", "x"], ["--cut-fraction", "expected a number"]),
    (["--cut", "fraction", "--cut-fraction", "nan"], ["--cut-fraction nan: give a finite number"]),
    (["--cut", "sideways"], ["--cut", "invalid choice"]),
    (["--cut", "fraction", "--cut-fraction", "0.99"],
     ["--surface", "--cut fraction --cut-fraction 0.99", "crosses a valve ring", "use fraction <="]),
    (["--cut", "fraction", "--cut-fraction", "1.5"],
     ["--cut-fraction 1.5", "fraction must be a number in (0, 1)"]),
    (["--cut", "annulus", "--cut-depth", "-5"], ["--cut annulus --cut-depth -5", "depth must be"]),
    (["--cut", "valves", "--cut-margin", "500"], ["--cut-margin 500", "beyond the apex"]),
])
def test_bad_cut_options_are_refused_before_any_work(addon, uncut, tmp_path, capsys, bad, words):
    files, hearts = uncut
    out = tmp_path / "moved.ply"
    objects = sorted(bpy.data.objects.keys())
    assert addon.cardiomap_addon.cli._command([*_base(files, hearts), *bad, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    for word in words:
        assert word in err, (word, err)
    assert not os.path.exists(out) and sorted(bpy.data.objects.keys()) == objects


def test_a_named_landmark_the_cut_removes_is_refused_before_any_work(addon, core, uncut, tmp_path,
                                                                     capsys):
    files, hearts = uncut
    VS, VT = hearts["S"][0], hearts["T"][0]
    top = int(np.argmax(VS @ hearts["S"][4]))            # on a valve ring: above every cut
    low = int(np.argmin(VT @ hearts["T"][4]))
    headless = addon.cardiomap_addon.headless.pipeline
    with pytest.raises(headless.HeadlessError, match=rf"--surface .*named 'top' landmark \(vertex {top}\) "
                                                     "lies beyond the cut"):
        headless.check([*_base(files, hearts), "--cut", "fraction", "--landmark", f"top={top}",
                        "--target-landmark", f"top={low}", "--out", str(tmp_path / "x.ply")])
    assert not any(ob.type == 'MESH' for ob in bpy.data.objects)
    parsed, _ = headless.check([*_base(files, hearts), "--out", str(tmp_path / "x.ply")])
    assert parsed.cut is None and parsed.cut_fraction is None and parsed.cut_depth is None
