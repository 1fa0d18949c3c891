"""Sequence benchmark (issue 20, "the beating heart"): does a mesh transferred onto every frame of
a cardiac cycle follow the wall's motion?

    python bench/bench_sequence.py                      # 1.0 mm voxels, biv-me and the population
    python bench/bench_sequence.py --voxel-size 0.75 --points 50000 --people 4

Sequences, each on surfaces of one fitted template (vertex i <-> vertex i across frames):

- **biv-me** patient 1, frames 000 / 005 / 010 (data/bivme_patient1), LV and RV.  The RV meshes are
  repaired first (duplicated seam vertices merged, winding made consistent), as in
  bench/bench_correspondence.py.  Every frame is cut by the *template's* faces below frame 000's
  consistent base plane (``core.propose_base_plane(rule="fraction")``, 0.75 LV / 0.7 RV): the same
  faces on every frame, so the cut surfaces share one template (a plane cut per frame would add
  different new vertices to each and break that).  Septal landmarks from frame 000
  (``core.propose_rv_insertions``, ``core.lv_septal_from_rv``), the same template vertices on every
  frame.
- **population**: the CAP LV population model (data/cap_lv_population, if present: it is copied
  there with its licence by the correspondence work; skipped with a message otherwise), end-diastole
  (ED) -> end-systole (ES) of one person, with three phases in between interpolated linearly on
  the template (ED, 1/4, 1/2, 3/4, ES), so that jitter can be measured.  ``core.prepare_surface``
  (the seam merged, the collapsed apex dropped, the same on every phase); septal landmarks: the same
  two template vertices of the base rim for everyone.  Some ES bases are so non-circular that the
  default hemisphere H of 5 mm reaches S: such frames are built with the largest radius of
  5 / 4 / 3 / 2 / 1.5 / 1 mm that fits, and the table says which.  Also one *cross-person* sequence: the
  source is another person's ED.

M is a set of wall-attached points: random points on the source's S triangles (uniform barycentric
coordinates) plus S's vertices.  Source = the first frame of the sequence (cross-person: another
person's ED).  For every frame k, the points transferred there, p_k, are compared with the
*template motion* g_k of their landing point on frame 0 (its triangle and barycentric coordinates
on frame 0's S, the same on frame k's S).  Rules:

- ``per frame``   : ``core.transfer`` onto each frame on its own
  (``transfer_sequence(follow_template=False)``)
- ``template``    : ``core.transfer_sequence`` (the template's barycentric motion; the default)
- ``dense pairs`` : ``core.transfer`` from frame 0 to frame k with every interior template vertex
  (all but the rim and the two frames' apexes) as a landmark pair (the alternative the template
  rule was chosen over); its time and refusals are reported.
- ``spread pairs`` : the same with a thinned subset: 64 template vertices spread by farthest-point
  sampling, more than 5 mm from the apexes.

Columns: flagged: points left out of the statistics of that rule because a map flagged them on
some frame (on the population: points of S above its fitted base plane, the model's base being
open and not planar; they are projected onto the plane even on frame 0); mean / p95 / max of
|p_k - g_k| in mm over the frames after the first (frame 0 is the same for every rule), and the
share of those above 0.5 mm; jitter:
mean over points and inner frames of |p_{k-1} - 2 p_k + p_{k+1}|, and of the template's own
|g_{k-1} - 2 g_k + g_{k+1}|; excess jitter: mean |second difference of p - that of g|; time of
the rule over the whole sequence.  Cross-person: also the mean distance to the true counterpart
(template vertex i of the source <-> vertex i of the target).
"""

import argparse
import csv
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import core  # noqa: E402

BIVME = os.path.join(ROOT, "data", "bivme_patient1")
POP = os.path.join(ROOT, "data", "cap_lv_population")
FRAMES = ("000", "005", "010")
REPAIR = ("merge_duplicate_vertices", "make_winding_consistent")
RADII = (5.0, 4.0, 3.0, 2.0, 1.5, 1.0)
PHASES = (0.0, 0.25, 0.5, 0.75, 1.0)
THIN = 64                     # landmark pairs of the "spread pairs" rule


