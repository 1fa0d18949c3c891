"""core.analysis: AHA segments (analytic hemisphere, real LV), partitions, layers, measures, pictures."""

import os

import numpy as np
import pytest

import core
from core import analysis as A, constants as C, synthetic
from core.errors import InputError

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "data")
LV_SEPTAL = (717, 4468)          # Cobiveco geo2 LV (bench/bench_frame.py)


@pytest.fixture(scope="module")
def hemi(hemi_lv_1mm):
    return hemi_lv_1mm[3]            # hemisphere(30, 1), LV frame at 1 mm voxels, radial exponent 1/3


@pytest.fixture(scope="module")
def lv():
    V, F = core.read_mesh(os.path.join(DATA, "cobiveco_geo2", "heart_endo_lv.ply"))
    return core.build_frame(V, F, "LV", LV_SEPTAL, voxel_size=1.0)


def _analytic_share(r_in, r_out, width, n=1.0 / 3.0):
    """Share of a hemisphere's area between disk radii r_in, r_out over ``width`` radians.

    Harmonic map of the hemisphere = stereographic projection rho = tan(theta / 2), then the
    radial warp r = rho**n: theta = 2 atan(r**(1/n)); cap area fraction = 1 - cos(theta).
    """
    th = [2 * np.arctan(r ** (1 / n)) for r in (r_in, r_out)]
    return (np.cos(th[0]) - np.cos(th[1])) * width / (2 * np.pi)


def test_hemisphere_segment_areas_match_analytic(hemi):
    a = A.septal_half_angle(hemi)
    assert a == pytest.approx(np.pi / 3, abs=0.02)          # landmarks at +-60 degrees
    shares = core.area_shares(hemi, core.aha_partition(a))
    r0, r1, r2 = C.AHA_RING_RADII
    rings = {17: (0, r0), **{k: (r0, r1) for k in range(13, 17)},
             **{k: (r1, r2) for k in range(7, 13)}, **{k: (r2, 1.0) for k in range(1, 7)}}
    width = {17: 2 * np.pi, **{k: np.pi / 2 for k in range(13, 17)}}
    width.update({k: (np.pi - 2 * a if k in (1, 4, 7, 10) else a) for k in range(1, 13)})
    for k in range(1, 18):
        exact = _analytic_share(*rings[k], width[k])
        assert shares[k] == pytest.approx(exact, abs=1e-3, rel=0.02), k
    assert sum(shares.values()) == pytest.approx(1.0, abs=1e-12)


def test_hemisphere_layers_mm_follow_radial_streamlines(hemi):
    rng = np.random.default_rng(0)
    r = rng.uniform(8, 29, 300)
    th = rng.uniform(0.1, 1.3, 300)
    ph = rng.uniform(-np.pi, np.pi, 300)
    P = np.column_stack([r * np.sin(th) * np.cos(ph), r * np.sin(th) * np.sin(ph), -r * np.cos(th)])
    lay, ls = core.layers_mm(hemi, P, (2.0, 5.0))
    np.testing.assert_allclose(ls, 30.0 - r, atol=0.15)           # arc length from S, mm
    assert np.array_equal(lay, 1 + (30 - r >= 2.0).astype(int) + (30 - r >= 5.0).astype(int)) or \
        np.mean(lay == 1 + (30 - r >= 2.0) + (30 - r >= 5.0)) > 0.97


