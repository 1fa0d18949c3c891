"""The paper's experiments (Paun et al. 2017, §5.3-5.5), reproducible: tables + PNGs, one command.

    python bench/bench_analysis.py                 # all experiments, 1 mm voxels (~4 min, 2 cores)
    python bench/bench_analysis.py --only distortion partitions --out out/paper
    python bench/bench_analysis.py --voxel-size 0.75 --points 4000
    python bench/bench_analysis.py --only partitions --readme-images   # docs/images/{bullseye,segments}.png

Experiments (``--only`` names):

- ``distortion`` (§5.3.1, Fig. 12): the §4.1 circumferential and longitudinal tubes of the
  hemisphere and of the Cobiveco LV mapped to the disk; deviation of the longitudinal
  centrelines from straight rays (distance to the best line through the apex) and of the
  circumferential ones from circles (|r - mean r| per curve), disk units.
- ``reconstruction`` (§5.3.2, Table 2): forward then inverse map of a synthetic trabeculated M
  in every embedded heart (Cobiveco LV/RV, biv-me frames 000/005/010 LV/RV), error in mm.
- ``sensitivity`` (§5.4, Fig. 14): one septal landmark moved, both towards / away from each
  other, the apex moved in 4 directions, by 1, 3 and 5 mm; displacement of mapped points of M
  on the disk (mean +- sd) and a picture of the change of S's flat map at 5 mm.
- ``overlap`` (§5.5.2, Fig. 20): M of the Cobiveco LV transferred into the biv-me LV and back,
  pictured over the target surface.
- ``partitions`` (§5.5.4, Fig. 22-23): the equal-thirds and landmark Cerqueira partitions and
  the disk partition side by side on two hearts, in 3-D and on the disk, with their agreement
  (fraction of S's area with the same label); and the per-segment measures of M (CSV) with
  their bull's-eye; the segments on the heart, on the disk and (M) in the cylinder.

Times are wall and process CPU seconds (the machine is shared).  Markdown tables go to stdout
and to ``OUT/tables.md``; pictures and CSV files to ``OUT`` (default ``out/paper``).
"""

import argparse
import os
import shutil
import time

import numpy as np

import core
from core import analysis, synthetic

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

LV_SEPTAL = (717, 4468)        # Cobiveco geo2 LV (bench/bench_frame.py)
TURQUOISE, GREY = (0.10, 0.75, 0.75), (0.80, 0.80, 0.80)
_LINES = []


def emit(text=""):
    print(text, flush=True)
    _LINES.append(text)


def table(rows, cols, title):
    emit(f"### {title}\n")
    emit("| " + " | ".join(cols) + " |")
    emit("|" + "---|" * len(cols))
    for r in rows:
        emit("| " + " | ".join(str(r.get(c, "")) for c in cols) + " |")
    emit()


class Clock:
    def __init__(self):
        self.w, self.c = time.perf_counter(), time.process_time()

    def __str__(self):
        return f"{time.perf_counter() - self.w:.1f} s wall, {time.process_time() - self.c:.1f} s CPU"


# --- the embedded hearts --------------------------------------------------------------------
def _data(*p):
    return os.path.join(ROOT, "data", *p)


def _cut(V, F):
    V, F, _ = core.repair_surface(V, F, steps=("merge_duplicate_vertices", "make_winding_consistent"))
    V2, F2, _ = core.cut_by_plane(V, F, *core.propose_base_plane(V, F))
    return V2, F2


def hearts():
    """{name: dict(LV=(V, F, septal), RV=(V, F, septal))} of the embedded data."""
    out = {}
    lv = core.read_mesh(_data("cobiveco_geo2", "heart_endo_lv.ply"))
    rv = core.read_mesh(_data("cobiveco_geo2", "heart_endo_rv.ply"))
    i, j, _ = core.propose_rv_insertions(*lv, *rv)
    out["Cobiveco geo2"] = {"LV": (*lv, LV_SEPTAL), "RV": (*rv, (i, j))}
    for fr in ("000", "005", "010"):
        lv = _cut(*core.read_mesh(_data("bivme_patient1", f"patient1_LV_ENDOCARDIAL_{fr}.obj")))
        rv = _cut(*core.read_mesh(_data("bivme_patient1", f"patient1_RV_ENDOCARDIAL_{fr}.obj")))
        i, j, _ = core.propose_rv_insertions(*lv, *rv)
        left, right, _ = core.lv_septal_from_rv(*lv, rv[0][[i, j]])
        out[f"biv-me {fr}"] = {"LV": (*lv, (left, right)), "RV": (*rv, (i, j))}
    return out


