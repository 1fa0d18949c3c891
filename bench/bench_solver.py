"""Benchmark of core.frame.solver on the voxel Laplace systems of the field stage.

Domains (7-point stencil, sub-voxel Dirichlet boundaries after Gibou et al. 2002, exact crossing
fractions; the matrix builder is core.synthetic.gibou_system, also used by the solver tests):

- ``sphere``: between concentric spheres R = 30 mm (u = -1) and r = 5 mm (u = +1);
- ``lv``: LV-like cavity, the half ellipsoid of semi-axes 30 x 30 x 90 mm below the base plane
  z = 0 (zero flux through the plane: links dropped) minus a 5 mm ball centred on the plane
  (u = +1), u = -1 on the ellipsoid.  Its box is 60 x 60 x 90 mm.

Solvers: ``amg`` = core.LaplaceSolver (default MultigridOptions: unsmoothed 2x2x2 aggregation,
W-cycle, coarse correction x1.5, damped Jacobi); variants of it (other MultigridOptions):
``ua-v`` = plain V-cycle without over-correction, ``sa-v`` = classic smoothed aggregation
V-cycle (prolongators smoothed on every level, Chebyshev degree 2), ``sa1-w`` = smoothed
prolongator on the finest level only, W-cycle below;
``jacobi`` = CG preconditioned by the diagonal (core.conjugate_gradient); ``pyamg`` =
pyamg.smoothed_aggregation_solver + CG (only if pyamg is installed; it is a bench-only
comparison, core never imports it).  All stop at ||b - A x|| / ||b|| <= rtol (1e-10).

Times are wall-clock seconds, the best of ``--repeat`` runs; ``cpu s`` is the process CPU time
of setup + solve (the machine is shared: the load average is printed, and under load the wall
time is up to twice the CPU time).  Memory is the MB of the solver's hierarchy (matrices, prolongators,
factors), not counting A itself.

Usage: python bench/bench_solver.py [--quick] [--full] [--repeat N] [--cases sphere,lv]
"""

import argparse
import importlib.util
import os
import time

import numpy as np

import core
from core import ComputationError, LaplaceSolver, MultigridOptions, conjugate_gradient

gibou_system = core.synthetic.gibou_system

RTOL = 1e-10


def build(case, h):
    if case == "sphere":
        return gibou_system(h, ((0, 0, 0), (30.0,) * 3, -1.0), [((0, 0, 0), (5.0,) * 3, 1.0)])
    if case == "lv":
        return gibou_system(h, ((0, 0, 0), (30.0, 30.0, 90.0), -1.0),
                            [((0, 0, 0), (5.0,) * 3, 1.0)], plane_z=0.0)
    raise ValueError(case)


def _nbytes(M):
    return M.data.nbytes + M.indices.nbytes + M.indptr.nbytes


def run_amg(A, b, gi, opts=None):
    t0 = time.perf_counter()
    S = LaplaceSolver(A, gi, rtol=RTOL, options=MultigridOptions(**(opts or {})))
    t1 = time.perf_counter()
    x, info = S.solve(b)
    t2 = time.perf_counter()
    return x, t1 - t0, t2 - t1, info.iterations, S.memory_bytes, info.levels


def run_jacobi(A, b, gi, maxiter=5000):
    t0 = time.perf_counter()
    dinv = 1.0 / A.diagonal()
    t1 = time.perf_counter()
    x, it, _ = conjugate_gradient(A, b, lambda r: dinv * r, rtol=RTOL, maxiter=maxiter)
    t2 = time.perf_counter()
    return x, t1 - t0, t2 - t1, it, dinv.nbytes, [A.shape[0]]


def run_pyamg(A, b, gi):
    import pyamg
    t0 = time.perf_counter()
    ml = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", max_coarse=5000)
    t1 = time.perf_counter()
    res = []
    x = ml.solve(b, tol=RTOL, accel="cg", maxiter=500, residuals=res)
    t2 = time.perf_counter()
    mem = sum(_nbytes(lv.A) + (_nbytes(lv.P) + _nbytes(lv.R) if hasattr(lv, "P") else 0)
              for lv in ml.levels[1:]) + sum(_nbytes(lv.P) + _nbytes(lv.R) for lv in ml.levels[:1])
    return x, t1 - t0, t2 - t1, len(res) - 1, mem, [lv.A.shape[0] for lv in ml.levels]