def test_real_lv_segments(lv):
    seg = core.surface_labels(lv, core.aha_partition(A.septal_half_angle(lv)))
    assert set(seg.tolist()) == set(range(1, 18))                 # all 17 labels occur
    assert seg[lv.landmarks.apex] == 17                            # 17 holds the apex
    loop = core.boundary_loops(lv.faces)[0]
    assert set(seg[loop].tolist()) == set(range(1, 7))             # basal segments touch the base
    # the septal segments lie between the septal landmarks, about the long axis in 3-D
    apex, axis, _ = A.long_axis(lv)

    R = lv.vertices - apex
    R -= np.outer(R @ axis, axis)
    ins = R[[lv.landmarks.left, lv.landmarks.right]]
    ins /= np.linalg.norm(ins, axis=1)[:, None]
    mid = ins.sum(0) / np.linalg.norm(ins.sum(0))
    Rn = R / np.linalg.norm(R, axis=1)[:, None].clip(1e-9)
    half = np.arccos(ins[0] @ mid)
    septal = np.isin(seg, (2, 3, 8, 9, 14)) & (np.linalg.norm(R, axis=1) > 5)
    between = np.arccos(np.clip(Rn @ mid, -1, 1)) <= half + np.radians(10)
    assert between[septal].mean() > 0.95
    free = np.isin(seg, (1, 4, 5, 6, 7, 10, 11, 12)) & (np.linalg.norm(R, axis=1) > 5)
    assert between[free].mean() < 0.15


def test_points_and_coords_agree(lv):
    inner = lv.vertices + 0.02 * (lv.vertices.mean(0) - lv.vertices)     # just inside S
    seg_p, flags = core.aha_segments(lv, inner, return_flags=True)
    seg_s = core.surface_labels(lv, core.aha_partition(A.septal_half_angle(lv)))
    ok = flags == 0
    assert ok.mean() > 0.95 and np.mean(seg_p[ok] == seg_s[ok]) > 0.97
    np.testing.assert_array_equal(core.aha_segments(lv, coords=lv.surface_uv), seg_s)


def test_agreement_with_cerqueira_planes(lv):
    res = core.disk_vs_planes(lv, core.aha_partition(A.septal_half_angle(lv)))
    print(f"\nagreement with Cerqueira (fraction of S's area): equal thirds {res['equal']:.3f}, "
          f"landmark planes {res['landmarks']:.3f}")
    assert res["equal"] > 0.6 and res["landmarks"] > 0.6
    assert sum(v[0] for v in res["per_segment"].values()) == pytest.approx(1.0)
    lab = core.cerqueira_segments(lv, lv.vertices, "equal")
    assert set(lab.tolist()) == set(range(1, 18)) and lab[lv.landmarks.apex] == 17


def test_equal_sectors_are_sixty_degrees():
    part = core.aha_partition(sectors="equal")
    ang = np.radians(np.arange(-180, 180, 1) + 0.5)
    xy = 0.9 * np.column_stack([np.cos(ang), np.sin(ang)])
    lab = part.labels(xy)
    assert np.array_equal(np.bincount(lab)[1:7], np.full(6, 60))
    assert lab[180] == 2 and lab[179] == 3                        # anteroseptal above +x, inferoseptal below


def test_user_partitions():
    rs = core.ring_sector_partition(rings=2, sectors=4)
    xy = np.array([[0.9, 0.1], [-0.1, 0.9], [-0.9, -0.1], [0.2, -0.1], [0.0, 0.0]])
    assert rs.labels(xy).tolist() == [1, 2, 3, 8, 5]
    poly = core.polygon_partition([(7, [(0, 0), (1, 0), (0, 1)]), (9, [(-1, -1), (1, -1), (1, 1), (-1, 1)])])
    assert poly.labels(np.array([[0.2, 0.2], [-0.5, 0.5], [2.0, 0.0]])).tolist() == [7, 9, 0]
    rv = core.rv_partition()
    xy = np.array([[1.3, -0.5], [2.1, -0.5], [1.6, 0.0], [1.95, 0.1], [1.3, 0.5], [2.1, 0.5], [1.0, 0.0]])
    assert rv.labels(xy).tolist() == [1, 2, 3, 4, 5, 6, 0]
    rvr = core.ring_sector_partition(rings=1, sectors=2, ventricle="RV")
    assert rvr.labels(np.array([[1.5, -0.5], [1.5, 0.5], [1.0, 0.0]])).tolist() == [1, 2, 0]


