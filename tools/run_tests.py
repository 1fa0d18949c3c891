"""Run the whole CardioMap test suite: the one test command of the project.

    python tools/run_tests.py            # everything (what .ci/run runs)
    python tools/run_tests.py core-np2   # only some runs (names below)

It needs only Python 3.11 and the package registries. It creates (once) the virtual
environments listed in ``ENVS`` under ``.venv-test/`` (override with ``CARDIOMAP_VENV_DIR``),
each from its requirements file in ``requirements/``; an environment is rebuilt when its
requirements change. Then it runs:

- ``core-np1``   tests/core on numpy 1.26 (Blender's numpy)
- ``core-np2``   tests/core on numpy 2.x
- ``addon-5.0``  tests/addon on Blender 5.0.1 (bpy wheel, built zip installed)
- ``addon-4.2``  tests/addon on Blender 4.2.23 LTS

Before the tests it lints the whole tree with ``ruff check`` (rules in pyproject.toml); a lint
error fails the command (its ruff output is printed) but the tests still run. It prints a
summary and fails when the lint or any run fails OR a run collects no test (pytest exit 5).
Extra pytest arguments go after ``--``: ``python tools/run_tests.py addon-5.0 -- -k cache``.
"""

import argparse
import hashlib
import os
import re
import subprocess
import sys
import time
import venv
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REQ = ROOT / "requirements"

ENVS = {  # name -> requirements file
    "blender-5.0": REQ / "test-blender-5.0.txt",
    "blender-4.2": REQ / "test-blender-4.2.txt",
    "numpy2": REQ / "test-numpy2.txt",
}

RUNS = {  # name -> (environment, test folder, extra environment variables)
    "core-np1": ("blender-5.0", "tests/core", {}),
    "core-np2": ("numpy2", "tests/core", {}),
    "addon-5.0": ("blender-5.0", "tests/addon", {}),
    "addon-4.2": ("blender-4.2", "tests/addon", {"CARDIOMAP_EXPECT_BUNDLED_SCIPY": "1"}),
}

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


def run_pytest(run, py, pytest_args):
    """Run one pytest invocation; return (exit code, seconds, last summary line)."""
    _, folder, extra_env = RUNS[run]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", **extra_env)
    env.pop("PYTHONPATH", None)
    cmd = [str(py), "-m", "pytest", folder, "-p", "no:cacheprovider", *pytest_args]
    print(f"\n[run_tests] === {run}: {' '.join(cmd[1:])}", flush=True)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, bufsize=1)
    last = ""
    for line in proc.stdout:
        sys.stdout.write(line)
        if _SUMMARY.search(line):
            last = line.strip().strip("= ").strip()
    code = proc.wait()
    return code, time.perf_counter() - t0, last


def run_lint(py):
    """``ruff check`` of the whole tree with the environment's ruff; return (exit code, seconds)."""
    cmd = [str(py), "-m", "ruff", "check", "--no-cache", "."]
    print(f"\n[run_tests] === lint: {' '.join(cmd[1:])}", flush=True)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sys.stdout.write(proc.stdout)
    return proc.returncode, time.perf_counter() - t0


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    pytest_args = []
    if "--" in argv:
        i = argv.index("--")
        argv, pytest_args = argv[:i], argv[i + 1:]
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="*", metavar="RUN",
                        help=f"which runs, of {', '.join(RUNS)} (default: all)")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.runs) - set(RUNS))
    if unknown:
        parser.error(f"unknown run {', '.join(unknown)}; choose from {', '.join(RUNS)}")
    runs = args.runs or list(RUNS)
    root = venv_root()

    t_all = time.perf_counter()
    results = []
    # Environments are prepared in the background while the first runs test (pip mostly
    # waits on the disk and the network); each run waits only for its own.
    needed = list(dict.fromkeys(RUNS[run][0] for run in runs))
    with ThreadPoolExecutor(max_workers=2) as pool:
        envs = {name: pool.submit(ensure_env, name, root) for name in needed}
        code, seconds = run_lint(envs[needed[0]].result())
        lint = (code, seconds, "ruff: all checks passed" if code == 0 else "ruff found problems (above)")
        for run in runs:
            py = envs[RUNS[run][0]].result()
            code, seconds, summary = run_pytest(run, py, pytest_args)
            results.append((run, code, seconds, summary))

    print("\n[run_tests] summary")
    failed = lint[0] != 0
    print(f"  {'lint':<10} {'ok' if not failed else f'FAILED (ruff exit {lint[0]})':<28} "
          f"{lint[1]:6.1f} s  {lint[2]}")
    for run, code, seconds, summary in results:
        if code == 0:
            verdict = "ok"
        elif code == PYTEST_NO_TESTS:
            verdict, failed = "FAILED (collected no test)", True
        else:
            verdict, failed = f"FAILED (pytest exit {code})", True
        print(f"  {run:<10} {verdict:<28} {seconds:6.1f} s  {summary}")
    print(f"  total {time.perf_counter() - t_all:.0f} s")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
