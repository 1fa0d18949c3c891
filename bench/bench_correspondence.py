"""Correspondence benchmark (issue 13): does a transferred point land at the *corresponding* place?

    python bench/bench_correspondence.py                 # 1.0 mm voxels, consistent base cut
    python bench/bench_correspondence.py --cut valves    # the cut 2 mm below the valve rings
    python bench/bench_correspondence.py --voxel-size 0.75 --pairs 0 4 8 16

The biv-me frames 000 / 005 / 010 of patient 1 (data/bivme_patient1) share one template mesh:
vertex i of one frame corresponds to vertex i of the others.  Each frame is cut at its base
(``core.propose_base_plane``, by default with the consistent rule ``rule="fraction"``: the same
fraction of the apex-to-annulus distance on every heart), the RV meshes are repaired first
(duplicated seam vertices merged, winding made consistent).  Landmarks come from the RV:
``core.propose_rv_insertions`` (the RV frame's septal pair) and ``core.lv_septal_from_rv`` (the
LV's).  Template vertices kept in both cuts are the ground-truth pairs.

For every ordered pair of frames and both ventricles the vertices of the source S are mapped
onto the target S and compared with their counterparts (mean / p95 / max distance, mm):

- ``CardioMap k`` : ``core.transfer`` with k matching landmark pairs (k = 0: no pairs, today's
  transfer); the pairs are template vertices spread over S by farthest-point sampling (nested:
  the first 4 of the 8, the first 8 of the 16), interior on both surfaces.  The landmark
  vertices themselves are left out of every column's statistics.
- ``nearest`` : the nearest point of the target S (what Blender's Shrinkwrap does).
- ``none`` : no mapping at all (the frames share one coordinate system).

It also checks that each pair's own vertices land on their counterparts (max error, mm) and
counts flipped triangles of the source's flat map under every warp.  Tables print as Markdown.
"""

import argparse
import os
import time

import numpy as np

import core

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

FRAMES = ("000", "005", "010")
DATA = os.path.join(ROOT, "data", "bivme_patient1")
REPAIR = ("merge_duplicate_vertices", "make_winding_consistent")


def _mesh(ventricle, frame):
    V, F = core.read_mesh(os.path.join(DATA, f"patient1_{ventricle}_ENDOCARDIAL_{frame}.obj"))
    V2, F2, log = core.repair_surface(V, F, steps=REPAIR)
    n_out = len(V2)
    template = np.full(n_out, -1, np.int64)             # template index of each repaired vertex
    order = np.arange(len(V))[::-1]                     # the smallest input index wins
    template[log.vertex_map[order]] = order
    return V2, F2, template


def _cut(V, F, template, cut, fraction):
    kw = dict(rule="fraction", fraction=fraction) if cut == "fraction" else {}
    V2, F2, info = core.cut_by_plane(V, F, *core.propose_base_plane(V, F, **kw))
    t2 = np.full(len(V2), -1, np.int64)
    kept = info.vertex_map >= 0
    t2[info.vertex_map[kept]] = template[kept]
    t2[info.new_vertices] = -1                           # new vertices on the cut: no counterpart
    return V2, F2, t2


def prepare(frame, cut, fractions):
    """Both cut surfaces of one frame, their template indices and septal landmarks."""
    lv = _cut(*_mesh("LV", frame), cut, fractions["LV"])
    rv = _cut(*_mesh("RV", frame), cut, fractions["RV"])
    i, j, _ = core.propose_rv_insertions(lv[0], lv[1], rv[0], rv[1])
    left, right, _ = core.lv_septal_from_rv(lv[0], lv[1], rv[0][[i, j]])
    return {"LV": (*lv, (int(left), int(right))), "RV": (*rv, (int(i), int(j)))}


def spread_pairs(src, tgt, ts, tt, k_max):
    """Up to k_max landmark pairs (source vertex, target vertex) spread over the source's S.

    Farthest-point sampling over template vertices interior to both surfaces, away from the
    frames' own landmarks (apex, septal pair) from the start.
    """
    pos_t = {int(t): i for i, t in enumerate(tt) if t >= 0}
    rim_s, rim_t = set(src.boundary.tolist()), set(tgt.boundary.tolist())
    cand = np.array([i for i, t in enumerate(ts) if t >= 0 and t in pos_t and i not in rim_s
                     and pos_t[int(t)] not in rim_t and i < len(src.vertices)], np.int64)
    V = src.vertices
    lm = src.landmarks
    d = np.min([np.linalg.norm(V[cand] - V[v], axis=1) for v in (lm.apex, lm.left, lm.right)], axis=0)
    picked = []
    for _ in range(k_max):
        k = int(np.argmax(d))
        picked.append(int(cand[k]))
        d = np.minimum(d, np.linalg.norm(V[cand] - V[cand[k]], axis=1))
    return np.array([[i, pos_t[int(ts[i])]] for i in picked], np.int64).reshape(-1, 2)


def stats(err):
    return float(err.mean()), float(np.percentile(err, 95)), float(err.max())


def fmt(s):
    return f"{s[0]:.2f} ({s[1]:.2f} / {s[2]:.2f})"


