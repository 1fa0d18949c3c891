"""The optional numba gradient kernel against the scipy path (issue 24), in one process.

    python bench/bench_accel.py                      # 0.5 mm frame, 100 k points, 4 pairs
    python bench/bench_accel.py --voxel 1.0 --points 20000 --pairs 2

Forward and inverse of n interior points of the Cobiveco LV (as bench_frame.py's speed table)
and the gradient alone on n sorted points, timed alternately with ``CARDIOMAP_NUMBA=0`` (scipy) and
``=1`` (numba), the order swapped every pair, so a loaded host slows both alike; prints each
pair's CPU ratio (process CPU time, all threads) and their median, and checks that both paths
give the same numbers bit for bit and the round trip.  Needs numba installed (else it says so).
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import core  # noqa: E402

from bench_frame import LV_PATH, LV_SEPTAL, interior_points  # noqa: E402


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--voxel", type=float, default=0.5)
    ap.add_argument("--points", type=int, default=100000)
    ap.add_argument("--pairs", type=int, default=4)
    a = ap.parse_args()
    try:
        import numba
    except ImportError:
        sys.exit("numba is not importable here: nothing to compare")
    print(f"numpy {np.__version__}, numba {numba.__version__}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f}\n")
    V, F = core.read_mesh(LV_PATH)[:2]
    fr = core.build_frame(V, F, "LV", LV_SEPTAL, voxel_size=a.voxel)
    P = interior_points(fr, a.points, 0)
    g = fr.field.gradient
    X = fr.base.to_local(P)
    Xs = X[np.lexsort(np.floor((X - g.lo) / g.h).T[::-1])]       # sorted by voxel
    coords = fr.forward(P)
    steps = {"forward": lambda: fr.forward(P, return_flags=True),
             "inverse": lambda: fr.inverse(coords, return_flags=True),
             "gradient (sorted points)": lambda: np.array(g.gradient(Xs))}
    res = {k: {} for k in steps}
    ratios = {k: [] for k in steps}
    cpus = {k: {"0": [], "1": []} for k in steps}
    for i in range(a.pairs):
        for name, fn in steps.items():
            got = {}
            for mode in (("0", "1") if i % 2 == 0 else ("1", "0")):
                os.environ["CARDIOMAP_NUMBA"] = mode
                out, w, c = timed(fn)
                got[mode] = c
                cpus[name][mode].append(c)
                res[name][mode] = out
            ratios[name].append(got["0"] / got["1"])
    print(f"| step ({a.points // 1000} k points, {a.voxel:g} mm frame) | scipy cpu s (median) | "
          "numba cpu s (median) | paired cpu ratios scipy/numba | median ratio |")
    print("|---|---|---|---|---|")
    for name in steps:
        r = ratios[name]
        print(f"| {name} | {np.median(cpus[name]['0']):.3f} | {np.median(cpus[name]['1']):.3f} | "
              f"{', '.join(f'{x:.2f}' for x in r)} | {np.median(r):.2f} |")
    (c0, f0), (c1, f1) = res["forward"]["0"], res["forward"]["1"]
    same = np.array_equal(c0, c1, equal_nan=True) and np.array_equal(f0, f1)
    same_g = np.array_equal(res["gradient (sorted points)"]["0"], res["gradient (sorted points)"]["1"])
    print(f"\nforward identical on both paths: {same}; gradient identical: {same_g}")
    for mode in ("0", "1"):
        os.environ["CARDIOMAP_NUMBA"] = mode
        err = np.linalg.norm(fr.inverse(c0) - P, axis=1) * 1000.0
        print(f"round trip (CARDIOMAP_NUMBA={mode}): mean {err.mean():.4f} um, max {err.max():.2f} um")


if __name__ == "__main__":
    main()
