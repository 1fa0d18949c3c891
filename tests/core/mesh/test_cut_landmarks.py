"""core.landmarks_after_cut: the landmarks of an uncut surface on its base cut (issue 23)."""

import numpy as np
import pytest

import core
from core.synthetic import hemisphere


@pytest.fixture(scope="module")
def cup():
    V, F = hemisphere(30.0, 3.0)                    # rim on z = 0, pole V[0] at z = -30
    V2, F2, info = core.cut_by_plane(V, F, (0.0, 0.0, -12.0), (0.0, 0.3, 1.0))   # a tilted plane
    return V, F, V2, F2, info


def _azimuth(P, normal, centre):
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    e1 = np.cross(n, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return np.degrees(np.arctan2((P - centre) @ e2, (P - centre) @ e1))


def test_septal_landmarks_go_down_the_wall_to_the_new_rim_at_their_angle(cup):
    V, F, V2, F2, info = cup
    rim_old = core.boundary_loops(F)[0]
    i, j = int(rim_old[0]), int(rim_old[len(rim_old) // 3])             # 120 degrees apart
    (a, b), apex, named = core.landmarks_after_cut(V, info, V2, (i, j))
    rim = core.boundary_loops(F2)[0]
    assert a in rim and b in rim and apex is None and named == {}
    centre = V2[rim].mean(axis=0)
    for old, new in ((i, a), (j, b)):
        want, got = (_azimuth(P, info.normal, centre) for P in (V[old], V2[new]))
        gaps = np.abs((_azimuth(V2[rim], info.normal, centre) - want + 180) % 360 - 180)
        assert abs((got - want + 180) % 360 - 180) == pytest.approx(gaps.min())  # the nearest angle
        assert gaps.min() < 360 / len(rim)
    core.check_frame_inputs(V2, F2, septal=(a, b))       # a valid landmark pair of the cut surface


def test_apex_and_named_follow_their_vertex_and_a_removed_one_is_refused(cup):
    V, F, V2, F2, info = cup
    rim_old = core.boundary_loops(F)[0]
    septal = (int(rim_old[0]), int(rim_old[len(rim_old) // 3]))
    low = int(np.flatnonzero(V[:, 2] < -20)[5])
    (_, _), apex, named = core.landmarks_after_cut(V, info, V2, septal, apex=0, named={"pm": low})
    np.testing.assert_allclose(V2[apex], V[0], atol=1e-12)
    np.testing.assert_allclose(V2[named["pm"]], V[low], atol=1e-12)
    high = int(np.flatnonzero(V[:, 2] > -3)[0])
    with pytest.raises(core.InputError, match=r"named 'pm' landmark \(vertex \d+\) lies beyond the cut"):
        core.landmarks_after_cut(V, info, V2, septal, named={"pm": high})
    with pytest.raises(core.InputError, match="apex landmark") as exc:
        core.landmarks_after_cut(V, info, V2, septal, apex=high)
    assert exc.value.fix == "apex"


@pytest.mark.parametrize("septal, words", [
    ((0, 10**6), "not a vertex of the uncut surface"),
    (("a", 3), "must be a vertex index"),
])
def test_bad_indices_are_refused(cup, septal, words):
    V, F, V2, F2, info = cup
    with pytest.raises(core.InputError, match=words):
        core.landmarks_after_cut(V, info, V2, septal)


def test_two_septal_landmarks_on_one_rim_vertex_are_refused(cup):
    V, F, V2, F2, info = cup
    rim_old = core.boundary_loops(F)[0]
    with pytest.raises(core.InputError, match="land on the same vertex") as exc:
        core.landmarks_after_cut(V, info, V2, (int(rim_old[0]), int(rim_old[0])))
    assert exc.value.fix == "septal"
    with pytest.raises(core.InputError, match="CutInfo of a surface"):
        core.landmarks_after_cut(V[:-1], info, V2, (int(rim_old[0]), int(rim_old[3])))
