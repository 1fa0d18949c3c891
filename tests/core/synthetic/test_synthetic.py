"""Tests of core.synthetic: exactness of the analytic shapes, validity, tubes, networks."""

import numpy as np
import pytest

from core.common.geometry import triangle_angles as _triangle_angles
from core.errors import InputError
from core.frame.align import boundary_centroid
from core.io.meshio import read_mesh
from core.mesh.remesh import flip_to_delaunay as _flip_to_delaunay
from core.mesh.surface import boundary_loops, connected_components, edge_topology, validate_surface
from core.synthetic import (
    PART_LABELS,
    bumpy,
    bumpy_limit,
    circumferential_tubes,
    hemisphere,
    hemisphere_landmarks,
    is_closed,
    longitudinal_tubes,
    lv_ellipsoid,
    lv_ellipsoid_landmarks,
    rv_crescent,
    rv_crescent_landmarks,
    slice_mesh,
    trabecular_network,
    trabeculated_ventricle,
    tube_mesh,
)
from core.synthetic._inside import _Region


@pytest.fixture(scope="module")
def hemi():
    return hemisphere(30.0, 1.0)


def test_hemisphere_exact_radius_base_and_pole(hemi):
    V, F = hemi
    assert V.dtype == np.float64 and F.dtype == np.int64
    np.testing.assert_allclose(np.linalg.norm(V, axis=1), 30.0, rtol=0, atol=1e-12)
    assert V[:, 2].max() <= 0.0
    np.testing.assert_array_equal(V[0], [0.0, 0.0, -30.0])
    (loop,) = boundary_loops(F)
    assert np.all(V[loop, 2] == 0.0)
    np.testing.assert_allclose(np.hypot(V[loop, 0], V[loop, 1]), 30.0, atol=1e-12)
    # every vertex with z == 0 is on the boundary (the boundary is the whole equator ring)
    assert set(np.flatnonzero(V[:, 2] == 0.0)) == set(loop.tolist())


def test_hemisphere_is_valid_well_shaped_and_outward(hemi):
    V, F = hemi
    rep = validate_surface(V, F)
    assert rep.is_valid_bounding_surface, rep.summary()
    assert _triangle_angles(V, F).min() > 25.0
    E = np.linalg.norm(V[F] - V[np.roll(F, 1, axis=1)], axis=2)
    assert 0.9 < E.mean() < 1.1
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    assert np.all(np.einsum("ij,ij->i", n, V[F].mean(1)) > 0)     # normals point outward
    # area close to 2 pi R^2 (inscribed polyhedron: slightly less)
    area = 0.5 * np.linalg.norm(n, axis=1).sum()
    assert 0.995 < area / (2 * np.pi * 30.0 ** 2) < 1.0


def test_hemisphere_landmarks(hemi):
    V, F = hemi
    il, ir, apex = hemisphere_landmarks(V, F)
    assert apex == 0
    np.testing.assert_allclose(np.degrees(np.arctan2(V[[il, ir], 1], V[[il, ir], 0])),
                               [-60.0, 60.0], atol=1e-9)
    assert V[il, 2] == 0.0 and V[ir, 2] == 0.0


def test_hemisphere_rejects_bad_sizes():
    with pytest.raises(InputError, match="radius"):
        hemisphere(-1.0)
    with pytest.raises(InputError, match="edge_length"):
        hemisphere(5.0, 10.0)


def test_flips_make_a_bad_quad_delaunay():
    # a flat rhombus split along its long diagonal: the flip takes the short one
    V = np.array([[-2.0, 0, 0], [0, -0.5, 0], [2.0, 0, 0], [0, 0.5, 0]])
    F = np.array([[0, 1, 2], [0, 2, 3]])
    G = _flip_to_delaunay(V, F)
    assert sorted(map(sorted, G.tolist())) == [[0, 1, 3], [1, 2, 3]]
    n = np.cross(V[G[:, 1]] - V[G[:, 0]], V[G[:, 2]] - V[G[:, 0]])
    assert np.all(n[:, 2] > 0)                                  # winding kept
    np.testing.assert_array_equal(_flip_to_delaunay(V, G), G)  # already Delaunay


