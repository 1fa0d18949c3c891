"""The headless CLI refuses bad arguments and bad files before any work: one line, exit 1,
nothing written, no traceback; a fuzz of generated argument vectors through its checks (no
Blender job); a saved .blend holds no factory objects."""

import os
import subprocess
import sys

import bpy
import numpy as np
import pytest

from conftest import (
    ROOT,
)


@pytest.fixture
def cli(addon, core, heart_files, tmp_path):
    """(headless module, valid argv by verb, paths incl. corrupt files, out folder)."""
    paths, septal_s, septal_t, _, _ = heart_files
    V, F = core.read_mesh(paths["S"])
    bad = {}
    data = open(paths["S"], "rb").read()
    bad["huge"] = data.replace(b"element vertex %d" % len(V), b"element vertex 4000000000")
    bad["truncated"] = data[:len(data) // 2]
    bad["empty"] = b""
    bad["not ply"] = b"solid nothing\n" + os.urandom(200)
    bad["header only"] = data[:data.index(b"end_header") + 11]
    bad["bad count"] = data.replace(b"element face %d" % len(F), b"element face -3")
    F_bad = F.copy()
    F_bad[7, 2] = len(V) + 40                               # one face index beyond the vertices
    files = {}
    for name, blob in bad.items():
        files[name] = str(tmp_path / f"bad_{name.replace(' ', '_')}.ply")
        with open(files[name], "wb") as fh:
            fh.write(blob)
    files["bad index"] = str(tmp_path / "bad_index.ply")
    _write_ply_raw(files["bad index"], V, F_bad)
    files["bad index obj"] = str(tmp_path / "bad_index.obj")
    with open(files["bad index obj"], "w") as fh:
        fh.writelines(f"v {x} {y} {z}\n" for x, y, z in V)
        fh.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F_bad)
    F_deg = F.copy()
    F_deg[5] = (F_deg[5, 0], F_deg[5, 0], F_deg[5, 1])      # the engine reads it, Blender drops it
    files["degenerate"] = str(tmp_path / "degenerate.ply")
    core.write_mesh(files["degenerate"], V, F_deg)
    files["stl truncated"] = str(tmp_path / "bad.stl")
    core.write_mesh(files["stl truncated"], V, F)
    with open(files["stl truncated"], "r+b") as fh:
        fh.truncate(300)
    files["huge stl"] = str(tmp_path / "huge.stl")          # a binary STL declaring 4e9 triangles
    core.write_mesh(files["huge stl"], V, F)
    with open(files["huge stl"], "r+b") as fh:
        fh.seek(80)
        fh.write((4_000_000_000).to_bytes(4, "little"))
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "a_dir.ply").mkdir()
    files.update(paths, a_file=str(tmp_path / "a_file"), a_dir=str(tmp_path / "a_dir.ply"))
    out = tmp_path / "out"
    common = ["--ventricle", "LV", "--voxel-size", "1.0"]
    argv = {
        "transfer": ["transfer", "--detailed", paths["M"], "--surface", paths["S"], "--septal",
                     septal_s, "--target", paths["T"], "--target-septal", septal_t, *common,
                     "--out", str(out / "moved.ply")],
        "reference": ["reference", "--detailed", paths["M"], "--surface", paths["S"], "--septal",
                      septal_s, *common, "--out", str(out / "ref.ply")],
        "hemisphere": ["hemisphere", "--detailed", paths["M"], "--surface", paths["S"],
                       "--septal", septal_s, *common, "--out", str(out / "hemi.obj")],
        "flatten": ["flatten", "--surface", paths["S"], "--septal", septal_s, *common,
                    "--out", str(out / "flat.ply")],
    }
    return addon.cardiomap_addon.headless.pipeline, argv, files, out


def _write_ply_raw(path, V, F):
    """An ASCII PLY written here (any indices, no checks)."""
    with open(path, "w") as fh:
        fh.write(f"ply\nformat ascii 1.0\nelement vertex {len(V)}\nproperty double x\n"
                 f"property double y\nproperty double z\nelement face {len(F)}\n"
                 "property list uchar int vertex_indices\nend_header\n")
        fh.writelines(f"{x!r} {y!r} {z!r}\n" for x, y, z in V)
        fh.writelines(f"3 {a} {b} {c}\n" for a, b, c in F)


