"""The frame: analytic check, round trip, flags, persistence, bad input, transfer."""

import os

import numpy as np
import pytest

import core
from core import constants as C, synthetic
from core.errors import Cancelled, InputError, MappingWarning

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "data")


def _hemi_points(n, seed=1, rmin=7.0, rmax=28.0, thmax=np.pi / 2):
    rng = np.random.default_rng(seed)
    r = rng.uniform(rmin, rmax, n)
    th = np.arccos(rng.uniform(np.cos(thmax), 1, n))
    ph = rng.uniform(-np.pi, np.pi, n)
    P = np.stack([r * np.sin(th) * np.cos(ph), r * np.sin(th) * np.sin(ph), -r * np.cos(th)], 1)
    return P, r, th, ph


@pytest.fixture(scope="module")
def hemi():
    V, F = synthetic.hemisphere(30.0, 1.0)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    fr = core.build_frame(V, F, "LV", (il, ir), apex=ap, voxel_size=1.0, hemisphere_radius=5.0,
                          radial_exponent=1.0)
    return V, F, fr


def test_concentric_hemispheres_exact_map(hemi):
    """S radius 30, H radius 5: streamlines are radial, d = (30 - r) / 25, disk = tan(theta/2) e^(i phi)."""
    V, F, fr = hemi
    P, r, th, ph = _hemi_points(2000)
    coords, flags = fr.forward(P, return_flags=True)
    assert not flags.any()
    exact, fit = synthetic.hemisphere_exact_coords(P, V, fr.surface_uv)
    np.testing.assert_allclose(exact[:, 2], (30 - r) / 25)
    assert fit < 1e-4
    depth_err = np.abs(coords[:, 2] - exact[:, 2])
    assert depth_err.mean() <= 0.001
    disk_err = np.linalg.norm(coords[:, :2] - exact[:, :2], axis=1)
    assert disk_err.mean() <= 0.003 and np.percentile(disk_err, 95) <= 0.008


def test_round_trip(hemi):
    _, _, fr = hemi
    P, *_ = _hemi_points(2000, seed=2)
    back = fr.inverse(fr.forward(P))
    err = np.linalg.norm(back - P, axis=1)
    assert np.median(err) <= 1e-4 and err.mean() <= 1e-3      # mm, at 1 mm voxels


def test_surface_uv_and_points_on_s(hemi):
    V, F, fr = hemi
    assert fr.surface_uv.shape == (len(V), 2)
    loop = core.boundary_loops(F)[0]
    np.testing.assert_allclose(np.linalg.norm(fr.surface_uv[loop], axis=1), 1.0, atol=1e-9)
    inner = V[np.linalg.norm(V[:, :2], axis=1) < 20] * 0.999           # just inside S
    c = fr.forward(inner)
    idx = np.flatnonzero(np.linalg.norm(V[:, :2], axis=1) < 20)
    assert np.all(c[:, 2] < 0.002)
    np.testing.assert_allclose(c[:, :2], fr.surface_uv[idx], atol=3e-3)


def test_depth_increases_towards_h(hemi):
    _, _, fr = hemi
    t = np.linspace(6, 29, 40)
    d = np.array([0.3, -0.4, -0.866])
    c = fr.forward(t[:, None] * d / np.linalg.norm(d))
    assert np.all(np.diff(c[:, 2]) < 0)
    assert np.ptp(c[:, 0]) < 3e-3 and np.ptp(c[:, 1]) < 3e-3        # one radial streamline (1 mm grid)


def test_save_load_bit_identical(hemi, tmp_path):
    _, _, fr = hemi
    path = tmp_path / "frame.npz"
    fr.save(path)
    with np.load(path, allow_pickle=False) as z:                      # no pickled objects inside
        assert "meta" in z.files
    fr2 = core.load_frame(path)
    P, *_ = _hemi_points(300, seed=5)
    a, b = fr.forward(P), fr2.forward(P)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fr.inverse(a), fr2.inverse(a))
    np.testing.assert_array_equal(fr.surface_uv, fr2.surface_uv)


def test_load_rejects_other_files(tmp_path):
    bad = tmp_path / "x.npz"
    np.savez(bad, a=np.zeros(3))
    with pytest.raises(InputError, match="not a CardioMap frame"):
        core.load_frame(bad)
    with pytest.raises(InputError, match="cannot read"):
        core.load_frame(tmp_path / "missing.npz")


