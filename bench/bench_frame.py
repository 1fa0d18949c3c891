"""Benchmarks of the frame: accuracy, round trip, speed, voxel sweep.

    python bench/bench_frame.py            # everything (several minutes on 2 cores)
    python bench/bench_frame.py --quick    # 1 mm, fewer points (a minute)
    python bench/bench_frame.py --only speed             # issue 9's table (+ a 0.3 mm build)
    python bench/bench_frame.py --only speed --fine-voxel 0      # without the 0.3 mm build
    python bench/bench_frame.py --only sweep --voxels 1.2 0.5
    python bench/bench_frame.py --only flat --rounds 3        # cost per point, 10 k vs 1 M points

The speed table: forward, inverse and transfer of the same n interior points of the real LV
(0.5 mm frame) in one process, best of ``--repeat`` runs, wall and process CPU seconds (the
machine may be shared: CPU time is the steadier number), then one profiled run per step whose
top functions (by CPU time) are listed; the fine build runs in its own process (peak memory).

Tables are printed as Markdown.  Each voxel size of the sweep runs in its own process, so its
peak memory (max RSS) is its own.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

import core
from core import synthetic

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

LV_PATH = os.path.join(ROOT, "data", "cobiveco_geo2", "heart_endo_lv.ply")
LV_SEPTAL = (717, 4468)        # Cobiveco geo2 LV: ends of the boundary stretch facing the RV


def table(rows, cols):
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(str(r[c]) for c in cols) + " |")
    print()


def interior_points(fr, n, seed=0, clearance=0.0):
    """n uniform random points inside the frame's domain (between S, the base and H)."""
    rng = np.random.default_rng(seed)
    V = fr.vertices
    out = []
    while sum(len(o) for o in out) < n:
        P = rng.uniform(V.min(0), V.max(0), (4 * n, 3))
        X = fr.base.to_local(P)
        ok = (X[:, 2] < 0) & (np.linalg.norm(X, axis=1) > fr.hemisphere_radius + clearance)
        ok[ok] = core.points_inside_closed(fr._closed, X[ok])
        out.append(P[ok])
    return np.concatenate(out)[:n]


def target_frame(h):
    """A second, different heart: the biv-me patient LV (frame 000) cut below its valves, septal
    landmarks from its RV (as in tools/demo.py)."""
    base = os.path.join(ROOT, "data", "bivme_patient1")
    V, F = core.read_mesh(os.path.join(base, "patient1_LV_ENDOCARDIAL_000.obj"))[:2]
    V, F, _ = core.cut_by_plane(V, F, *core.propose_base_plane(V, F))
    VR, FR = core.read_mesh(os.path.join(base, "patient1_RV_ENDOCARDIAL_000.obj"))[:2]
    VR, FR, _ = core.repair_surface(VR, FR, steps=("merge_duplicate_vertices", "make_winding_consistent"))
    VR, FR, _ = core.cut_by_plane(VR, FR, *core.propose_base_plane(VR, FR))
    i, j, _ = core.propose_rv_insertions(V, F, VR, FR)
    left, right, _ = core.lv_septal_from_rv(V, F, VR[[i, j]])
    return core.build_frame(V, F, "LV", (left, right), voxel_size=h)


def _best(fn, repeat):
    """(result, best wall s, CPU s of that run) over ``repeat`` runs."""
    best = None
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        w, cpu = time.perf_counter() - t, time.process_time() - c
        if best is None or w < best[1]:
            best = (out, w, cpu)
    return best


def _profile_summary(fn, top=5):
    """Top functions of one run by own CPU time: 'name s (share)' strings."""
    import cProfile
    import pstats
    pr = cProfile.Profile(time.process_time)
    threads = os.environ.get("CARDIOMAP_THREADS")
    os.environ["CARDIOMAP_THREADS"] = "1"       # one thread: the profile sees the functions
    try:
        pr.enable()
        fn()
        pr.disable()
    finally:
        if threads is None:
            del os.environ["CARDIOMAP_THREADS"]
        else:
            os.environ["CARDIOMAP_THREADS"] = threads
    st = pstats.Stats(pr)
    total = max(st.total_tt, 1e-9)
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:top]
    out = []
    for (path, _line, name), (_, _, tt, _, _) in rows:
        if path == "~":           # a builtin: its last dotted name (map_coordinates runs in C's
            where = name.strip("<>").split(" ")[-1].split(".")[-1]         # geometric_transform)
            where = where.replace("geometric_transform", "map_coordinates")
        else:
            where = f"{os.path.basename(path)}:{name}"
        out.append(f"{where} {tt:.2f} s ({100 * tt / total:.0f} %)")
    return total, out