def _set(argv, option, value):
    """``argv`` with ``option``'s value replaced (or the option added)."""
    argv = list(argv)
    if option in argv:
        argv[argv.index(option) + 1] = value
    else:
        argv += [option, value]
    return argv


def _drop(argv, option):
    argv = list(argv)
    k = argv.index(option)
    return argv[:k] + argv[k + 2:]


def _refused(headless, core, argv):
    """The error ``headless.check`` raises for ``argv`` (a project error class, one line)."""
    try:
        headless.check(argv)
    except (headless.HeadlessError, core.CardioMapError) as exc:
        text = str(exc)
        assert text and "\n" not in text, (argv, text)
        return text
    return None


def _bad_values(files, tmp_path):
    corrupt = [files[k] for k in ("huge", "truncated", "empty", "not ply", "header only",
                                  "bad count", "bad index", "bad index obj", "stl truncated",
                                  "huge stl")]
    mesh = [str(tmp_path / "missing.ply"), str(tmp_path / "x.txt"), files["a_dir"], "", "-",
            files["a_file"], *corrupt]
    pair = ["1", "1,2,3", "a,b", "-1,2", "1.5,2", "", ",", "2208.5,3", "1;2", "nan,1", "1,-0x2",
            "99999999999,1", "2,4294967296", f"{2**31},0"]
    index = ["-1", "x", "1.5", "", "1e3", "--", "99999999999", str(2**63), str(2**31)]
    proc = "/proc/cardiomap/x"
    return {
        "--detailed": mesh, "--surface": mesh, "--target": mesh,
        "--septal": pair, "--target-septal": pair, "--apex": index, "--target-apex": index,
        "--ventricle": ["lv", "XV", "", "LVRV", "RV LV"],
        "--voxel-size": ["0", "-1", "nan", "inf", "-inf", "abc", "", "1e-400", "0x1", "-0", "1e308"],
        "--reference-size": ["0", "-5", "nan", "inf", "x", "", "1e39"],
        "--out": [str(tmp_path / "o.stl"), str(tmp_path / "o.txt"), str(tmp_path / "o"),
                  files["a_dir"], os.path.join(files["a_file"], "o.ply"), proc + ".ply",
                  files["S"], files["M"], ""],
        "--blend": [str(tmp_path / "s.ply"), str(tmp_path / "dir.blend"),
                    os.path.join(files["a_file"], "s.blend"), proc + ".blend", "/sys/s.blend"],
        "--render": [str(tmp_path / "r.jpg"), os.path.join(files["a_file"], "r.png"),
                     proc + ".png", "/sys/r.png", ""],
        "--samples": ["0", "-3", "x", "1.5", "", str(2**24 + 1), str(10**12)],
        "--resolution": ["0x0", "1x1", "100000x10", "axb", "640", "640x", "-4x4", "64x0"],
    }


