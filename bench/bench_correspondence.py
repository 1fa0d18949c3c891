"""Correspondence benchmark (issues 13, 20): does a transferred point land at the *corresponding* place?

    python bench/bench_correspondence.py                 # 1.0 mm voxels, every case
    python bench/bench_correspondence.py --quick         # a subset (3 population pairs, 1 ED -> ES,
                                                         # biv-me LV 000 -> 010)
    python bench/bench_correspondence.py --cut valves    # biv-me cut 2 mm below the valve rings
    python bench/bench_correspondence.py --voxel-size 0.75 --pairs 0 4 8 16

Two sources of ground truth, each a template shared by its meshes (vertex i <-> vertex i):

- ``data/cap_lv_population``: LVs of 12 people from a population shape model (CAP), at ED and
  ES.  Each is made a valid S by ``core.prepare_surface`` (seam merged, collapsed apex removed;
  the same merges on every subject, so vertex i still corresponds, checked).  The population has
  no RV surface, so the septal landmarks cannot come from ``core.propose_rv_insertions``: they
  are the same two template vertices on every subject, chosen once on the mean ED shape as the
  base-rim vertices nearest to azimuth -60 / +60 degrees about the long axis from the model's
  +y direction (a convention of this bench, not an anatomical claim; it makes the frames'
  landmarks correspond exactly, so what differs between the maps is the frames themselves).
  Cases: 7 pairs of 8 different people at ED (4 volunteers, 4 after infarction, chained
  cap0929 -> cap1273 -> cap0726 -> cap0052 -> cap2260 -> cap2249 -> cap2045 -> cap2199) and
  ED -> ES of 4 people (cap0929, cap1273, cap0052, cap0354).  Some ES bases are so non-circular
  that the default hemisphere H of 5 mm reaches S: the bench then uses the largest radius in
  0.5 mm steps below 0.8 x the bound ``build_frame``'s refusal states, and prints the radius of
  every case (cap0726 ES cannot be built at 1 mm at all and is not used).
- ``data/bivme_patient1``: frames 000 / 005 / 010 of one patient over the cycle, LV and RV.
  Each frame is cut at its base (``core.propose_base_plane``, by default with the consistent rule
  ``rule="fraction"``), the RV meshes are repaired first (duplicated seam vertices merged,
  winding made consistent).  Landmarks come from the RV: ``core.propose_rv_insertions`` (the RV
  frame's septal pair) and ``core.lv_septal_from_rv`` (the LV's).  Template vertices kept in
  both cuts are the ground-truth pairs.

For every case the vertices of the source S are mapped onto the target S and compared with their
counterparts (mean and p95 distance, mm, and the mean as a fraction of nearest point's):

- ``nearest`` : the nearest point of the target S in the given coordinates (what Blender's
  Shrinkwrap does once the hearts are aligned; both sources are already aligned);
- ``plain`` : ``core.transfer`` with no landmark pairs;
- ``refined`` : ``core.transfer(..., refine=True)`` (``core.refine_warp``), no pairs;
- ``refined + k`` : refined with k matching landmark pairs as hard constraints; the pairs are
  template vertices spread over S by farthest-point sampling (nested: the first 4 of the 8, the
  first 8 of the 16), interior on both surfaces.  The landmark vertices themselves are left out
  of every column's statistics.  "monotone": adding pairs never made the mean worse.
- ``heights`` / ``heights + 8`` (LV cases): ``transfer(..., refine="heights")``, the refinement
  started from the consistent radial coordinate (corresponding heights at the same radius),
  with no pairs / the first 8 pairs;
- ``plain + k`` (``--plain-pairs``): the landmark warp without refinement, as in issue 13.

Also: each pair's own vertices land on their counterparts (max error, mm), flipped triangles of
the source's flat map under every warp, the refinement's time per pair, and the time of one
transfer of 100 k points inside S (plain and refined, the refinement timed apart).  Tables
print as Markdown.
"""

import argparse
import os
import re
import sys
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
    return float(err.mean()), float(np.percentile(err, 95))


def fmt(s):
    return f"{s[0]:.2f} / {s[1]:.2f}"


# --- the population (data/cap_lv_population) ------------------------------------------------

PEOPLE = ("cap0929", "cap1273", "cap0726", "cap0052", "cap2260", "cap2249", "cap2045", "cap2199")
ED_ES = ("cap0929", "cap1273", "cap0052", "cap0354")
POP = os.path.join(ROOT, "data", "cap_lv_population")


