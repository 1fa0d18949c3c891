"""Run the whole CardioMap test suite: the one test command of the project.

    python tools/run_tests.py            # everything (what .ci/run runs)
    python tools/run_tests.py core-np2   # only some runs (names below)

It needs only Python 3.11 and the package registries. It creates (once) the virtual
environments listed in ``ENVS`` under ``.venv-test/`` (override with ``CARDIOMAP_VENV_DIR``),
each from its requirements file in ``requirements/``; an environment is rebuilt when its
requirements change. Then it runs:

- ``core-np1``   tests/core on numpy 1.26 (Blender's numpy), without numba: the scipy gradient
- ``core-np2``   tests/core on numpy 2.x, with numba: the optional fused kernels
  (core/common/accel.py; tests/core/common/test_accel.py checks them against the scipy path),
  all but tests/core/cohort
- ``core-np2-cohort``  tests/core/cohort on numpy 2.x: the cohort runner (process pools, Dask);
  its own run so that the runs pack onto the cores (the two numpy-2 runs together are tests/core
  once)
- ``addon-5.0``  tests/addon on Blender 5.0.1 (bpy wheel, built zip installed)
- ``addon-4.2``  tests/addon on Blender 4.2.23 LTS

Before the tests it lints the whole tree with ``ruff check`` (rules in pyproject.toml); a lint
error fails the command (its ruff output is printed) but the tests still run. It prints a
summary and fails when the lint or any run fails OR a run collects no test (pytest exit 5).
Extra pytest arguments go after ``--``: ``python tools/run_tests.py addon-5.0 -- -k cache``.

Every run reports its 10 slowest tests (``--durations=10``); the summary gives each run's wall
and CPU time (user + system, with every process it started: on a shared machine the wall time
says little). The runs go in parallel processes, as many at once as the machine has cores
(``os.cpu_count()``; on 2 cores: core-np2 and core-np1, then the add-on runs and
core-np2-cohort as cores free up; see ``START_ORDER``);
each run's output is kept and printed whole when it ends, so the log reads run by run.
``--jobs N`` (or ``CARDIOMAP_TEST_JOBS=N``) sets how many at once; ``--jobs 1`` is the old
serial order with live output.

What each run does once (tests/core/conftest.py): core-np1 leaves out the tests that do not
depend on numpy's version (architecture, validation messages, orchestration; they run on
core-np2 and core-np2-cohort) and the heavy guards whose lines it runs in other tests, and
repeats the property-based tests with a quarter of the examples
(hypothesis profile ``cardiomap-repeat``; every run is derandomized).
"""

import argparse
import hashlib
import os
import re
import subprocess
import sys
import time
import venv
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REQ = ROOT / "requirements"

ENVS = {  # name -> requirements file
    "blender-5.0": REQ / "test-blender-5.0.txt",
    "blender-4.2": REQ / "test-blender-4.2.txt",
    "numpy2": REQ / "test-numpy2.txt",
}

RUNS = {  # name -> (environment, pytest's paths and options, extra environment variables)
    # the repeat of tests/core: numpy-independent tests left out, fewer hypothesis examples
    "core-np1": ("blender-5.0", ["tests/core"], {"CARDIOMAP_CORE_REPEAT": "1"}),
    "core-np2": ("numpy2", ["tests/core", "--ignore=tests/core/cohort"], {}),
    "core-np2-cohort": ("numpy2", ["tests/core/cohort"], {}),
    "addon-5.0": ("blender-5.0", ["tests/addon"], {}),
    "addon-4.2": ("blender-4.2", ["tests/addon"], {"CARDIOMAP_EXPECT_BUNDLED_SCIPY": "1"}),
}
# Order in which parallel runs start: the longest first, each on the first core free, so that
# the pool ends together. Measured on the 2-core CI machine (wall s, quiet): core-np2 with the
# cohort folder was 286 s against core-np1 149, addon-5.0 132, addon-4.2 118; as one run it
# left a core idle for ~110 s at the end (any split of those four runs ends near 400 s). The
# cohort folder (~60 s) on its own fills that gap: {core-np2, addon-4.2} and {core-np1,
# addon-5.0, core-np2-cohort} both come to about 340 s.
START_ORDER = ["core-np2", "core-np1", "addon-5.0", "addon-4.2", "core-np2-cohort"]
DURATIONS = ["--durations=10"]