def test_fuzz_bad_argument_vectors(cli, core, tmp_path, capsys):
    """Generated argument vectors, each with a known defect, through the checks the CLI runs
    before any work (``headless.check``): every one refused with the project's error, on one
    line naming the option; the valid vectors they are made from pass."""
    headless, argv, files, out = cli
    (tmp_path / "dir.blend").mkdir()
    rng = np.random.default_rng(21)
    for verb, good in argv.items():                      # the bases are valid ...
        assert _refused(headless, core, good) is None, verb
        args, counts = headless.check(good)
        assert args.verb == verb and len(counts) == (3 if verb == "transfer" else
                                                     1 if verb == "flatten" else 2)
        pairs = [good[k:k + 2] for k in range(1, len(good), 2)]       # ... in any order, a=b
        order = rng.permutation(len(pairs))
        shuffled = [verb] + [t for k in order for t in pairs[k]]
        assert _refused(headless, core, shuffled) is None
        assert _refused(headless, core, [verb] + [f"{o}={v}" for o, v in pairs]) is None
    assert _refused(headless, core, argv["transfer"][1:]) is None   # transfer is the default verb
    cases = []
    for option, values in _bad_values(files, tmp_path).items():
        for verb, good in argv.items():
            if option in ("--target", "--target-septal", "--target-apex") and verb != "transfer":
                continue
            if option == "--detailed" and verb == "flatten":
                continue
            if verb != "transfer" and rng.random() < 0.6:      # every value on transfer, some else
                continue
            for v in values:
                cases.append((f"{verb} {option} {v!r}", _set(good, option, v), option))
    for verb, good in argv.items():                       # each required option left out
        for option in ("--detailed", "--surface", "--septal", "--target", "--target-septal",
                       "--ventricle", "--out"):
            if option in good:
                cases.append((f"{verb} without {option}", _drop(good, option), option))
    unknown = ["--voxel", "--vox", "--outt", "--foo", "-x", "--septal-left", "--Surface",
               "--voxel_size", "--target-apex-auto", "---out", "--blend-file"]
    for name in unknown:
        for verb, good in argv.items():
            cases.append((f"{verb} {name}", good + [name, "1"], name))
            cases.append((f"{verb} {name}, out missing", _drop(good, "--out") + [name], name))
    for verb in ("reference", "hemisphere", "flatten"):    # transfer's options on other verbs
        cases.append((f"{verb} --target", argv[verb] + ["--target", files["T"]], "--target"))
    cases.append(("flatten --detailed", argv["flatten"] + ["--detailed", files["M"]], "--detailed"))
    cases += [("stray word", argv["transfer"] + ["extra"], "extra"),
              ("verb twice", ["transfer"] + argv["transfer"], "transfer"),
              ("misspelt verb", ["transfre"] + argv["transfer"][1:], "transfre"),
              ("nothing", [], "required"),
              ("out = input", _set(argv["flatten"], "--out", files["S"]), "--out")]
    vocab = (["--detailed", "--surface", "--septal", "--apex", "--target", "--target-septal",
              "--ventricle", "--voxel-size", "--out", "--blend", "--samples", "--resolution",
              "LV", "RV", "1,2", "0", "-1", "nan", "x", files["S"], files["huge"],
              str(out / "r.ply"), "=", "--", "transfer", "flatten"])
    for n in range(60):                                   # token soup: refused, never a crash
        soup = [vocab[int(i)] for i in rng.integers(0, len(vocab), int(rng.integers(0, 12)))]
        cases.append((f"soup {n}: {soup}", soup, None))
    assert len(cases) >= 300, len(cases)
    print(f"{len(cases)} generated argument vectors")
    failures = []
    for name, bad, word in cases:
        try:
            text = _refused(headless, core, bad)
        except Exception as exc:                          # noqa: BLE001 - the point of the test
            failures.append((name, f"{type(exc).__name__}: {exc}"))
            continue
        if text is None:
            failures.append((name, "accepted"))
        elif word is not None and word not in text:
            failures.append((name, f"does not name {word}: {text}"))
    assert not failures, (len(failures), failures[:12])
    assert not out.exists()                               # the checks write nothing
    for name, bad, _ in cases[::15]:                      # the same through the whole CLI
        code = headless.main(bad)
        captured = capsys.readouterr()
        err = captured.err.strip().splitlines()
        if code != 1 or len(err) != 1 or "Traceback" in captured.out + captured.err:
            failures.append((name, code, err[-3:]))
    assert not failures, failures[:12]
    assert not out.exists()


def test_argument_messages_name_the_problem(cli, core):
    headless, argv, _, _ = cli
    good = argv["transfer"]
    for value in ("0", "-1"):                              # was silently 0.5 mm
        text = _refused(headless, core, _set(good, "--voxel-size", value))
        assert text.startswith(f"--voxel-size {value}") and "positive" in text, text
    text = _refused(headless, core, _drop(good, "--surface") + ["--voxl-size", "1"])
    assert text.startswith("unknown option --voxl-size") and "did you mean --voxel-size" in text
    text = _refused(headless, core, _set(good, "--septal", "2208.5,3"))
    assert "--septal" in text and "2208.5" in text
    for option, value in (("--septal", "99999999999,1"), ("--target-apex", "4294967296")):
        text = _refused(headless, core, _set(good, option, value))    # beyond Blender's int32
        assert option in text and "beyond any mesh Blender holds" in text, text
        assert headless.main(_set(good, option, value)) == 1