@pytest.fixture(scope="module")
def lv():
    return lv_ellipsoid(25.0, 22.0, 50.0, base_height=10.0, edge_length=1.5)


@pytest.fixture(scope="module")
def rv():
    return rv_crescent(edge_length=1.5)


def _check_generated_surface(V, F, apex_z):
    rep = validate_surface(V, F)
    assert rep.is_valid_bounding_surface, rep.summary()
    (loop,) = rep.boundary_loops
    assert np.all(V[loop, 2] == 0.0)
    assert V[:, 2].max() == 0.0
    np.testing.assert_array_equal(V[0], [0.0, 0.0, apex_z])
    assert _triangle_angles(V, F).min() > 25.0
    # the hemisphere H (radius 5 mm) at the centroid of the base fits with room to spare
    assert np.linalg.norm(V - boundary_centroid(V, loop), axis=1).min() > 7.0
    return loop


def test_lv_ellipsoid_on_its_ellipsoid_and_valid(lv):
    V, F = lv
    _check_generated_surface(V, F, -60.0)
    q = (V[:, 0] / 25.0) ** 2 + (V[:, 1] / 22.0) ** 2 + ((V[:, 2] + 10.0) / 50.0) ** 2
    np.testing.assert_allclose(q, 1.0, atol=1e-12)
    il, ir, apex = lv_ellipsoid_landmarks(V, F)
    assert apex == 0 and V[il, 1] < 0 < V[ir, 1] and V[il, 0] > 0 and V[ir, 0] > 0


def test_lv_ellipsoid_rejects_a_plane_that_misses_it():
    with pytest.raises(InputError, match="base_height"):
        lv_ellipsoid(c=50.0, base_height=60.0)


def test_rv_crescent_is_valid_and_concave_on_the_septum(rv):
    V, F = rv
    loop = _check_generated_surface(V, F, -60.0)
    il, ir, apex = rv_crescent_landmarks(V, F)
    assert apex == 0 and V[il, 1] == V[loop, 1].min() and V[ir, 1] == V[loop, 1].max()
    # mid-ventricle sections are crescents: the middle of the septal side (-x side, |y|
    # small) is pushed past the chord between the two horns of the section
    for k, bulge in ((1.1, 1.0), (1.6, 6.0)):
        W, G = (V, F) if k == 1.1 else rv_crescent(crescent=k, edge_length=1.5)
        (P,) = slice_mesh(W, G, (0.0, 0.0, -35.0), (0.0, 0.0, 1.0))
        horns = P[[np.argmin(P[:, 1]), np.argmax(P[:, 1])], 0].mean()
        assert P[np.abs(P[:, 1]) < 1.5, 0].min() > horns + bulge
    with pytest.raises(InputError, match="crescent"):
        rv_crescent(crescent=2.5)


def test_bumpy_limit_is_the_amplitude_bumpy_accepts(lv):
    V, F = lv
    for seed in (0, 3, 7):
        lim = bumpy_limit(V, F, seed=seed)
        assert 0.5 < lim < 50.0
        bumpy(V, F, amplitude=0.999 * lim, seed=seed)
        with pytest.raises(InputError, match=f"use at most {lim:.2f} mm"):
            bumpy(V, F, amplitude=1.001 * lim, seed=seed)


def test_bumpy_is_deterministic_smooth_and_keeps_the_base(lv):
    V, F = lv
    V0 = V.copy()
    W = bumpy(V, F, amplitude=2.0, seed=3)
    np.testing.assert_array_equal(V, V0)                       # input untouched
    np.testing.assert_array_equal(W, bumpy(V, F, amplitude=2.0, seed=3))
    assert not np.allclose(W, bumpy(V, F, amplitude=2.0, seed=4))
    np.testing.assert_allclose(np.abs(W - V).max(), 2.0, rtol=1e-12)
    (loop,) = boundary_loops(F)
    assert np.all(W[loop, 2] == 0.0) and np.all(np.delete(W[:, 2], loop) < 0.0)
    rep = validate_surface(W, F)
    assert rep.is_valid_bounding_surface, rep.summary()
    assert _triangle_angles(W, F).min() > 20.0
    with pytest.raises(InputError, match="amplitude"):
        bumpy(V, F, amplitude=50.0)