def fine_build(h):
    """Build at voxel size h in this process -> dict (run it in a child: peak memory is its own)."""
    V, F = core.read_mesh(LV_PATH)
    t, c = time.perf_counter(), time.process_time()
    fr = core.build_frame(V, F, "LV", LV_SEPTAL, voxel_size=h)
    w, cpu = time.perf_counter() - t, time.process_time() - c
    f = fr.report.field
    return dict(wall=w, cpu=cpu, unknowns=f["unknowns"], estimate=f["memory_estimate"],
                timings={k: round(v, 2) for k, v in fr.report.timings.items()})


def speed_table(h, n, fine, repeat):
    """Issue 9's table: forward / inverse / transfer of n points (one process), a build at
    ``fine`` mm (own process, peak memory) and its memory per unknown."""
    V, F = core.read_mesh(LV_PATH)
    fr = core.build_frame(V, F, "LV", LV_SEPTAL, voxel_size=h)
    tgt = target_frame(h)
    P = interior_points(fr, n, 0)
    coords = fr.forward(P, return_flags=True)[0]
    steps = [("forward", lambda: fr.forward(P, return_flags=True), 3.0),
             ("inverse", lambda: fr.inverse(coords, return_flags=True), 3.0),
             ("transfer", lambda: core.transfer(P, fr, tgt, return_flags=True), 6.0)]
    rows, profiles = [], []
    for name, fn, goal in steps:
        _, w, cpu = _best(fn, repeat)
        rows.append({"step": f"{name}, {n // 1000} k interior points ({h:g} mm frame)", "wall s": f"{w:.2f}",
                     "cpu s": f"{cpu:.2f}", "goal": f"<= {goal:g} s"})
        profiles.append((name,) + _profile_summary(fn))
    B = fr.inverse(coords)
    err = np.linalg.norm(B - P, axis=1) * 1000.0
    if fine:
        res, peak = in_child(f"b.fine_build({fine})")
        if "error" not in res:
            u = res["unknowns"]
            rows.append({"step": f"build at {fine:g} mm, Cobiveco LV ({u / 1e6:.1f} M unknowns)",
                         "wall s": f"{res['wall']:.1f}", "cpu s": f"{res['cpu']:.1f}",
                         "goal": "<= 20 s, <= 3 GB", "peak": f"{peak / 2**30:.2f} GiB"})
            rows.append({"step": f"memory per unknown at {fine:g} mm", "goal": "<= 300 B",
                         "peak": f"{peak / u:.0f} B (guard estimate {res['estimate'] / u:.0f} B)"})
            stages = [f"{k} {v} s" for k, v in res["timings"].items()]
            profiles.append((f"build {fine:g} mm, wall time per stage", res["cpu"], stages))
        else:
            rows.append({"step": f"build at {fine:g} mm", "wall s": res["error"]})
    cols = ["step", "wall s", "cpu s", "goal", "peak"]
    table([{c: r.get(c, "") for c in cols} for r in rows], cols)
    print(f"round trip of the {n} points: mean {err.mean():.4f} um, max {err.max():.2f} um\n")
    print("Profile per step (one run each in one thread, top functions by own CPU time):\n")
    for name, total, lines in profiles:
        print(f"- **{name}** ({total:.2f} s CPU): " + "; ".join(lines))
    print()