def test_bad_mesh_files_stop_before_blender_imports_them(cli, core, capsys):
    """A face index beyond the vertices (PLY, OBJ), a header declaring 4e9 vertices, a face
    Blender's importer would drop: exit 1, one line, before any frame, nothing written."""
    headless, argv, files, out = cli
    cases = [("--surface", files["bad index"], "face index"),
             ("--detailed", files["bad index obj"], "face index"),
             ("--target", files["huge"], "4000000000"),
             ("--detailed", files["huge stl"], "4000000000"),
             ("--surface", files["degenerate"], "Blender's importer made")]
    for option, path, words in cases:
        before = set(bpy.data.objects)
        code = headless.main(_set(argv["transfer"], option, path))
        captured = capsys.readouterr()
        err = captured.err.strip().splitlines()
        assert code == 1 and len(err) == 1, (option, captured)
        assert option in err[0] and words in err[0], err[0]
        assert "Traceback" not in captured.out + captured.err
        assert "frame of" not in captured.out
        assert not out.exists()
        if words != "Blender's importer made":
            assert set(bpy.data.objects) == before        # never handed to Blender's importer


def test_unwritable_outputs_are_found_before_any_work(cli, capsys, tmp_path):
    headless, argv, files, out = cli
    for option, path in (("--out", os.path.join(files["a_file"], "moved.ply")),
                         ("--blend", "/proc/cardiomap/scene.blend"),
                         ("--render", "/sys/cardiomap.png"),
                         ("--out", files["a_dir"])):
        code = headless.main(_set(argv["transfer"], option, path))
        captured = capsys.readouterr()
        err = captured.err.strip().splitlines()
        assert code == 1 and len(err) == 1 and err[0].count(option) == 1, captured
        assert "imported" not in captured.out and "frame of" not in captured.out
    assert not out.exists() and open(files["a_file"]).read() == "x"


def test_outputs_appear_together_or_not_at_all(cli, tmp_path):
    headless = cli[0]
    outputs = headless._Outputs()
    finals = [tmp_path / "new" / "deeper" / "a.ply", tmp_path / "new" / "b.png"]
    staged = [outputs.staged(str(p)) for p in finals]
    with open(staged[0], "w") as fh:                       # one written, then the run fails
        fh.write("half")
    outputs.discard()
    assert not (tmp_path / "new").exists()                 # no file, no folder left
    outputs = headless._Outputs()
    staged = [outputs.staged(str(p)) for p in finals]
    for p in staged:
        with open(p, "w") as fh:
            fh.write("done")
    assert not any(p.exists() for p in finals)
    outputs.commit()
    outputs.discard()
    assert all(p.read_text() == "done" for p in finals)
    assert sorted(os.listdir(tmp_path / "new")) == ["b.png", "deeper"]


def test_bad_runs_of_the_example_script_exit_1_with_one_line(installed, cli, tmp_path):
    """Real processes: the 4e9-vertex header (which killed the process inside Blender's PLY
    importer, exit 134), --voxel-size 0, an unknown option with a required one missing."""
    _, argv, files, out = cli
    script = [sys.executable, str(ROOT / "examples" / "transfer_headless.py"), "--"]
    for bad, words in ((_set(argv["transfer"], "--surface", files["huge"]), "4000000000"),
                       (_set(argv["transfer"], "--voxel-size", "0"), "--voxel-size 0"),
                       (_drop(argv["flatten"], "--out") + ["--bogus"], "unknown option --bogus")):
        proc = subprocess.run(script + bad, capture_output=True, text=True, timeout=300)
        errors = [line for line in proc.stderr.splitlines() if "error:" in line]
        assert proc.returncode == 1, (proc.returncode, proc.stderr[-2000:])
        assert len(errors) == 1 and words in errors[0], proc.stderr
        assert "Traceback" not in proc.stdout + proc.stderr
    assert not out.exists()


