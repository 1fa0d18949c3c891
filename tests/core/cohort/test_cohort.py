"""Cohort tool: manifest checks, resumable batch (kill + rerun = clean run), failures logged,
Dask LocalCluster = process pool, atlas against a brute-force count, synthetic cohort truth."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import core
from core import FrameSettings, InputError
from core.cohort import build_atlas, load_atlas, plot_atlas, read_manifest, run_cohort, write_blender_meshes
from core.synthetic import synthetic_heart, write_synthetic_cohort

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
SETTINGS = FrameSettings(voxel_size=2.0)
TINY = dict(edge_length=2.5, n_strands=12, n_apical_extra=6)
VARYING = ("timings", "frame_timings", "traceback")        # wall-clock numbers differ run to run


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    """A tiny synthetic cohort (4 LV hearts) and one clean in-process run of it."""
    d = tmp_path_factory.mktemp("cohort")
    manifest = write_synthetic_cohort(d / "in", 4, seed=5, **TINY)
    run = run_cohort(manifest, str(d / "clean"), workers=1, settings=SETTINGS, progress=False)
    return manifest, str(d / "clean"), run


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=ROOT)
    return [sys.executable, "-m", "core.cohort", *args], env


def _csv(path, drop=("time_",)):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [{k: v for k, v in r.items() if not k.startswith(drop)} for r in rows]


def _summary(path):
    with open(path) as fh:
        s = json.load(fh)
    return {k: v for k, v in s.items() if k not in VARYING}


def assert_same_outputs(a, b):
    """Two run folders hold the same results (everything but wall-clock times)."""
    assert _csv(os.path.join(a, "summary.csv")) == _csv(os.path.join(b, "summary.csv"))
    assert _csv(os.path.join(a, "failures.csv")) == _csv(os.path.join(b, "failures.csv"))
    ids = sorted(os.listdir(os.path.join(a, "hearts")))
    assert ids == sorted(os.listdir(os.path.join(b, "hearts")))
    for i in ids:
        ha, hb = os.path.join(a, "hearts", i), os.path.join(b, "hearts", i)
        assert sorted(os.listdir(ha)) == sorted(os.listdir(hb))
        sa, sb = _summary(os.path.join(ha, "summary.json")), _summary(os.path.join(hb, "summary.json"))
        sa["inputs"], sb["inputs"] = None, None
        assert sa == sb, i
        for name in ("reference.ply", "measures.csv"):
            if os.path.exists(os.path.join(ha, name)):
                with open(os.path.join(ha, name), "rb") as fa, open(os.path.join(hb, name), "rb") as fb:
                    assert fa.read() == fb.read(), (i, name)
        if os.path.exists(os.path.join(ha, "frame.npz")):
            with np.load(os.path.join(ha, "frame.npz")) as za, np.load(os.path.join(hb, "frame.npz")) as zb:
                assert za.files == zb.files
                for k in za.files:
                    if k != "meta":                          # meta holds the build's timings
                        x, y = za[k], zb[k]
                        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), (i, k)


# --- manifest ---------------------------------------------------------------------------------
def _manifest(tmp_path, rows, header="id,detailed,surface,ventricle,septal,apex"):
    (tmp_path / "M.ply").write_bytes(b"")
    (tmp_path / "S.ply").write_bytes(b"")
    p = tmp_path / "m.csv"
    p.write_text(header + "\n" + "\n".join(rows) + "\n")
    return p


@pytest.mark.parametrize("rows, header, message", [
    (["a,M.ply,S.ply,LV,1;2,"], "id,detailed,surface,ventricle,septal", "lacks the column(s) apex"),
    (["a,M.ply,S.ply,LV,1;2,", "a,M.ply,S.ply,LV,1;2,"], None, "line 3: id 'a' already used on line 2"),
    (["a,M.ply,S.ply,XV,1;2,"], None, "ventricle 'XV' must be LV or RV"),
    (["a,M.ply,S.ply,LV,1-2,"], None, "must be two vertex indices of S written 'i;j'"),
    (["a,M.ply,S.ply,LV,3;3,"], None, "names the same vertex twice"),
    (["a,M.ply,,LV,1;2,"], None, "surface is empty (S is extracted from M)"),
    (["a,missing.ply,S.ply,LV,,"], None, "does not exist"),
    (["a b,M.ply,S.ply,LV,,"], None, "it names a folder"),
    (["a,M.ply,S.ply,LV,,-4"], None, "apex -4 is negative"),
])
def test_manifest_errors_name_line_and_fix(tmp_path, rows, header, message):
    p = _manifest(tmp_path, rows, header or "id,detailed,surface,ventricle,septal,apex")
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_manifest(p)


def test_manifest_paths_relative_extra_columns_and_partner(tmp_path):
    p = _manifest(tmp_path, ["lv,M.ply,S.ply,lv,,,rv,g1", "rv,M.ply,S.ply,RV,,,lv,g1"],
                  "id,detailed,surface,ventricle,septal,apex,partner,group")
    lv, rv = read_manifest(p)
    assert lv.detailed == str(tmp_path / "M.ply") and lv.ventricle == "LV"
    assert lv.partner.id == "rv" and rv.partner.id == "lv" and lv.extra == {"group": "g1"}


# --- batch ----------------------------------------------------------------------------------
def test_clean_run_outputs(cohort):
    manifest, clean, run = cohort
    assert run.failed == [] and len(run.mapped) == 4
    s = _summary(os.path.join(clean, "hearts", "heart0001", "summary.json"))
    assert s["status"] == "ok" and s["landmarks"]["rule"] == "manifest"
    assert set(s["segments"]) == {str(k) for k in range(1, 18)}
    ref = os.path.join(clean, "hearts", "heart0001", "reference.ply")
    V, _, pd = core.read_mesh(ref, return_point_data=True)
    assert len(V) == s["counts"]["detailed_vertices"]
    assert {"cardiomap_x", "cardiomap_y", "cardiomap_depth", "cardiomap_flag", "cardiomap_segment"} <= set(pd)
    assert np.allclose(V[:, 2], pd["cardiomap_depth"])
    assert np.all(pd["cardiomap_segment"][pd["cardiomap_flag"] == 0] > 0)
    # the stored frame maps M as the run did
    MV, _ = core.read_mesh(os.path.join(os.path.dirname(manifest), "meshes", "heart0001_M.ply"))
    fr = core.load_frame(os.path.join(clean, "hearts", "heart0001", "frame.npz"))
    assert np.array_equal(fr.forward(MV[:200], return_flags=True)[0], V[:200])
    assert _csv(os.path.join(clean, "failures.csv")) == []


def test_rerun_skips_unchanged_and_remaps_changed(cohort, tmp_path):
    manifest, clean, _ = cohort
    out = str(tmp_path / "run")
    shutil.copytree(clean, out)
    again = run_cohort(manifest, out, workers=1, settings=SETTINGS, progress=False)
    assert again.mapped == [] and len(again.skipped) == 4
    # new content of one mesh (same path): only that heart is mapped again
    src = os.path.dirname(manifest)
    shutil.copytree(src, tmp_path / "in")
    V, F = core.read_mesh(tmp_path / "in" / "meshes" / "heart0002_M.ply")
    core.write_mesh(tmp_path / "in" / "meshes" / "heart0002_M.ply", V[:, [0, 1, 2]] * 0.999, F)
    changed = run_cohort(str(tmp_path / "in" / "manifest.csv"), out, workers=1, settings=SETTINGS,
                         progress=False)
    assert changed.mapped == ["heart0002"] and len(changed.skipped) == 3
    # other settings: every heart again, those up to date under the old settings too (in the
    # same folder; two of the four hearts show it at half the cost)
    two = tmp_path / "in" / "two.csv"
    two.write_text("\n".join((tmp_path / "in" / "manifest.csv").read_text().splitlines()[:3]) + "\n")
    other = run_cohort(str(two), out, workers=1, settings=SETTINGS.replace(voxel_size=2.5), progress=False)
    assert other.mapped == ["heart0000", "heart0001"] and other.skipped == []


def test_kill_mid_run_then_rerun_equals_clean_run(cohort, tmp_path):
    manifest, clean, _ = cohort
    out = str(tmp_path / "killed")
    cmd, env = _cli("run", manifest, "--out", out, "--workers", "1", "--voxel-size", "2", "--quiet")
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # kill the batch process alone (its pool worker must not outlive it)
    first = os.path.join(out, "hearts", "heart0000", "summary.json")
    t0 = time.time()
    while not os.path.exists(first) and proc.poll() is None and time.time() - t0 < 120:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    time.sleep(1.0)
    listing = sorted(os.listdir(os.path.join(out, "hearts")))
    time.sleep(3.0)
    assert sorted(os.listdir(os.path.join(out, "hearts"))) == listing, "a worker outlived the batch"
    assert os.path.exists(first), "the batch did not get to its first heart"
    assert not os.path.exists(os.path.join(out, "summary.csv")), "a killed run must not look finished"
    done = sorted(h for h in os.listdir(os.path.join(out, "hearts")) if not h.startswith("."))
    assert len(done) < 4, "the kill came too late to test anything"
    for h in done:                                       # whatever looks complete is complete
        assert os.path.exists(os.path.join(out, "hearts", h, "reference.ply"))
    stamp = os.stat(first).st_mtime_ns
    rc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert rc.returncode == 0, rc.stderr
    assert f"{len(done)} up to date" in rc.stdout
    assert os.stat(first).st_mtime_ns == stamp            # finished hearts were not redone
    assert not [h for h in os.listdir(os.path.join(out, "hearts")) if h.startswith(".")]
    assert_same_outputs(out, clean)


def test_failing_hearts_are_logged_and_the_batch_goes_on(cohort, tmp_path):
    manifest, _, _ = cohort
    src = os.path.dirname(manifest)
    (tmp_path / "broken.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n")
    def row(hid, k, surface=None, ventricle="LV", septal=""):
        return dict(id=hid, detailed=f"{src}/meshes/heart000{k}_M.ply",
                    surface=surface or f"{src}/meshes/heart000{k}_S.ply", ventricle=ventricle,
                    septal=septal, apex="")
    rows = [row("good", 0), row("unreadable", 1, surface=str(tmp_path / "broken.ply")),
            row("badseptal", 2, septal="0;999999"), row("rvalone", 3, ventricle="RV")]
    p = tmp_path / "m.csv"
    with open(p, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    cmd, env = _cli("run", str(p), "--out", str(tmp_path / "out"), "--workers", "2", "--voxel-size", "2",
                    "--quiet")
    rc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert rc.returncode == 2, rc.stdout + rc.stderr
    fails = {r["id"]: r["reason"] for r in _csv(str(tmp_path / "out" / "failures.csv"))}
    assert set(fails) == {"unreadable", "badseptal", "rvalone"}
    assert "broken.ply" in fails["unreadable"]
    assert "999999" in fails["badseptal"]
    assert "partner LV row" in fails["rvalone"]
    table = {r["id"]: r for r in _csv(str(tmp_path / "out" / "summary.csv"))}
    assert table["good"]["status"] == "ok"
    assert table["good"]["landmark_rule"] == "LV alone: septum towards world +x"
    # the +x rule is the generator's rule: the same landmarks it wrote for heart0000
    assert table["good"]["septal"] == _csv(manifest)[0]["septal"]
    assert not os.path.exists(tmp_path / "out" / "hearts" / "unreadable" / "reference.ply")


def test_local_cluster_equals_process_pool(cohort, tmp_path):
    pytest.importorskip("dask.distributed")
    manifest, clean, _ = cohort
    pool = run_cohort(manifest, str(tmp_path / "pool"), workers=2, settings=SETTINGS, progress=False)
    assert pool.executor.startswith("process pool of 2")
    dask = run_cohort(manifest, str(tmp_path / "dask"), scheduler="local:2", settings=SETTINGS,
                      progress=False)
    assert dask.executor.startswith("Dask LocalCluster of 2")
    assert_same_outputs(str(tmp_path / "pool"), str(tmp_path / "dask"))
    assert_same_outputs(str(tmp_path / "pool"), clean)


def _free_port():
    import socket
    with socket.socket() as so:
        so.bind(("127.0.0.1", 0))
        return so.getsockname()[1]


def test_remote_scheduler_address_equals_process_pool(cohort, tmp_path):
    """--scheduler tcp://...: a real Dask scheduler and worker started as their own processes
    (as on a cluster), the batch submitted to the address; outputs equal the clean run.

    The worker runs without a nanny (Dask's supervising parent process, one more interpreter
    importing distributed): the batch reaches it through the address all the same."""
    pytest.importorskip("dask.distributed")
    manifest, clean, _ = cohort
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=ROOT)
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr,
                                       "--nworkers", "1", "--nthreads", "1", "--no-nanny", "--no-dashboard"],
                                      cwd=str(tmp_path), env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        cmd, env2 = _cli("run", manifest, "--out", str(tmp_path / "remote"), "--voxel-size", "2",
                         "--scheduler", addr, "--quiet")
        rc = subprocess.run(cmd, env=env2, capture_output=True, text=True, timeout=600)
        assert rc.returncode == 0, rc.stdout + rc.stderr
        assert f"Dask scheduler {addr}" in rc.stdout
        assert_same_outputs(str(tmp_path / "remote"), clean)
    finally:
        for p in procs[::-1]:
            p.terminate()
            p.wait(timeout=30)
    with pytest.raises(InputError, match="cannot reach the Dask scheduler"):
        run_cohort(manifest, str(tmp_path / "gone"), scheduler=addr, settings=SETTINGS, progress=False)


def test_local_cluster_workers_keep_glibc_default_trimming():
    """Dask's default MALLOC_TRIM_THRESHOLD_=65536 made every large temporary an mmap/munmap
    (14x the system CPU on a cohort): our LocalCluster's workers start without it."""
    pytest.importorskip("dask.distributed")
    from core.cohort.runner import _dask_client
    client, cluster, what = _dask_client("local:1", 1)
    try:
        env = client.run(lambda: (os.environ.get("MALLOC_TRIM_THRESHOLD_"),
                                  os.environ.get("OMP_NUM_THREADS")))
        assert list(env.values()) == [(None, "1")], env
    finally:
        client.close()
        cluster.close()


