"""The memory guard's estimate (core.frame.field.estimate_build_bytes) against the measured peak.

Each build runs in a fresh subprocess: its peak resident memory (ru_maxrss) minus the resident
memory just before the build (after imports and a warm-up build at a coarse voxel size) is
what the build itself needed.  The estimate, made before any grid array exists (grid nodes
from the box, unknowns from the enclosed volume), must lie within 20 % of it, at two voxel sizes.
"""

import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LV = os.path.join(ROOT, "data", "cobiveco_geo2", "heart_endo_lv.ply")

CHILD = r"""
import json, resource, sys
sys.path.insert(0, {root!r})
import core
def rss():
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) * 1024 for l in fh if l.startswith("VmRSS:"))
V, F = core.read_mesh({lv!r})
core.build_frame(V, F, "LV", (717, 4468), voxel_size=3.0)
before = rss()
fr = core.build_frame(V, F, "LV", (717, 4468), voxel_size={h})
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - before
print("RESULT" + json.dumps(dict(peak=peak, estimate=fr.report.field["memory_estimate"],
                                 unknowns=fr.report.field["unknowns"])))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status, ru_maxrss in KiB")
@pytest.mark.parametrize("h", [0.8, 0.6])
def test_memory_estimate_within_20_percent_of_measured_peak(h):
    code = CHILD.format(root=ROOT, lv=LV, h=h)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads([ln for ln in r.stdout.splitlines() if ln.startswith("RESULT")][-1][6:])
    ratio = res["estimate"] / res["peak"]
    assert 0.8 <= ratio <= 1.2, (f"{h} mm: estimate {res['estimate'] / 2**20:.0f} MiB, measured peak "
                                 f"{res['peak'] / 2**20:.0f} MiB ({res['unknowns']} unknowns)")
