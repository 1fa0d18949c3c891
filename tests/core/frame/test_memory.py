"""The memory guard's estimate (core.frame.field.estimate_build_bytes) against the measured peak.

Each build runs in a fresh subprocess under tracemalloc, which counts every numpy array the
build allocates (deterministic, unlike the resident set of a process on a shared machine whose
pages the kernel may reclaim meanwhile).  The estimate, made before any grid array exists
(grid nodes from the box, unknowns from the enclosed volume), must lie within 20 % of the
traced peak at two voxel sizes.  (Peak RSS on the same builds: 0.91-1.09 x the estimate; at
0.3 mm 2.37 GiB against 2.26 GiB estimated.)
"""

import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
LV = os.path.join(ROOT, "data", "cobiveco_geo2", "heart_endo_lv.ply")

CHILD = r"""
import json, sys, tracemalloc
sys.path.insert(0, {root!r})
import core
V, F = core.read_mesh({lv!r})
tracemalloc.start()
fr = core.build_frame(V, F, "LV", (717, 4468), voxel_size={h})
peak = tracemalloc.get_traced_memory()[1]
print("RESULT" + json.dumps(dict(peak=peak, estimate=fr.report.field["memory_estimate"],
                                 unknowns=fr.report.field["unknowns"])))
"""


@pytest.mark.parametrize("h", [0.8, 0.6])
def test_memory_estimate_within_20_percent_of_measured_peak(h):
    code = CHILD.format(root=ROOT, lv=LV, h=h)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads([ln for ln in r.stdout.splitlines() if ln.startswith("RESULT")][-1][6:])
    ratio = res["estimate"] / res["peak"]
    assert 0.8 <= ratio <= 1.2, (f"{h} mm: estimate {res['estimate'] / 2**20:.0f} MiB, measured peak "
                                 f"{res['peak'] / 2**20:.0f} MiB ({res['unknowns']} unknowns)")
