"""The optional numba kernels (core.common.accel: the gradient, the fused Dormand-Prince step, the
cubic spline): bit for bit the scipy/numpy path on random points and on a real frame, and the
scipy fallback when numba is missing or disabled.

core-np2 (requirements/test-numpy2.txt installs numba) runs the kernel tests; core-np1 has no
numba and runs the fallback ones (the kernel tests skip there)."""

import os
import subprocess
import sys

import numpy as np
import pytest

import core.common.accel as accel
from core.frame.streamlines import GradientField


@pytest.fixture
def fresh_accel(monkeypatch):
    """accel with its cached kernel state reset (restored after the test)."""
    monkeypatch.setattr(accel, "_KERNEL", None)
    return accel


def _needs_numba():
    """Skip unless numba is installed (a folder named numba on sys.path is not numba)."""
    numba = pytest.importorskip("numba")
    if not hasattr(numba, "njit"):
        pytest.skip("numba is not installed")


def _gradients(g, P, monkeypatch, numba_on):
    monkeypatch.setenv("CARDIOMAP_NUMBA", "1" if numba_on else "0")
    return np.array(g.gradient(P))


def _random_field(rng, shape=(23, 17, 29), h=0.7):
    lo = np.array([-3.0, 1.0, -8.0])
    f = rng.standard_normal(shape).cumsum(0).cumsum(1)      # smooth-ish, all nodes defined
    return GradientField(f, lo, h), lo, h, np.array(shape)