# --- surfaces -----------------------------------------------------------------------------
def _template_cut(Vs, F, fraction):
    """Keep the template faces wholly below frame 0's consistent base plane -> (Vs', F')."""
    o, nrm = core.propose_base_plane(Vs[0], F, rule="fraction", fraction=fraction)
    below = (Vs[0] - o) @ nrm < 0
    keep = below[F].all(axis=1)
    used = np.unique(F[keep])
    new = np.full(len(Vs[0]), -1, np.int64)
    new[used] = np.arange(len(used))
    return [V[used] for V in Vs], new[F[keep]], used


def bivme(ventricle, fraction):
    """The three biv-me frames of one ventricle, cut by the same template faces."""
    Vs, F0 = [], None
    for fr in FRAMES:
        V, F = core.read_mesh(os.path.join(BIVME, f"patient1_{ventricle}_ENDOCARDIAL_{fr}.obj"))
        V2, F2, _ = core.repair_surface(V, F, steps=REPAIR)
        if F0 is not None and not np.array_equal(F2, F0):
            raise SystemExit(f"biv-me {ventricle}: repair gave other faces on frame {fr}")
        F0 = F2
        Vs.append(V2)
    return _template_cut(Vs, F0, fraction)


def population_subjects():
    with open(os.path.join(POP, "subjects.csv")) as fh:
        return [(r["subject"], r["group"], r["ed_endo"], r["es_endo"]) for r in csv.DictReader(fh)]


def population(files):
    """ED and ES of one person, prepared the same way -> (V_ED, V_ES, F)."""
    out, F0 = [], None
    for name in files:
        V, F = core.read_mesh(os.path.join(POP, name))
        V2, F2, _ = core.prepare_surface(V, F)
        if F0 is not None and not np.array_equal(F2, F0):
            raise SystemExit(f"{name}: prepare_surface gave other faces than on the other phase")
        F0 = F2
        out.append(V2)
    return out[0], out[1], F0


def build(V, F, ventricle, septal, voxel):
    """A frame, with the largest hemisphere radius of RADII that fits -> (frame, radius)."""
    last = None
    for r in RADII:
        try:
            s = core.FrameSettings(ventricle=ventricle, voxel_size=voxel, hemisphere_radius=r)
            return core.build_frame(V, F, settings=s, septal=septal), r
        except core.InputError as e:
            last = e
    raise last


# --- measures -----------------------------------------------------------------------------
def wall_points(V, F, n, seed=0):
    rng = np.random.default_rng(seed)
    tri = rng.integers(0, len(F), n)
    bary = rng.dirichlet([1.0, 1.0, 1.0], n)
    return np.vstack([np.einsum("ij,ijk->ik", bary, V[F[tri]]), V])


def template_motion(p0, frames):
    """The template's motion g_k (K, n, 3) of points p0 on frame 0's S."""
    f0 = frames[0]
    ok = np.all(np.isfinite(p0), axis=1)
    _, tri, bary = core.nearest_on_surface(f0.vertices, f0.faces, p0[ok])
    g = np.full((len(frames), len(p0), 3), np.nan)
    for k, f in enumerate(frames):
        g[k, ok] = np.einsum("ij,ijk->ik", bary, f.vertices[f.faces[tri]])
    return g


def measure(pos, g, ok):
    """Errors and jitter over the points ``ok`` (mapped without a flag on every frame)."""
    pos, g = pos[:, ok], g[:, ok]
    err = np.linalg.norm(pos[1:] - g[1:], axis=2).ravel()
    err = err[np.isfinite(err)]
    if len(err) == 0:                                    # every frame refused
        err = np.array([np.nan])
    d2p = pos[:-2] - 2 * pos[1:-1] + pos[2:]
    d2g = g[:-2] - 2 * g[1:-1] + g[2:]
    jit = np.nanmean(np.linalg.norm(d2p, axis=2)) if len(pos) > 2 else np.nan
    jig = np.nanmean(np.linalg.norm(d2g, axis=2)) if len(pos) > 2 else np.nan
    exc = np.nanmean(np.linalg.norm(d2p - d2g, axis=2)) if len(pos) > 2 else np.nan
    return dict(mean=err.mean(), p95=np.percentile(err, 95), max=err.max(), over=np.mean(err > 0.5),
                jitter=jit,
                jitter_template=jig, excess=exc)


