"""Cohort benchmark: a synthetic LV cohort mapped by the cohort tool, its atlas, the planted difference.

    python bench/bench_cohort.py                          # 200 hearts at 0.8 mm, pool and local:2
    python bench/bench_cohort.py --hearts 10 --voxel-size 1.5 --out out/bench_cohort_small
    python bench/bench_cohort.py --skip-dask              # only the process pool

Steps (each a subprocess, timed: wall and CPU of the whole process tree; peak memory = the
largest sum of the resident sets of the tree, sampled every 0.2 s):

1. ``write_synthetic_cohort``: LV hearts (~40-60 k-vertex M), half with a denser apical network;
2. ``python -m core.cohort run`` with a process pool of ``--workers`` (default 2);
3. the same through ``--scheduler local:2`` (Dask LocalCluster) into another folder, checked
   equal to step 2 (summary.csv without the time columns);
4. ``python -m core.cohort atlas`` (all hearts, then each group) with pictures;
5. the planted difference: apical density ratio dense / sparse with a 95 % bootstrap interval,
   next to the generator's truth (share of M's vertices in the apical third of the long axis).

Markdown tables go to stdout and to ``OUT/results.md``.
"""

import argparse
import csv
import json
import os
import resource
import subprocess
import sys
import threading
import time

import numpy as np

from core import cohort

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _tree_rss(pid):
    """Resident bytes of ``pid`` and all its descendants (Linux /proc)."""
    children = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
                children.setdefault(ppid, []).append(int(d))
            except (OSError, ValueError, IndexError):
                pass
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        todo += children.get(p, [])
        try:
            with open(f"/proc/{p}/status") as fh:
                for line in fh:
                    if line.startswith("VmRSS:"):
                        total += int(line.split()[1]) * 1024
        except OSError:
            pass
    return total


def timed(cmd, log):
    """Run ``cmd``; -> dict(wall, cpu, peak_rss, rc)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with open(log, "w") as fh:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT,
                                env=dict(os.environ, PYTHONPATH=ROOT))
    peak = [0]

    def sample():
        while proc.poll() is None:
            peak[0] = max(peak[0], _tree_rss(proc.pid))
            time.sleep(0.2)
    th = threading.Thread(target=sample, daemon=True)
    th.start()
    rc = proc.wait()
    th.join()
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    return dict(wall=wall, cpu=cpu, peak_rss=peak[0], rc=rc)


def _table(rows, cols, out):
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for r in rows]
    text = "\n".join(lines) + "\n"
    print(text)
    out.append(text)


def _summary_rows(path):
    with open(path, newline="") as fh:
        return [{k: v for k, v in r.items() if not k.startswith("time_")} for r in csv.DictReader(fh)]


def _first_rows(manifest, k, path):
    """A manifest of the first ``k`` hearts (same folder, so relative paths still hold)."""
    with open(manifest, newline="") as fh:
        rows = list(csv.DictReader(fh))
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows[:k])
    return path


def _run_row(name, n, t):
    return dict(run=name, hearts=n, wall_min=f"{t['wall'] / 60:.1f}", cpu_min=f"{t['cpu'] / 60:.1f}",
                hearts_per_min=f"{n / (t['wall'] / 60):.2f}", peak_GiB=f"{t['peak_rss'] / 2**30:.2f}",
                rc=t["rc"])


def planted(out_dir, run_dir, md):
    """Apical density ratio dense / sparse (recovered) next to the generator's truth."""
    with open(os.path.join(out_dir, "cohort", "truth.json")) as fh:
        truth = json.load(fh)["hearts"]
    dense = cohort.build_atlas(run_dir, where={"group": "dense"})
    sparse = cohort.build_atlas(run_dir, where={"group": "sparse"})
    ratio, lo, hi = cohort.group_ratio(dense.apical, sparse.apical)
    tv = {g: [truth[i]["apical_fraction"] for i in a.ids] for g, a in (("dense", dense), ("sparse", sparse))}
    t_ratio, t_lo, t_hi = cohort.group_ratio(tv["dense"], tv["sparse"])
    n = f"{len(dense.ids)} / {len(sparse.ids)}"
    _table([dict(statistic="apical density (M area share in AHA 13-17 / S area share), mapped",
                 ratio=f"{ratio:.3f}", ci95=f"{lo:.3f} .. {hi:.3f}", hearts=n),
            dict(statistic="truth: share of M's vertices in the apical third of the long axis",
                 ratio=f"{t_ratio:.3f}", ci95=f"{t_lo:.3f} .. {t_hi:.3f}", hearts=n)],
           ["statistic", "ratio", "ci95", "hearts"], md)
    cohort.plot_atlas(dense, os.path.join(out_dir, "atlas_dense.png"),
               title=f"dense apical network ({len(dense.ids)} hearts)")
    cohort.plot_atlas(sparse, os.path.join(out_dir, "atlas_sparse.png"),
                      title=f"sparse ({len(sparse.ids)} hearts)")
    _difference_picture(dense, sparse, os.path.join(out_dir, "atlas_difference.png"))


