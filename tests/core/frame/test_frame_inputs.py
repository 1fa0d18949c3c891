"""core.check_frame_inputs: the check build_frame runs, and the automatic landmarks on surfaces
with openings (the prepared biv-me LV and RV, both valve openings kept)."""

import os

import numpy as np
import pytest

import core
from core import synthetic

BIVME = os.path.join(os.path.dirname(__file__), "..", "..", "..", "data", "bivme_patient1")


@pytest.fixture(scope="module")
def bivme():
    """The biv-me LV and RV of frame 000 as Prepare Surface makes them: no cut, openings kept."""
    out = {}
    for v in ("LV", "RV"):
        V, F = core.read_mesh(os.path.join(BIVME, f"patient1_{v}_ENDOCARDIAL_000.obj"))[:2]
        V2, F2, _ = core.prepare_surface(V, F)
        assert len(core.boundary_loops(F2)) == 2          # mitral + aortic, tricuspid + pulmonary
        out[v] = (V2, F2)
    return out


def test_build_frame_runs_the_same_check():
    V, F = synthetic.hemisphere(25.0, 2.0)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    loop = core.boundary_loops(F)[0]
    inner = np.setdiff1d(np.arange(len(V)), loop)
    near = int(inner[np.argmin(np.linalg.norm(V[inner] - V[il], axis=1))])   # one ring inside
    fi = core.check_frame_inputs(V, F, (near, ir), ap)
    fr = core.build_frame(V, F, "LV", (near, ir), apex=ap, voxel_size=2.0)
    assert fi.septal == (fr.landmarks.left, fr.landmarks.right) and fi.septal[0] != near
    assert fi.apex == fr.landmarks.apex and fi.snap_distances == fr.landmarks.snap_distances
    assert [n.text for n in fi.notes] == [n.text for n in fr.report.notes[:len(fi.notes)]]
    assert [n.level for n in fi.notes[:1]] == ["warning"] and fi.notes[0].fix == "septal"
    assert [n.fix for n in fi.warnings] == ["septal"]            # the septal order is fine
    for bad, words in (((il, il), "same boundary vertex"), ((il, len(V) + 3), "not a vertex of S"),
                       ((int(ap), ir), "farther than")):
        with pytest.raises(core.InputError, match=words) as e1:
            core.check_frame_inputs(V, F, bad, ap)
        with pytest.raises(core.InputError, match=words) as e2:
            core.build_frame(V, F, "LV", bad, apex=ap, voxel_size=2.0)
        assert str(e1.value) == str(e2.value) and e1.value.fix == "septal"
    with pytest.raises(core.InputError, match="apex landmark .* lies on the boundary") as e:
        core.check_frame_inputs(V, F, (il, ir), int(loop[3]))
    assert e.value.fix == "apex"


def test_partial_and_no_landmarks(bivme):
    V, F = bivme["LV"]
    loops = core.boundary_loops(F)
    fi = core.check_frame_inputs(V, F)                  # nothing set yet: the longest loop
    assert fi.base_loop == 0 and fi.septal == (None, None) and fi.landmarks is None
    assert [n.level for n in fi.notes] == ["info"]
    one = int(loops[1][2])                               # a landmark on the aortic rim chooses it
    fi = core.check_frame_inputs(V, F, (None, one))
    assert fi.base_loop == 1 and fi.septal == (None, one)
    assert len(fi.openings) == 1 and np.array_equal(fi.openings[0], loops[0])


def test_automatic_landmarks_on_surfaces_with_openings(bivme):
    (VL, FL), (VR, FR) = bivme["LV"], bivme["RV"]
    i, j, info = core.propose_rv_insertions(VL, FL, VR, FR)
    base_rv = core.boundary_loops(FR)[0]
    assert i in base_rv and j in base_rv and i != j
    assert not any(n.warning for n in info.notes)
    left, right, info2 = core.lv_septal_from_rv(VL, FL, VR[[i, j]])
    base_lv = core.boundary_loops(FL)[0]
    assert left in base_lv and right in base_lv and left != right
    assert not any(n.warning for n in info2.notes)
    # the insertions flank the septum: each LV landmark lies near its RV insertion
    assert np.linalg.norm(VL[left] - VR[i]) < np.linalg.norm(VL[left] - VR[j])
    assert np.linalg.norm(VL[right] - VR[j]) < np.linalg.norm(VL[right] - VR[i])
    fi = core.check_frame_inputs(VL, FL, (left, right), settings=core.FrameSettings(ventricle="LV"))
    assert fi.base_loop == 0 and not fi.warnings
    sens = core.landmark_sensitivity(VL, FL, "LV", (left, right), tol=0.2, max_steps=2)
    assert [r.name for r in sens] == ["left", "right", "apex"] and all(r.changes for r in sens)


def test_sensitivity_warns_only_where_the_map_amplifies_a_move():
    V, F = synthetic.hemisphere(20.0, 2.0)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    res = core.landmark_sensitivity(V, F, "LV", (il, ir), apex=ap, max_steps=2)
    assert all(g < core.constants.SENSITIVITY_WARN_GAIN for r in res for g in r.gains.values())
    assert not any(n.warning for r in res for n in r.notes)
    loop = core.boundary_loops(F)[0]
    k = int(np.flatnonzero(loop == il)[0])
    opposite = int(loop[(k + len(loop) // 2 - 1) % len(loop)])   # almost opposite: the bisector swings
    res = core.landmark_sensitivity(V, F, "LV", (il, opposite), apex=ap, max_steps=1)
    left = res[0]
    assert left.gains[1] >= core.constants.SENSITIVITY_WARN_GAIN
    assert [n.level for n in left.notes] == ["warning"] and left.notes[0].fix == "septal"
