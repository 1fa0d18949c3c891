"""Progress and cancel of the point maps: forward, inverse, transfer, landmark sensitivity.

With a ``progress`` callback the points are mapped in chunks: the result must be bit-identical
to one call, the callback must run often with rising fractions, and raising from it must stop
the work promptly with ``core.Cancelled``.
"""

import os
import time

import numpy as np
import pytest

import core
from core import constants as C, synthetic
from core.errors import Cancelled


@pytest.fixture(scope="module")
def hemi(hemi_lv_1mm):
    return hemi_lv_1mm               # hemisphere(30, 1), LV frame at 1 mm voxels, H radius 5 mm


def _points(n, seed=0):
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(n, 3))
    P /= np.linalg.norm(P, axis=1)[:, None]
    P *= rng.uniform(6.0, 29.0, (n, 1))
    P[:, 2] = -np.abs(P[:, 2])
    P[3] = np.nan                                  # flagged, NaN out, in chunked and plain alike
    P[7] = (0.0, 0.0, 40.0)                        # outside S
    return P


class Recorder:
    def __init__(self, cancel_at=None):
        self.calls, self.cancel_at, self.cancelled_at = [], cancel_at, None

    def __call__(self, fraction, message):
        self.calls.append((time.perf_counter(), fraction, message))
        if self.cancel_at is not None and fraction >= self.cancel_at:
            self.cancelled_at = time.perf_counter()
            raise KeyboardInterrupt("user pressed ESC")


def test_chunked_maps_are_bit_identical(hemi):
    *_, fr = hemi
    P = _points(3000)
    for method, A in (("forward", P), ("inverse", fr.forward(P, return_flags=True)[0])):
        fn = getattr(fr, method)
        plain, flags = fn(A, return_flags=True)
        rec = Recorder()
        chunked, flags_c = fn(A, return_flags=True, progress=rec)
        np.testing.assert_array_equal(chunked, plain)
        np.testing.assert_array_equal(flags_c, flags)
        fractions = [f for _, f, _ in rec.calls]
        assert len(rec.calls) >= 3 and fractions == sorted(fractions) and fractions[-1] == 1.0
        assert all(isinstance(m, str) and m for *_, m in rec.calls)
    moved, flags = core.transfer(P, fr, fr, return_flags=True)
    rec = Recorder()
    moved_c, flags_c = core.transfer(P, fr, fr, return_flags=True, progress=rec)
    np.testing.assert_array_equal(moved_c, moved)
    np.testing.assert_array_equal(flags_c, flags)
    fractions = [f for _, f, _ in rec.calls]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    assert any(0.4 < f < 0.6 for f in fractions)           # the forward half, then the inverse


def test_chunked_maps_with_a_warped_rim_give_the_same_numbers():
    """A non-planar rim: the base warp runs on every chunk. Its Newton inverse converges point by
    point and its thin plate spline is contracted by row sums (a BLAS matrix-vector product
    rounded the rows of a short chunk's tail differently), so chunks change nothing."""
    V, F = synthetic.hemisphere(30.0, 1.5)
    il, ir, ap = synthetic.hemisphere_landmarks(V, F)
    loop = core.boundary_loops(F)[0]
    V = V.copy()
    V[loop[::2], 2] += 1.0
    fr = core.build_frame(V, F, "LV", (il, ir), apex=ap, voxel_size=1.5)
    assert fr.base.warped
    P = _points(5003, seed=4)
    coords, flags = fr.forward(P, return_flags=True)
    chunked = fr.forward(P, return_flags=True, progress=Recorder())
    np.testing.assert_array_equal(chunked[0], coords)
    np.testing.assert_array_equal(chunked[1], flags)
    C_ok = coords[np.all(np.isfinite(coords), axis=1)]
    back = fr.inverse(C_ok, return_flags=True)
    back_c = fr.inverse(C_ok, return_flags=True, progress=Recorder())
    np.testing.assert_array_equal(back_c[0], back[0])
    np.testing.assert_array_equal(back_c[1], back[1])


def test_transfer_return_coords(hemi):
    *_, fr = hemi
    P = _points(500)
    coords, moved, flags = core.transfer(P, fr, fr, return_flags=True, return_coords=True)
    np.testing.assert_array_equal(coords, fr.forward(P, return_flags=True)[0])
    np.testing.assert_array_equal(moved, core.transfer(P, fr, fr, return_flags=True)[0])