def test_forward_flags(hemi):
    _, _, fr = hemi
    P = np.array([[0.0, 0.0, -20.0],        # clean
                  [0.0, 0.0, -40.0],        # outside S
                  [1.0, 0.5, -2.0],         # inside H
                  [10.0, 0.0, 0.5],         # beyond the base plane
                  [np.nan, 0.0, -10.0]])
    c, fl = fr.forward(P, return_flags=True)
    assert fl[0] == 0
    assert fl[1] & C.FLAG_OUTSIDE_S and c[1, 2] == 0.0 and np.linalg.norm(c[1, :2]) < 0.01
    assert fl[2] & C.FLAG_INSIDE_H and c[2, 2] == 1.0
    assert fl[3] & C.FLAG_ABOVE_BASE and 0 < c[3, 2] < 1
    assert fl[4] & C.FLAG_NONFINITE and np.all(np.isnan(c[4]))
    with pytest.warns(MappingWarning, match="4 of 5 points flagged"):
        fr.forward(P)


def test_inverse_flags(hemi):
    _, _, fr = hemi
    c = np.array([[0.2, 0.1, 0.5], [2.0, 0.0, 0.5], [0.0, 0.3, 1.5], [0.0, 0.3, 1.0], [0.1, 0.1, 0.0]])
    P, fl = fr.inverse(c, return_flags=True)
    assert fl[0] == 0 and fl[3] == 0 and fl[4] == 0
    assert fl[1] & C.FLAG_OUTSIDE_DISK and np.isfinite(P[1]).all()
    assert fl[2] & C.FLAG_DEPTH_CLAMPED
    assert np.linalg.norm(P[3]) == pytest.approx(5.0, abs=1e-3)       # d = 1 lies on H
    assert np.linalg.norm(P[4]) == pytest.approx(30.0, abs=0.05)      # d = 0 lies on S


def test_progress_and_cancel():
    V, F = synthetic.hemisphere(30.0, 2.0)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    seen = []
    core.build_frame(V, F, "LV", (il, ir), voxel_size=2.0, progress=lambda f, m: seen.append((f, m)))
    fr = [f for f, _ in seen]
    assert fr[0] == 0.0 and fr[-1] == 1.0 and all(0 <= f <= 1 for f in fr)
    assert all(isinstance(m, str) and m for _, m in seen)

    def stop(f, m):
        if f > 0.3:
            raise KeyboardInterrupt
    with pytest.raises(Cancelled):
        core.build_frame(V, F, "LV", (il, ir), voxel_size=2.0, progress=stop)


def _sphere(n=12):
    V, F = synthetic.hemisphere(10.0, 2.0)
    loop = core.boundary_loops(F)[0]
    W = V * [1, 1, -1]
    m = len(V)
    F2 = np.vstack([F, F[:, ::-1] + m])
    # glue the two halves along the equator
    V2 = np.vstack([V, W])
    remap = np.arange(2 * m)
    remap[loop + m] = loop
    return V2, remap[F2]


