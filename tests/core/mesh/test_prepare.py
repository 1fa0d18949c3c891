"""core.prepare_surface on real meshes as people bring them (data/ only)."""

import os
import sys
from pathlib import Path

import numpy as np
import pytest

import core
from core.mesh.holes import fill_hole, loop_perimeter
from core.mesh.prepare import check_heart_size, prepare_surface
from core.mesh.surface import face_areas

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "..", "bench"))
from base_region import _ring, corrupt  # noqa: E402  (shared with bench/bench_base.py's dirty LV)

DATA = Path(__file__).resolve().parents[3] / "data"
BIVME = [f"patient1_{v}_ENDOCARDIAL_{k}.obj" for v in ("LV", "RV") for k in ("000", "005", "010")]


def _lv():
    V, F = core.read_mesh(DATA / "cobiveco_geo2" / "heart_endo_lv.ply")[:2]
    return np.asarray(V, float), np.asarray(F, np.int64)


def test_corrupted_cobiveco_lv_gives_a_valid_s_with_99_percent_of_the_area():
    V0, F0 = _lv()
    area0 = face_areas(V0, F0).sum()
    V, F = corrupt(V0, F0, np.random.default_rng(0))
    assert not core.validate_surface(V, F).is_valid_bounding_surface
    V2, F2, rep = prepare_surface(V, F)
    r = core.validate_surface(V2, F2)
    assert r.is_valid_bounding_surface, r.summary()
    assert rep.area_kept >= 0.99
    assert face_areas(V2, F2).sum() >= 0.99 * area0
    assert abs(face_areas(V2, F2).sum() / area0 - 1) < 0.01
    assert len(rep.openings) == 1 and rep.openings[0].n_vertices == 137
    assert len(rep.holes_filled) >= 2
    text = rep.summary()
    for word in ("merged", "duplicate", "non-manifold", "filled", "flipped"):
        assert word in text, text
    # every input vertex that survives maps onto the same position
    kept = np.flatnonzero(rep.vertex_map >= 0)
    assert np.allclose(V2[rep.vertex_map[kept]], V[kept])


@pytest.mark.parametrize("name", BIVME)
def test_bivme_uncut_keeps_every_opening(name):
    V, F = core.read_mesh(DATA / "bivme_patient1" / name)[:2]
    V2, F2, rep = prepare_surface(V, F)
    assert rep.area_kept == pytest.approx(1.0)
    assert len(rep.openings) == 2                          # mitral + aortic, tricuspid + pulmonary
    assert all(o.perimeter > 40 for o in rep.openings)
    r = core.validate_surface(V2, F2)
    assert [p.code for p in r.problems] == ["boundary_loops"]
    if "RV" in name:
        assert "merged 80 duplicated vertices" in rep.summary()


def test_fill_hole_is_fair_and_matches_the_surface():
    V, F = _lv()
    F1 = np.delete(F, _ring(F, 3000, 2), axis=0)
    loop = [lp for lp in core.boundary_loops(F1) if len(lp) < 100][0]
    V2, F2, t = fill_hole(V, F1, loop)
    assert len(V2) > len(V)                                # refined: interior vertices added
    assert core.validate_surface(V2, F2).n_components == 1
    assert len(core.boundary_loops(F2)) == 1
    assert face_areas(V2, F2).sum() == pytest.approx(face_areas(V, F).sum(), rel=2e-4)
    # the new vertices lie close to where the removed ones were (the surface is smooth there)
    removed = np.setdiff1d(np.unique(F), np.unique(F1))
    d = np.linalg.norm(V2[len(V):, None] - V[removed][None], axis=2).min(axis=1)
    assert d.max() < 1.0


def test_a_wall_hole_is_filled_but_openings_are_kept():
    V, F = core.read_mesh(DATA / "bivme_patient1" / BIVME[0])[:2]
    F = np.asarray(F)
    rim = np.concatenate(core.boundary_loops(F))
    far = np.argmax(np.linalg.norm(V[:, None] - V[rim][None], axis=2).min(axis=1))
    F = np.delete(F, _ring(F, far), axis=0)               # a 1-ring hole in the wall: 6 vertices
    V2, F2, rep = prepare_surface(V, F)
    assert len(rep.openings) == 2 and len(rep.holes_filled) == 1
    assert rep.area_added > 0


def test_units_are_checked():
    V, F = _lv()
    with pytest.raises(core.InputError, match="look like m: scale by 1000"):
        prepare_surface(V / 1000, F)
    assert 20 < check_heart_size(V) < 300


def test_refusals_name_what_to_do():
    with pytest.raises(core.InputError, match="empty"):
        prepare_surface(np.zeros((0, 3)), np.zeros((0, 3), int))
    V, F = _lv()
    with pytest.raises(core.InputError, match="Extract Bounding Surface"):
        # a pile of loose, overlapping triangles: not a surface with a few bad spots
        rng = np.random.default_rng(1)
        prepare_surface(V[rng.integers(0, len(V), (3000, 3))].reshape(-1, 3),
                        np.arange(9000).reshape(-1, 3))


def test_closed_mesh_says_cut():
    V, F = _lv()
    loop = core.boundary_loops(F)[0]
    V = np.concatenate([V, V[loop].mean(axis=0)[None]])
    c = len(V) - 1
    cap = np.stack([np.roll(loop, -1), loop, np.full(len(loop), c)], axis=1)
    with pytest.raises(core.InputError, match="cut it at the base.*fix: cut_by_plane"):
        prepare_surface(V, np.concatenate([F, cap]), max_hole_perimeter=1.0)


def test_loop_perimeter():
    V = np.array([[0, 0, 0], [3, 0, 0], [3, 4, 0.0]])
    assert loop_perimeter(V, [0, 1, 2]) == pytest.approx(12.0)