def _points(rng, lo, h, shape, n):
    """Points in the grid, a band beyond it on every side (the "nearest" clamp), nodes and
    half-nodes exactly (the floor(x + 0.5) ties), points far outside, and NaN coordinates."""
    span = h * (shape - 1)
    inside = lo + rng.random((n, 3)) * span
    beyond = lo - 2 * h + rng.random((n // 4, 3)) * (span + 4 * h)
    nodes = lo + h * rng.integers(0, shape, (n // 8, 3))
    half = lo + h * (rng.integers(0, shape - 1, (n // 8, 3)) + 0.5)
    far = lo + h * (rng.random((n // 8, 3)) * 80 - 40) * shape      # tens of grids away
    nan = inside[: n // 16].copy()
    nan[np.arange(len(nan)), rng.integers(0, 3, len(nan))] = np.nan
    return np.concatenate([inside, beyond, nodes, half, far, nan])


def test_kernel_equals_scipy_random(monkeypatch):
    _needs_numba()
    rng = np.random.default_rng(5)
    g, lo, h, shape = _random_field(rng)
    P = _points(rng, lo, h, shape, 20000)
    assert accel.gradient_kernel() is not None
    fast = _gradients(g, P, monkeypatch, True)
    ref = _gradients(g, P, monkeypatch, False)
    assert np.array_equal(fast, ref, equal_nan=True)       # bit for bit


def test_kernel_equals_scipy_real_frame(cobiveco_lv_frame, monkeypatch):
    """On the Cobiveco LV's 1.5 mm frame: the gradient at points over its grid, and the forward
    map of the mesh's vertices, identical with and without numba."""
    _needs_numba()
    V, _, fr = cobiveco_lv_frame
    assert accel.gradient_kernel() is not None
    g = fr.field.gradient
    shape = np.array(fr.field.values.shape)
    rng = np.random.default_rng(11)
    P = _points(rng, g.lo, g.h, shape, 20000)
    assert np.array_equal(_gradients(g, P, monkeypatch, True), _gradients(g, P, monkeypatch, False),
                          equal_nan=True)
    X = V[::7]
    monkeypatch.setenv("CARDIOMAP_NUMBA", "1")
    c1, f1 = fr.forward(X, return_flags=True)
    b1 = fr.inverse(c1, return_flags=True)
    monkeypatch.setenv("CARDIOMAP_NUMBA", "0")
    c0, f0 = fr.forward(X, return_flags=True)
    b0 = fr.inverse(c0, return_flags=True)
    assert np.array_equal(f1, f0)
    assert np.array_equal(np.asarray(c1), np.asarray(c0), equal_nan=True)
    assert np.array_equal(b1[0], b0[0], equal_nan=True) and np.array_equal(b1[1], b0[1])


def test_disabled_uses_scipy(fresh_accel, monkeypatch):
    for off in ("0", "false", "OFF"):
        monkeypatch.setenv("CARDIOMAP_NUMBA", off)
        assert not fresh_accel.numba_enabled()
        assert fresh_accel.gradient_kernel() is None
    assert fresh_accel._KERNEL is None                     # disabled: numba not even tried


def test_missing_numba_falls_back(fresh_accel, monkeypatch):
    """numba not importable: the kernel is None and the gradient is the scipy path's."""
    monkeypatch.setenv("CARDIOMAP_NUMBA", "1")
    monkeypatch.setitem(sys.modules, "numba", None)        # import numba -> ImportError
    assert fresh_accel.gradient_kernel() is None
    assert fresh_accel._KERNEL is False
    rng = np.random.default_rng(2)
    g, lo, h, shape = _random_field(rng, (9, 8, 7), 1.0)
    P = _points(rng, lo, h, shape, 500)
    got = np.array(g.gradient(P))
    from scipy import ndimage
    idx = ((P - lo) / h).T
    ref = np.array([ndimage.map_coordinates(c, idx, order=2, prefilter=False, mode="nearest",
                                            output=np.float64)
                    for c in g.gcoef])
    assert np.array_equal(got, ref.T, equal_nan=True)


def test_set_cache_dir(fresh_accel, monkeypatch, tmp_path):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    d = tmp_path / "cache"
    assert fresh_accel.set_cache_dir(d) == str(d) and not d.exists()     # numba creates it
    assert os.environ["NUMBA_CACHE_DIR"] == str(d)
    assert fresh_accel.set_cache_dir(tmp_path / "other") == str(d)   # never overrides a set one
    import core
    assert core.set_accel_cache_dir is fresh_accel.set_cache_dir


def test_import_core_does_not_import_numba():
    code = "import sys, core; assert 'numba' not in sys.modules and 'llvmlite' not in sys.modules"
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    subprocess.run([sys.executable, "-c", code], check=True, cwd=root)


@pytest.mark.parametrize("numba_on", [True, False])
def test_nonfinite_points_give_nan_and_never_read_outside_the_grid(monkeypatch, numba_on):
    """map_coordinates(mode="nearest") reads memory at the index cast from NaN (a segmentation
    fault on large grids): the points with a NaN or infinite coordinate get NaN, the others the
    same numbers as without them."""
    if numba_on:
        _needs_numba()
    rng = np.random.default_rng(3)
    g, lo, h, shape = _random_field(rng, shape=(60, 60, 60))
    P = lo + rng.random((3000, 3)) * h * (shape - 1)
    bad = np.zeros(len(P), bool)
    bad[::3] = True
    Q = P.copy()
    Q[bad, rng.integers(0, 3, bad.sum())] = rng.choice([np.nan, np.inf, -np.inf], bad.sum())
    grad = _gradients(g, Q, monkeypatch, numba_on)
    assert np.isnan(grad[bad]).all()
    assert np.array_equal(grad[~bad], _gradients(g, P[~bad], monkeypatch, numba_on))
    val = g.value(Q)
    assert np.isnan(val[bad]).all() and np.array_equal(val[~bad], g.value(P[~bad]))


@pytest.mark.parametrize("direction", [1, -1])
def test_fused_step_equals_numpy_step(monkeypatch, direction):
    """The fused Dormand-Prince step (accel.step_kernel) gives the numpy step's numbers bit for
    bit: end point, velocity, |grad f|, f at the end, acceptance, stall and next proposal, on
    points across a random field (beyond its grid and with NaN coordinates too) and steps from
    1e-5 to 10 voxels."""
    _needs_numba()
    from core.frame import streamlines as sl
    rng = np.random.default_rng(8)
    g, lo, h, shape = _random_field(rng)
    X = _points(rng, lo, h, shape, 6000)
    vel = sl._unit_velocity(g, direction)
    v, gn = vel(np.nan_to_num(X))
    act = sl._Active(np.arange(len(X)), X, v, np.zeros(len(X)), None, np.zeros(len(X)), gn)
    hs = h * 10.0 ** rng.uniform(-5, 1, len(X))
    tol = sl.TRACE_RTOL * h
    out = {}
    for on in (True, False):
        monkeypatch.setenv("CARDIOMAP_NUMBA", "1" if on else "0")
        assert (accel.step_kernel() is not None) == on
        out[on] = sl._dormand_prince(vel, act, hs, tol, h, want_f=True)
    for name in ("x_new", "v_new", "g_new", "f_new", "ok", "stalled", "next_step"):
        assert np.array_equal(getattr(out[True], name), getattr(out[False], name), equal_nan=True), name
    assert out[True].ok.any() and (~out[True].ok).any()          # both outcomes exercised


def test_cubic_kernel_equals_scipy(monkeypatch):
    """f's cubic spline (GradientField.value, read from the interleaved array) and a float64
    spline (spline_values, as the arc-length field's) with and without numba, bit for bit."""
    _needs_numba()
    from core.frame.streamlines import spline_values
    rng = np.random.default_rng(9)
    g, lo, h, shape = _random_field(rng)
    P = _points(rng, lo, h, shape, 20000)
    coef = rng.standard_normal(tuple(shape))
    idx = ((P - lo) / h).T
    assert accel.cubic_kernel() is not None
    got = {}
    for on in (True, False):
        monkeypatch.setenv("CARDIOMAP_NUMBA", "1" if on else "0")
        got[on] = (g.value(P), spline_values(coef, idx, 3))
    for a, b in zip(got[True], got[False]):
        assert np.array_equal(a, b, equal_nan=True)
    assert np.array_equal(np.isnan(got[True][0]), ~np.isfinite(P).all(axis=1))     # NaN: no read


def test_layout_follows_the_kernels(monkeypatch):
    """With the kernels, grad f and f are one interleaved array (gcoef and fcoef its views);
    without (scipy path), four C-contiguous arrays, which map_coordinates reads fastest; the same
    numbers either way."""
    rng = np.random.default_rng(4)
    f = rng.standard_normal((12, 11, 10)).cumsum(0)
    lo, h = np.zeros(3), 0.8
    P = lo + rng.random((3000, 3)) * h * 9
    monkeypatch.setenv("CARDIOMAP_NUMBA", "0")
    plain = GradientField(f, lo, h)
    assert plain.coef is None
    assert all(c.flags.c_contiguous for c in plain.gcoef) and plain.fcoef.flags.c_contiguous
    ref = (np.array(plain.gradient(P)), plain.value(P))
    monkeypatch.setenv("CARDIOMAP_NUMBA", "1")
    if accel.gradient_kernel() is None:
        return                                             # core-np1: no numba, nothing more
    inter = GradientField(f, lo, h)
    assert inter.coef.shape == f.shape + (4,)
    assert all(np.shares_memory(c, inter.coef) for c in inter.gcoef + [inter.fcoef])
    for on in ("1", "0"):
        monkeypatch.setenv("CARDIOMAP_NUMBA", on)
        assert np.array_equal(np.array(inter.gradient(P)), ref[0]) and np.array_equal(inter.value(P), ref[1])
