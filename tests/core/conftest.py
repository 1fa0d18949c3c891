"""Shared set-up of tests/core: each thing done once.

- **Session fixtures** for the inputs and frames that several test files build with the same
  arguments (built once per pytest process). Their arrays are read-only: a test that wrote
  into one would change the input of the next, so it fails at the write instead.
- **numpy-independent tests** (listed in numpy_independent.py) carry the marker
  ``numpy_independent``; the repeat run ``core-np1`` of tools/run_tests.py
  (``CARDIOMAP_CORE_REPEAT=1``) deselects them, ``core-np2`` runs them. core-np1 also leaves out
  the heavy guards of ``COVERED_IN_REPEAT`` there, whose lines of core it runs in other tests
  (``CARDIOMAP_KEEP_COVERED=1`` keeps them: tools/repeat_coverage.py measures that).
- **hypothesis profiles**: every run is derandomized (the same examples each time, no example
  database). ``cardiomap`` is the full budget; ``cardiomap-repeat``, loaded in core-np1, a
  quarter of it (the property tests scale their budgets from the profile's ``max_examples``).
  ``pytest --hypothesis-profile=cardiomap-explore`` draws new random examples instead.
"""

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

import core
from core import synthetic
from core.frame.base import base_frame
from core.frame.field import solve_field
from core.mesh import boundary_loops

from exact_case import R_H, R_S
from numpy_independent import is_covered_in_repeat, is_numpy_independent

DATA = Path(__file__).resolve().parents[2] / "data"
REPEAT = os.environ.get("CARDIOMAP_CORE_REPEAT", "") == "1"
KEEP_COVERED = os.environ.get("CARDIOMAP_KEEP_COVERED", "") == "1"

settings.register_profile("cardiomap", max_examples=100, derandomize=True, database=None, deadline=None)
settings.register_profile("cardiomap-repeat", settings.get_profile("cardiomap"), max_examples=25)
settings.register_profile("cardiomap-explore", settings.get_profile("cardiomap"), derandomize=False)
settings.load_profile("cardiomap-repeat" if REPEAT else "cardiomap")


def pytest_collection_modifyitems(config, items):
    marker = pytest.mark.numpy_independent
    kept, dropped = [], []
    for item in items:
        name = getattr(item, "originalname", None) or item.name.split("[")[0]
        if is_numpy_independent(item.path.name, name):
            item.add_marker(marker)
            if REPEAT:
                dropped.append(item)
                continue
        if REPEAT and not KEEP_COVERED and is_covered_in_repeat(item.path.name, name, item.name):
            dropped.append(item)
            continue
        kept.append(item)
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = kept


def pytest_report_header(config):
    return (f"tests/core: hypothesis profile {settings.get_current_profile_name()}; "
            + ("numpy-independent tests and heavy guards covered by the others deselected "
               "(CARDIOMAP_CORE_REPEAT=1: they run in core-np2)"
               if REPEAT else "numpy-independent tests included"))


def _frozen(*arrays):
    for a in arrays:
        a.setflags(write=False)
    return arrays


# --- the same frames, built once ------------------------------------------------------------------
@pytest.fixture(scope="session")
def hemi_lv_1mm():
    """hemisphere(30 mm, edges 1 mm), its landmarks and its LV frame at 1 mm voxels (default H
    radius and radial exponent): ``(V, F, (il, ir, ap), frame)``. test_analysis, test_progress."""
    V, F = _frozen(*synthetic.hemisphere(30.0, 1.0))
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    return V, F, (il, ir, ap), core.build_frame(V, F, "LV", (il, ir), apex=ap, voxel_size=1.0)


@pytest.fixture(scope="session")
def cobiveco_lv():
    """The Cobiveco geo2 LV endocardium (data/): ``(V, F)`` float64, int64."""
    V, F = core.read_mesh(DATA / "cobiveco_geo2" / "heart_endo_lv.ply")[:2]
    return _frozen(np.asarray(V, float), np.asarray(F, np.int64))


@pytest.fixture(scope="session")
def cobiveco_lv_frame(cobiveco_lv):
    """The Cobiveco LV's frame at 1.5 mm voxels, septal landmarks 717 and 4468 (as in
    bench/bench_frame.py): ``(V, F, frame)``. test_real_meshes, test_frame."""
    V, F = cobiveco_lv
    return V, F, core.build_frame(V, F, "LV", (717, 4468), voxel_size=1.5)


@pytest.fixture(scope="session")
def hemi_fields():
    """The exact case (exact_case.py) on hemisphere(30 mm, edges 1.5 mm): its base frame and the
    solved Laplace fields at 1.5 and 1.0 mm, ``(V, F, loop, base, {h: LaplaceField})``.
    test_field, test_depth."""
    V, F = _frozen(*synthetic.hemisphere(R_S, 1.5))
    loop = boundary_loops(F)[0]
    base = base_frame(V, loop, int(np.argmin(V[:, 2])))
    fields = {h: solve_field(V, F, loop, base, h, R_H) for h in (1.5, 1.0)}
    for fld in fields.values():
        _frozen(fld.f, fld.lo, fld.domain)
    return V, F, loop, base, fields
