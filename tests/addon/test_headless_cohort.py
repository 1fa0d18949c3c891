"""``blender --command cardiomap cohort ...``: the cohort tool inside Blender (one heart at a time)."""

import csv
import os

import bpy
import pytest


def test_cohort_run_and_atlas_through_the_blender_command(addon, core, tmp_path):
    manifest = core.synthetic.write_synthetic_cohort(tmp_path / "in", 2, seed=2, edge_length=2.5,
                                                     n_strands=8, n_apical_extra=4)
    cli = addon.cardiomap_addon.headless.cli._command
    out = tmp_path / "run"
    assert cli(["cohort", "run", manifest, "--out", str(out), "--voxel-size", "2", "--quiet"]) == 0
    with open(out / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    # the same heart through the engine directly: same reference coordinates
    V, F, pd = core.read_mesh(str(out / "hearts" / "heart0000" / "reference.ply"), return_point_data=True)
    S = core.read_mesh(os.path.join(os.path.dirname(manifest), "meshes", "heart0000_S.ply"))
    M = core.read_mesh(os.path.join(os.path.dirname(manifest), "meshes", "heart0000_M.ply"))
    septal = tuple(int(i) for i in rows[0]["septal"].split(";"))
    frame = core.build_frame(*S, septal=septal, apex=int(rows[0]["apex"]),
                             settings=core.FrameSettings(voxel_size=2.0))
    assert (frame.forward(M[0][:300], return_flags=True)[0] == V[:300]).all()
    prefix = str(tmp_path / "atlas")
    assert cli(["cohort", "atlas", str(out), "--out", str(tmp_path / "a.npz"), "--blender", prefix]) == 0
    atlas = core.cohort.load_atlas(str(tmp_path / "a.npz"))
    # the atlas meshes open with Blender's own PLY importer, coloured
    for path, n_vertices in ((prefix + "_flat.ply", 4 * int(atlas.in_domain.sum())),
                             (prefix + "_volume.ply", None)):
        before = set(bpy.data.objects)
        assert bpy.ops.wm.ply_import(filepath=path) == {'FINISHED'}
        (ob,) = set(bpy.data.objects) - before
        me = ob.data
        assert me.color_attributes, f"{path}: no colour attribute"
        if n_vertices is not None:
            assert len(me.vertices) == n_vertices


def test_cohort_refuses_a_pool_inside_blender(addon, core, tmp_path, capsys):
    manifest = core.synthetic.write_synthetic_cohort(tmp_path / "in", 1, seed=2, edge_length=2.5,
                                                     n_strands=8, n_apical_extra=4)
    cli = addon.cardiomap_addon.headless.cli._command
    assert cli(["cohort", "run", manifest, "--out", str(tmp_path / "o"), "--workers", "2", "--quiet"]) == 1
    assert "one heart at a time" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli(["cohort", "nonsense"])


def test_cohort_bad_manifest_and_out_through_the_blender_command(addon, core, tmp_path, capsys):
    manifest = core.synthetic.write_synthetic_cohort(tmp_path / "in", 1, seed=2, edge_length=2.5,
                                                     n_strands=8, n_apical_extra=4)
    cli = addon.cardiomap_addon.headless.cli._command
    latin1 = tmp_path / "latin1.csv"
    latin1.write_bytes(open(manifest, "rb").read().replace(b"heart0000,", b"h\xe9art0000,", 1))
    (tmp_path / "a_file").write_text("x")
    for argv, words in ((["cohort", "run", str(latin1), "--out", str(tmp_path / "o")], "not UTF-8"),
                        (["cohort", "run", manifest, "--out", str(tmp_path / "a_file")],
                         "is a file, not a folder")):
        assert cli([*argv, "--quiet"]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    assert not (tmp_path / "o").exists() and (tmp_path / "a_file").read_text() == "x"