def build(V, F, ventricle, septal, args, **kw):
    return core.build_frame(V, F, ventricle, septal, voxel_size=args.voxel_size, **kw)


def grid_png(paths, cols, out):
    """Compose PNG files into one picture, ``cols`` per row."""
    imgs = [analysis.read_png(p) for p in paths]
    h = max(i.shape[0] for i in imgs)
    w = max(i.shape[1] for i in imgs)
    tiles = [np.pad(i, ((0, h - i.shape[0]), (0, w - i.shape[1]), (0, 0)), constant_values=255) for i in imgs]
    tiles += [np.full_like(tiles[0], 255)] * (-len(tiles) % cols)
    rows = [np.concatenate(tiles[k:k + cols], axis=1) for k in range(0, len(tiles), cols)]
    analysis.write_png(out, np.concatenate(rows, axis=0))
    for p in paths:
        os.remove(p)
    return out


# --- §5.3.1 distortion ----------------------------------------------------------------------
def _deviation(frame, curves, kind):
    devs = []
    for c in curves:
        xy = frame.forward(c, return_flags=True)[0][:, :2]
        if kind == "circumferential":
            r = np.hypot(xy[:, 0], xy[:, 1])
            devs.append(np.abs(r - r.mean()))
        else:
            u = np.linalg.svd(xy, full_matrices=False)[2][0]     # best line through the apex
            devs.append(np.abs(xy[:, 0] * u[1] - xy[:, 1] * u[0]))
    d = np.concatenate(devs)
    return d, np.array([x.max() for x in devs])


def exp_distortion(args, H):
    rows = []
    V, F = synthetic.hemisphere(30.0, 1.0)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    cases = [("hemisphere r 30 mm", build(V, F, "LV", (il, ir), args, apex=ap, radial_exponent=1.0)),
             ("Cobiveco LV", build(*H["Cobiveco geo2"]["LV"][:2], "LV", LV_SEPTAL, args))]
    pics = []
    for name, fr in cases:
        _, _, circ = synthetic.circumferential_tubes(fr.vertices, fr.faces, n_planes=8)
        _, _, long = synthetic.longitudinal_tubes(fr.vertices, fr.faces, angle_step=30.0)
        pts, fam = [], []
        for kind, curves in (("circumferential", circ), ("longitudinal", long)):
            d, per = _deviation(fr, curves, kind)
            rows.append({"surface": name, "tubes": f"{len(curves)} {kind}",
                         "deviation mean": f"{d.mean():.4f}", "p95": f"{np.percentile(d, 95):.4f}",
                         "max": f"{d.max():.4f}", "worst curve max": f"{per.max():.4f}"})
            for c in curves:
                pts.append(fr.forward(c, return_flags=True)[0])
                fam.append(np.full(len(c), 1 if kind == "circumferential" else 4))
        path = os.path.join(args.out, f"_dist_{len(pics)}.png")
        core.cylinder_top(np.concatenate(pts), path, values=np.concatenate(fam), cmap="segments",
                          title=f"{name}: tube centrelines on the disk", point_size=2.0)
        pics.append(path)
    grid_png(pics, 2, os.path.join(args.out, "distortion.png"))
    table(rows, ["surface", "tubes", "deviation mean", "p95", "max", "worst curve max"],
          "Distortion of the §4.1 tubes on the disk (disk units; n = 1 on the hemisphere, 1/3 on the LV)")