def population_cases(quick):
    people = [((PEOPLE[i], "ED"), (PEOPLE[i + 1], "ED")) for i in range(len(PEOPLE) - 1)]
    cycle = [((s, "ED"), (s, "ES")) for s in ED_ES]
    return (people[:3] + cycle[:1]) if quick else people + cycle


def population_surfaces(keys):
    """Prepared S of each (subject, phase), the septal pair (template vertices, from the mean shape)."""
    out = {}
    for subj, ph in sorted(set(keys) | {(p, "ED") for p in PEOPLE}):
        V, F = core.read_mesh(os.path.join(POP, f"{subj}_{ph}_endo.obj"))
        V2, F2, rep = core.prepare_surface(V, F)
        out[subj, ph] = (V2, F2, rep.vertex_map)
    first = next(iter(out.values()))
    for k, (_V2, F2, vm) in out.items():
        if not (np.array_equal(F2, first[1]) and np.array_equal(vm, first[2])):
            raise SystemExit(f"{k}: prepare_surface merged differently; vertex i no longer corresponds")
    F0 = first[1]
    loop = core.boundary_loops(F0)[0]
    mean = np.mean([out[p, "ED"][0] for p in PEOPLE], axis=0)
    c = mean[loop].mean(axis=0)
    axis = c - mean[core.apex_auto(mean, F0)]
    axis /= np.linalg.norm(axis)
    ref = np.array([0.0, 1.0, 0.0]) - axis * axis[1]
    ref /= np.linalg.norm(ref)
    d = mean[loop] - c
    az = np.degrees(np.arctan2(d @ np.cross(axis, ref), d @ ref))
    septal = (int(loop[np.argmin(np.abs(az + 60))]), int(loop[np.argmin(np.abs(az - 60))]))
    return {k: v[:2] for k, v in out.items()}, septal


def build_population(keys, surfaces, septal, voxel):
    """Frames of the population; the radius of H each needed (None: it cannot be built)."""
    frames, radii = {}, {}
    for key in keys:
        V, F = surfaces[key]
        r = None
        for _ in range(4):
            try:
                st = core.FrameSettings(ventricle="LV", voxel_size=voxel,
                                        **({} if r is None else dict(hemisphere_radius=r)))
                frames[key] = core.build_frame(V, F, settings=st, septal=septal)
                radii[key] = st.hemisphere_radius
                break
            except core.InputError as e:
                m = re.search(r"< ([0-9.]+) mm", str(e))
                if m is None or float(m.group(1)) * 0.8 < 0.5:
                    radii[key] = None
                    break
                r = np.floor(float(m.group(1)) * 0.8 * 2) / 2
    return frames, radii


# --- measuring --------------------------------------------------------------------------------

def measure(src, tgt, ts, tt, pairs_k, plain_pairs):
    """One case: the statistics of every column, checks, refinement times."""
    pairs_all = spread_pairs(src, tgt, ts, tt, max(pairs_k))
    pos_t = {int(t): i for i, t in enumerate(tt) if t >= 0}
    skip = set(pairs_all[:, 0].tolist())
    meas = np.array([i for i, t in enumerate(ts) if t >= 0 and t in pos_t and i not in skip], np.int64)
    P = src.vertices[meas]
    Q = tgt.vertices[[pos_t[int(ts[i])] for i in meas]]
    row = {"n": len(meas)}
    near = core.nearest_on_surface(tgt.vertices, tgt.faces, P)[0]
    row["nearest"] = stats(np.linalg.norm(near - Q, axis=1))
    row["plain"] = stats(np.linalg.norm(core.transfer(P, src, tgt, return_flags=True)[0] - Q, axis=1))
    checks, times = [], []
    if src.ventricle == "LV":
        for k in (0, 8):
            lm = None if k == 0 else pairs_all[:k]
            moved = core.transfer(P, src, tgt, landmarks=lm, return_flags=True, refine="heights")[0]
            row["heights", k] = stats(np.linalg.norm(moved - Q, axis=1))
            w = core.refine_warp(src, tgt, landmarks=lm, heights=True)
            land = 0.0 if lm is None else float(np.abs(w(src.surface_uv[lm[:, 0]])
                                                       - tgt.surface_uv[lm[:, 1]]).max())
            checks.append(dict(k=k, land=land, land_mm=0.0, flagged=0, backoffs=w.refine_report.backoffs,
                               flipped=len(w.folded_triangles(src.surface_uv, src.faces))))
    for k in pairs_k:
        lm = None if k == 0 else pairs_all[:k]
        t0 = time.perf_counter()
        w = core.refine_warp(src, tgt, landmarks=lm)
        times.append(time.perf_counter() - t0)
        moved = core.transfer(P, src, tgt, landmarks=lm, return_flags=True, refine=True)[0]
        row["refined", k] = stats(np.linalg.norm(moved - Q, axis=1))
        row["apart", k] = (w.refine_report.before, w.refine_report.after)
        land, land_mm, flagged = 0.0, 0.0, 0
        if lm is not None:
            land = float(np.abs(w(src.surface_uv[lm[:, 0]]) - tgt.surface_uv[lm[:, 1]]).max())
            own, fl = core.transfer(src.vertices[lm[:, 0]], src, tgt, landmarks=lm, return_flags=True,
                                    refine=True)
            ok = fl == 0                                 # a flagged forward map is not the warp's
            flagged = int(np.count_nonzero(~ok))
            if ok.any():
                land_mm = float(np.linalg.norm(own[ok] - tgt.vertices[lm[ok, 1]], axis=1).max())
            if plain_pairs:
                row["plain", k] = stats(np.linalg.norm(
                    core.transfer(P, src, tgt, landmarks=lm, return_flags=True)[0] - Q, axis=1))
        checks.append(dict(k=k, land=land, land_mm=land_mm, flagged=flagged,
                           backoffs=w.refine_report.backoffs,
                           flipped=len(w.folded_triangles(src.surface_uv, src.faces))))
    return row, checks, times