def test_scheduler_errors(cohort, tmp_path):
    manifest, _, _ = cohort
    with pytest.raises(InputError, match="neither an address"):
        run_cohort(manifest, str(tmp_path / "x"), scheduler="nonsense", settings=SETTINGS, progress=False)
    with pytest.raises(InputError, match="local:N with N >= 1"):
        run_cohort(manifest, str(tmp_path / "x"), scheduler="local:zero", settings=SETTINGS, progress=False)


# --- atlas ----------------------------------------------------------------------------------
def test_atlas_counts_match_brute_force(cohort, tmp_path):
    _, clean, _ = cohort
    atlas = build_atlas(clean, bins=16)
    assert atlas.ventricle == "LV" and len(atlas.ids) == 4
    assert atlas.fraction.shape == (16, 16, len(atlas.bands) - 1)
    pts = []
    for h in atlas.ids:
        _, _, pd = core.read_mesh(os.path.join(clean, "hearts", h, "reference.ply"), return_point_data=True)
        ok = pd["cardiomap_flag"] == 0
        pts.append(np.column_stack([pd["cardiomap_x"], pd["cardiomap_y"], pd["cardiomap_depth"]])[ok])
    rng = np.random.default_rng(0)
    for i, j in zip(*np.nonzero(atlas.in_domain)):
        if rng.random() > 0.15:
            continue
        x0, x1, y0, y1 = atlas.xedges[i], atlas.xedges[i + 1], atlas.yedges[j], atlas.yedges[j + 1]
        ins = [P[(P[:, 0] >= x0) & (P[:, 0] < x1) & (P[:, 1] >= y0) & (P[:, 1] < y1)] for P in pts]
        assert atlas.fraction_any[i, j] == pytest.approx(np.mean([len(q) > 0 for q in ins]))
        ext = [q[:, 2].max() for q in ins if len(q)]
        assert atlas.n_material[i, j] == len(ext)
        if ext:
            assert atlas.depth_mean[i, j] == pytest.approx(np.mean(ext))
        for k in range(len(atlas.bands) - 1):
            band = [np.any((q[:, 2] >= atlas.bands[k]) & (q[:, 2] < atlas.bands[k + 1])) for q in ins]
            assert atlas.fraction[i, j, k] == pytest.approx(np.mean(band))
    # per-segment statistics are those of the hearts' summaries
    dens = [json.load(open(os.path.join(clean, "hearts", h, "summary.json")))["segments"]["17"]["density"]
            for h in atlas.ids]
    m = list(atlas.measures).index("density")
    assert atlas.stats[16, m, 0] == pytest.approx(np.nanmean(dens))
    path = str(tmp_path / "a.npz")
    atlas.save(path)
    back = load_atlas(path)
    assert np.array_equal(back.fraction, atlas.fraction) and back.ventricle == "LV"


