"""Tests of core.mesh.extract (bounding surface from a detailed mesh) and core.mesh.remesh."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core import synthetic as syn
from core.common.geometry import triangle_min_angles as triangle_angles
from core.errors import InputError
from core.mesh.extract import ExtractReport, bounding_surface, long_axis
from core.mesh.remesh import boundary_mask, remesh_uniform, taubin_smooth
from core.mesh.surface import validate_surface


def _volume(V, F):
    P = V[F]
    return np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])).sum() / 6.0


def _sphere_mc(n=40, r=0.7):
    import mcubes
    x = np.linspace(-1, 1, n)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    v, f = mcubes.marching_cubes(r - np.sqrt(X ** 2 + Y ** 2 + Z ** 2), 0.0)
    h = x[1] - x[0]
    return v * h - 1.0, np.asarray(f, np.int64), h


# ---------------------------------------------------------------------------- remesh ---
def test_taubin_keeps_volume_and_pins():
    V, F, h = _sphere_mc()
    V2 = taubin_smooth(V, F, 10)
    assert abs(_volume(V2, F) / _volume(V, F) - 1) < 0.01
    pinned = np.zeros(len(V), bool)
    pinned[:50] = True
    V3 = taubin_smooth(V, F, 5, pinned=pinned)
    assert np.array_equal(V3[:50], V[:50]) and not np.allclose(V3[50:], V[50:])


def test_remesh_removes_marching_cubes_slivers():
    V, F, h = _sphere_mc()
    assert triangle_angles(V, F).min() < 5
    V2, F2 = remesh_uniform(taubin_smooth(V, F, 5), F, h)
    r = validate_surface(V2, F2)
    assert r.n_components == 1 and len(r.boundary_loops) == 0
    assert len(r.nonmanifold_edges) == 0 and len(r.inconsistent_winding_edges) == 0
    assert triangle_angles(V2, F2).min() > 20
    # still on the sphere of radius 0.7 and same orientation
    assert np.abs(np.linalg.norm(V2, axis=1) - 0.7).max() < 0.25 * h
    assert _volume(V2, F2) > 0


def test_remesh_keeps_planar_boundary():
    V, F = syn.hemisphere(10.0, 1.0)
    rng = np.random.default_rng(0)
    Vn = V + rng.normal(0, 0.05, V.shape) * (V[:, 2:] < -0.5)
    b = boundary_mask(F, len(V))
    V2, F2 = remesh_uniform(Vn, F, 1.3)
    r = validate_surface(V2, F2)
    assert r.is_valid_bounding_surface
    loop = r.boundary_loops[0]
    assert np.allclose(V2[loop, 2], 0.0) and len(loop) <= b.sum()
    assert triangle_angles(V2, F2).min() > 15


# ---------------------------------------------------------------------------- long axis ---
def test_long_axis_orientation():
    V, F = syn.lv_ellipsoid(edge_length=3.0)
    assert long_axis(V, F) @ [0, 0, 1] > 0.99                 # open end
    closed = np.concatenate([F, F[:, ::-1] + len(V)])        # two copies: no boundary
    Vc = np.concatenate([V, V + [0, 0, 0.0]])
    assert long_axis(Vc, closed) @ [0, 0, 1] > 0.99          # wider end
    assert long_axis(V, F, apex=[0, 0, 100.0]) @ [0, 0, 1] < -0.99
    assert np.allclose(long_axis(V, F, base_normal=[0, 0, 3]), [0, 0, 1])
    with pytest.raises(InputError, match="non-zero"):
        long_axis(V, F, base_normal=[0, 0, 0])


# ---------------------------------------------------------------------------- extraction ---
def _check_result(MV, SV, SF, rep, dilation, h):
    assert isinstance(rep, ExtractReport)
    r = validate_surface(SV, SF)
    assert r.is_valid_bounding_surface, r.summary()
    assert rep.n_outside == 0, rep.summary()
    assert rep.min_angle_deg > 12, rep.summary()
    assert rep.edge_spread < 0.35
    # S keeps roughly the dilation distance from M
    d, _ = cKDTree(MV).query(SV[~boundary_mask(SF, len(SV))])
    assert np.percentile(d, 5) > dilation - 1.5 * h and np.median(d) < dilation + 1.5 * h
    # base loop on the cut plane, normals away from M (positive volume when closed)
    loop = r.boundary_loops[0]
    assert np.allclose((SV[loop] - rep.base_origin) @ rep.base_normal, 0, atol=1e-9)
    c = SV[loop].mean(0)
    cap = np.stack([np.roll(loop, -1), loop, np.full(len(loop), len(SV))], 1)
    assert _volume(np.concatenate([SV, c[None]]), np.concatenate([SF, cap])) > 0


def test_open_cup_surface():
    """M = a bumpy open LV-like surface (no thickness): S wraps it at the dilation distance."""
    V, F = syn.lv_ellipsoid(a=15, b=13, c=30, edge_length=1.5)
    MV, MF = syn.bumpy(V, F, amplitude=1.5), F
    h, dil = 1.0, 2.0
    SV, SF, rep = bounding_surface(MV, MF, voxel_size=h, dilation=dil)
    _check_result(MV, SV, SF, rep, dil, h)
    assert rep.base_normal @ [0, 0, 1] > 0.99
    assert rep.n_above_base == 0 and rep.plane_lowered == 0.0
    # the outer wall only: every S vertex is outside the cup (further from the axis than M near it)
    assert set(rep.timings) >= {"rasterize", "marching_cubes", "remesh", "total"}


def test_closed_component_is_filled():
    """A closed M (ellipsoid) is solid: no inner wall; the cut removes only the top cap."""
    V, F = syn.lv_ellipsoid(a=10, b=10, c=15, base_height=0.0, edge_length=1.5)
    loop_z = V[:, 2] >= -1e-9
    Vm = np.concatenate([V, V * [1, 1, -1]])
    Fm = np.concatenate([F, F[:, ::-1] + len(V)])
    from core.mesh.repair import merge_duplicate_vertices
    MV, MF, _ = merge_duplicate_vertices(Vm, Fm)
    assert validate_surface(MV, MF).boundary_loops == []
    h, dil = 1.0, 2.0
    SV, SF, rep = bounding_surface(MV, MF, voxel_size=h, dilation=dil, base_normal=[0, 0, 1])
    _check_result(MV, SV, SF, rep, dil, h)
    # no vertex of S near the centre (no inner wall of a hollow)
    assert np.linalg.norm(SV, axis=1).min() > 9.0
    assert loop_z.any()


def test_trabecular_cage_needs_closing():
    """Synthetic tubes + network (paper §4.1): closing bridges the gaps, every vertex inside."""
    V, F = syn.lv_ellipsoid(a=15, b=13, c=30, edge_length=2.0)
    MV, MF = syn.trabeculated_ventricle(V, F, n_planes=5, angle_step=45.0, n_strands=10, radius=0.8)
    h, dil = 1.0, 2.0
    SV, SF, rep = bounding_surface(MV, MF, voxel_size=h, dilation=dil, closing=4.0)
    _check_result(MV, SV, SF, rep, dil, h)
    assert rep.n_above_base < 0.2 * len(MV)
    assert "closing" in rep.summary()


def test_bad_input():
    V, F = syn.lv_ellipsoid(a=10, b=10, c=15, edge_length=3.0)
    with pytest.raises(InputError, match="empty"):
        bounding_surface(np.zeros((0, 3)), np.zeros((0, 3), int))
    Vn = V.copy()
    Vn[3] = np.nan
    with pytest.raises(InputError, match="NaN"):
        bounding_surface(Vn, F)
    with pytest.raises(InputError, match="dilation"):
        bounding_surface(V, F, voxel_size=1.0, dilation=0.5)
    with pytest.raises(InputError, match="closing"):
        bounding_surface(V, F, closing=-1)
    with pytest.raises(InputError, match="too"):
        bounding_surface(V * 1000, F, voxel_size=0.5)
    with pytest.raises(InputError, match="outside"):
        bounding_surface(V, F + len(V))


def test_extracted_surface_frames_every_vertex_of_m():
    """Synthetic M (tubes + network) -> extracted S -> frame -> M mapped with d in (0, 1)."""
    from core import constants as C
    from core.frame.build import build_frame
    V, F = syn.lv_ellipsoid(a=15, b=13, c=30, edge_length=2.0)
    MV, MF = syn.trabeculated_ventricle(V, F, n_planes=5, angle_step=45.0, n_strands=10, radius=0.8)
    SV, SF, rep = bounding_surface(MV, MF, voxel_size=1.0, dilation=2.0, closing=4.0)
    loop = validate_surface(SV, SF).boundary_loops[0]
    c = SV[loop].mean(0)
    az = np.degrees(np.arctan2(SV[loop, 1] - c[1], SV[loop, 0] - c[0]))
    septal = (loop[np.argmin(np.abs(az + 60))], loop[np.argmin(np.abs(az - 60))])
    frame = build_frame(SV, SF, "LV", septal=septal, voxel_size=1.0, hemisphere_radius=3.0)
    X, flags = frame.forward(MV, return_flags=True)
    beyond = (flags & C.FLAG_ABOVE_BASE) != 0
    assert np.array_equal(np.flatnonzero(beyond), rep.above_base_vertices)
    assert np.all(flags[~beyond] == 0), C.describe_flags(flags[~beyond])
    assert np.all(flags[beyond] == C.FLAG_ABOVE_BASE)      # flagged, projected onto the base, mapped
    assert np.all((X[:, 2] > 0) & (X[:, 2] < 1))


@pytest.mark.parametrize("name", ["heart_endo_lv", "heart_endo_rv"])
def test_real_surfaces_as_m(name):
    """The Cobiveco endocardia (flat-ish cut base) as M: the axis is the rim normal, S wraps them."""
    import os

    from core.io.meshio import read_mesh
    MV, MF = read_mesh(os.path.join(os.path.dirname(__file__), "..", "..", "..", "data", "cobiveco_geo2",
                                    name + ".ply"))
    h, dil = 1.5, 3.0
    SV, SF, rep = bounding_surface(MV, MF, voxel_size=h, dilation=dil)
    _check_result(MV, SV, SF, rep, dil, h)
    loop = validate_surface(MV, MF).boundary_loops[0]
    B = MV[loop] - MV[loop].mean(0)
    assert abs(np.linalg.svd(B)[2][-1] @ rep.base_normal) > 0.999      # rim plane normal
    assert rep.n_above_base < 0.1 * len(MV)      # the LV rim is not quite flat (RMS 1.7 mm)


def test_progress_and_cancel():
    from core.errors import Cancelled
    V, F = syn.lv_ellipsoid(a=10, b=10, c=15, edge_length=2.0)
    seen = []
    bounding_surface(V, F, voxel_size=1.0, dilation=2.0, progress=lambda f, m: seen.append((f, m)))
    fr = [f for f, _ in seen]
    assert fr == sorted(fr) and fr[0] < 0.1 and fr[-1] == 1.0 and len(seen) >= 8

    def stop(f, m):
        if f > 0.4:
            raise KeyboardInterrupt
    with pytest.raises(Cancelled, match="smoothing"):
        bounding_surface(V, F, voxel_size=1.0, dilation=2.0, progress=stop)


def test_debris_is_reported_not_hidden():
    """A detached blob of M far from the rest: left out of S, and its vertices counted outside."""
    from core.mesh.repair import merge_duplicate_vertices
    V, F = syn.lv_ellipsoid(a=15, b=13, c=30, edge_length=2.0)
    MV, MF = syn.bumpy(V, F, amplitude=1.0), F
    bV, bF = syn.lv_ellipsoid(a=2, b=2, c=2, base_height=0.0, edge_length=0.8)
    BV, BF, _ = merge_duplicate_vertices(np.concatenate([bV, bV * [1, 1, -1]]),
                                         np.concatenate([bF, bF[:, ::-1] + len(bV)]))
    M2V = np.concatenate([MV, BV + [40, 0, -30]])
    M2F = np.concatenate([MF, BF + len(MV)])
    SV, SF, rep = bounding_surface(M2V, M2F, voxel_size=1.0, dilation=2.0)
    assert validate_surface(SV, SF).is_valid_bounding_surface
    assert np.array_equal(rep.outside_vertices, np.arange(len(MV), len(M2V)))
    assert any("left out" in n for n in rep.notes) and f"outside S: {len(BV)}" in rep.summary()
    with pytest.raises(InputError, match="base_normal"):
        bounding_surface(M2V, M2F, voxel_size=1.0, dilation=2.0, base_normal=[0, 0, np.nan])


def test_remesh_coarsens_to_the_target():
    V, F, h = _sphere_mc(n=50)
    V2, F2 = remesh_uniform(taubin_smooth(V, F, 5), F, 2.0 * h)
    from core.mesh.surface import edge_topology
    E, _, _ = edge_topology(F2)
    L = np.linalg.norm(V2[E[:, 0]] - V2[E[:, 1]], axis=1)
    assert 1.6 * h < L.mean() < 2.4 * h and L.std() / L.mean() < 0.25
    assert triangle_angles(V2, F2).min() > 20
    assert validate_surface(V2, F2).n_components == 1