def flat_cost(h, small, big, rounds):
    """Cost per point of a forward map of ``small`` and of ``big`` interior points of the real LV,
    in one process, alternately (small, big, small per round: a drifting host slows both alike);
    process CPU and wall microseconds per point and each round's ratio small / big (CPU)."""
    V, F = core.read_mesh(LV_PATH)
    fr = core.build_frame(V, F, "LV", LV_SEPTAL, voxel_size=h)
    P = interior_points(fr, big + small, 0)
    A, B = P[big:], P[:big]
    fr.forward(A[:2000], return_flags=True)            # lazy tables and kernels, once

    def per_point(X):
        _, w, cpu = _best(lambda: fr.forward(X, return_flags=True), 1)
        return 1e6 * cpu / len(X), 1e6 * w / len(X)
    rows = []
    for r in range(rounds):
        a1, b, a2 = per_point(A), per_point(B), per_point(A)
        two = f"{a1[0]:.1f} / {a1[1]:.1f}, {a2[0]:.1f} / {a2[1]:.1f}"
        rows.append({"round": r + 1, f"{small // 1000} k: cpu / wall us a point": two,
                     f"{big // 1000} k: cpu / wall us a point": f"{b[0]:.1f} / {b[1]:.1f}",
                     "ratio (cpu)": f"{(a1[0] + a2[0]) / 2 / b[0]:.2f}"})
    table(rows, list(rows[0]))


def bench_analytic(h, n):
    V, F = synthetic.hemisphere(30.0, 1.0)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    t = time.perf_counter()
    fr = core.build_frame(V, F, "LV", (il, ir), apex=ap, voxel_size=h, radial_exponent=1.0)
    tb = time.perf_counter() - t
    rng = np.random.default_rng(1)
    r = rng.uniform(7, 28, n)
    th = np.arccos(rng.uniform(0, 1, n))
    ph = rng.uniform(-np.pi, np.pi, n)
    P = np.stack([r * np.sin(th) * np.cos(ph), r * np.sin(th) * np.sin(ph), -r * np.cos(th)], 1)
    t = time.perf_counter()
    c, flags = fr.forward(P, return_flags=True)
    tf = time.perf_counter() - t
    exact, _ = synthetic.hemisphere_exact_coords(P, V, fr.surface_uv)
    depth = np.abs(c[:, 2] - exact[:, 2])
    disk = np.linalg.norm(c[:, :2] - exact[:, :2], axis=1)
    return dict(voxel=h, points=n, build_s=f"{tb:.2f}", forward_s=f"{tf:.2f}",
                flagged=int(np.count_nonzero(flags)),
                depth_mean=f"{depth.mean():.2e}", depth_max=f"{depth.max():.2e}",
                disk_mean=f"{disk.mean():.2e}", disk_p95=f"{np.percentile(disk, 95):.2e}",
                disk_max=f"{disk.max():.2e}")


def bench_lv(h, n, seed=0):
    """Build on the real LV, forward + inverse of n interior points and of a trabeculated M."""
    V, F = core.read_mesh(LV_PATH)
    t = time.perf_counter()
    fr = core.build_frame(V, F, "LV", LV_SEPTAL, voxel_size=h)
    tb = time.perf_counter() - t
    P = interior_points(fr, n, seed)
    t = time.perf_counter()
    c, f1 = fr.forward(P, return_flags=True)
    tf = time.perf_counter() - t
    t = time.perf_counter()
    B, f2 = fr.inverse(c, return_flags=True)
    ti = time.perf_counter() - t
    w = os.cpu_count() or 1
    t = time.perf_counter()
    cw = fr.forward(P, return_flags=True, workers=w)[0]
    tfw = time.perf_counter() - t
    assert np.array_equal(cw, c)
    err = np.linalg.norm(B - P, axis=1) * 1000.0
    MV, _ = synthetic.trabeculated_ventricle(V, F, seed=seed)
    t = time.perf_counter()
    cm, fm = fr.forward(MV, return_flags=True)
    tm = time.perf_counter() - t
    rep = fr.report
    uv = fr.surface_uv
    loop = core.boundary_loops(F)[0]
    return dict(voxel=h, unknowns=rep.field["unknowns"], build_s=round(tb, 2),
                flatten_s=round(rep.timings["flatten"], 2), field_s=round(rep.timings["field"], 2),
                depth_s=round(rep.timings["depth"], 2), cg_iters=rep.field["iterations"],
                residual=f"{rep.field['relative_residual']:.1e}", points=n, forward_s=round(tf, 2),
                inverse_s=round(ti, 2), **{f"forward_{w}proc_s": round(tfw, 2)},
                rt_mean_um=f"{err.mean():.4f}", rt_median_um=f"{np.median(err):.4f}",
                rt_p99_um=f"{np.percentile(err, 99):.3f}", rt_max_um=f"{err.max():.2f}",
                flagged=int(np.count_nonzero(f1 | f2)), M_vertices=len(MV), M_forward_s=round(tm, 2),
                M_flagged=int(np.count_nonzero(fm)), flipped=rep.flattening["flipped"],
                boundary_err=f"{np.abs(np.linalg.norm(uv[loop], axis=1) - 1).max():.1e}",
                apex_err=f"{np.abs(fr.flat_uv[fr.landmarks.apex]).max():.1e}")