def time_100k(src, tgt, seed=0):
    """Seconds of one transfer of 100 k points inside the source's S, plain and refined (the
    refinement already cached: what a second transfer between the same hearts costs), and of
    the cache hit itself."""
    rng = np.random.default_rng(seed)
    uv = src.surface_uv[rng.integers(0, len(src.vertices), 100_000)]
    c = src.centre + 0.98 * (uv - src.centre)
    P = src.inverse(np.column_stack([c, rng.uniform(0.02, 0.98, 100_000)]), return_flags=True)[0]
    t0 = time.perf_counter()
    core.transfer(P, src, tgt, return_flags=True)
    t1 = time.perf_counter()
    core.refine_warp(src, tgt)
    t2 = time.perf_counter()
    core.transfer(P, src, tgt, return_flags=True, refine=True)
    t3 = time.perf_counter()
    return t1 - t0, t3 - t2, t2 - t1


def run(args):
    t0 = time.perf_counter()
    cases = []                                    # (group, label, src, tgt, ts, tt, radii)
    keys = [k for case in population_cases(args.quick) for k in case]
    surfaces, septal = population_surfaces(keys)
    pop, radii = build_population(sorted(set(keys)), surfaces, septal, args.voxel_size)
    for a, b in population_cases(args.quick):
        if a not in pop or b not in pop:
            print(f"skipped {a} -> {b}: H does not fit at {args.voxel_size} mm")
            continue
        ident = np.arange(len(pop[a].vertices))
        group = "population, ED -> ES" if a[0] == b[0] else "population, people"
        cases.append((group, f"{a[0]} {a[1]} -> {b[0]} {b[1]}", pop[a], pop[b], ident, ident,
                      (radii[a], radii[b])))
    fractions = {"LV": args.fraction_lv, "RV": args.fraction_rv}
    bframes = ("000", "010") if args.quick else FRAMES
    data = {fr: prepare(fr, args.cut, fractions) for fr in bframes}
    biv = {}
    for fr in bframes:
        for v in (("LV",) if args.quick else ("LV", "RV")):
            V, F, tmpl, sept = data[fr][v]
            settings = core.FrameSettings(ventricle=v, voxel_size=args.voxel_size)
            biv[fr, v] = (core.build_frame(V, F, settings=settings, septal=sept), tmpl)
    for (a, v), (src, ts) in biv.items():
        for (b, w), (tgt, tt) in biv.items():
            if w == v and b != a and not (args.quick and b < a):
                cases.append((f"biv-me {v}", f"{a} -> {b}", src, tgt, ts, tt, (5.0, 5.0)))
    t_build = time.perf_counter() - t0
    rows = []
    for group, label, src, tgt, ts, tt, rad in cases:
        row, checks, times = measure(src, tgt, ts, tt, args.pairs, args.plain_pairs)
        row.update(group=group, label=label, radii=rad, checks=checks, t_refine=times)
        rows.append(row)
        print(f"  {group}: {label} done (refinement {times[0]:.2f} s)", file=sys.stderr, flush=True)
    timing = {}
    for group, label, src, tgt, *_ in cases:
        if group not in timing and group != "population, ED -> ES":
            timing[group] = (label, time_100k(src, tgt))
    return rows, timing, t_build


def _ratio(r, col):
    return r[col][0] / r["nearest"][0]


