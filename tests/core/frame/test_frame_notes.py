"""FrameReport: every remark is a note; only those needing attention are also warnings."""

import numpy as np

import core
from core import constants as C, synthetic


def test_clean_surface_has_no_warnings_and_snapped_landmark_warns():
    V, F = synthetic.hemisphere(30.0, 1.5)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    fr = core.build_frame(V, F, "LV", (il, ir), apex=ap, voxel_size=1.5)
    assert fr.report.warnings == []
    assert set(fr.report.warnings) <= set(fr.report.notes)
    loop = core.boundary_loops(F)[0]
    inner = np.setdiff1d(np.arange(len(V)), loop)
    near = inner[np.argmin(np.linalg.norm(V[inner] - V[il], axis=1))]   # one ring inside the rim
    fr2 = core.build_frame(V, F, "LV", (int(near), ir), apex=ap, voxel_size=1.5)
    assert any("snapped" in w for w in fr2.report.warnings)
    assert set(fr2.report.warnings) <= set(fr2.report.notes)


def test_rim_deviation_below_threshold_is_a_note_only():
    V, F = synthetic.hemisphere(30.0, 1.5)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    loop = core.boundary_loops(F)[0]
    V = V.copy()
    limit = C.RIM_DEVIATION_WARN_REL * 30.0                  # mm: the apex is 30 mm deep
    V[loop[::2], 2] += 0.4 * limit                          # a rim off its plane by < the limit
    fr = core.build_frame(V, F, "LV", (il, ir), apex=ap, voxel_size=1.5)
    assert any("basal rim" in n for n in fr.report.notes)   # warped: said, as information
    assert fr.base.rim_deviation < limit
    assert not any("basal rim" in w for w in fr.report.warnings)
    V[loop[::2], 2] += 2.0 * limit
    fr = core.build_frame(V, F, "LV", (il, ir), apex=ap, voxel_size=1.5)
    assert any("basal rim" in w for w in fr.report.warnings)