def test_atlas_where_blender_meshes_and_picture(cohort, tmp_path):
    pytest.importorskip("matplotlib")
    _, clean, _ = cohort
    dense = build_atlas(clean, bins=16, where={"group": "dense"})
    assert list(dense.ids) == ["heart0001", "heart0003"]
    flat, volume = write_blender_meshes(dense, str(tmp_path / "atlas"))
    V, F, pd = core.read_mesh(flat, return_point_data=True)
    assert len(V) == 4 * dense.in_domain.sum() and np.all(V[:, 2] == 0)
    assert pd["red"].dtype == np.uint8 and "fraction_any" in pd
    V, F, pd = core.read_mesh(volume, return_point_data=True)
    assert V[:, 2].min() >= 0 and V[:, 2].max() <= 1 and pd["fraction"].min() >= 0.05
    plot_atlas(dense, str(tmp_path / "atlas.png"))
    assert os.path.getsize(tmp_path / "atlas.png") > 10000
    with pytest.raises(InputError, match="no mapped heart"):
        build_atlas(clean, where={"group": "nobody"})
    cmd, env = _cli("atlas", clean, "--out", str(tmp_path / "b.npz"), "--compare", "group=dense:sparse",
                    "--png", str(tmp_path / "b.png"))
    rc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert rc.returncode == 0, rc.stderr
    assert "apical density group=dense / group=sparse" in rc.stdout
    for name in core.cohort.load_atlas(str(tmp_path / "b.npz")).measures:   # one bull's-eye per measure
        assert os.path.getsize(tmp_path / f"b_bullseye_{name}.png") > 1000


