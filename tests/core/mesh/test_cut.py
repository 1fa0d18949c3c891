"""Tests of core.mesh.cut: exact plane cuts, one clean boundary loop, the proposed base plane."""

import os

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from core.common.geometry import triangle_min_angles
from core.errors import InputError
from core.io.meshio import read_mesh
from core.mesh.cut import cut_by_plane, propose_base_plane
from core.mesh.repair import repair_surface
from core.mesh.surface import face_areas, require_bounding_surface, validate_surface

from surface_meshes import grid

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "data")
FRAMES = ("000", "005", "010")


def cup(k=16, rings=6, height=10.0, radius=4.0):
    """Open cup: apex vertex 0 at the origin, rim (one loop of k vertices) at z = height."""
    V, F = [[0.0, 0.0, 0.0]], []
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    for r in range(1, rings + 1):
        z = height * r / rings
        rad = radius * np.sqrt(r / rings)
        V += np.stack([rad * np.cos(t), rad * np.sin(t), np.full(k, z)], 1).tolist()
    F += [[0, 1 + i, 1 + (i + 1) % k] for i in range(k)]
    for r in range(rings - 1):
        for i in range(k):
            a, b = 1 + r * k + i, 1 + r * k + (i + 1) % k
            F += [[a, a + k, b + k], [a, b + k, b]]
    return np.array(V), np.array(F)


def bivme(ventricle, frame):
    V, F = read_mesh(os.path.join(DATA, "bivme_patient1",
                                  f"patient1_{ventricle}_ENDOCARDIAL_{frame}.obj"))
    return V, F


def test_grid_cut_is_exact():
    V, F = grid(4, 4)
    x0 = 1.37
    V2, F2, info = cut_by_plane(V, F, [x0, 0, 0], [1, 0, 0], snap=0)
    assert face_areas(V2, F2).sum() == pytest.approx(4 * x0, rel=1e-12)
    assert np.all(V2[:, 0] <= x0 + 1e-12)
    # every new vertex lies on the plane and on its original edge at parameter t
    a, b = info.new_vertex_edges.T
    expect = (1 - info.new_vertex_t)[:, None] * V[a] + info.new_vertex_t[:, None] * V[b]
    np.testing.assert_allclose(V2[info.new_vertices], expect, atol=1e-12)
    np.testing.assert_allclose(V2[info.new_vertices, 0], x0, atol=1e-12)
    assert np.all((info.new_vertex_t > 0) & (info.new_vertex_t < 1))
    # crossing edges: horizontal edges between x=1 and x=2 (5) and the diagonals (4)
    assert info.n_new_vertices == 9
    r = validate_surface(V2, F2)
    assert r.is_valid_bounding_surface, r.summary()    # new vertices shared, no seam
    kept = info.vertex_map >= 0
    np.testing.assert_array_equal(V2[info.vertex_map[kept]], V[kept])
    assert kept.sum() == 10                              # columns x = 0 and x = 1


def test_keep_positive_and_winding_kept():
    V, F = grid(4, 4)
    V2, F2, info = cut_by_plane(V, F, [1.37, 0, 0], [1, 0, 0], keep="positive", snap=0)
    assert face_areas(V2, F2).sum() == pytest.approx(4 * (4 - 1.37), rel=1e-12)
    n = np.cross(V2[F2[:, 1]] - V2[F2[:, 0]], V2[F2[:, 2]] - V2[F2[:, 0]])
    assert np.all(n[:, 2] > 0)                           # same orientation as the input


def test_cup_cut_single_loop_on_plane():
    V, F = cup()
    o, nrm = propose_base_plane(V, F, margin=2.0)
    np.testing.assert_allclose(nrm, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(o, [0, 0, 8.0], atol=1e-12)
    V2, F2, info = cut_by_plane(V, F, o, nrm)
    Vv, Fv, loop = require_bounding_surface(V2, F2)
    np.testing.assert_array_equal(loop, info.boundary_loop)
    np.testing.assert_allclose(V2[loop, 2], 8.0, atol=1e-12)
    assert V2[:, 2].max() <= 8.0 + 1e-12
    assert info.min_angle_deg > 10


def test_snap_prevents_slivers():
    V, F = cup(rings=5)                 # rings at z = 2, 4, 6, 8, 10
    plane = ([0, 0, 6.05], [0, 0, 1])   # 0.05 mm above a ring: slivers without snapping
    _, _, exact = cut_by_plane(V, F, *plane, snap=0)
    V2, F2, info = cut_by_plane(V, F, *plane)
    assert exact.min_angle_deg < 5
    assert info.min_angle_deg > 20
    assert len(info.snapped_vertices) == 16 and info.max_snap_distance == pytest.approx(0.05)
    assert validate_surface(V2, F2).is_valid_bounding_surface


def test_keep_point_chooses_the_piece():
    V, F = grid(8, 2)
    V = V.copy()
    V[:, 2] = np.cos(np.pi * V[:, 0] / 2)              # z > 0.1 on three separate bands
    V2, F2, info = cut_by_plane(V, F, [0, 0, 0.1], [0, 0, 1], keep="positive")
    assert info.n_dropped_components == 2               # x ~ 0, 4 (largest), 8
    assert np.all(np.abs(V2[:, 0] - 4) <= 1.0)
    V3, F3, info = cut_by_plane(V, F, [0, 0, 0.1], [0, 0, 1], keep="positive",
                                keep_point=[8.0, 1.0, 1.0])
    assert np.all(V3[:, 0] >= 6.0)


def test_cut_errors():
    V, F = grid(2, 2)
    with pytest.raises(InputError, match="keeps nothing.*flip its normal"):
        cut_by_plane(V, F, [-1, 0, 0], [1, 0, 0])
    with pytest.raises(InputError, match="snapped onto it.*smaller snap"):
        cut_by_plane(V, F, [0.1, 0, 0], [1, 0, 0])
    with pytest.raises(InputError, match="non-zero"):
        cut_by_plane(V, F, [0, 0, 0], [0, 0, 0])
    V = V.copy()
    V[3] = np.nan
    with pytest.raises(InputError, match=r"NaN/inf coordinates \(vertices 3\)"):
        cut_by_plane(V, F, [1, 0, 0], [1, 0, 0])
    with pytest.raises(InputError, match="keep must be"):
        cut_by_plane(grid(1, 1)[0], grid(1, 1)[1], [0.5, 0, 0], [1, 0, 0], keep="apex")


def test_propose_base_plane_errors():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    F = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    with pytest.raises(InputError, match="closed"):
        propose_base_plane(V, F)
    with pytest.raises(InputError, match="use a margin below"):
        propose_base_plane(*cup(), margin=50.0)


def test_triangle_min_angles():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.5, np.sqrt(3) / 2, 0]])
    np.testing.assert_allclose(triangle_min_angles(V, [[0, 1, 2], [0, 1, 3]]), [45, 60])