# --- §5.3.2 reconstruction ------------------------------------------------------------------
def exp_reconstruction(args, H):
    rows = []
    for name, h in H.items():
        for vent in ("LV", "RV"):
            V, F, septal = h[vent]
            clock = Clock()
            try:
                fr = build(V, F, vent, septal, args)
                MV, _ = synthetic.trabeculated_ventricle(V, F, seed=0, n_strands=30)
            except core.CardioMapError as exc:
                rows.append({"heart": name, "ventricle": vent, "note": str(exc)[:80]})
                continue
            P = MV[np.random.default_rng(0).choice(len(MV), min(args.points, len(MV)), replace=False)]
            c, fl = fr.forward(P, return_flags=True)
            back, fl2 = fr.inverse(c, return_flags=True)
            e = np.linalg.norm(back - P, axis=1)
            rows.append({"heart": name, "ventricle": vent, "S vertices": len(V), "points": len(P),
                         "flagged": int(np.count_nonzero(fl | fl2)), "mean mm": f"{e.mean():.2e}",
                         "sd mm": f"{e.std():.2e}", "p95 mm": f"{np.percentile(e, 95):.2e}",
                         "max mm": f"{e.max():.2e}", "time": str(clock)})
    table(rows, ["heart", "ventricle", "S vertices", "points", "flagged", "mean mm", "sd mm", "p95 mm",
                 "max mm", "time", "note"],
          "Reconstruction error |inverse(forward(p)) - p| of synthetic trabeculae "
          f"(voxel {args.voxel_size} mm)")


# --- §5.4 landmark sensitivity ----------------------------------------------------------------
def _walk(V, loop, index, mm, step):
    """The boundary vertex ``mm`` of arc length from ``index`` along the loop (step +1 / -1)."""
    k = int(np.flatnonzero(loop == index)[0])
    acc = 0.0
    while acc < mm:
        nxt = (k + step) % len(loop)
        acc += float(np.linalg.norm(V[loop[nxt]] - V[loop[k]]))
        k = nxt
    return int(loop[k])


def _schemes(fr, mm):
    """{scheme: (septal, apex)} with the landmarks moved by ``mm``."""
    V, loop, lm = fr.vertices, core.boundary_loops(fr.faces)[0], fr.landmarks
    pos = {int(v): i for i, v in enumerate(loop)}
    gap = (pos[lm.right] - pos[lm.left]) % len(loop)
    towards = 1 if gap < len(loop) / 2 else -1          # loop direction from P_L to P_R, septal side
    _, _, mid, ant = analysis.septal_directions(fr)
    left_out, left_in = (_walk(V, loop, lm.left, mm, s) for s in (-towards, towards))
    right_out, right_in = (_walk(V, loop, lm.right, mm, s) for s in (towards, -towards))
    out = {"P_L moved": ((left_out, lm.right), lm.apex), "P_R moved": ((lm.left, right_out), lm.apex),
           "both towards": ((left_in, right_in), lm.apex), "both away": ((left_out, right_out), lm.apex)}
    for name, d in (("septal", mid), ("lateral", -mid), ("anterior", ant), ("inferior", -ant)):
        target = V[lm.apex] + mm * d
        out[f"apex {name}"] = ((lm.left, lm.right), int(np.argmin(np.linalg.norm(V - target, axis=1))))
    return out


def exp_sensitivity(args, H):
    V, F, septal = H["Cobiveco geo2"]["LV"]
    base = build(V, F, "LV", septal, args)
    MV, _ = synthetic.trabeculated_ventricle(V, F, seed=0, n_strands=30)
    P = MV[np.random.default_rng(1).choice(len(MV), min(args.points, len(MV)), replace=False)]
    c0 = base.forward(P, return_flags=True)[0]
    rows, pics = {}, []
    clock = Clock()
    for mm in args.distances:
        for scheme, (sep, ap) in _schemes(base, mm).items():
            fr = build(V, F, "LV", sep, args, apex=ap)
            c = fr.forward(P, return_flags=True)[0]
            d = np.linalg.norm(c[:, :2] - c0[:, :2], axis=1)
            rows.setdefault(scheme, {"scheme": scheme})[f"{mm:g} mm"] = f"{d.mean():.4f} ± {d.std():.4f}"
            if mm == max(args.distances):
                du = np.linalg.norm(fr.surface_uv - base.surface_uv, axis=1)
                path = os.path.join(args.out, f"_sens_{len(pics)}.png")
                core.flat_map(base, du, path, f"{scheme} {mm:g} mm", "disk units", vmin=0.0, vmax=0.1,
                              partition=core.frame_partition(base), width=420, height=360)
                pics.append(path)
    grid_png(pics, 4, os.path.join(args.out, "sensitivity.png"))
    table(list(rows.values()), ["scheme"] + [f"{mm:g} mm" for mm in args.distances],
          f"Landmark sensitivity, Cobiveco LV: displacement of {len(P)} mapped points of M on the disk "
          f"(mean ± sd, disk units; {clock})")