def test_rv_frame_regions():
    V, F = synthetic.rv_crescent()
    il, ir, ap = synthetic.rv_crescent_landmarks(V, F)
    fr = core.build_frame(V, F, "RV", (il, ir), apex=ap, voxel_size=1.0)
    lab = core.surface_labels(fr, core.rv_partition())
    assert set(lab.tolist()) == set(range(1, 7))
    with pytest.raises(InputError, match="rv_segments"):
        core.aha_segments(fr, coords=fr.surface_uv)


def test_layers():
    d = np.array([0.0, 0.2, 0.34, 0.5, 0.9, 1.0, np.nan])
    assert core.layers(d).tolist() == [1, 1, 2, 2, 3, 3, 0]
    assert core.layers(d, (0.25,)).tolist() == [1, 1, 2, 2, 2, 2, 0]
    with pytest.raises(InputError, match="increasing"):
        core.layers(d, (0.5, 0.2))


def test_box_counting_dimension_of_plane_and_line():
    rng = np.random.default_rng(0)
    plane = np.column_stack([rng.uniform(0, 64, 200000), rng.uniform(0, 64, 200000), np.zeros(200000)])
    line = np.column_stack([np.linspace(0, 63.99, 20000), np.zeros(20000), np.zeros(20000)])
    fd = A.box_counting_dimension(np.vstack([plane, line]), np.r_[np.ones(200000), 2 * np.ones(20000)])
    assert fd[1][0] == pytest.approx(2.0, abs=0.05) and fd[2][0] == pytest.approx(1.0, abs=0.05)
    with pytest.raises(InputError, match="box_sizes"):
        A.box_counting_dimension(plane, np.ones(len(plane)), (1.0,))


def test_segment_measures_add_up(hemi):
    S_V, S_F = hemi.vertices, hemi.faces
    MV, MF, _ = synthetic.circumferential_tubes(S_V, S_F, n_planes=4)
    part = core.aha_partition(A.septal_half_angle(hemi))
    tab = core.segment_measures(hemi, MV, MF, part)
    allrows = [r for r in tab.rows if r["layer"] == 0]
    assert sum(r["vertices"] for r in allrows) == len(MV)
    area = A.sampling.triangle_areas(MV, MF).sum()
    assert sum(r["area_mm2"] for r in allrows) == pytest.approx(area)
    T = MV[MF]
    vol = np.einsum("ij,ij->i", T[:, 0], np.cross(T[:, 1], T[:, 2])).sum() / 6
    assert sum(r["volume_mm3"] for r in allrows) == pytest.approx(abs(vol), rel=0.08)
    per_layer = [r for r in tab.rows if r["layer"] > 0]
    assert sum(r["vertices"] for r in per_layer) == len(MV)
    fd = [r["fractal_dimension"] for r in allrows if r["vertices"] > 200]
    assert fd and all(1.0 < f < 2.6 for f in fd)


def test_measures_csv_and_open_mesh(hemi, tmp_path):
    MV, MF, _ = synthetic.circumferential_tubes(hemi.vertices, hemi.faces, n_planes=2)
    tab = core.segment_measures(hemi, MV, MF[:-10], core.aha_partition(), layer_bands=2)
    assert any("not closed" in n for n in tab.notes)
    assert all(np.isnan(r["volume_mm3"]) for r in tab.rows)
    path = tmp_path / "m.csv"
    tab.to_csv(path)
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == list(A.measures.COLUMNS) and len(lines) == 1 + 17 * 3
    with pytest.raises(InputError, match="faces index"):
        core.segment_measures(hemi, MV[:5], MF, core.aha_partition())