# ------------------------------------------------------------------------------------------
# slicing
# ------------------------------------------------------------------------------------------
def test_slice_hemisphere_gives_one_circle(hemi):
    V, F = hemi
    polylines = slice_mesh(V, F, (0.0, 0.0, -15.0), (0.0, 0.0, 2.0))
    assert len(polylines) == 1
    (P,) = polylines
    assert is_closed(P)
    np.testing.assert_allclose(P[:, 2], -15.0, atol=1e-12)
    r = np.hypot(P[:, 0], P[:, 1])
    r0 = np.sqrt(30.0 ** 2 - 15.0 ** 2)
    assert r.max() <= r0 + 1e-9 and r.min() > r0 - 0.01     # chords of the sphere
    length = np.linalg.norm(np.diff(P, axis=0), axis=1).sum()
    assert abs(length / (2 * np.pi * r0) - 1) < 1e-3
    assert len(np.unique(P[:-1], axis=0)) == len(P) - 1       # no repeated points


def test_slice_through_the_axis_is_one_open_curve_ending_on_the_boundary(hemi):
    V, F = hemi
    (P,) = slice_mesh(V, F, (0.0, 0.0, -3.0), (np.cos(0.3), np.sin(0.3), 0.0))
    assert not is_closed(P)
    np.testing.assert_allclose(P[[0, -1], 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(P, axis=1), 30.0, atol=0.01)
    # ordered: consecutive points are about one edge apart, never far
    assert np.linalg.norm(np.diff(P, axis=0), axis=1).max() < 1.5
    assert slice_mesh(V, F, (0, 0, 5.0), (0, 0, 1)) == []


def test_slice_rejects_inconsistent_winding(hemi):
    V, F = hemi
    F = F.copy()
    F[100] = F[100, ::-1]
    with pytest.raises(InputError, match="wound"):
        slice_mesh(V, F, V[F[100]].mean(0), (0, 0, 1))


# ------------------------------------------------------------------------------------------
# tubes
# ------------------------------------------------------------------------------------------
def _watertight(F):
    _, count, _ = edge_topology(F)
    return bool(np.all(count == 2))


def _volume(V, F):
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0


@pytest.mark.parametrize("sides", [3, 8])
def test_open_tube_is_watertight_outward_with_the_right_volume(sides):
    t = np.linspace(0, 1, 30)
    P = np.column_stack([20 * t, 5 * np.sin(3 * t), 4 * t ** 2])     # a bent curve
    V, F = tube_mesh(P, radius=0.7, sides=sides)
    assert _watertight(F)
    assert connected_components(F, len(V))[0] == 1
    L = np.linalg.norm(np.diff(P, axis=0), axis=1).sum()
    polygon = 0.5 * sides * np.sin(2 * np.pi / sides) * 0.7 ** 2
    assert abs(_volume(V, F) / (polygon * L) - 1) < 0.02
    # rings are orthogonal to the centreline and have the right radius
    ring = V[:sides]
    np.testing.assert_allclose(np.linalg.norm(ring - ring.mean(0), axis=1), 0.7, rtol=1e-9)


def test_closed_tube_is_a_watertight_torus_without_twist():
    th = np.linspace(0, 2 * np.pi, 41)
    P = np.column_stack([10 * np.cos(th), 10 * np.sin(th), np.zeros_like(th)])
    P[-1] = P[0]
    V, F = tube_mesh(P, radius=1.0, sides=8)
    assert _watertight(F)
    assert abs(_volume(V, F) / (2 * np.sqrt(2) * 1.0 * 2 * np.pi * 10) - 1) < 0.02
    # Euler characteristic of a torus
    n_edges = len(edge_topology(F)[0])
    assert len(V) - n_edges + len(F) == 0


def test_cone_tube_follows_the_radius_profile():
    P = np.array([[0.0, 0, 0], [0, 0, 10.0]])
    V, F = tube_mesh(P, radius=[2.0, 0.5], sides=8)
    assert _watertight(F)
    rad = np.hypot(V[:-2, 0], V[:-2, 1])
    np.testing.assert_allclose(rad, 2.0 - 0.15 * V[:-2, 2], atol=1e-9)


def test_tube_rejects_bad_input():
    with pytest.raises(InputError, match="radius"):
        tube_mesh(np.eye(3), radius=-1.0)
    with pytest.raises(InputError, match="two distinct"):
        tube_mesh(np.zeros((4, 3)))
    with pytest.raises(InputError, match="sides"):
        tube_mesh(np.eye(3), sides=2)


def _check_tubes_inside(S, TV, TF, region):
    assert len(TV) > 0 and _watertight(TF)
    assert region.allowed(TV).all()
    assert region.signed_base_distance(TV).max() < -1.0


def test_circumferential_tubes_follow_the_paper(lv):
    V, F = lv
    TV, TF, C = circumferential_tubes(V, F, n_planes=8, scale=0.85, radius=0.7)
    region = _Region(V, F)
    _check_tubes_inside(lv, TV, TF, region)
    assert len(C) == 8 and all(is_closed(c) for c in C)
    assert connected_components(TF, len(TV))[0] == 8
    # planes orthogonal to the long axis (here z), equally spaced on the scaled axis
    assert all(np.ptp(c[:, 2]) < 1e-9 for c in C)
    z = np.sort([c[0, 2] for c in C])
    np.testing.assert_allclose(np.diff(z), 0.85 * 60.0 / 9, atol=1e-9)
    # centrelines lie on (the chords of) the copy of S scaled by 0.85 about the base centroid
    Q = np.concatenate(C) / 0.85
    q = (Q[:, 0] / 25) ** 2 + (Q[:, 1] / 22) ** 2 + ((Q[:, 2] + 10) / 50) ** 2
    assert np.all(q <= 1 + 1e-9) and np.all(q > 0.995)


def test_longitudinal_tubes_every_30_degrees(lv):
    V, F = lv
    TV, TF, C = longitudinal_tubes(V, F, angle_step=30.0, radius=1.0, sides=6)
    region = _Region(V, F)
    _check_tubes_inside(lv, TV, TF, region)
    assert len(C) == 6 and not any(is_closed(c) for c in C)
    # each centreline lies in a plane through the z axis, at 0, 30, ..., 150 degrees
    ang = []
    for c in C:
        _, _, vt = np.linalg.svd(c - [0, 0, c[:, 2].mean()] * np.array([0, 0, 1.0]))
        n = vt[2]
        assert abs(n[2]) < 1e-9
        assert np.abs(c @ n).max() < 1e-9
        ang.append(np.degrees(np.arctan2(-n[0], n[1])) % 180)
    np.testing.assert_allclose(np.sort(ang), np.arange(0, 180, 30), atol=1e-6)


def test_tube_patterns_reject_bad_settings(lv):
    with pytest.raises(InputError, match="n_planes"):
        circumferential_tubes(*lv, n_planes=0)
    with pytest.raises(InputError, match="scale"):
        circumferential_tubes(*lv, scale=1.5)
    with pytest.raises(InputError, match="angle_step"):
        longitudinal_tubes(*lv, angle_step=0.0)
    with pytest.raises(InputError, match="apex"):
        longitudinal_tubes(*lv, apex=10 ** 7)
    V, F = lv
    holed = F[~np.any(F == 0, axis=1)]            # a hole at the apex: two boundary loops
    with pytest.raises(InputError, match="2 boundary loops"):
        circumferential_tubes(V, holed)


def test_tubes_are_trimmed_where_the_scaled_copy_leaves_s(rv):
    V, F = rv                      # concave septum: the scaled copy pokes through it
    TV, TF, C = circumferential_tubes(V, F, n_planes=4, sides=6)
    region = _Region(V, F)
    _check_tubes_inside(rv, TV, TF, region)
    assert any(not is_closed(c) for c in C)


# ------------------------------------------------------------------------------------------
# trabecular network and the detailed mesh M
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def network(lv):
    return trabecular_network(*lv, n_strands=8, seed=7)


def test_network_is_inside_s_below_the_base_and_outside_h(lv, network):
    V, F = lv
    NV, NF, strands = network
    region = _Region(V, F)
    assert region.allowed(NV).all()
    assert NV[:, 2].max() < -1.0
    assert np.linalg.norm(NV, axis=1).min() > 5.0          # centroid of the base is the origin
    assert _watertight(NF)
    kinds = [s.kind for s in strands]
    assert kinds.count("trabecula") == 8 and kinds.count("papillary") == 2
    assert kinds.count("false_tendon") == 3
    assert connected_components(NF, len(NV))[0] == len(strands)
    assert sum(s.n_vertices for s in strands) == len(NV)


def test_network_strands_have_the_requested_sizes(lv, network):
    V, F = lv
    _, _, strands = network
    tree_d = np.array([np.min(np.linalg.norm(V[:, None, :] - s.centreline[None, ::8], axis=2),
                              axis=0).min() for s in strands if s.kind == "trabecula"])
    r = np.array([s.radius[0] for s in strands if s.kind == "trabecula"])
    assert np.all((r >= 0.3) & (r <= 1.0))
    # trabeculae hug the wall: centreline within depth + radius (+ mesh error) of S
    assert np.all(tree_d < 3.0 + r + 0.5) and np.all(tree_d > r)
    pap = [s for s in strands if s.kind == "papillary"]
    assert all(p.radius[0] >= 2.0 and p.radius[-1] <= 1.0 for p in pap)   # cones
    assert all(p.centreline[-1, 2] > p.centreline[0, 2] for p in pap)      # towards the base


def test_papillary_muscles_sit_opposite_the_septum(lv):
    V, F = lv
    (loop,) = boundary_loops(F)
    az = np.degrees(np.arctan2(V[loop, 1], V[loop, 0]))
    for target in (0.0, 90.0):                # septum at +x (default), then at +y
        i_l, i_r = (loop[np.argmin(np.abs((az - target + d + 180) % 360 - 180))]
                    for d in (60.0, -60.0))
        _, _, strands = trabecular_network(V, F, n_strands=0, n_false_tendons=0, seed=2,
                                           septal=(i_l, i_r))
        roots = np.array([s.centreline[0] for s in strands if s.kind == "papillary"])
        ang = np.degrees(np.arctan2(roots[:, 1], roots[:, 0])) - (target + 180.0)
        ang = np.sort((ang + 180) % 360 - 180)
        assert len(roots) == 2
        np.testing.assert_allclose(ang, [-45.0, 45.0], atol=15.0)   # 180 +- 45 from septum
    with pytest.raises(InputError, match="septal"):
        trabecular_network(V, F, septal=(0,))


def test_network_is_deterministic_with_its_seed(lv, network):
    NV, NF, _ = network
    NV2, NF2, _ = trabecular_network(*lv, n_strands=8, seed=7)
    np.testing.assert_array_equal(NV, NV2)
    np.testing.assert_array_equal(NF, NF2)
    NV3, _, _ = trabecular_network(*lv, n_strands=8, seed=8)
    assert NV3.shape != NV.shape or not np.allclose(NV3, NV)


def test_network_rejects_bad_ranges(lv):
    with pytest.raises(InputError, match="depth"):
        trabecular_network(*lv, depth=(3.0, 1.0))
    with pytest.raises(InputError, match="n_strands"):
        trabecular_network(*lv, n_strands=-2)


def test_trabeculated_ventricle_on_the_real_cobiveco_lv():
    V, F = read_mesh("data/cobiveco_geo2/heart_endo_lv.ply")[:2]
    MV, MF, labels = trabeculated_ventricle(V, F, seed=1, n_planes=2, angle_step=90.0,
                                            n_strands=4, n_false_tendons=1, sides=6,
                                            return_labels=True)
    region = _Region(V, F)                   # base plane fitted to the loop (not z = 0)
    assert abs(region.normal[2]) < 0.9
    assert region.allowed(MV).all()
    assert region.signed_base_distance(MV).max() < -1.0
    assert _watertight(MF)
    assert len(labels) == len(MV)
    assert set(np.unique(labels)) == set(PART_LABELS.values())
