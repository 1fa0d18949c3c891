"""The test suite's own rules (tests/core/conftest.py, numpy_independent.py) and the package
metadata (pyproject.toml agrees with blender_manifest.toml)."""

import ast
from pathlib import Path

from hypothesis import settings

from numpy_independent import COVERED_IN_REPEAT, NUMPY_INDEPENDENT, is_covered_in_repeat, is_numpy_independent

HERE = Path(__file__).resolve().parent


def test_every_listed_entry_names_an_existing_test():
    """A renamed file or test would silently run twice again: the lists must follow."""
    files = {p.name: p for p in HERE.rglob("test_*.py")}
    for listing in (NUMPY_INDEPENDENT, COVERED_IN_REPEAT):
        for filename, names in listing.items():
            assert filename in files, f"numpy_independent.py lists {filename}, which is not in tests/core"
            tree = ast.parse(files[filename].read_text())
            tests = {n.name for n in tree.body
                     if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")}
            missing = sorted({n.split("[")[0] for n in names or ()} - tests)
            assert not missing, f"numpy_independent.py lists {missing} of {filename}, which has no such test"


def test_covered_in_repeat_takes_one_parameter_set_or_all():
    one = "test_real_base_region_is_clean"
    assert is_covered_in_repeat("test_base_region.py", one, one + "[Cobiveco LV]")
    assert not is_covered_in_repeat("test_base_region.py", one, one + "[biv-me LV 000, openings kept]")
    assert is_covered_in_repeat("test_memory.py", "test_memory_estimate_within_20_percent_of_measured_peak",
                                "test_memory_estimate_within_20_percent_of_measured_peak[0.6]")
    assert not is_covered_in_repeat("test_frame.py", "test_round_trip", "test_round_trip")


def test_numerical_tests_are_not_listed():
    assert is_numpy_independent("test_architecture.py", "test_no_import_circle")
    assert is_numpy_independent("test_cohort.py", "test_scheduler_errors")
    assert not is_numpy_independent("test_cohort.py", "test_clean_run_outputs")
    assert not is_numpy_independent("test_frame.py", "test_round_trip")
    assert not is_numpy_independent("test_no_blender_imports.py",
                                    "test_every_core_module_imports_without_blender")


def test_hypothesis_runs_are_reproducible():
    """The profiles tools/run_tests.py uses draw the same examples every time, the repeat run a
    quarter of them; only the explicit explore profile draws at random."""
    full, repeat = settings.get_profile("cardiomap"), settings.get_profile("cardiomap-repeat")
    assert full.derandomize and repeat.derandomize and full.database is None is repeat.database
    assert repeat.max_examples * 4 == full.max_examples
    assert not settings.get_profile("cardiomap-explore").derandomize
    assert settings.get_current_profile_name() in ("cardiomap", "cardiomap-repeat", "cardiomap-explore")


def test_the_package_version_is_the_extensions():
    import tomllib
    root = HERE.parents[1]
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    manifest = tomllib.loads((root / "blender_manifest.toml").read_text())
    assert project["version"] == manifest["version"], "pyproject.toml and blender_manifest.toml disagree"
    assert project["name"] == manifest["id"]