HCOLS = [("heights", 0), ("heights", 8)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--voxel-size", type=float, default=1.0, help="mm (default 1.0)")
    ap.add_argument("--quick", action="store_true", help="a subset: 3 population pairs, 1 ED -> ES, "
                    "biv-me LV 000 -> 010")
    ap.add_argument("--cut", choices=("fraction", "valves"), default="fraction",
                    help="biv-me base cut rule of propose_base_plane (default: fraction, the consistent one)")
    ap.add_argument("--fraction-lv", type=float, default=0.75, help="LV cut fraction (default 0.75)")
    ap.add_argument("--fraction-rv", type=float, default=0.7, help="RV cut fraction (default 0.7)")
    ap.add_argument("--pairs", type=int, nargs="+", default=[0, 4, 8, 16])
    ap.add_argument("--plain-pairs", action="store_true", help="also the landmark warp without refinement")
    args = ap.parse_args()
    args.pairs = sorted(set(args.pairs) | {0})
    rows, timing, t_build = run(args)
    ks = [k for k in args.pairs if k]
    print(f"voxel size {args.voxel_size} mm; mean / p95 distance to the known counterpart, mm\n")
    cols = ["case", "pair", "H mm", "nearest", "plain", "refined"] + [f"refined + {k}" for k in ks]
    cols += ["heights", "heights + 8"]
    if args.plain_pairs:
        cols += [f"plain + {k}" for k in ks]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        rad = "/".join(f"{x:g}" for x in r["radii"])
        vals = [r["group"], r["label"], rad, fmt(r["nearest"]), fmt(r["plain"])]
        vals += [fmt(r["refined", k]) for k in args.pairs]
        vals += [fmt(r[c]) if c in r else "–" for c in HCOLS]
        if args.plain_pairs:
            vals += [fmt(r["plain", k]) for k in ks]
        print("| " + " | ".join(vals) + " |")
    print("\nmean as a fraction of nearest point's; surfaces apart before -> after refinement (mm, "
          "common pose); monotone: adding pairs never made the refined mean worse\n")
    cols = (["case", "pair", "plain", "refined"] + [f"refined + {k}" for k in ks] + ["heights", "heights + 8"]
            + ["apart", "monotone"])
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        means = [r["refined", k][0] for k in args.pairs]
        mono = all(y <= x + 1e-9 for x, y in zip(means, means[1:]))
        b, a = r["apart", 0]
        print(f"| {r['group']} | {r['label']} | {_ratio(r, 'plain'):.2f} | "
              + " | ".join(f"{_ratio(r, ('refined', k)):.2f}" for k in args.pairs) + " | "
              + " | ".join(f"{_ratio(r, c):.2f}" if c in r else "–" for c in HCOLS)
              + f" | {b:.2f} -> {a:.2f} | {'yes' if mono else 'NO'} |")
    print("\nsummary of the ratios (median / max over the cases of each group)\n")
    groups = sorted({r["group"] for r in rows}, key=[r["group"] for r in rows].index)
    cols = ["group", "cases", "plain", "refined"] + [f"refined + {k}" for k in ks]
    cols += ["heights", "heights + 8"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for g in groups:
        rs = [r for r in rows if r["group"] == g]
        cells = []
        for col in ["plain"] + [("refined", k) for k in args.pairs] + HCOLS:
            x = [_ratio(r, col) for r in rs if col in r]
            cells.append(f"{np.median(x):.2f} / {np.max(x):.2f}" if x else "–")
        print(f"| {g} | {len(rs)} | " + " | ".join(cells) + " |")
    checks = [c for r in rows for c in r["checks"]]
    t_ref = [t for r in rows for t in r["t_refine"][:1]]
    worst = max(c["land"] for c in checks)
    print(f"\nlandmark vertices: warped flat position off its target's by at most {worst:.1e}; "
          f"transferred, at most {max(c['land_mm'] for c in checks):.1e} mm from their counterparts "
          f"({sum(c['flagged'] for c in checks)} whose forward map was flagged left out); "
          f"flipped flat triangles under the refined warps: {sum(c['flipped'] for c in checks)}; "
          f"halved steps: {sum(c['backoffs'] for c in checks)}")
    print(f"refinement (no pairs, first call): median {np.median(t_ref):.2f} s, max {np.max(t_ref):.2f} s "
          f"over {len(t_ref)} cases")
    for g, (label, (tp, tr, hit)) in timing.items():
        print(f"100 k points, {g} {label}: plain transfer {tp:.2f} s, refined transfer {tr:.2f} s "
              f"(refinement cached; the cache hit {1e3 * hit:.2f} ms)")
    print(f"frames built in {t_build:.1f} s")


if __name__ == "__main__":
    main()