def test_progress_is_frequent_and_cancel_is_prompt(hemi):
    *_, fr = hemi
    P = _points(20000, seed=1)
    rec = Recorder()
    fr.forward(P, return_flags=True, progress=rec)
    gaps = np.diff([t for t, *_ in rec.calls])
    # chunks aim at MAP_CHUNK_SECONDS of wall time; a machine with more runnable processes than
    # cores stretches every chunk's wall time by about that ratio (the test runs share the cores)
    crowding = max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))
    assert np.median(gaps) <= 1.5 * C.MAP_CHUNK_SECONDS * crowding, (gaps, crowding)
    rec = Recorder(cancel_at=0.3)
    t0 = time.perf_counter()
    with pytest.raises(Cancelled, match="cancelled"):
        core.transfer(P, fr, fr, progress=rec)
    assert rec.cancelled_at is not None and rec.cancelled_at - t0 > 0.1   # it was mid-trace
    assert time.perf_counter() - rec.cancelled_at < 0.5 * crowding


def test_chunks_do_not_shrink_for_wall_time_without_work():
    """A chunk whose wall time is waiting, not work (a machine with more runnable processes
    than cores: the process waits for a core), does not make the next chunk smaller: chunks are
    sized by the shorter of wall and CPU time. Sized by wall time alone, a 0.3 s wait would cut
    the next chunk to 1024 * MAP_CHUNK_SECONDS / 0.3 points, toward MAP_CHUNK_MIN_POINTS, where
    each trace step's fixed cost is most of the work."""
    from core.frame.chunked import map_in_chunks
    sizes = []

    def waiting(chunk):
        sizes.append(len(chunk))
        time.sleep(0.3)                                 # wall time, no CPU
        return chunk.copy(), np.zeros(len(chunk), np.int32)

    first = C.MAP_CHUNK_POINTS
    A = np.random.default_rng(0).normal(size=(7 * first, 3))
    out, flags = map_in_chunks(waiting, A, lambda f, m: None, "waiting")
    assert sizes == [first, 2 * first, 4 * first]       # each one doubles, as on an idle machine
    np.testing.assert_array_equal(out, A)
    assert not flags.any()


def test_chunked_map_checks_its_input(hemi):
    *_, fr = hemi
    with pytest.raises(core.InputError, match=r"\(n, 3\)"):
        fr.forward(np.zeros((4, 2)), progress=lambda f, m: None)
    out, flags = fr.forward(np.zeros((0, 3)), return_flags=True, progress=lambda f, m: None)
    assert out.shape == (0, 3) and flags.shape == (0,)


def test_landmark_sensitivity_progress_and_cancel(hemi):
    V, F, (il, ir, ap), _ = hemi
    rec = Recorder()
    plain = core.landmark_sensitivity(V, F, "LV", (il, ir), apex=ap, max_steps=2)
    res = core.landmark_sensitivity(V, F, "LV", (il, ir), apex=ap, max_steps=2, progress=rec)
    assert [(r.name, r.steps, r.changes) for r in res] == [(r.name, r.steps, r.changes) for r in plain]
    fractions = [f for _, f, _ in rec.calls]
    assert len(fractions) >= 5 and fractions == sorted(fractions) and fractions[-1] == 1.0
    with pytest.raises(Cancelled):
        core.landmark_sensitivity(V, F, "LV", (il, ir), apex=ap, max_steps=2,
                                  progress=Recorder(cancel_at=0.3))


@pytest.mark.skipif(not core.common.can_fork(), reason="process parallelism needs fork (Linux)")
def test_parallel_maps_report_progress_and_match(hemi):
    *_, fr = hemi
    P = _points(12000, seed=3)
    plain, flags = fr.forward(P, return_flags=True)
    rec = Recorder()
    par, flags_p = fr.forward(P, return_flags=True, workers=2, progress=rec)
    # the workers get spatially sorted pieces: a streamline ending exactly on an edge shared by
    # two triangles of S may take its hit from the other one, which differs by rounding only
    np.testing.assert_allclose(par, plain, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(flags_p, flags)
    fractions = [f for _, f, _ in rec.calls]
    assert len(fractions) >= 8 and fractions == sorted(fractions) and fractions[-1] == 1.0
    with pytest.raises(Cancelled):
        fr.forward(P, workers=2, progress=Recorder(cancel_at=0.2))