@pytest.mark.parametrize("frame", FRAMES)
def test_bivme_lv_cut_is_valid(frame):
    V, F = bivme("LV", frame)
    with pytest.raises(InputError, match=r"2 openings \(boundary loops of 48, 24"):
        require_bounding_surface(V, F)
    V2, F2, info = cut_by_plane(V, F, *propose_base_plane(V, F))
    r = validate_surface(V2, F2)
    assert r.is_valid_bounding_surface, r.summary()
    assert info.min_angle_deg > 10, info.summary()


@pytest.mark.parametrize("frame", FRAMES)
def test_bivme_rv_repair_then_cut_is_valid(frame):
    V, F = bivme("RV", frame)
    # as shipped: two sheets (free wall, septum) with a duplicated seam
    with pytest.raises(InputError, match=r"(?s)80 vertices sit at the same position.*2 "
                                         r"separate components.*4 openings") as e:
        require_bounding_surface(V, F)
    assert e.value.report.n_components == 2
    Vr, Fr, log = repair_surface(V, F, steps=("merge_duplicate_vertices",
                                              "make_winding_consistent"))
    with pytest.raises(InputError, match=r"S has 2 openings \(boundary loops of 40, 32"):
        require_bounding_surface(Vr, Fr)
    V2, F2, info = cut_by_plane(Vr, Fr, *propose_base_plane(Vr, Fr))
    r = validate_surface(V2, F2)
    assert r.is_valid_bounding_surface, r.summary()
    assert info.min_angle_deg > 10, info.summary()


@pytest.mark.parametrize("name", ["heart_endo_lv", "heart_endo_rv"])
def test_cobiveco_valid_as_is(name):
    V, F = read_mesh(os.path.join(DATA, "cobiveco_geo2", f"{name}.ply"))
    _, _, loop = require_bounding_surface(V, F)
    assert len(loop) == {"heart_endo_lv": 137, "heart_endo_rv": 183}[name]


@settings(max_examples=settings.default.max_examples * 3 // 2)   # 150 (conftest's profiles)
@given(k=st.integers(5, 24), rings=st.integers(2, 8), height=st.floats(0.2, 0.95),
       tilt=st.floats(0, 0.5), azimuth=st.floats(0, 2 * np.pi),
       snap=st.sampled_from([0.0, 0.05, 0.2, 0.35]))
def test_cut_invariants_on_random_cups(k, rings, height, tilt, azimuth, snap):
    """Any plane that cuts a cup's wall once gives a valid S on the plane's negative side;
    without snapping, the two sides' areas add up to the whole."""
    V, F = cup(k=k, rings=rings)
    nrm = np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth),
                    np.cos(tilt)])
    o = np.array([0, 0, 10.0 * height])
    s = (V - o) @ nrm
    # apex below (beyond the snapping band), whole rim above
    assume(s[0] < -snap * 10.0 and np.all(s[-k:] > 0))
    # unsnapped, a vertex a hair off the plane leaves a sliver (as documented for snap=0)
    assume(snap > 0 or np.abs(s).min() > 1e-6)
    V2, F2, info = cut_by_plane(V, F, o, nrm, snap=snap)
    r = validate_surface(V2, F2)
    assert r.is_valid_bounding_surface, r.summary()
    s2 = (V2 - o) @ nrm
    assert np.all(s2 <= 1e-9)
    np.testing.assert_allclose(s2[info.boundary_loop], 0, atol=1e-9)
    np.testing.assert_allclose(s2[info.new_vertices], 0, atol=1e-9)
    if snap == 0:
        V3, F3, _ = cut_by_plane(V, F, o, nrm, keep="positive", snap=0)
        total = face_areas(V, F).sum()
        assert face_areas(V2, F2).sum() + face_areas(V3, F3).sum() == pytest.approx(total,
                                                                                   rel=1e-9)
