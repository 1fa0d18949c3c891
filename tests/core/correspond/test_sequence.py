"""One mesh onto every frame of a sequence (issue 20, "the beating heart"): core.transfer_sequence.

A synthetic LV (a truncated ellipsoid, 2.5 mm edges) and smoothly deformed copies of it (twist,
contraction, shortening: the same vertices and faces, so the exact motion of every point of the
wall is known: the same barycentric coordinates on the same triangle), frames at 2 mm voxels.
"""

import inspect

import numpy as np
import pytest

import core
from core.errors import Cancelled, InputError

PHASES = (0.0, 0.5, 1.0)


def _deform(V, t):
    """A smooth beat: twist towards the apex, radial contraction, long-axis shortening."""
    z = V[:, 2]
    zn = (z - z.min()) / (0.0 - z.min())
    ang = np.deg2rad(12.0 * t) * (1.0 - zn)
    s = 1.0 - 0.18 * t * (0.5 + 0.5 * np.sin(np.pi * zn))
    x, y = V[:, 0] * s, V[:, 1] * s * (1.0 - 0.05 * t)
    c, sn = np.cos(ang), np.sin(ang)
    return np.column_stack([c * x - sn * y, sn * x + c * y, z * (1.0 - 0.1 * t)])


def _frame(V, F, lm, ventricle="LV"):
    settings = core.FrameSettings(ventricle=ventricle, voxel_size=2.0)
    return core.build_frame(V, F, settings=settings, septal=lm[:2], apex=lm[2])


@pytest.fixture(scope="module")
def beat():
    V, F = core.synthetic.lv_ellipsoid(a=25.0, b=22.0, c=45.0, base_height=10.0, edge_length=2.5)
    lm = core.synthetic.lv_ellipsoid_landmarks(V, F)
    return V, F, [_frame(_deform(V, t), F, lm) for t in PHASES]


def _on_wall(V, F, n=1500, seed=0):
    rng = np.random.default_rng(seed)
    tri = rng.integers(0, len(F), n)
    bary = rng.dirichlet([1.0, 1.0, 1.0], n)
    return tri, bary, np.einsum("ij,ijk->ik", bary, V[F[tri]])


def test_wall_points_follow_the_template_motion_exactly(beat):
    V, F, frames = beat
    tri, bary, P = _on_wall(V, F)
    res = core.transfer_sequence(P, frames[0], frames)
    assert res.follows_template and res.positions.shape == (3, len(P), 3)
    assert not res.flags.any()
    for k, fr in enumerate(frames):
        truth = np.einsum("ij,ijk->ik", bary, fr.vertices[F[tri]])
        assert np.abs(res.positions[k] - truth).max() < 1e-9
    # the vertices themselves land on the same vertex of every frame
    own = core.transfer_sequence(V, frames[0], frames)
    for k, fr in enumerate(frames):
        assert np.abs(own.positions[k] - fr.vertices).max() < 1e-9


def test_per_frame_transfer_slides_along_the_wall(beat):
    """The reason for the template rule: independent transfers drift by about a millimetre here."""
    V, F, frames = beat
    tri, bary, P = _on_wall(V, F)
    res = core.transfer_sequence(P, frames[0], frames, follow_template=False)
    assert not res.follows_template and "follow_template=False" in res.notes[0]
    truth = np.einsum("ij,ijk->ik", bary, frames[2].vertices[F[tri]])
    assert np.linalg.norm(res.positions[2] - truth, axis=1).mean() > 0.5
    np.testing.assert_array_equal(res.positions[0], core.transfer(P, frames[0], frames[0]))


def test_points_inside_keep_their_depth_and_follow_the_flat_map(beat):
    V, F, frames = beat
    _, _, P = _on_wall(V, F, n=600, seed=1)
    c = np.array([0.0, 0.0, -15.0])                       # inside the cavity, between S and H
    P = c + np.random.default_rng(2).uniform(0.4, 0.95, (len(P), 1)) * (P - c)
    res = core.transfer_sequence(P, frames[0], frames)
    assert not res.flags.any()
    c0 = frames[0].forward(res.positions[0])
    assert np.ptp(c0[:, 2]) > 0.2                          # at many depths
    tri, bary = frames[0].locate(c0[:, :2])[:2]
    for k, fr in enumerate(frames):
        ck = fr.forward(res.positions[k])
        assert np.abs(ck[:, 2] - c0[:, 2]).max() < 1e-4
        foot = np.einsum("ij,ijk->ik", bary, fr.flat_vertices[fr.flat_faces[tri]])  # same triangle
        want = fr.forward(foot)[:, :2]
        assert np.abs(ck[:, :2] - want).max() < 2e-4        # the frames' round trip at depth (~5 um)
    # frame 0 is the plain transfer, bit for bit
    np.testing.assert_array_equal(res.positions[0], core.transfer(P, frames[0], frames[0]))