@pytest.mark.parametrize("case, match", [
    ("closed", "closed"),
    ("two_loops", "no one of them holds both septal landmarks"),
    ("nan", "not finite|NaN|nan"),
    ("same_landmark", "same boundary vertex"),
    ("no_landmarks", "septal landmarks are missing"),
    ("ventricle", "ventricle must be"),
    ("voxel", "voxel_size must be"),
    ("memory", "use voxel_size="),
    ("hemisphere", "smaller hemisphere_radius"),
    ("components", "component"),
    ("nonmanifold", "shared by more than two faces"),
    ("zero_area", "zero area"),
])
def test_bad_input(case, match):
    V, F = synthetic.hemisphere(30.0, 2.0)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    kw = dict(ventricle="LV", septal=(il, ir), voxel_size=2.0)
    if case == "closed":
        V, F = _sphere()
    elif case == "two_loops":                         # septal landmarks on different openings
        hole = np.flatnonzero(np.linalg.norm(V - [15.0, 0, -25.0], axis=1) < 8.0)   # an opening, not a hole
        V, F, log = core.mesh.repair.remove_unreferenced_vertices(V, F[~np.isin(F, hole).any(axis=1)])
        il, ir = log.vertex_map[il], core.boundary_loops(F)[1][0]
        kw["septal"] = (il, ir)
    elif case == "nan":
        V = V.copy()
        V[5] = np.nan
    elif case == "same_landmark":
        kw["septal"] = (il, il)
    elif case == "no_landmarks":
        kw["septal"] = None
    elif case == "ventricle":
        kw["ventricle"] = "XV"
    elif case == "voxel":
        kw["voxel_size"] = -1.0
    elif case == "memory":
        kw["voxel_size"] = 0.002
    elif case == "hemisphere":
        kw["hemisphere_radius"] = 29.5
    elif case == "components":
        V = np.vstack([V, V + [100.0, 0, 0]])
        F = np.vstack([F, F + len(V) // 2])
    elif case == "nonmanifold":                       # a third face on an interior edge
        a, b = F[len(F) // 2, :2]
        V = np.vstack([V, V[a] + [0.0, 0.0, 3.0]])
        F = np.vstack([F, [a, b, len(V) - 1]])
    elif case == "zero_area":                         # a sliver: one vertex moved onto an edge
        V = V.copy()
        a, b, c = F[len(F) // 3]
        V[c] = 0.5 * (V[a] + V[b])
    with pytest.raises(InputError, match=match):
        core.build_frame(V, F, **kw)


def test_input_arrays_are_not_modified(hemi):
    V, F = synthetic.hemisphere(30.0, 2.0)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    V0, F0 = V.copy(), F.copy()
    fr = core.build_frame(V, F, "LV", (il, ir), voxel_size=2.0)
    P = np.array([[1.0, 2.0, -10.0]])
    P0 = P.copy()
    fr.inverse(fr.forward(P))
    np.testing.assert_array_equal(V, V0)
    np.testing.assert_array_equal(F, F0)
    np.testing.assert_array_equal(P, P0)


@pytest.fixture(scope="module")
def ellipsoid():
    V, F = synthetic.lv_ellipsoid()
    il, ir, ap = synthetic.lv_ellipsoid_landmarks(V, F)
    return V, F, core.build_frame(V, F, "LV", (il, ir), apex=ap, voxel_size=1.5)


def test_transfer_is_consistent(hemi, ellipsoid):
    """transfer = target.inverse o source.forward: mapping the result forward in the target gives
    the source coordinates back (so trabeculae keep their place in the reference frame)."""
    _, _, src = hemi
    _, _, tgt = ellipsoid
    P, *_ = _hemi_points(500, seed=9, rmin=8, rmax=29)
    moved, flags = core.transfer(P, src, tgt, return_flags=True)
    assert not flags.any()
    c_src = src.forward(P)
    c_tgt = tgt.forward(moved)
    # compare before the target's radial warp rho -> rho^(1/3), which magnifies any difference
    # near the centre of the disk without meaning anything
    from core.frame.align import radial_unwarp

    def un(c):
        return radial_unwarp(c[:, :2], tgt.radial_exponent, tgt.centre)

    np.testing.assert_allclose(un(c_tgt), un(c_src), atol=5e-4)
    np.testing.assert_allclose(c_tgt[:, 2], c_src[:, 2], atol=5e-4)
    assert np.all(np.isfinite(moved))


def test_transfer_between_ventricle_types_is_refused(hemi):
    V, F = synthetic.rv_crescent()
    il, ir, ap = synthetic.rv_crescent_landmarks(V, F)
    rv = core.build_frame(V, F, "RV", (il, ir), apex=ap, voxel_size=2.0)
    with pytest.raises(InputError, match="same ventricle type"):
        core.transfer(np.zeros((1, 3)), hemi[2], rv)


def test_rv_frame_maps_a_trabeculated_mesh():
    V, F = synthetic.rv_crescent()
    il, ir, ap = synthetic.rv_crescent_landmarks(V, F)
    fr = core.build_frame(V, F, "RV", (il, ir), apex=ap, voxel_size=1.5)
    uv = fr.surface_uv
    assert np.all(uv[:, 0] >= 1.25 - 1e-9)
    np.testing.assert_allclose(uv[ap], C.RV_APEX_UV, atol=1e-9)
    MV, MF = synthetic.trabeculated_ventricle(V, F, seed=1)
    c, flags = fr.forward(MV[::7], return_flags=True)
    assert not flags.any()
    assert np.all((c[:, 2] > 0) & (c[:, 2] < 1))
    assert np.all(c[:, 0] >= 1.25 - 1e-9)
    back = fr.inverse(c)
    assert np.median(np.linalg.norm(back - MV[::7], axis=1)) < 1e-3


def test_real_lv_surface(cobiveco_lv_frame):
    """Cobiveco LV: non-planar rim (5 mm), real geometry; every vertex of a synthetic M maps into (0, 1)."""
    V, F, fr = cobiveco_lv_frame       # septal 717, 4468; 1.5 mm voxels (conftest)
    assert fr.report.flattening["flipped"] == 0
    assert any("rim" in n for n in fr.report.notes)
    MV, MF = synthetic.trabeculated_ventricle(V, F, seed=0)
    sub = MV[::5]
    c, flags = fr.forward(sub, return_flags=True)
    assert np.count_nonzero(flags) == 0
    assert np.all((c[:, 2] > 0) & (c[:, 2] < 1))
    assert np.all(np.linalg.norm(c[:, :2], axis=1) <= 1 + 1e-9)
    back = fr.inverse(c)
    err = np.linalg.norm(back - sub, axis=1)
    assert np.median(err) < 1e-3


def test_parallel_mapping_is_bit_identical(hemi):
    from core.common.parallel import can_fork
    _, _, fr = hemi
    P, *_ = _hemi_points(11000, seed=11)
    a, fa = fr.forward(P, return_flags=True)
    b, fb = fr.forward(P, return_flags=True, workers=2)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fa, fb)
    np.testing.assert_array_equal(fr.inverse(a, workers=2), fr.inverse(a))
    if not can_fork():
        pytest.skip("no fork here: the serial path was compared with itself")