PYTEST_NO_TESTS = 5
_SUMMARY = re.compile(r"^=*\s*(\d+ (passed|failed|errors?|skipped|deselected)\b.* in [\d.]+s|no tests ran)")


def _requirements_digest(path):
    """Hash of a requirements file and every file it includes with ``-r``."""
    h = hashlib.sha256()
    todo = [path]
    while todo:
        p = todo.pop()
        text = p.read_text()
        h.update(p.name.encode() + b"\0" + text.encode())
        for line in text.splitlines():
            if line.strip().startswith("-r "):
                todo.append((p.parent / line.split(None, 1)[1].strip()).resolve())
    return h.hexdigest()


def _python(env_dir):
    sub = "Scripts" if os.name == "nt" else "bin"
    exe = "python.exe" if os.name == "nt" else "python"
    return env_dir / sub / exe


def venv_root():
    """Folder holding the environments: ``CARDIOMAP_VENV_DIR`` or ``.venv-test/`` (created)."""
    root = Path(os.environ.get("CARDIOMAP_VENV_DIR", ROOT / ".venv-test")).resolve()
    root.mkdir(parents=True, exist_ok=True)
    return root


def ensure_env(name, venv_root):
    """Create or update the virtual environment ``name``; return its Python."""
    req = ENVS[name]
    env_dir = venv_root / name
    stamp = env_dir / "cardiomap-requirements.sha256"
    digest = _requirements_digest(req)
    py = _python(env_dir)
    if py.exists() and stamp.exists() and stamp.read_text().strip() == digest:
        return py
    print(f"[run_tests] preparing environment {name} from {req.relative_to(ROOT)}", flush=True)
    t0 = time.perf_counter()
    if not py.exists():
        venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                    "-r", str(req)], check=True, cwd=ROOT)
    stamp.write_text(digest + "\n")
    print(f"[run_tests] environment {name} ready in {time.perf_counter() - t0:.0f} s", flush=True)
    return py


def _wait(proc):
    """Exit code and CPU seconds (user + system) of a finished child and all it waited for
    (None where the platform has no ``os.wait4``): on a shared machine the wall time says little."""
    if not hasattr(os, "wait4"):
        return proc.wait(), None
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, usage.ru_utime + usage.ru_stime


def run_pytest(run, py, pytest_args, live=True):
    """Run one pytest invocation; return (exit code, seconds, CPU seconds, last summary line,
    output).

    ``live``: stream the output as it comes (serial runs); otherwise keep it and return it
    whole (parallel runs print it when they end, so the runs do not interleave).
    """
    _, paths, extra_env = RUNS[run]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", **extra_env)
    env.pop("PYTHONPATH", None)
    cmd = [str(py), "-m", "pytest", *paths, "-p", "no:cacheprovider", *DURATIONS, *pytest_args]
    header = f"\n[run_tests] === {run}: {' '.join(cmd[1:])}\n"
    if live:
        sys.stdout.write(header)
        sys.stdout.flush()
    else:
        print(f"[run_tests] {run} started", flush=True)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL,
                            stderr=subprocess.STDOUT, text=True, bufsize=1)
    last, kept = "", [header]
    try:
        for line in proc.stdout:
            if live:
                sys.stdout.write(line)
            else:
                kept.append(line)
            if _SUMMARY.search(line):
                last = line.strip().strip("= ").strip()
        code, cpu = _wait(proc)
    finally:
        if proc.poll() is None:                      # interrupted: do not leave pytest behind
            proc.kill()
            proc.wait()
    return code, time.perf_counter() - t0, cpu, last, "".join(kept)


def run_lint(py):
    """``ruff check`` of the whole tree with the environment's ruff; return (exit code, seconds)."""
    cmd = [str(py), "-m", "ruff", "check", "--no-cache", "."]
    print(f"\n[run_tests] === lint: {' '.join(cmd[1:])}", flush=True)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sys.stdout.write(proc.stdout)
    return proc.returncode, time.perf_counter() - t0


