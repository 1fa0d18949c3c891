"""Check that core-np1 may leave out the heavy guards of ``COVERED_IN_REPEAT``: no line of core
runs only in them on numpy 1.26.

    .venv-test/blender-5.0/bin/python tools/repeat_coverage.py [pytest args]

Run it with the numpy 1.26 environment of tools/run_tests.py (it needs ``coverage``: ``pip install
coverage`` there, or put a folder holding it on ``PYTHONPATH``). It runs tests/core as core-np1
does (``CARDIOMAP_CORE_REPEAT=1``) but keeps the listed tests (``CARDIOMAP_KEEP_COVERED=1``),
records which test ran each line of core (one coverage context per test, parameters included),
then prints the lines of core that only the listed tests run. Exit 0 when there is none, 1 when
some are (then list fewer tests, or give core-np1 a lighter test that runs those lines), 2 when a
test failed. About 2x the time of core-np1 (20 min on the 2-core CI machine under load).
"""

import os
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TESTS = ROOT / "tests" / "core"


class _Contexts:
    """pytest plugin: one coverage context per test (its node id), set up and teardown included."""

    def __init__(self, cov):
        self.cov = cov

    def pytest_runtest_setup(self, item):
        self.cov.switch_context(item.nodeid)

    def pytest_runtest_teardown(self, item):
        self.cov.switch_context("")


def main(argv):
    try:
        import coverage
    except ImportError:
        sys.exit("tools/repeat_coverage.py needs coverage: pip install coverage (in the numpy 1.26 "
                 "environment, .venv-test/blender-5.0)")
    import pytest
    os.environ.update(CARDIOMAP_CORE_REPEAT="1", CARDIOMAP_KEEP_COVERED="1")
    os.chdir(ROOT)
    sys.path[:0] = [str(ROOT), str(TESTS)]
    from numpy_independent import is_covered_in_repeat

    data_file = os.path.join(tempfile.mkdtemp(prefix="cardiomap-cov-"), "coverage")
    cov = coverage.Coverage(data_file=data_file, source=[str(ROOT / "core")])
    cov.start()
    code = pytest.main(["tests/core", "-q", "-p", "no:cacheprovider", *argv], plugins=[_Contexts(cov)])
    cov.stop()
    cov.save()
    if code not in (0, 5):
        print(f"[repeat_coverage] a test failed (pytest exit {code}): no verdict")
        return 2

    def listed(nodeid):
        path, _, name = nodeid.partition("::")
        return is_covered_in_repeat(Path(path).name, name.split("[")[0], name)

    data = cov.get_data()
    kept, only_listed, n_listed = set(), defaultdict(set), set()
    for f in data.measured_files():
        for line, contexts in data.contexts_by_lineno(f).items():
            for c in contexts:
                if c and listed(c):
                    only_listed[(f, line)].add(c)
                    n_listed.add(c)
                else:
                    kept.add((f, line))
    lost = sorted(k for k in only_listed if k not in kept)
    print(f"[repeat_coverage] {len(n_listed)} listed tests ran; {len(kept)} lines of core run by the "
          f"others; {len(lost)} run only by listed tests")
    for f, line in lost:
        print(f"  {os.path.relpath(f, ROOT)}:{line}  ({', '.join(sorted(only_listed[(f, line)]))})")
    return 1 if lost else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