def test_atlas_meshes_are_the_blender_plys_with_a_legend(cohort, tmp_path):
    _, clean, _ = cohort
    atlas = build_atlas(clean, bins=16)
    meshes = core.cohort.atlas_meshes(atlas)
    assert [m.name for m in meshes] == ["flat", "volume"]
    paths = write_blender_meshes(atlas, str(tmp_path / "atlas"))
    for mesh, path in zip(meshes, paths):
        V, F, pd = core.read_mesh(path, return_point_data=True)
        np.testing.assert_allclose(V, mesh.V, atol=1e-6)
        np.testing.assert_array_equal(F, mesh.F)
        assert set(pd) == set(mesh.point_data)
        for key, values in mesh.point_data.items():
            np.testing.assert_allclose(pd[key], values, atol=1e-6, equal_nan=True)
        assert mesh.legend and all(isinstance(line, str) for line in mesh.legend)
    assert any("fraction_band0" in line and "[0, 0.05)" in line for line in meshes[0].legend)
    assert "at least 0.05 of the hearts" in meshes[1].legend[0]
    assert core.cohort.atlas_title(atlas).startswith("LV atlas of 4 hearts, 16 x 16 bins")


def test_rv_atlas_bullseyes_on_the_rv_half_disk(tmp_path):
    segments = np.arange(1, 7)
    stats = np.zeros((6, 1, 7))
    stats[:, 0, 0] = np.arange(6.0)
    rv = core.cohort.Atlas(**{**{k: np.zeros(1) for k in core.cohort.Atlas.__dataclass_fields__},
                              "ventricle": "RV", "ids": np.array(["a", "b"]), "segments": segments,
                              "measures": np.array(["density"]), "stats": stats})
    (path,) = core.cohort.write_bullseyes(rv, str(tmp_path / "rv"))
    direct = str(tmp_path / "direct.png")
    core.bullseye(dict(zip(range(1, 7), np.arange(6.0))), direct, title="density: mean of 2 hearts",
                  partition=core.rv_partition())
    assert open(path, "rb").read() == open(direct, "rb").read()