def default_jobs():
    """How many runs at once: ``CARDIOMAP_TEST_JOBS`` or the machine's cores."""
    env = os.environ.get("CARDIOMAP_TEST_JOBS", "").strip()
    if env:
        try:
            jobs = int(env)
        except ValueError:
            sys.exit(f"CARDIOMAP_TEST_JOBS must be a whole number of runs at once, got {env!r}")
        if jobs < 1:
            sys.exit(f"CARDIOMAP_TEST_JOBS must be at least 1 (1 = one run after another), got {jobs}")
        return jobs
    return os.cpu_count() or 1


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    pytest_args = []
    if "--" in argv:
        i = argv.index("--")
        argv, pytest_args = argv[:i], argv[i + 1:]
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="*", metavar="RUN",
                        help=f"which runs, of {', '.join(RUNS)} (default: all)")
    parser.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                        help="runs at once (default: CARDIOMAP_TEST_JOBS or the number of cores; "
                             "1 = one after another with live output)")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.runs) - set(RUNS))
    if unknown:
        parser.error(f"unknown run {', '.join(unknown)}; choose from {', '.join(RUNS)}")
    if args.jobs is not None and args.jobs < 1:
        parser.error("--jobs must be at least 1 (1 = one run after another)")
    runs = args.runs or list(RUNS)
    jobs = min(args.jobs or default_jobs(), len(runs))
    if jobs > 1:                                   # the longest first
        runs = sorted(runs, key=START_ORDER.index)
    root = venv_root()

    t_all = time.perf_counter()
    results = {}
    # Environments are prepared in the background while the first runs test (pip mostly
    # waits on the disk and the network); each run waits only for its own.
    needed = list(dict.fromkeys(RUNS[run][0] for run in runs))
    with ThreadPoolExecutor(max_workers=2) as env_pool:
        envs = {name: env_pool.submit(ensure_env, name, root) for name in needed}
        code, seconds = run_lint(envs[needed[0]].result())
        lint = (code, seconds, "ruff: all checks passed" if code == 0 else "ruff found problems (above)")
        if jobs == 1:
            for run in runs:
                code, seconds, cpu, summary, _ = run_pytest(run, envs[RUNS[run][0]].result(), pytest_args)
                results[run] = (code, seconds, cpu, summary)
        else:
            print(f"\n[run_tests] {len(runs)} runs, {jobs} at a time (--jobs 1: one after another); "
                  f"each run's output follows when it ends", flush=True)

            def one(run):
                return run_pytest(run, envs[RUNS[run][0]].result(), pytest_args, live=False)

            with ThreadPoolExecutor(max_workers=jobs) as pool:
                futures = {pool.submit(one, run): run for run in runs}
                for fut in as_completed(futures):
                    code, seconds, cpu, summary, output = fut.result()
                    sys.stdout.write(output)
                    sys.stdout.flush()
                    results[futures[fut]] = (code, seconds, cpu, summary)

    print("\n[run_tests] summary" + (f" ({jobs} runs at a time)" if jobs > 1 else ""))
    failed = lint[0] != 0
    width = max(len(r) for r in ["lint", *runs])
    print(f"  {'lint':<{width}} {'ok' if not failed else f'FAILED (ruff exit {lint[0]})':<28} "
          f"{lint[1]:6.1f} s  {lint[2]}")
    for run in runs:
        code, seconds, cpu, summary = results[run]
        if code == 0:
            verdict = "ok"
        elif code == PYTEST_NO_TESTS:
            verdict, failed = "FAILED (collected no test)", True
        else:
            verdict, failed = f"FAILED (pytest exit {code})", True
        cpu_text = "" if cpu is None else f"cpu {cpu:6.1f} s  "
        print(f"  {run:<{width}} {verdict:<28} {seconds:6.1f} s  {cpu_text}{summary}")
    cpus = [r[2] for r in results.values()]
    cpu_total = "" if None in cpus else f", cpu of the runs {sum(cpus):.0f} s"
    print(f"  total {time.perf_counter() - t_all:.0f} s{cpu_total}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