def run(args):
    fractions = {"LV": args.fraction_lv, "RV": args.fraction_rv}
    t0, c0 = time.perf_counter(), time.process_time()
    data = {fr: prepare(fr, args.cut, fractions) for fr in FRAMES}
    frames = {}
    for fr in FRAMES:
        for v in ("LV", "RV"):
            V, F, tmpl, septal = data[fr][v]
            settings = core.FrameSettings(ventricle=v, voxel_size=args.voxel_size)
            frames[fr, v] = (core.build_frame(V, F, settings=settings, septal=septal), tmpl)
    t_build, c_build = time.perf_counter() - t0, time.process_time() - c0
    rows, checks = [], []
    t1, c1 = time.perf_counter(), time.process_time()
    for v in ("LV", "RV"):
        for a in FRAMES:
            for b in FRAMES:
                if a == b:
                    continue
                (src, ts), (tgt, tt) = frames[a, v], frames[b, v]
                pairs_all = spread_pairs(src, tgt, ts, tt, max(args.pairs))
                pos_t = {int(t): i for i, t in enumerate(tt) if t >= 0}
                skip = set(pairs_all[:, 0].tolist())
                meas = np.array([i for i, t in enumerate(ts) if t >= 0 and t in pos_t and i not in skip],
                                np.int64)
                P = src.vertices[meas]
                Q = tgt.vertices[[pos_t[int(ts[i])] for i in meas]]
                row = {"ventricle": v, "pair": f"{a} -> {b}", "n": len(meas)}
                near = core.nearest_on_surface(tgt.vertices, tgt.faces, P)[0]
                row["nearest"] = stats(np.linalg.norm(near - Q, axis=1))
                row["none"] = stats(np.linalg.norm(P - Q, axis=1))
                for k in args.pairs:
                    lm = None if k == 0 else pairs_all[:k]
                    moved = core.transfer(P, src, tgt, landmarks=lm, return_flags=True)[0]
                    row[k] = stats(np.linalg.norm(moved - Q, axis=1))
                    if lm is not None:
                        w = core.correspondence_warp(src, tgt, lm)
                        own = core.transfer(src.vertices[lm[:, 0]], src, tgt, landmarks=lm,
                                            return_flags=True)[0]
                        land = np.linalg.norm(own - tgt.vertices[lm[:, 1]], axis=1).max()
                        checks.append(dict(ventricle=v, pair=row["pair"], k=k, steps=w.n_steps,
                                           land=float(land), notes=w.notes,
                                           flipped=len(w.folded_triangles(src.surface_uv, src.faces))))
                rows.append(row)
    t_map, c_map = time.perf_counter() - t1, time.process_time() - c1
    return rows, checks, (t_build, c_build, t_map, c_map)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--voxel-size", type=float, default=1.0, help="mm (default 1.0)")
    ap.add_argument("--cut", choices=("fraction", "valves"), default="fraction",
                    help="base cut rule of propose_base_plane (default: fraction, the consistent one)")
    ap.add_argument("--fraction-lv", type=float, default=0.75, help="LV cut fraction (default 0.75)")
    ap.add_argument("--fraction-rv", type=float, default=0.7, help="RV cut fraction (default 0.7)")
    ap.add_argument("--pairs", type=int, nargs="+", default=[0, 4, 8, 16])
    args = ap.parse_args()
    args.pairs = sorted(set(args.pairs) | {0})
    rows, checks, (tb, cb, tm, cm) = run(args)
    cut = (f"fraction {args.fraction_lv} (LV) / {args.fraction_rv} (RV) of the apex-to-annulus distance"
           if args.cut == "fraction" else "2 mm below the lowest valve ring")
    print(f"voxel size {args.voxel_size} mm, base cut: {cut}; mean (p95 / max) distance to the known "
          "counterpart, mm\n")
    cols = ["ventricle", "pair", "n", "none", "nearest"] + [f"CardioMap {k}" for k in args.pairs]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        vals = [r["ventricle"], r["pair"], str(r["n"]), fmt(r["none"]), fmt(r["nearest"])]
        vals += [fmt(r[k]) for k in args.pairs]
        print("| " + " | ".join(vals) + " |")
    print("\nratio of the mean to nearest point's (must show: 0 pairs <= 1, 8 pairs <= 0.8, "
          "16 pairs <= 0.6)\n")
    print("| ventricle | pair | " + " | ".join(f"{k} pairs" for k in args.pairs) + " | monotone |")
    print("|" + "---|" * (len(args.pairs) + 3))
    for r in rows:
        ratios = [r[k][0] / r["nearest"][0] for k in args.pairs]
        means = [r[k][0] for k in args.pairs]
        mono = all(y <= x + 1e-9 for x, y in zip(means, means[1:]))
        print(f"| {r['ventricle']} | {r['pair']} | " + " | ".join(f"{x:.2f}" for x in ratios)
              + f" | {'yes' if mono else 'NO'} |")
    if checks:
        print(f"\nlandmark vertices: max distance to their counterparts "
              f"{max(c['land'] for c in checks):.2e} mm; flipped flat triangles under the warps: "
              f"{sum(c['flipped'] for c in checks)}; warp steps: "
              f"{sorted(set(c['steps'] for c in checks))}")
    print(f"\n6 frames built in {tb:.1f} s wall / {cb:.1f} s CPU; mapping {tm:.1f} s wall / {cm:.1f} s CPU")


if __name__ == "__main__":
    main()