def test_atlas_refuses_an_unfinished_run(tmp_path):
    os.makedirs(tmp_path / "hearts")
    with pytest.raises(InputError, match="no finished cohort run"):
        build_atlas(str(tmp_path))


# --- synthetic cohort -----------------------------------------------------------------------
def test_synthetic_heart_is_reproducible_and_dense_has_more_apical_material():
    a = synthetic_heart(3, seed=1, group="dense", **TINY)
    b = synthetic_heart(3, seed=1, group="dense", **TINY)
    assert np.array_equal(a.M[0], b.M[0]) and np.array_equal(a.S[0], b.S[0])
    sparse = synthetic_heart(3, seed=1, group="sparse", **TINY)
    assert np.array_equal(sparse.S[0], a.S[0])             # same shape, only the network differs
    assert a.truth["n_apical_extra"] == 6 and sparse.truth["n_apical_extra"] == 0
    assert a.truth["apical_vertices"] > sparse.truth["apical_vertices"]
    with pytest.raises(InputError, match="group must be one of"):
        synthetic_heart(0, group="medium")


def test_a_draw_that_would_fold_the_shape_gets_a_safe_amplitude():
    """Heart 132 of seed 0 draws 2.47 mm for waves that allow 2.41 mm: it is made at 95 % of
    the limit (and says so in its truth) instead of stopping the generator."""
    h = synthetic_heart(132, seed=0, **TINY)
    assert h.truth["shape"]["amplitude"] < 2.41
    assert core.validate_surface(*h.S).is_valid_bounding_surface