def _segment_centres_bullseye():
    """Centre of each AHA segment in the standard bull's-eye (x right, y up, unit radius)."""
    r0, r1, r2 = C.AHA_RING_RADII
    out = {17: (0.0, 0.0)}
    for k in range(6):
        for ring, (ra, rb) in ((0, (r2, 1.0)), (1, (r1, r2))):
            ang = np.radians(90 + 60 * k)
            rr = (ra + rb) / 2
            out[1 + k + 6 * ring] = (rr * np.cos(ang), rr * np.sin(ang))
    for k, deg in zip(range(13, 17), (90, 180, 270, 0)):
        rr = (r0 + r1) / 2
        out[k] = (rr * np.cos(np.radians(deg)), rr * np.sin(np.radians(deg)))
    return out


@pytest.mark.parametrize("cmap", ["viridis", "segments"])
def test_bullseye_png_has_17_colours_in_place(tmp_path, cmap):
    path = tmp_path / "be.png"
    values = {k: float(k) for k in range(1, 18)}
    lay = core.bullseye(values, str(path), title="Segment", units="label", cmap=cmap, numbers=False)
    img = A.read_png(path)
    cen = _segment_centres_bullseye()
    px = lay.pixel(np.array([cen[k] for k in range(1, 18)]))
    got = img[np.round(px[:, 1]).astype(int), np.round(px[:, 0]).astype(int)].astype(int)
    assert len({tuple(c) for c in got}) == 17
    want = np.round(A.colormap(np.arange(1, 18), 1, 17, cmap) * 255)
    assert np.abs(got - want).max() <= 2


RV_POINTS = {1: (1.30, -0.80), 2: (1.90, -0.70), 3: (1.50, 0.05), 4: (2.00, 0.05),
             5: (1.30, 0.80), 6: (1.90, 0.70)}     # one point inside each RV region (half disk)


@pytest.mark.parametrize("cmap", ["viridis", "segments"])
def test_rv_bullseye_has_its_6_regions_in_place(tmp_path, cmap):
    part = core.rv_partition()
    pts = np.array([RV_POINTS[k] for k in range(1, 7)])
    np.testing.assert_array_equal(part.labels(pts), np.arange(1, 7))     # the points are right
    path = tmp_path / "rv.png"
    lay = core.bullseye({k: float(k) for k in range(1, 7)}, str(path), title="RV", units="mm",
                        partition=part, cmap=cmap, numbers=False)
    img = A.read_png(path)
    assert img.shape == (470, 560, 3)
    px = np.round(lay.pixel(pts)).astype(int)
    got = img[px[:, 1], px[:, 0]].astype(int)
    want = np.round(A.colormap(np.arange(1, 7), 1, 6, cmap) * 255)
    assert np.abs(got - want).max() <= 2
    # outside the half disk (left of the septal edge, beyond the arc): background white
    out = np.round(lay.pixel(np.array([[1.15, 0.0], [2.3, 0.0]]))).astype(int)
    assert (img[out[:, 1], out[:, 0]] == 255).all()
    with pytest.raises(InputError, match="one value per segment is needed \\(6\\)"):
        core.bullseye([1.0] * 17, str(path), partition=part)


def test_bullseye_caption_is_drawn_under_the_plot(tmp_path):
    values = {k: float(k) for k in range(1, 18)}
    plain, captioned = tmp_path / "a.png", tmp_path / "b.png"
    core.bullseye(values, str(plain), title="LV")
    core.bullseye(values, str(captioned), title="LV", caption="Sectors: six equal 60 degree sectors")
    a, b = A.read_png(plain), A.read_png(captioned)
    assert (a[-14:] == 255).all()                       # no caption: white bottom band
    dark = (b[-14:].astype(int).sum(axis=2) < 300).sum()
    assert dark > 100                                    # the caption's letters


