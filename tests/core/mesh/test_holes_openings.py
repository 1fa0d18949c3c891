"""Holes vs openings (core.mesh.holes.hole_reasons): build_frame refuses a hole instead of taking
it for a valve opening; prepare_surface fills it by the same rule; real openings stay openings."""

from pathlib import Path

import numpy as np
import pytest

import core
from core import constants as C
from core.mesh.holes import classify_loops, hole_reasons, loop_width

DATA = Path(__file__).resolve().parents[3] / "data"
REAL = {"bivme LV": [f"bivme_patient1/patient1_LV_ENDOCARDIAL_{k}.obj" for k in ("000", "005", "010")],
        "bivme RV": [f"bivme_patient1/patient1_RV_ENDOCARDIAL_{k}.obj" for k in ("000", "005", "010")],
        "cobiveco": ["cobiveco_geo2/heart_endo_lv.ply", "cobiveco_geo2/heart_endo_rv.ply"]}
OPENINGS = {"bivme LV": 2, "bivme RV": 2, "cobiveco": 1}     # mitral + aortic, tricuspid + pulmonary, base


def _lv():
    V, F = core.read_mesh(DATA / "cobiveco_geo2/heart_endo_lv.ply")
    loop = core.boundary_loops(F)[0]
    return V, F, (int(loop[0]), int(loop[len(loop) // 4]))


def _middle_face(V, F):
    loop = core.boundary_loops(F)[0]
    d = np.linalg.norm(V[F].mean(axis=1) - V[loop].mean(axis=0), axis=1)
    return int(np.argsort(d)[len(d) // 2])


@pytest.mark.parametrize("kind", sorted(REAL))
def test_real_openings_stay_openings(kind):
    for name in REAL[kind]:
        V, F = core.read_mesh(DATA / name)
        raw = core.boundary_loops(F)                 # as exported (the RV's septal seam: two more loops)
        assert hole_reasons(V, F, raw)[0] == [""] * len(raw)
        V2, F2, rep = core.prepare_surface(V, F)
        loops = core.boundary_loops(F2)
        why, per = hole_reasons(V2, F2, loops)
        assert why == [""] * OPENINGS[kind], (name, why)
        assert rep.holes_filled == [] and len(rep.openings) == OPENINGS[kind]
        core.mesh.holes.require_no_holes(V2, F2, loops)          # build_frame's check passes


def test_a_missing_triangle_is_a_hole_and_build_frame_refuses_it():
    V, F, sep = _lv()
    f = _middle_face(V, F)
    F1 = np.delete(F, f, axis=0)
    loops = core.boundary_loops(F1)
    assert [len(lp) for lp in loops] == [len(loops[0]), 3]
    why, per = hole_reasons(V, F1, loops)
    assert why[0] == "" and "fewer than 8 vertices" in why[1] and per[1] < 10.0
    F0 = F1.copy()
    with pytest.raises(core.InputError, match=r"1 hole\(s\) that are not openings.*3 vertices.*"
                                              r"core\.prepare_surface") as e:
        core.build_frame(V, F1, "LV", sep, voxel_size=3.0)
    assert sorted(e.value.indices.tolist()) == sorted(F[f].tolist())   # the hole's vertices, to select
    np.testing.assert_array_equal(F1, F0)                                 # the input is untouched
    # the fix the message names works: prepare_surface fills it, the frame builds with one opening
    V2, F2, rep = core.prepare_surface(V, F1)
    assert len(rep.holes_filled) == 1 and len(rep.openings) == 1
    fr = core.build_frame(V2, F2, "LV", sep, voxel_size=3.0)
    assert fr.openings == [] and not any("inner opening" in n for n in fr.report.notes)


def test_a_slit_is_a_hole_although_it_is_long():
    V, F, sep = _lv()
    cent = V[F].mean(axis=1)
    c0 = V[core.boundary_loops(F)[0]].mean(axis=0)
    r = np.linalg.norm(V - c0, axis=1)
    mid = V[np.argmin(np.abs(r - 0.5 * r.max()))]          # half way down the wall
    n = np.array([1.0, 0.3, 0.2]) / np.linalg.norm([1.0, 0.3, 0.2])
    strip = (np.abs((cent - mid) @ n) < 0.9) & (np.linalg.norm(cent - mid, axis=1) < 10.0)
    V, F1, log = core.mesh.repair.remove_unreferenced_vertices(V, F[~strip])
    sep = tuple(int(log.vertex_map[i]) for i in sep)
    loops = core.boundary_loops(F1)
    assert len(loops) == 2 and len(loops[1]) >= C.OPENING_MIN_VERTICES
    why, per = hole_reasons(V, F1, loops)
    assert per[1] > core.mesh.holes.hole_perimeter_limit(V, F1)          # long enough for an opening...
    assert why[1].startswith("width")                                      # ...but a slit
    with pytest.raises(core.InputError, match="hole"):
        core.build_frame(V, F1, "LV", sep, voxel_size=3.0)
    assert len(core.prepare_surface(V, F1)[2].holes_filled) == 1


def test_a_closed_surface_with_a_hole_is_told_to_fill_and_cut():
    V, F, sep = _lv()
    loop = core.boundary_loops(F)[0]
    V = np.concatenate([V, V[loop].mean(axis=0)[None]])
    cap = np.stack([np.roll(loop, -1), loop, np.full(len(loop), len(V) - 1)], axis=1)
    F1 = np.delete(np.concatenate([F, cap]), _middle_face(V, F), axis=0)
    lp = core.boundary_loops(F1)[0]
    with pytest.raises(core.InputError, match="prepare_surface, then cut S at the base with core.cut_"):
        core.build_frame(V, F1, "LV", (int(lp[0]), int(lp[1])), voxel_size=3.0)


def test_the_rule_on_its_own_criteria():
    # a regular polygon's width; an 8 mm opening in a hemisphere is one, one vertex's fan is a hole
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.stack([np.cos(t), np.sin(t), 0 * t], 1)
    assert loop_width(10 * ring, np.arange(24)) == pytest.approx(10 * np.cos(np.pi / 24))   # R cos(pi/N)
    V, F = core.synthetic.hemisphere(30.0, 2.0)
    near = np.flatnonzero(np.linalg.norm(V - [15.0, 0, -25.0], axis=1) < 8.0)
    F1 = F[~np.isin(F, near).any(axis=1)]
    loops = core.boundary_loops(F1)
    is_open, per = classify_loops(V, F1, loops)
    assert is_open.tolist() == [True, True]
    # the same opening is a hole by an explicit perimeter limit above it
    assert classify_loops(V, F1, loops, max_hole_perimeter=per[1] + 1)[0].tolist() == [True, False]
    one = np.flatnonzero(np.linalg.norm(V - [15.0, 0, -25.0], axis=1) < 2.5)[:1]   # one vertex's fan
    F2 = F[~np.isin(F, one).any(axis=1)]
    assert classify_loops(V, F2, core.boundary_loops(F2))[0].tolist() == [True, False]


def test_prepare_without_filling_keeps_holes_as_holes():
    V, F, sep = _lv()
    F1 = np.delete(F, _middle_face(V, F), axis=0)
    V2, F2, rep = core.prepare_surface(V, F1, fill_holes=False)
    assert len(rep.openings) == 1 and len(rep.holes_kept) == 1 and rep.holes_kept[0].n_vertices == 3
    assert any("1 hole(s) unfilled" in c and "build_frame refuses them" in c for c in rep.changes)
    assert "1 hole(s) kept" in rep.summary()
    with pytest.raises(core.InputError, match="hole"):
        core.build_frame(V2, F2, "LV", sep, voxel_size=3.0)
