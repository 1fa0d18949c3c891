"""Engine behaviour on real meshes: points on S, landmark snapping, winding report (data/ only)."""

from pathlib import Path

import numpy as np
import pytest

import core
from core import constants as C

DATA = Path(__file__).resolve().parents[3] / "data"


@pytest.fixture(scope="module")
def cobiveco(cobiveco_lv_frame):
    return cobiveco_lv_frame         # (V, F, frame at 1.5 mm), septal 717, 4468 (conftest)


def test_vertices_of_s_map_unflagged_with_depth_zero(cobiveco):
    V, F, fr = cobiveco
    c, flags = fr.forward(V, return_flags=True)
    assert np.count_nonzero(flags) == 0, C.describe_flags(flags)
    assert np.all(c[:, 2] == 0.0)
    np.testing.assert_allclose(c[:, :2], fr.surface_uv, atol=1e-6)
    # face centroids lie on S as well: never flagged, depth ~ 0 (the rim warp bends the faces
    # by up to 0.15 mm in the frame's space, within the on-S tolerance of 0.1 voxel)
    cen = V[F[::7]].mean(axis=1)
    c, flags = fr.forward(cen, return_flags=True)
    assert np.count_nonzero(flags) == 0, C.describe_flags(flags)
    assert np.all(c[:, 2] < 0.01)


def test_points_clearly_outside_s_are_still_flagged(cobiveco):
    V, F, fr = cobiveco
    n = core.mesh.face_normals(V, F)[::50]
    cen = V[F[::50]].mean(axis=1)
    inward = fr.forward(cen - 3.0 * n, return_flags=True)[1] == 0
    out = np.where(inward.mean() > 0.5, cen + 3.0 * n, cen - 3.0 * n)
    _, flags = fr.forward(out, return_flags=True)
    assert np.mean(flags & C.FLAG_OUTSIDE_S > 0) > 0.9


def test_septal_landmarks_far_from_the_base_are_refused_with_the_distance():
    V, F = core.synthetic.hemisphere(30.0, 2.0)
    il, ir, ap = core.synthetic.hemisphere_landmarks(V, F)
    with pytest.raises(core.InputError, match=r"left septal landmark \(vertex \d+\) is \d+\.\d mm from the"):
        core.build_frame(V, F, "LV", (ap, ir), voxel_size=2.0)
    # one ring away from the base is snapped, with a note
    loop = core.boundary_loops(F)[0]
    inner = np.setdiff1d(np.unique(F[np.isin(F, [il]).any(axis=1)]), loop)[0]
    fr = core.build_frame(V, F, "LV", (inner, ir), voxel_size=2.0)
    assert fr.landmarks.left == il or fr.landmarks.snap_distances[0] > 0
    assert any("snapped" in n for n in fr.report.notes)


def test_a_miswound_patch_is_one_line_and_selects_its_faces():
    V, F = core.read_mesh(DATA / "cobiveco_geo2" / "heart_endo_lv.ply")[:2]
    F = np.array(F)
    patch = np.flatnonzero(np.isin(F, F[np.isin(F, [2500]).any(axis=1)]).any(axis=1))
    F[patch] = F[patch][:, ::-1]
    r = core.validate_surface(V, F)
    (p,) = [p for p in r.problems if p.code == "inconsistent_winding"]
    assert p.element == "face" and set(p.indices.tolist()) == set(patch.tolist())
    assert f"{len(patch)} faces wound against their neighbours" in p.message


def test_extract_a_trabecular_network_without_a_wall():
    """The project's own synthetic network in the Cobiveco LV: the closing is found automatically,
    and a closing that is too small is refused naming one that works."""
    V, F = core.read_mesh(DATA / "cobiveco_geo2" / "heart_endo_lv.ply")[:2]
    MV, MF = core.synthetic.trabecular_network(V, F, seed=0)[:2]
    SV, SF, rep = core.bounding_surface(MV, MF, voxel_size=1.0)
    assert core.validate_surface(SV, SF).is_valid_bounding_surface
    assert len(rep.outside_vertices) == 0
    assert "chosen automatically" in rep.notes[0] and rep.closing > 0
    with pytest.raises(core.ComputationError, match=rf"closing={rep.closing:g} mm works.*Closing"):
        core.bounding_surface(MV, MF, voxel_size=1.0, closing=2.0)


def test_a_heart_in_the_wrong_unit_gets_a_units_message_not_voxel_advice():
    V, F = core.read_mesh(DATA / "cobiveco_geo2" / "heart_endo_lv.ply")[:2]
    with pytest.raises(core.InputError, match=r"not in millimetres.*scale by 0.001") as info:
        core.build_frame(np.asarray(V) * 1000.0, F, "LV", (717, 4468), voxel_size=1.0)   # um
    assert "voxel_size=" not in str(info.value)