def test_valid_polygon_files_are_not_refused(cli, core, tmp_path):
    """Quads, an n-gon, negative and v/vt/vn OBJ indices, an ASCII PLY with an extra property,
    an ASCII STL: the engine's counts equal the triangles Blender makes, so they import."""
    headless = cli[0]
    obj = tmp_path / "q.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nv 1 1 0\nv 2 1 0\nv 1.5 1.8 0\n"
                   "vt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 5/1/1 4/1/1\nf 2//1 3//1 6//1 5//1\n"
                   "f 4 5 7\nf -3 -2 -1\no second\nf 5 6 7 4\n")
    ply = tmp_path / "q.ply"
    ply.write_text("ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
                   "property float z\nproperty float quality\nelement face 2\n"
                   "property list uchar int vertex_indices\nend_header\n0 0 0 1\n1 0 0 1\n"
                   "1 1 0 1\n0 1 0 1\n2 0.5 0 1\n4 0 1 2 3\n3 1 4 2\n")
    V, F = core.synthetic.lv_ellipsoid(12.0, 11.0, 25.0, 5.0, 1.5)
    stl = tmp_path / "a.stl"
    stl.write_text("solid a\n" + "".join(
        "facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {x!r} {y!r} {z!r}\n"
                                                     for x, y, z in V[f]) + "endloop\nendfacet\n"
        for f in F) + "endsolid a\n")
    for path, n_v, n_tri in ((obj, 7, 8), (ply, 5, 3), (stl, len(V), len(F))):
        assert headless.read_checked(str(path)) == (n_v, n_tri)
        ob = headless.import_mesh(str(path))
        assert len(ob.data.vertices) == n_v, path


# --- headless: clean errors, inputs checked first, render, no factory objects ----------------
@pytest.fixture
def headless_files(heart_files):
    paths, septal_s, septal_t, n_s, _ = heart_files
    args = dict(detailed=paths["M"], surface=paths["S"], septal=septal_s, target=paths["T"],
                target_septal=septal_t)
    return args, paths, n_s


def _argv(args, out, **changes):
    a = dict(args, **changes)
    return ["transfer", "--detailed", a["detailed"], "--surface", a["surface"],
            "--septal", a["septal"], "--target", a["target"], "--target-septal",
            a["target_septal"], "--ventricle", "LV", "--voxel-size", "1.0", "--out", str(out)]


def test_headless_bad_inputs_one_line_no_traceback(addon, headless_files, tmp_path, capsys):
    args, paths, n_s = headless_files
    t_left = args["target_septal"].split(",")[0]
    main = addon.cardiomap_addon.headless.pipeline.main
    out = tmp_path / "moved.ply"
    cases = {
        "vertices": dict(septal=f"{n_s + 5},1"),                   # index beyond the mesh
        "same boundary vertex": dict(target_septal=f"{t_left},{t_left}"),   # the same index twice
        "boundary": dict(target=paths["closed"]),                   # an uncut target
        "no such file": dict(detailed=str(tmp_path / "missing.ply")),
    }
    for words, change in cases.items():
        code = main(_argv(args, out, **change))
        captured = capsys.readouterr()
        err = captured.err.strip().splitlines()
        assert code == 1 and len(err) == 1 and words in err[0], (words, captured)
        assert "Traceback" not in captured.out + captured.err
        assert "frame of" not in captured.out          # checked before any heavy work
        assert not out.exists()


def test_headless_script_errors_and_blend_without_factory_objects(installed, headless_files,
                                                                tmp_path):
    args, paths, _ = headless_files
    script = [sys.executable, str(ROOT / "examples" / "transfer_headless.py"), "--"]
    bad = subprocess.run(script + _argv(args, tmp_path / "x.ply", target=paths["closed"]),
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0
    assert "Traceback" not in bad.stdout + bad.stderr
    errors = [line for line in bad.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1 and "--target" in errors[0], bad.stderr
    blend, png = tmp_path / "scene.blend", tmp_path / "scene.png"
    good = subprocess.run(script + _argv(args, tmp_path / "moved.ply") +
                          ["--blend", str(blend), "--render", str(png), "--samples", "1",
                           "--resolution", "64x48"], capture_output=True, text=True, timeout=600)
    assert good.returncode == 0, good.stdout + good.stderr
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    names = set(bpy.data.objects.keys())
    assert not names & {"Cube", "Light", "Camera"}, names
    moved = next(ob for ob in bpy.data.objects if ob.cardiomap.result == 'TRANSFER')
    target = bpy.data.objects["T"]
    assert moved.name in bpy.data.objects and png.is_file()
    slot = target.material_slots[0]                        # the target drawn translucent
    assert slot.link == 'OBJECT' and slot.material.diffuse_color[3] < 0.5
    assert not target.hide_render and not moved.hide_render