def test_write_synthetic_cohort_manifest_and_truth(cohort):
    manifest, _, _ = cohort
    rows = _csv(manifest)
    assert [r["group"] for r in rows] == ["sparse", "dense", "sparse", "dense"]
    truth = json.load(open(os.path.join(os.path.dirname(manifest), "truth.json")))
    assert set(truth["hearts"]) == {r["id"] for r in rows}
    assert [s.extra["group"] for s in read_manifest(manifest)] == [r["group"] for r in rows]


def test_partner_rows_give_automatic_landmarks_on_a_real_heart(tmp_path):
    data = os.path.join(ROOT, "data", "cobiveco_geo2")
    lv, rv = (core.read_mesh(os.path.join(data, f"heart_endo_{v}.ply")) for v in ("lv", "rv"))
    for name, S in (("lv", lv), ("rv", rv)):
        NV, NF, _ = core.synthetic.trabecular_network(*S, n_strands=6, n_papillary=0, n_false_tendons=0)
        core.write_mesh(tmp_path / f"M_{name}.ply", NV, NF)
    (tmp_path / "m.csv").write_text(
        "id,detailed,surface,ventricle,septal,apex,partner\n"
        f"lv,M_lv.ply,{data}/heart_endo_lv.ply,LV,,,rv\n"
        f"rv,M_rv.ply,{data}/heart_endo_rv.ply,RV,,,lv\n")
    run = run_cohort(str(tmp_path / "m.csv"), str(tmp_path / "out"), workers=1,
                     settings=FrameSettings(voxel_size=2.0), progress=False)
    assert run.failed == [], [s["reason"] for s in run.summaries]
    s_lv, s_rv = run.summaries
    i, j, _ = core.propose_rv_insertions(*lv, *rv)
    assert s_rv["landmarks"]["septal"] == [i, j] and "partner lv" in s_rv["landmarks"]["rule"]
    k, m, _ = core.lv_septal_from_rv(*lv, rv[0][[i, j]])
    assert s_lv["landmarks"]["septal"] == [k, m] and "partner RV rv" in s_lv["landmarks"]["rule"]
    assert set(s_rv["segments"]) == {str(k) for k in range(1, 7)}


def test_empty_surface_is_extracted_from_m_and_the_lv_alone_rule_applies(tmp_path):
    V, F = core.synthetic.lv_ellipsoid(a=20, b=18, c=40, edge_length=2.0)
    MV, MF = core.synthetic.trabeculated_ventricle(V, F, n_strands=20)
    core.write_mesh(tmp_path / "M.ply", MV, MF)
    (tmp_path / "m.csv").write_text("id,detailed,surface,ventricle,septal,apex,closing\nx,M.ply,,LV,,,4\n")
    run = run_cohort(str(tmp_path / "m.csv"), str(tmp_path / "out"), workers=1,
                     settings=FrameSettings(voxel_size=1.5), progress=False)
    assert run.failed == [], run.summaries[0]["reason"]
    s = run.summaries[0]
    assert s["notes"][0].startswith("S extracted from M at 1 mm")
    assert s["landmarks"]["rule"] == "LV alone: septum towards world +x"
    # the septal landmarks face +x: their midpoint lies on the +x side of the base
    SV = core.load_frame(os.path.join(tmp_path, "out", "hearts", "x", "frame.npz")).vertices
    mid = SV[s["landmarks"]["septal"]].mean(0)
    assert mid[0] > 0.5 * np.abs(mid[1]).max() + 5.0
    bad = tmp_path / "bad.csv"
    bad.write_text("id,detailed,surface,ventricle,septal,apex,closing\nx,M.ply,M.ply,LV,,,4\n")
    with pytest.raises(InputError, match="closing applies only when S is extracted"):
        read_manifest(bad)