def in_child(call):
    """Evaluate ``call`` (an expression on this module as ``b``) in a fresh process ->
    (its JSON result or {"error": ...}, that process's own peak memory in bytes)."""
    here = os.path.dirname(os.path.abspath(__file__))
    code = (f"import sys, json, resource; sys.path.insert(0, {here!r});"
            f"import bench_frame as b; r = {call};"
            "print('RESULT' + json.dumps([r, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss]))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if r.returncode != 0:
        return dict(error=r.stderr.strip().splitlines()[-1]), 0
    res, kib = json.loads([ln for ln in r.stdout.splitlines() if ln.startswith("RESULT")][-1][6:])
    return res, kib * 1024


def run_isolated(h, n):
    """bench_lv in a child process; adds its peak memory."""
    res, peak = in_child(f"b.bench_lv({h}, {n})")
    if "error" in res:
        return dict(voxel=h, **res)
    res["peak_MB"] = round(peak / 2**20)
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", choices=["speed", "analytic", "lv", "sweep", "flat"])
    ap.add_argument("--fine-voxel", type=float, default=0.3,
                    help="voxel size of the speed table's build, mm (0: none)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per speed-table step, best kept")
    ap.add_argument("--voxels", type=float, nargs="*", default=None)
    ap.add_argument("--points", type=int, default=None)
    ap.add_argument("--rounds", type=int, default=3, help="rounds of --only flat")
    a = ap.parse_args()
    h0 = 1.0 if a.quick else 0.5
    n = a.points or (20000 if a.quick else 100000)
    print(f"numpy {np.__version__}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}\n")
    if a.only in (None, "speed"):
        print(f"## Speed (issue 9): {n} interior points of the real LV, one process\n")
        speed_table(h0, n, 0 if a.quick else a.fine_voxel, a.repeat)
    if a.only == "flat":
        big = a.points or 1000000
        print(f"## Cost per point: forward of 10 k against {big // 1000} k interior points of the real LV "
              f"({h0:g} mm), one process\n")
        flat_cost(h0, 10000, big, a.rounds)
    if a.only in (None, "analytic"):
        print("## Analytic case: concentric hemispheres (S 30 mm, H 5 mm), points with r in [7, 28] mm\n")
        print("Targets at 0.5 mm: depth error mean <= 0.001; disk error mean <= 0.003, p95 <= 0.008.\n")
        rows = [bench_analytic(h, min(n, 20000)) for h in ([h0] if a.quick else [1.0, 0.5])]
        table(rows, list(rows[0]))
    if a.only in (None, "lv"):
        print(f"## Real LV (Cobiveco geo2, 6309 vertices) at {h0} mm: build, {n} interior points "
              "forward and inverse, and a synthetic trabeculated M\n")
        print("forward_Nproc_s: the same forward map with workers=os.cpu_count() (forked processes, "
              "bit-identical result).\n")
        print("Targets: build <= 10 s, forward of 100k points <= 10 s, round trip mean <= 0.1 um, "
              "max <= 5 um (paper: 9 min 10 s per mesh; mean 1.40 um, max 35 um at 0.3 mm).\n")
        r = run_isolated(h0, n)
        table([r], list(r))
    if a.only in (None, "sweep"):
        vox = a.voxels or ([1.2, 1.0] if a.quick else [1.2, 1.0, 0.8, 0.6, 0.5, 0.4, 0.3])
        print("## Voxel sweep on the real LV (paper Fig. 11): time, unknowns, memory, round trip\n")
        rows = [run_isolated(h, min(n, 20000)) for h in vox]
        cols = ["voxel", "unknowns", "build_s", "field_s", "depth_s", "peak_MB", "forward_s", "inverse_s",
                "rt_mean_um", "rt_median_um", "rt_p99_um", "rt_max_um", "flagged"]
        table([{c: r.get(c, r.get("error", "")) for c in cols} for r in rows], cols)


if __name__ == "__main__":
    main()
