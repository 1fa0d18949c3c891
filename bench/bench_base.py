"""The base region of real hearts (issue 19): cavity points flagged, and where H sits.

    python bench/bench_base.py                 # every heart of the table, 1 mm frames
    python bench/bench_base.py --voxel 1.5 --only "Cobiveco LV"

For each heart: build the frame, then sample the cavity on a 1 mm lattice (inside S closed by
the rim's harmonic surface of closure, by ray parity; > 0.5 mm from S and the closure, > 6 mm
from the rim's centroid and the base centre; see ``bench/base_region.py``, which uses nothing of
the frame's warp) and map it forward.  Columns: the rim's heights about its best-fitting plane,
the cavity points, the share flagged (target <= 0.2 %) and why, how far below the rim plane the
flagged points lie, H's world centre against the base centre (the harmonic closure above the
rim's centroid; target <= 0.5 mm; signed: + beyond the base), and S's own vertices flagged.
Printed as Markdown.
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import base_region  # noqa: E402
import numpy as np  # noqa: E402

import core  # noqa: E402


def row(name, make, voxel):
    V, F, ventricle, septal = make()
    t = time.perf_counter()
    fr = core.build_frame(V, F, ventricle, septal, voxel_size=voxel)
    tb = time.perf_counter() - t
    m = base_region.measure(fr, step=1.0)
    _, own = fr.forward(fr.vertices, return_flags=True)
    depth = "–" if m["depth"] is None else f"{m['depth'][0]:.1f}–{m['depth'][1]:.1f} mm"
    return {"S": name, "rim heights": f"{m['rim'][0]:+.1f}…{m['rim'][1]:+.1f} mm",
            "cavity points": m["points"], "flagged": f"{100 * m['share']:.3f} %",
            "why": m["by_flag"] or "–", "below the rim plane": depth,
            "H centre − base centre": f"{m['centre_offset']:.2f} mm ({m['centre_signed']:+.2f})",
            "own vertices flagged": int(np.count_nonzero(own)), "build": f"{tb:.0f} s"}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--voxel", type=float, default=1.0)
    ap.add_argument("--only", nargs="*", default=None, help="names of the hearts (default: all)")
    a = ap.parse_args()
    cases = base_region.cases()
    names = a.only or list(cases)
    for k, n in enumerate(names):
        r = row(n, cases[n], a.voxel)
        if k == 0:
            print("| " + " | ".join(r) + " |")
            print("|" + "---|" * len(r))
        print("| " + " | ".join(str(v) for v in r.values()) + " |", flush=True)


if __name__ == "__main__":
    main()