# --- §5.5.2 overlap ---------------------------------------------------------------------------
def exp_overlap(args, H):
    a, b = H["Cobiveco geo2"]["LV"], H["biv-me 000"]["LV"]
    fa, fb = build(*a[:2], "LV", a[2], args), build(*b[:2], "LV", b[2], args)
    rows, pics = [], []
    for (na, fra, Sa), (nb, frb, Sb) in ((("Cobiveco LV", fa, a), ("biv-me 000 LV", fb, b)),
                                         (("biv-me 000 LV", fb, b), ("Cobiveco LV", fa, a))):
        MV, MF = synthetic.trabeculated_ventricle(*Sa[:2], seed=0, n_strands=30)
        ca = fra.forward(MV, return_flags=True)[0]
        moved = frb.inverse(ca, return_flags=True)[0]
        cb, flags = frb.forward(moved, return_flags=True)
        rows.append({"M of": na, "into": nb, "vertices": len(MV),
                     "outside target": int(np.count_nonzero(flags & core.constants.FLAG_OUTSIDE_S)),
                     "depth kept (mean abs)": f"{np.abs(cb[:, 2] - ca[:, 2]).mean():.2e}",
                     "disk kept (mean)": f"{np.linalg.norm(cb[:, :2] - ca[:, :2], axis=1).mean():.2e}"})
        side, up = _views(frb)
        VB, FB = Sb[0], Sb[1]
        far = VB[FB].mean(axis=1) @ side > VB.mean(axis=0) @ side     # cut away the near half of S
        path = os.path.join(args.out, f"_ov_{len(pics)}.png")
        core.surface_view([(VB, FB[far], None, GREY), (moved, MF, None, TURQUOISE)], path,
                          direction=side, up=up, title=f"M of {na} in {nb} (near half of S cut away)")
        pics.append(path)
    grid_png(pics, 2, os.path.join(args.out, "overlap.png"))
    table(rows, ["M of", "into", "vertices", "outside target", "depth kept (mean abs)", "disk kept (mean)"],
          "Two hearts mapped onto each other's surfaces (turquoise: the transferred M, grey: the target S)")


# --- §5.5.4 partitions and measures -----------------------------------------------------------
def _views(fr):
    """Viewing direction and up vector: the heart seen from its anterior side, base up."""
    _, axis, _, ant = analysis.septal_directions(fr)
    return -ant, axis


def exp_partitions(args, H):
    rows = []
    for name in ("Cobiveco geo2", "biv-me 000"):
        V, F, septal = H[name]["LV"]
        fr = build(V, F, "LV", septal, args)
        part = core.frame_partition(fr)
        labs = {"Cerqueira equal thirds": core.cerqueira_segments(fr, V, "equal"),
                "Cerqueira landmarks": core.cerqueira_segments(fr, V, "landmarks"),
                "disk (this frame)": core.surface_labels(fr, part)}
        agree = core.disk_vs_planes(fr, part)
        rows.append({"heart": name, "disk vs equal thirds": f"{agree['equal']:.3f}",
                     "disk vs landmark planes": f"{agree['landmarks']:.3f}",
                     "apex cap share (disk / planes)": f"{agree['per_segment'][17][0]:.3f} / "
                                                       f"{agree['per_segment'][17][1]:.3f}"})
        d, up = _views(fr)
        pics = []
        for k, (title, lab) in enumerate(labs.items()):
            p3, p2 = (os.path.join(args.out, f"_part_{k}_{s}.png") for s in ("3d", "2d"))
            core.surface_view([(V, F, lab, None)], p3, direction=d, up=up, title=title, cmap="segments",
                              width=420, height=400)
            core.flat_map(fr, lab, p2, title, partition=part, cmap="segments", width=420, height=400)
            pics.append((p3, p2))
        slug = name.split()[0].lower().replace("-", "")
        grid_png([p for p, _ in pics] + [q for _, q in pics], 3,
                 os.path.join(args.out, f"partitions_{slug}.png"))
    table(rows, ["heart", "disk vs equal thirds", "disk vs landmark planes",
                 "apex cap share (disk / planes)"],
          "Agreement of the disk partition with Cerqueira's plane partitions (fraction of S's area)")
    exp_measures(args, H)