def test_landmarks_steer_the_first_frame_and_the_others_follow(beat):
    V, F, frames = beat
    Vs, Fs = core.synthetic.lv_ellipsoid(a=24.0, b=23.0, c=48.0, base_height=9.0, edge_length=2.5)
    src = _frame(Vs, Fs, core.synthetic.lv_ellipsoid_landmarks(Vs, Fs))
    interior = np.setdiff1d(np.arange(len(V)), frames[0].boundary)
    targets = interior[[len(interior) // 5, len(interior) // 2, (4 * len(interior)) // 5]]
    mine = np.setdiff1d(np.arange(len(Vs)), src.boundary)
    pairs = np.column_stack([[mine[np.argmin(np.linalg.norm(Vs[mine] - V[t], axis=1))] for t in targets],
                             targets])
    res = core.transfer_sequence(Vs[pairs[:, 0]], src, frames, landmarks=pairs)
    assert res.follows_template
    np.testing.assert_allclose(res.positions[0],
                               core.transfer(Vs[pairs[:, 0]], src, frames[0], landmarks=pairs), atol=1e-12)
    for k, fr in enumerate(frames):                        # each landmark on its vertex in every frame
        assert np.abs(res.positions[k] - fr.vertices[pairs[:, 1]]).max() < 1e-6


def test_progress_covers_the_sequence_and_cancels(beat):
    V, F, frames = beat
    P = _on_wall(V, F, n=300)[2]
    seen = []
    core.transfer_sequence(P, frames[0], frames, progress=lambda f, m: seen.append((f, m)))
    fr = [f for f, _ in seen]
    assert fr == sorted(fr) and fr[-1] == 1.0 and any("frame 3 of 3" in m for _, m in seen)

    after = []

    def stop(f, m):
        after.append(m)
        if "frame 2" in m:
            raise KeyboardInterrupt
    with pytest.raises(Cancelled, match="cancelled"):
        core.transfer_sequence(P, frames[0], frames, progress=stop)
    assert "frame 2" in after[-1] and not any("frame 3" in m for m in after)


def test_bad_sequences_are_refused_clearly(beat):
    V, F, frames = beat
    P = V[:10]
    with pytest.raises(InputError, match="at least one target frame"):
        core.transfer_sequence(P, frames[0], [])
    Vr, Fr = core.synthetic.rv_crescent(edge_length=3.0)
    rv = _frame(Vr, Fr, core.synthetic.rv_crescent_landmarks(Vr, Fr), ventricle="RV")
    with pytest.raises(InputError, match="target 1 is an RV frame.*one ventricle type"):
        core.transfer_sequence(P, frames[0], [frames[0], rv])
    V2, F2 = core.synthetic.lv_ellipsoid(a=25.0, b=22.0, c=45.0, base_height=10.0, edge_length=3.0)
    other = _frame(V2, F2, core.synthetic.lv_ellipsoid_landmarks(V2, F2))
    with pytest.raises(InputError, match="do not share one template: target 2 has"):
        core.transfer_sequence(P, frames[0], [frames[0], frames[1], other], follow_template=True)
    with pytest.raises(InputError, match="does not accept"):
        core.transfer_sequence(P, frames[0], frames, no_such_option=1)
    with pytest.raises(InputError, match="follow_template must be"):
        core.transfer_sequence(P, frames[0], frames, follow_template="yes")
    # not forced: one transfer per frame, and the result says why
    res = core.transfer_sequence(P, frames[0], [frames[0], other])
    assert not res.follows_template and "target 1 has" in res.notes[0]
    np.testing.assert_array_equal(res.positions[1], core.transfer(P, frames[0], other))
    assert core.shared_template(frames) == (True, "")


@pytest.mark.skipif("refine" not in inspect.signature(core.transfer).parameters,
                    reason="core.transfer has no refinement option on this branch")
def test_transfer_options_are_passed_on(beat):
    V, F, frames = beat
    P = _on_wall(V, F, n=200)[2]
    res = core.transfer_sequence(P, frames[0], frames, refine=False)
    np.testing.assert_allclose(res.positions, core.transfer_sequence(P, frames[0], frames).positions,
                               atol=1e-9)