def test_flat_map_and_cylinder_top(lv, tmp_path):
    part = core.aha_partition(A.septal_half_angle(lv))
    seg = core.surface_labels(lv, part)
    lay = core.flat_map(lv, seg, str(tmp_path / "flat.png"), "segments", partition=part, cmap="segments")
    img = A.read_png(tmp_path / "flat.png")
    px = np.round(lay.pixel(np.array([[0.0, 0.0], [0.9 * np.cos(0.3), 0.9 * np.sin(0.3)]]))).astype(int)
    want = np.round(A.SEGMENT_COLOURS[[17, 2]] * 255)
    assert np.abs(img[px[:, 1], px[:, 0]].astype(int) - want).max() <= 2
    core.flat_map(lv, seg, str(tmp_path / "cap.png"), "segments", partition=part, cmap="segments",
                  caption="AHA sectors: landmark rule")
    cap = A.read_png(tmp_path / "cap.png")
    assert (img[-14:] == 255).all() and (cap[-14:].astype(int).sum(axis=2) < 300).sum() > 50
    c = np.array([[0.5, 0.5, 0.3], [-0.5, 0.1, 0.7]])
    core.cylinder_top(c, str(tmp_path / "top.png"), partition=part)
    assert A.read_png(tmp_path / "top.png").shape == (470, 560, 3)
    with pytest.raises(InputError, match="per vertex"):
        core.flat_map(lv, seg[:-1], str(tmp_path / "x.png"))


def test_bad_inputs(lv):
    with pytest.raises(InputError, match="either points"):
        core.aha_segments(lv)
    with pytest.raises(InputError, match="ring radii"):
        core.aha_partition(radii=(0.5, 0.3, 0.8))
    with pytest.raises(InputError, match="sectors"):
        core.aha_partition(sectors="thirds")
    with pytest.raises(InputError, match="flat points"):
        core.aha_partition().labels(np.zeros(3))
    with pytest.raises(InputError, match="method"):
        core.cerqueira_segments(lv, lv.vertices, "thirds")
    with pytest.raises(InputError, match="one value per segment"):
        core.bullseye([1.0, 2.0], "/nonexistent/x.png")


def test_surface_view_colours_the_nearest_surface(tmp_path):
    # two unit squares facing the viewer (looking along -z): the nearer one (z = 1) hides the other
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3]])
    lay = core.surface_view([(V, F, np.full(4, 3), None), (V + [0.25, 0.25, 1.0], F, np.full(4, 8), None)],
                            str(tmp_path / "v.png"), direction=(0, 0, -1), up=(0, 1, 0), cmap="segments")
    img = A.read_png(tmp_path / "v.png").astype(int)
    front, back = np.round(lay.pixel(np.array([[0.9, 0.9], [0.1, 0.1]]))).astype(int)
    col = A.SEGMENT_COLOURS * 255
    assert np.argmin(np.abs(col - img[front[1], front[0]]).sum(axis=1)) == 8     # shaded by 1.0 head-on
    assert np.argmin(np.abs(col - img[back[1], back[0]]).sum(axis=1)) == 3
    with pytest.raises(InputError, match="parallel"):
        core.surface_view([(V, F, None, None)], str(tmp_path / "x.png"), direction=(0, 1, 0), up=(0, 2, 0))


def test_real_lv_segments_have_the_anatomical_orientation(lv):
    """Cobiveco LV in patient LPS coordinates (+x left, +y posterior, +z superior): with P_R the
    anterior RV insertion, the anterior wall (1, 7) lies anterior-superior of the inferior wall
    (4, 10) and the septum (2, 3, 8, 9) right-anterior of the lateral wall (5, 6, 11, 12)."""
    seg = core.surface_labels(lv, core.frame_partition(lv))
    V = lv.vertices

    def centre(labels):
        return V[np.isin(seg, labels)].mean(axis=0)

    ant_inf = centre((1, 7)) - centre((4, 10))
    sep_lat = centre((2, 3, 8, 9)) - centre((5, 6, 11, 12))
    assert ant_inf @ np.array([0.0, -1.0, 1.0]) > 30.0             # mm, anterior-superior
    assert sep_lat @ np.array([-1.0, -1.0, 0.0]) > 30.0            # mm, right-anterior