def _difference_picture(dense, sparse, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.4))
    panels = ((axes[0], sparse.fraction_any, "sparse: hearts with material", "viridis", (0, 1)),
              (axes[1], dense.fraction_any, "dense: hearts with material", "viridis", (0, 1)),
              (axes[2], dense.fraction_any - sparse.fraction_any, "dense - sparse", "RdBu_r", (-0.6, 0.6)))
    for ax, v, title, cmap, lim in panels:
        m = ax.pcolormesh(dense.xedges, dense.yedges, np.where(dense.in_domain, v, np.nan).T, cmap=cmap,
                          vmin=lim[0], vmax=lim[1])
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        fig.colorbar(m, ax=ax, fraction=0.046)
    fig.suptitle("LV disk (septum +x, apex at the centre): the planted apical network", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hearts", type=int, default=200)
    ap.add_argument("--voxel-size", type=float, default=0.8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "bench_cohort"))
    ap.add_argument("--skip-dask", action="store_true")
    ap.add_argument("--dask-hearts", type=int, default=None,
                    help="run the Dask step on the first K hearts only (default: all)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    md, rows = [], []
    manifest = os.path.join(args.out, "cohort", "manifest.csv")
    if not os.path.exists(manifest):
        gen = [sys.executable, "-c",
               "import sys; from core.synthetic import write_synthetic_cohort as w; "
               f"w({os.path.join(args.out, 'cohort')!r}, {args.hearts}, seed={args.seed}, "
               f"workers={args.workers})"]
        t = timed(gen, os.path.join(args.out, "generate.log"))
        rows.append(_run_row("generate (write_synthetic_cohort)", args.hearts, t))
    pool_dir = os.path.join(args.out, "pool")
    cli = [sys.executable, "-m", "core.cohort", "run", manifest, "--voxel-size", str(args.voxel_size)]
    t = timed(cli + ["--out", pool_dir, "--workers", str(args.workers)], os.path.join(args.out, "pool.log"))
    rows.append(_run_row(f"run, process pool of {args.workers}", args.hearts, t))
    if not args.skip_dask:
        dask_dir = os.path.join(args.out, "dask")
        k = min(args.dask_hearts or args.hearts, args.hearts)
        sub = _first_rows(manifest, k, os.path.join(args.out, "cohort", "manifest_dask.csv"))
        t = timed([*cli[:4], sub, *cli[5:], "--out", dask_dir, "--scheduler", f"local:{args.workers}"],
                  os.path.join(args.out, "dask.log"))
        rows.append(_run_row(f"run, --scheduler local:{args.workers}", k, t))
        same = (_summary_rows(os.path.join(pool_dir, "summary.csv"))[:k]
                == _summary_rows(os.path.join(dask_dir, "summary.csv")))
        print(f"Dask run equals the process-pool run: {same}\n")
        md.append(f"Dask run equals the process-pool run (summary.csv without times): {same}\n")
    t = timed([sys.executable, "-m", "core.cohort", "atlas", pool_dir,
               "--out", os.path.join(args.out, "atlas.npz"),
               "--png", os.path.join(args.out, "atlas.png"), "--blender", os.path.join(args.out, "atlas"),
               "--compare", "group=dense:sparse"], os.path.join(args.out, "atlas.log"))
    rows.append(_run_row("atlas (all hearts) + picture + Blender meshes", args.hearts, t))
    _table(rows, ["run", "hearts", "wall_min", "cpu_min", "hearts_per_min", "peak_GiB", "rc"], md)
    with open(os.path.join(pool_dir, "summary.csv"), newline="") as fh:
        summ = list(csv.DictReader(fh))
    ok = [r for r in summ if r["status"] == "ok"]
    per = {k: np.array([float(r[k]) for r in ok]) for k in ("time_total", "time_frame", "time_forward",
                                                              "detailed_vertices", "flagged")}
    md.append(f"{len(ok)} of {len(summ)} hearts mapped; M {per['detailed_vertices'].mean():.0f} vertices on "
              f"average ({per['detailed_vertices'].min():.0f}..{per['detailed_vertices'].max():.0f}); "
              f"per heart (wall, in a worker): total {per['time_total'].mean():.1f} s, "
              f"frame {per['time_frame'].mean():.1f} s, forward {per['time_forward'].mean():.1f} s; "
              f"flagged points {int(per['flagged'].sum())} in all\n")
    print(md[-1])
    planted(args.out, pool_dir, md)
    with open(os.path.join(args.out, "results.md"), "w") as fh:
        fh.write("\n".join(md))


if __name__ == "__main__":
    main()