METHODS = {
    "amg": run_amg,
    "ua-v": lambda A, b, gi: run_amg(A, b, gi, dict(gamma=1, overcorrect=1.0)),
    "sa-v": lambda A, b, gi: run_amg(A, b, gi, dict(sa_levels=99, gamma=1, overcorrect=1.0,
                                                    cheb_degree=2, cheb_lower=1 / 30)),
    "sa1-w": lambda A, b, gi: run_amg(A, b, gi, dict(sa_levels=1, gamma_from=1, overcorrect=1.0,
                                                     cheb_lower=0.25)),
    "jacobi": run_jacobi,
    "pyamg": run_pyamg,
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="h = 1.2, 0.8 mm only")
    ap.add_argument("--full", action="store_true",
                    help="baselines at every h (default: pyamg and sa-v at h >= 0.8 mm, the other "
                         "baselines at h >= 0.5 mm)")
    ap.add_argument("--repeat", type=int, default=1, help="runs per entry, best time kept")
    ap.add_argument("--cases", default="sphere,lv")
    ap.add_argument("--hs", default=None, help="comma-separated spacings, mm")
    ap.add_argument("--methods", default=None, help="comma-separated subset of " + ",".join(METHODS))
    args = ap.parse_args()
    hs = [1.2, 0.8] if args.quick else [1.2, 0.8, 0.5, 0.4, 0.3]
    if args.hs:
        hs = [float(v) for v in args.hs.split(",")]
    methods = list(METHODS) if args.methods is None else args.methods.split(",")
    if "pyamg" in methods and importlib.util.find_spec("pyamg") is None:
        methods.remove("pyamg")
        print("(pyamg not installed: its column is skipped; pip install pyamg to compare)")
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
          f"rtol {RTOL:g}; times = best of {args.repeat}")
    head = (f"{'case':6} {'h mm':>5} {'unknowns':>9} {'method':7} {'setup s':>8} {'solve s':>8} "
            f"{'total s':>8} {'cpu s':>6} {'iters':>5} {'rel.res':>8} {'MB':>6}  levels")
    print(head)
    print("-" * len(head))
    t_start = time.perf_counter()
    for case in args.cases.split(","):
        for h in hs:
            A, b, gi, _ = build(case, h)
            n = A.shape[0]
            for m in methods:
                # baselines: jacobi / ua-v / sa1-w down to 0.5 mm, the slow ones (minutes under
                # load) down to 0.8 mm; --full runs everything everywhere
                floor = 0.8 if m in ("pyamg", "sa-v") else 0.5
                if m != "amg" and h < floor and not args.full:
                    continue
                best = None
                try:
                    for _ in range(args.repeat):
                        c0 = time.process_time()
                        out = METHODS[m](A, b, gi)
                        cpu = time.process_time() - c0
                        if best is None or out[1] + out[2] < best[1] + best[2]:
                            best, best_cpu = out, cpu
                except ComputationError as exc:
                    print(f"{case:6} {h:5.2f} {n:9d} {m:7} failed: {exc}")
                    continue
                x, ts, tv, it, mem, levels = best
                rr = np.linalg.norm(b - A @ x) / np.linalg.norm(b)
                lv = "/".join(f"{k // 1000}k" if k >= 1000 else str(k) for k in levels)
                print(f"{case:6} {h:5.2f} {n:9d} {m:7} {ts:8.2f} {tv:8.2f} {ts + tv:8.2f} "
                      f"{best_cpu:6.2f} {it:5d} {rr:8.1e} {mem / 1e6:6.0f}  {lv}", flush=True)
            del A, b, gi
    print(f"bench time {time.perf_counter() - t_start:.0f} s, load average now "
          f"{os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
