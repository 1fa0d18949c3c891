"""Base cuts of uncut real ventricles: holes vs openings, cut reports, one plane per annulus."""

from pathlib import Path

import numpy as np
import pytest

import core
from core.mesh.annuli import cut_openings, propose_annulus_planes

DATA = Path(__file__).resolve().parents[3] / "data" / "bivme_patient1"


def _bivme(v, k="000", prepare=True):
    V, F = core.read_mesh(DATA / f"patient1_{v}_ENDOCARDIAL_{k}.obj")[:2]
    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    return core.prepare_surface(V, F)[:2] if prepare else (V, F)


def test_raw_rv_seam_asks_for_prepare_surface():
    V, F = _bivme("RV", prepare=False)
    with pytest.raises(core.InputError, match="seam of duplicated vertices.*prepare_surface") as e:
        core.propose_base_plane(V, F)
    assert e.value.fix == "prepare_surface"


def test_a_wall_hole_does_not_move_the_plane():
    V, F = _bivme("LV")
    o0, n0 = core.propose_base_plane(V, F)
    rim = np.concatenate(core.boundary_loops(F))
    far = np.argmax(np.linalg.norm(V[:, None] - V[rim][None], axis=2).min(axis=1))
    F1 = F[~np.isin(F, [far]).any(axis=1)]                  # a 6-vertex hole in the wall
    o1, n1 = core.propose_base_plane(V, F1)
    np.testing.assert_allclose(o1, o0, atol=1e-9)
    np.testing.assert_allclose(n1, n0, atol=1e-9)


def test_cut_report_says_what_it_removed_first():
    V, F = _bivme("RV")
    V2, F2, info = core.cut_by_plane(V, F, *core.propose_base_plane(V, F))
    s = info.summary()
    assert info.n_removed_vertices == np.count_nonzero(info.vertex_map < 0) > 0
    assert 0.3 < info.area_removed < 0.45                 # the whole outflow tract goes
    assert s.startswith("removed ") and "% of the area" in s.splitlines()[0] and "WARNING" not in s
    assert [n.level for n in info.notes] == ["info"]      # a cut below the valve rings: no warning
    assert info.area_removed < core.constants.CUT_REMOVED_WARN
    assert "boundary loop(s) left" in s
    apex = np.argmin(V[:, 2])
    tip = V[apex] + [0, 0, 3.0]                          # a small cap off the lowest point
    small = core.cut_by_plane(V, F, tip, [0, 0, -1.0])[2]
    assert 0 < small.area_removed < 0.1 and small.summary().startswith("removed ")


@pytest.mark.parametrize("k", ["000", "005", "010"])
def test_one_plane_per_annulus_lv(k):
    V, F = _bivme("LV", k)
    planes = propose_annulus_planes(V, F)
    assert len(planes) == 2                               # mitral, aortic
    V2, F2, infos = cut_openings(V, F)
    assert len(infos) == 2
    total = 1 - core.mesh.face_areas(V2, F2).sum() / core.mesh.face_areas(V, F).sum()
    assert total < 0.08                                   # a single base plane removes 13 %
    assert all(i.area_removed < 0.1 for i in infos)
    r = core.validate_surface(V2, F2)
    assert r.is_valid_bounding_surface, r.summary()


def test_annulus_plane_normals_point_out_of_the_ventricle():
    V, F = _bivme("RV")
    for origin, normal, loop in propose_annulus_planes(V, F):
        assert np.mean((V - origin) @ normal < 0) > 0.5
        assert np.all((V[loop] - origin) @ normal > 0)      # the annulus lies beyond its plane
