"""Sizes and timings of the core.synthetic generators (surfaces S and detailed meshes M).

Rows: the bounding surfaces (hemisphere, LV-like ellipsoid, RV-like crescent, at 1 mm and
0.5 mm edges, with their smallest triangle angle), and the §4.1 tubes, the trabecular network
and the whole detailed mesh M (trabeculated_ventricle) on the LV-like ellipsoid and on the
embedded real Cobiveco LV and RV (tilted base planes).  Columns: wall and CPU seconds of one
call (the machine is shared: the load average is printed), vertices and faces produced.

Usage: python bench/bench_synthetic.py [--quick]
"""

import argparse
import os
import time

from core import read_mesh, synthetic as syn, triangle_min_angles

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _timed(fn, *a, **kw):
    w, c = time.perf_counter(), time.process_time()
    out = fn(*a, **kw)
    return out, time.perf_counter() - w, time.process_time() - c


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 mm surfaces and the ellipsoid only")
    args = ap.parse_args()
    print(f"load average: {os.getloadavg()[0]:.2f} (2 cores shared)")
    print(f"{'case':44s} {'wall s':>7s} {'cpu s':>7s} {'vertices':>9s} {'faces':>9s} {'min angle':>9s}")
    edges = (1.0,) if args.quick else (1.0, 0.5)
    for name, fn in (("hemisphere(30)", syn.hemisphere), ("lv_ellipsoid()", syn.lv_ellipsoid),
                     ("rv_crescent()", syn.rv_crescent)):
        for h in edges:
            (V, F), w, c = _timed(fn, edge_length=h)
            print(f"{name + f' edge {h} mm':44s} {w:7.2f} {c:7.2f} {len(V):9d} {len(F):9d} "
                  f"{triangle_min_angles(V, F).min():8.1f}°")
    surfaces = [("ellipsoid", syn.lv_ellipsoid())]
    if not args.quick:
        for part in ("lv", "rv"):
            V, F = read_mesh(os.path.join(ROOT, "data", "cobiveco_geo2", f"heart_endo_{part}.ply"))[:2]
            surfaces.append((f"Cobiveco {part.upper()}", (V, F)))
    for label, (V, F) in surfaces:
        W, w, c = _timed(syn.bumpy, V, F, 1.5, 0)
        print(f"{'bumpy ' + label:44s} {w:7.2f} {c:7.2f} {len(W):9d} {len(F):9d}")
        for name, fn in (("circumferential_tubes", syn.circumferential_tubes),
                         ("longitudinal_tubes", syn.longitudinal_tubes),
                         ("trabecular_network", syn.trabecular_network)):
            (TV, TF, _), w, c = _timed(fn, V, F)
            print(f"{name + ' ' + label:44s} {w:7.2f} {c:7.2f} {len(TV):9d} {len(TF):9d}")
        (MV, MF), w, c = _timed(syn.trabeculated_ventricle, V, F)
        print(f"{'trabeculated_ventricle ' + label:44s} {w:7.2f} {c:7.2f} {len(MV):9d} {len(MF):9d}")


if __name__ == "__main__":
    main()