def exp_measures(args, H):
    V, F, septal = H["Cobiveco geo2"]["LV"]
    fr = build(V, F, "LV", septal, args)
    MV, MF = synthetic.trabeculated_ventricle(V, F, seed=0)
    clock = Clock()
    part = core.frame_partition(fr)
    coords = fr.forward(MV, return_flags=True)[0]
    tab = core.segment_measures(fr, MV, MF, part, coords=coords)
    tab.to_csv(os.path.join(args.out, "measures_cobiveco_lv.csv"))
    seg = core.surface_labels(fr, part)
    d, up = _views(fr)
    pics = [os.path.join(args.out, f"_seg_{k}.png") for k in range(3)]
    core.surface_view([(V, F, seg, None)], pics[0], direction=d, up=up, title="on the heart (S)",
                      cmap="segments", width=360, height=340)
    core.flat_map(fr, seg, pics[1], "on the flat disk (S)", partition=part, cmap="segments",
                  width=360, height=340)
    core.cylinder_top(coords, pics[2], values=part.labels(coords), partition=part, cmap="segments",
                      title="M in the cylinder, from above", width=360, height=340, point_size=1.0)
    grid_png(pics, 3, os.path.join(args.out, "segments.png"))
    emit(f"### Per-segment measures of the synthetic M of the Cobiveco LV ({len(MV)} vertices; "
         f"box sizes {tab.box_sizes} mm; {clock})\n\n```\n{tab.summary()}\n```\n")
    core.bullseye(tab.value("fractal_dimension"), os.path.join(args.out, "bullseye_fd.png"),
                  "Fractal dimension of M per AHA segment", "D")
    core.bullseye(tab.value("depth_p95"), os.path.join(args.out, "bullseye_extent.png"),
                  "Trabecular extent (depth p95)", "d")
    core.bullseye({k: float(k) for k in range(1, 18)}, os.path.join(args.out, "bullseye_numbers.png"),
                  "AHA 17 segments", cmap="segments")


EXPERIMENTS = {"distortion": exp_distortion, "reconstruction": exp_reconstruction,
               "sensitivity": exp_sensitivity, "overlap": exp_overlap, "partitions": exp_partitions}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="+", choices=list(EXPERIMENTS), default=list(EXPERIMENTS))
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "paper"))
    ap.add_argument("--voxel-size", type=float, default=1.0, help="mm (default 1.0)")
    ap.add_argument("--points", type=int, default=2000, help="points of M per map (default 2000)")
    ap.add_argument("--distances", type=float, nargs="+", default=[1.0, 3.0, 5.0],
                    help="landmark moves, mm (default 1 3 5)")
    ap.add_argument("--readme-images", action="store_true",
                    help="also copy the bull's-eye and the segment pictures to docs/images/")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    clock = Clock()
    H = hearts()
    emit(f"# CardioMap: the paper's experiments (voxel {args.voxel_size} mm, {args.points} points)\n")
    for name in args.only:
        c = Clock()
        EXPERIMENTS[name](args, H)
        emit(f"_{name}: {c}_\n")
    if args.readme_images and "partitions" in args.only:
        for src, dst in (("bullseye_fd.png", "bullseye.png"), ("segments.png", "segments.png")):
            shutil.copyfile(os.path.join(args.out, src), os.path.join(ROOT, "docs", "images", dst))
    emit(f"_total: {clock}_")
    with open(os.path.join(args.out, "tables.md"), "w") as fh:
        fh.write("\n".join(_LINES) + "\n")


if __name__ == "__main__":
    main()
