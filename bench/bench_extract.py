"""Benchmark of core.bounding_surface (paper §4.2.3) on synthetic detailed meshes M.

M is core.synthetic.trabeculated_ventricle inside an LV-like ellipsoid (25 x 22 x 50 mm
semi-axes, 1 mm edges): the paper's circumferential and longitudinal tubes (0.7 mm radius)
plus a random network of trabeculae, papillary muscles and false tendons, every structure a
closed tube. Two sizes (about 50 k and 200 k vertices: more planes, tubes and strands). A cage
of tubes has gaps of several mm, so the extraction uses a morphological closing of 6 mm (gaps up to 12 mm)
(the paper's concave hull) and the default dilation of 1 mm.

Columns: wall and CPU seconds of one call (the machine is shared: the load average is
printed; under load the wall time can be several times the CPU time), the vertices of S, its
smallest triangle angle and edge-length spread (std / mean), vertices of M outside S (must be
0) and beyond the cut plane (the frame flags those as beyond the base), and how far the plane
went below the top of M to separate the outer from the inner wall.

Usage: python bench/bench_extract.py [--quick] [--closing 5.0]
"""

import argparse
import os
import time

from core import bounding_surface, synthetic as syn

SIZES = {  # label -> trabeculated_ventricle settings
    "50k": dict(n_planes=8, angle_step=30.0, n_strands=100),
    "200k": dict(n_planes=20, angle_step=7.5, n_strands=500),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="50k at 0.5 mm only")
    ap.add_argument("--closing", type=float, default=6.0, help="closing radius, mm")
    args = ap.parse_args()
    S_V, S_F = syn.lv_ellipsoid(edge_length=1.0)
    sizes = ["50k"] if args.quick else list(SIZES)
    voxels = [0.5] if args.quick else [0.5, 0.3]
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; closing {args.closing} mm, "
          f"dilation 1.0 mm")
    head = (f"{'M':>5} {'M verts':>8} {'voxel':>6} {'wall s':>7} {'cpu s':>6} {'S verts':>8} "
            f"{'min ang':>8} {'spread':>7} {'outside':>8} {'beyond':>7} {'lowered':>8}")
    print(head)
    print("-" * len(head))
    for label in sizes:
        MV, MF = syn.trabeculated_ventricle(S_V, S_F, **SIZES[label])
        for h in voxels:
            t, c = time.perf_counter(), time.process_time()
            SV, SF, rep = bounding_surface(MV, MF, voxel_size=h, closing=args.closing)
            wall, cpu = time.perf_counter() - t, time.process_time() - c
            print(f"{label:>5} {len(MV):>8} {h:>6.2f} {wall:>7.1f} {cpu:>6.1f} {len(SV):>8} "
                  f"{rep.min_angle_deg:>7.1f}° {100 * rep.edge_spread:>6.0f}% {rep.n_outside:>8} "
                  f"{rep.n_above_base:>7} {rep.plane_lowered:>6.1f}mm", flush=True)
            stages = ", ".join(f"{k} {v:.1f}" for k, v in rep.timings.items() if k != "total")
            print(f"{'':>5} stages (wall s): {stages}")


if __name__ == "__main__":
    main()