def dense_pairs(p0, frames, k_max=None, apex_clearance=5.0):
    """Frame 0 -> frame k with every interior template vertex as a landmark pair, or (``k_max``)
    that many spread by farthest-point sampling, ``apex_clearance`` mm away from both apexes."""
    f0 = frames[0]
    out = np.full((len(frames), len(p0), 3), np.nan)
    flags = np.zeros((len(frames), len(p0)), np.int64)
    out[0] = p0
    fails, n = [], []
    for k, f in enumerate(frames[1:], start=1):
        fixed = np.concatenate([f0.boundary, f.boundary, [f0.landmarks.apex, f.landmarks.apex]])
        inner = np.setdiff1d(np.arange(len(f0.vertices)), fixed)     # the apex is the frame's fixed point
        if k_max is not None:
            V = f0.vertices
            near = np.min([np.linalg.norm(V[inner] - V[a], axis=1)
                           for a in (f0.landmarks.apex, f.landmarks.apex)], axis=0)
            inner = inner[near > apex_clearance]
            d = np.linalg.norm(V[inner] - V[f0.landmarks.apex], axis=1)
            pick = []
            for _ in range(min(k_max, len(inner))):
                j = int(np.argmax(d))
                pick.append(inner[j])
                d = np.minimum(d, np.linalg.norm(V[inner] - V[inner[j]], axis=1))
            inner = np.array(pick, np.int64)
        lm = np.column_stack([inner, inner])
        n.append(len(lm))
        try:
            out[k], flags[k] = core.transfer(p0, f0, f, landmarks=lm, return_flags=True)
        except core.InputError as e:
            fails.append(f"frame {k}: {str(e)[:100]}")
    return out, flags, fails, min(n)


def _pairs_note(n, fails):
    if not fails:
        return f"{n} pairs"
    return f"{n} pairs; refused on {len(fails)} frame(s), e.g. {fails[0]}"