# --- bad manifests and outputs through the command line: one clean line, non-zero exit --------
def test_cohort_cli_non_utf8_manifest_and_out_a_file(tmp_path, capsys):
    p = _manifest(tmp_path, ["a,M.ply,S.ply,LV,1;2,"])
    p.write_bytes(p.read_bytes().replace(b"a,M", b"\xe9a,M"))       # latin-1 'é'
    with pytest.raises(InputError, match="is not UTF-8 text .*save the manifest as CSV in UTF-8"):
        read_manifest(p)
    assert core.cohort.main(["run", str(p), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not UTF-8" in err[0], err
    assert not (tmp_path / "o").exists()                      # nothing made for a bad manifest
    good = _manifest(tmp_path, ["a,M.ply,S.ply,LV,1;2,"])
    (tmp_path / "file").write_text("x")
    for out, words in ((tmp_path / "file", "is a file, not a folder"),
                       (tmp_path / "file" / "below", "cannot create the run's folder")):
        assert core.cohort.main(["run", str(good), "--out", str(out), "--workers", "1",
                                 "--quiet"]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    assert (tmp_path / "file").read_text() == "x"


_HEADER = "id,detailed,surface,ventricle,septal,apex,partner,closing"
_GOOD_ROWS = [["lv", "M.ply", "S.ply", "LV", "1;2", "", "rv", ""],
              ["rv", "M.ply", "S.ply", "RV", "3;4", "7", "lv", ""]]
_BAD_VALUES = {   # column -> values that are never valid there
    "id": ["", "a b", "../up", "x/y", "é", "-lead", ".hidden", "a\tb"],
    "detailed": ["", "missing.ply", "sub", "M.ply/x", "sub/"],
    "surface": ["missing.ply", "sub", "S.ply/x"],
    "ventricle": ["", "XV", "L V", "LVRV", "0", "left", "ÄV"],
    "septal": ["1", "1;2;3", "a;b", "-1;2", "1.5;2", "3;3", ";", "1;", " ;4", "1,2", "1e3;2",
               "0x1;2"],
    "apex": ["x", "-3", "1.5", "nan", "1;2", "--1"],
    "partner": ["nobody", "lv lv"],
    "closing": ["0", "-1", "nan", "inf", "abc", "1;2", "-inf", "1e-400"],
}


def _bad_manifests(tmp_path, rng):
    """(name, bytes) of manifests each with at least one error the reader must name."""
    cols = _HEADER.split(",")

    def text(rows, header=_HEADER):
        return (header + "\n" + "\n".join(",".join(r) for r in rows) + "\n").encode()

    cases = []
    for col, values in _BAD_VALUES.items():
        k = cols.index(col)
        for v in values:
            for row in range(2):
                rows = [list(r) for r in _GOOD_ROWS]
                rows[row][k] = v
                if col == "partner":
                    rows[1 - row][k] = ""                       # only the bad link
                cases.append((f"{col}={v!r} row {row}", text(rows)))
    for row in range(2):                     # partner of the same ventricle, partner itself
        rows = [list(r) for r in _GOOD_ROWS]
        rows[row][3] = rows[1 - row][3]
        cases.append((f"same ventricle {row}", text(rows)))
        rows = [list(r) for r in _GOOD_ROWS]
        rows[row][6] = rows[row][0]
        cases.append((f"partner self {row}", text(rows)))
        rows = [list(r) for r in _GOOD_ROWS]
        rows[row][2], rows[row][4], rows[row][5] = "", "", "3"       # apex without a surface
        cases.append((f"apex without surface {row}", text(rows)))
        rows = [list(r) for r in _GOOD_ROWS]
        rows[row][7] = "2.0"                                         # closing with a surface
        cases.append((f"closing with surface {row}", text(rows)))
    for col in cols[:6]:                                             # a required column missing
        keep = [c for c in cols if c != col]
        rows = [[r[cols.index(c)] for c in keep] for r in _GOOD_ROWS]
        cases.append((f"no column {col}", text(rows, ",".join(keep))))
    cases.append(("duplicate id", text([_GOOD_ROWS[0], _GOOD_ROWS[0]])))
    cases += [("empty", b""), ("header only", (_HEADER + "\n").encode()), ("blank", b"\n\n  \n"),
              ("one column", b"id\nlv\n"), ("huge field", text([_GOOD_ROWS[0]]) + b"x" * 200_000),
              ("BOM twice", b"\xef\xbb\xbf\xef\xbb\xbf" + text(_GOOD_ROWS))]
    good = text(_GOOD_ROWS)
    for n in range(60):                       # bytes that are not UTF-8, at random places
        at = int(rng.integers(0, len(good)))
        junk = bytes(rng.choice([0x80, 0xbf, 0xc0, 0xc3, 0xe9, 0xf5, 0xfe, 0xff],
                                size=int(rng.integers(1, 4))))
        if junk[0] in (0xc3,):
            junk = junk[:1] + b"\x28"          # a lead byte with a bad continuation
        cases.append((f"not UTF-8 {n}", good[:at] + junk + good[at:]))
    for n in range(30):                       # NUL bytes, random binary garbage, truncations
        at = int(rng.integers(0, len(good)))
        cases.append((f"NUL {n}", good[:at] + b"\x00" + good[at:]))
    for n in range(20):
        cases.append((f"garbage {n}", bytes(rng.integers(0, 256, int(rng.integers(1, 400)),
                                                        dtype=np.uint8))))
    for n in range(70):
        rows = [list(r) for r in _GOOD_ROWS]
        k = int(rng.integers(0, len(cols)))
        col = cols[k]
        pool = _BAD_VALUES.get(col) or ["x"]
        rows[int(rng.integers(0, 2))][k] = pool[int(rng.integers(0, len(pool)))]
        if col == "partner":
            for r in rows:
                r[k] = r[k] if r[k] in _BAD_VALUES["partner"] else ""
        cases.append((f"random field {n}", text(rows)))
    return cases


def test_fuzz_bad_manifests_through_the_cohort_cli(tmp_path, capsys):
    """Generated bad manifests: exit 1 with one 'error:' line, never another exception, no run
    folder made; the good manifest they are made from is read fine (so each case is bad for its
    own mutation)."""
    rng = np.random.default_rng(19)
    (tmp_path / "M.ply").write_bytes(b"")
    (tmp_path / "S.ply").write_bytes(b"")
    (tmp_path / "sub").mkdir()
    good = tmp_path / "good.csv"
    good.write_text(_HEADER + "\n" + "\n".join(",".join(r) for r in _GOOD_ROWS) + "\n")
    assert [s.id for s in read_manifest(good)] == ["lv", "rv"]
    cases = _bad_manifests(tmp_path, rng)
    assert len(cases) >= 300
    out = tmp_path / "out"
    failures = []
    for k, (name, data) in enumerate(cases):
        p = tmp_path / f"case{k}.csv"
        p.write_bytes(data)
        try:
            code = core.cohort.main(["run", str(p), "--out", str(out), "--workers", "1", "--quiet"])
        except Exception as exc:                 # noqa: BLE001 - the point of the test
            failures.append((name, f"{type(exc).__name__}: {exc}"))
            continue
        err = capsys.readouterr().err.strip().splitlines()
        if code != 1 or len(err) != 1 or not err[0].startswith("error: "):
            failures.append((name, code, err[-3:]))
        if out.exists():
            failures.append((name, "made the run folder"))
            shutil.rmtree(out)
    assert not failures, failures[:10]


def test_atlas_cli_bad_runs_options_and_outputs(cohort, tmp_path, capsys):
    """A damaged run folder, bad options, outputs that cannot be written: exit 1, one line."""
    _, clean, _ = cohort
    (tmp_path / "a_file").write_text("x")
    damaged = {}
    for name, damage in (("latin1", lambda d: _append(os.path.join(d, "summary.csv"), b"\xe9\xff\n")),
                         ("no status", lambda d: _rewrite(os.path.join(d, "summary.csv"),
                                                          lambda t: t.replace("status", "state", 1))),
                         ("bad json", lambda d: _rewrite(_first_summary_json(d), lambda t: t[:len(t) // 2])),
                         ("no json", lambda d: os.remove(_first_summary_json(d)))):
        d = str(tmp_path / name)
        shutil.copytree(clean, d)
        damage(d)
        damaged[name] = d
    out = str(tmp_path / "atlas.npz")
    inside_file = str(tmp_path / "a_file" / "x")
    cases = [[d, "--out", out] for d in damaged.values()]
    cases += [[str(tmp_path / "nope"), "--out", out], [str(tmp_path / "a_file"), "--out", out],
              [clean, "--out", inside_file + ".npz"], [clean, "--out", str(tmp_path)],
              [clean, "--out", out, "--png", inside_file + ".png"],
              [clean, "--out", out, "--blender", inside_file],
              [clean, "--out", out, "--compare", "group"], [clean, "--out", out, "--where", "group=none"]]
    cases += [[clean, "--out", out, "--bins", b] for b in ("0", "1", "-5", "100000")]
    cases += [[clean, "--out", out, "--bands", *b] for b in (("-1", "0.5"), ("nan",), ("0.5", "0.2"),
                                                              ("0", "2"), ("0.3",))]
    for argv in cases:
        code = core.cohort.main(["atlas", *argv])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 1 and len(err) == 1 and err[0].startswith("error: "), (argv, err)
        assert not os.path.exists(out), argv                    # refused before anything is written


def _append(path, data):
    with open(path, "ab") as fh:
        fh.write(data)


def _rewrite(path, change):
    with open(path) as fh:
        text = fh.read()
    with open(path, "w") as fh:
        fh.write(change(text))


def _first_summary_json(run):
    hearts = os.path.join(run, "hearts")
    return os.path.join(hearts, sorted(os.listdir(hearts))[0], "summary.json")