def run_case(label, source, frames, P, truth=None):
    """All rules on one sequence -> list of table rows."""
    rows = []
    t = time.perf_counter()
    tmpl = core.transfer_sequence(P, source, frames)
    t_tmpl = time.perf_counter() - t
    assert tmpl.follows_template, tmpl.notes
    g = template_motion(tmpl.positions[0], frames)
    t = time.perf_counter()
    per = core.transfer_sequence(P, source, frames, follow_template=False)
    t_per = time.perf_counter() - t
    t = time.perf_counter()
    dense, dflags, fails, n_pairs = dense_pairs(tmpl.positions[0], frames)
    dflags |= tmpl.flags[0]
    t_dense = time.perf_counter() - t
    t = time.perf_counter()
    thin, tflags, tfails, n_thin = dense_pairs(tmpl.positions[0], frames, k_max=THIN)
    tflags |= tmpl.flags[0]
    t_thin = time.perf_counter() - t
    for rule, pos, flags, secs, note in (
            ("per frame", per.positions, per.flags, t_per, ""),
            ("template", tmpl.positions, tmpl.flags, t_tmpl, ""),
            ("dense pairs", dense, dflags, t_dense, _pairs_note(n_pairs, fails)),
            ("spread pairs", thin, tflags, t_thin, _pairs_note(n_thin, tfails))):
        ok = ~np.any(flags, axis=0)
        m = measure(pos, g, ok)
        m.update(case=label, rule=rule, secs=secs, note=note, n=len(P), K=len(frames),
                 flagged=int(np.count_nonzero(~ok)))
        if truth is not None:
            e = np.linalg.norm(pos[:, ok] - truth[:, ok], axis=2)
            m["truth"] = float(np.nanmean(e))
        rows.append(m)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--voxel-size", type=float, default=1.0, help="mm (default 1.0)")
    ap.add_argument("--points", type=int, default=20000, help="random wall points (default 20000)")
    ap.add_argument("--people", type=int, default=4, help="population people (default 4: 2 + 2 groups)")
    args = ap.parse_args()
    rows, built = [], []
    t0 = time.perf_counter()
    for v, fraction in (("LV", 0.75), ("RV", 0.7)):
        Vs, F, used = bivme(v, fraction)
        if v == "RV":
            lvV, lvF, _ = bivme("LV", 0.75)
            i, j, _ = core.propose_rv_insertions(lvV[0], lvF, Vs[0], F)
            septal = (int(i), int(j))
        else:
            rvV, rvF, _ = bivme("RV", 0.7)
            i, j, _ = core.propose_rv_insertions(Vs[0], F, rvV[0], rvF)
            left, right, _ = core.lv_septal_from_rv(Vs[0], F, rvV[0][[i, j]])
            septal = (int(left), int(right))
        frames = []
        for fr, V in zip(FRAMES, Vs):
            f, r = build(V, F, v, septal, args.voxel_size)
            frames.append(f)
            built.append(f"biv-me {v} {fr}: H {r:g} mm")
        P = wall_points(Vs[0], F, args.points)
        rows += run_case(f"biv-me {v} 000/005/010", frames[0], frames, P)
    if not os.path.isdir(POP):
        print(f"(population skipped: {os.path.relpath(POP, ROOT)} is not here; it comes with the "
              "correspondence bench's data)\n")
    else:
        subj = population_subjects()
        groups = sorted({s[1] for s in subj})
        pick = [s for g in groups for s in [x for x in subj if x[1] == g][: max(1, args.people // 2)]]
        seqs = {}
        for name, group, ed, es in pick[: args.people]:
            Ved, Ves, F = population((ed, es))
            if not seqs:
                loop = core.boundary_loops(F)[0]
                # Left inferior: the later vertex (the CAP loops run clockwise about the long axis)
                septal = (int(loop[len(loop) // 3]), int(loop[0]))
            frames = []
            for ph in PHASES:
                f, r = build((1 - ph) * Ved + ph * Ves, F, "LV", septal, args.voxel_size)
                frames.append(f)
                built.append(f"{name} phase {ph:g}: H {r:g} mm")
            seqs[name] = (group, frames, Ved, F)
            P = wall_points(Ved, F, args.points)
            rows += run_case(f"{name} ({group}) ED->ES", frames[0], frames, P)
        names = list(seqs)
        if len(names) >= 2:
            a, b = names[0], names[-1]
            src = seqs[a][1][0]
            Va, F = seqs[a][2], seqs[a][3]
            rng = np.random.default_rng(1)
            tri = rng.integers(0, len(F), args.points)
            bary = rng.dirichlet([1.0, 1.0, 1.0], args.points)
            P = np.einsum("ij,ijk->ik", bary, Va[F[tri]])
            truth = np.stack([np.einsum("ij,ijk->ik", bary, f.vertices[F[tri]]) for f in seqs[b][1]])
            rows += run_case(f"{a} ED -> {b} ED->ES", src, seqs[b][1], P, truth)
    total = time.perf_counter() - t0
    print(f"voxel size {args.voxel_size} mm; {args.points} random wall points + S's vertices per "
          "case; error = distance to the template motion of the frame-0 landing point, over the "
          "frames after the first, mm\n")
    print("| sequence | frames | rule | flagged | mean | p95 | max | > 0.5 mm | jitter (template's own) | "
          "excess jitter | vs true counterpart | time, s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if not np.isfinite(r["mean"]):
            print(f"| {r['case']} | {r['K']} | {r['rule']} ({r['note']}) | – | – | – | – | – | – | – | – | "
                  f"{r['secs']:.1f} |")
            continue
        jt = "–" if not np.isfinite(r["jitter"]) else f"{r['jitter']:.3f} ({r['jitter_template']:.3f})"
        ex = "–" if not np.isfinite(r["excess"]) else f"{r['excess']:.3f}"
        tr = f"{r['truth']:.2f}" if "truth" in r else "–"
        note = f" ({r['note']})" if r["note"] else ""
        print(f"| {r['case']} | {r['K']} | {r['rule']}{note} | {r['flagged']} | {r['mean']:.3g} | "
              f"{r['p95']:.3g} | {r['max']:.3g} | {100 * r['over']:.2f} % | {jt} | {ex} | {tr} | "
              f"{r['secs']:.1f} |")
    print("\nframes: " + "; ".join(built))
    print(f"\ntotal {total:.0f} s wall")


if __name__ == "__main__":
    main()
