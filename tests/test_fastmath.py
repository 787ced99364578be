"""aidm.fastmath: the exact float64 replacements used on the hot path."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import aidm  # noqa: F401  (float64)
from aidm.fastmath import atan, running_min_mean_sum, sincos, tan

_atan = jax.jit(atan)
_running0 = jax.jit(running_min_mean_sum)
REL = 1e-15


def _rel_err(x):
    x = jnp.asarray(np.asarray(x, dtype=np.float64))
    a = np.asarray(_atan(x))
    b = np.asarray(jnp.arctan(x))
    assert a.shape == b.shape
    zero = b == 0
    assert np.all(a[zero] == 0)
    return np.abs(a[~zero] - b[~zero]) / np.abs(b[~zero])


def test_atan_dense_grid_and_branch_points():
    # Dense grid through the three range-reduction branches (|x| <= 0.66, <= tan(3pi/8), beyond).
    t3p8 = 2.414213562373095
    special = [0.66, np.nextafter(0.66, 1), np.nextafter(0.66, 0), t3p8, np.nextafter(t3p8, 10),
               np.nextafter(t3p8, 0), 1.0, 0.5, 2.0, 3.0]
    x = np.concatenate([np.linspace(-10, 10, 200_001), special, -np.asarray(special)])
    assert _rel_err(x).max() < REL


def test_atan_wide_range_tiny_huge_negative():
    mags = np.logspace(-300, 300, 30_001)
    x = np.concatenate([mags, -mags, [np.finfo(float).tiny, np.finfo(float).max, -np.finfo(float).max]])
    assert _rel_err(x).max() < REL


def test_atan_zero_sign_and_limits():
    x = jnp.asarray([0.0, -0.0, np.inf, -np.inf])
    a = np.asarray(_atan(x))
    assert a[0] == 0 and a[1] == 0
    assert np.signbit(a[1]) == np.signbit(np.arctan(-0.0))
    assert a[2] == pytest.approx(np.pi / 2, rel=REL) and a[3] == pytest.approx(-np.pi / 2, rel=REL)


def test_atan_odd_and_monotone():
    x = np.linspace(0, 50, 100_001)
    a = np.asarray(_atan(jnp.asarray(x)))
    assert np.array_equal(np.asarray(_atan(jnp.asarray(-x))), -a)  # odd, exactly
    assert np.all(np.diff(a) >= 0)


@settings(deadline=None, max_examples=300)
@given(st.floats(min_value=-1e300, max_value=1e300, allow_nan=False, allow_subnormal=False))
def test_atan_matches_arctan_property(x):
    b = float(jnp.arctan(jnp.asarray(x)))
    a = float(_atan(jnp.asarray(x)))
    if b == 0:
        assert a == 0
    else:
        assert abs(a - b) <= REL * abs(b)


def _running_min_reference(x, start):
    """x (T, M, N) step-major, start (M, N)."""
    run = np.minimum(np.minimum.accumulate(x, axis=0), start[None])
    return run.mean(-1).sum(0), run[-1]


@pytest.mark.parametrize("shape", [(1, 1, 1), (30, 3, 75), (1, 100, 75), (29, 7, 5)])
def test_running_min_mean_sum_equals_numpy(shape):
    rng = np.random.default_rng(sum(shape))
    x = rng.normal(size=shape) * 1e4
    x[rng.random(shape) < 0.2] = 0.0  # ties
    start = np.minimum(rng.normal(size=(shape[1], shape[2])) * 1e4, 0.0)
    got_sum, got_last = jax.jit(running_min_mean_sum)(jnp.asarray(x), jnp.asarray(start))
    want_sum, want_last = _running_min_reference(x, start)
    np.testing.assert_allclose(np.asarray(got_sum), want_sum, rtol=1e-13, atol=1e-9)
    assert np.array_equal(np.asarray(got_last), want_last)


@settings(deadline=None, max_examples=100)
@given(st.lists(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_subnormal=False), min_size=24, max_size=24))
def test_running_min_property(values):
    # Fixed shape (T, M, N) = (4, 2, 3): one compilation (hypothesis varies values, not shapes).
    x = np.asarray(values, dtype=np.float64).reshape(4, 2, 3)
    got_sum, got_last = _running0(jnp.asarray(x), jnp.zeros((2, 3)))
    want_sum, want_last = _running_min_reference(x, np.zeros((2, 3)))
    np.testing.assert_allclose(np.asarray(got_sum), want_sum, rtol=1e-12, atol=1e-9)
    assert np.array_equal(np.asarray(got_last), want_last)
    assert np.all(np.asarray(got_last) <= 0.0)


# ----------------------------------------------------------------------------------------------
# sin, cos, tan (Cephes): within a few units in the last place of NumPy's (glibc) values
# ----------------------------------------------------------------------------------------------

_sincos = jax.jit(sincos)
_tan = jax.jit(tan)


def _trig_errors(x):
    """Largest error of sin, cos, tan relative to max(|reference|, 1) (i.e. absolute below 1,
    because next to a zero of the function the relative error of any float64 evaluation of an
    inexact argument is unbounded); tan away from its poles."""
    x = np.asarray(x, dtype=np.float64)
    s, c = (np.asarray(v) for v in _sincos(jnp.asarray(x)))
    t = np.asarray(_tan(jnp.asarray(x)))
    err = lambda a, b: np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0))  # noqa: E731
    regular = np.abs(np.cos(x)) > 1e-6  # tan's poles: tested on their own below
    return err(s, np.sin(x)), err(c, np.cos(x)), err(t[regular], np.tan(x[regular])) if regular.any() else 0.0


def test_sin_cos_tan_dense_grid_octant_edges_and_wide_range():
    octants = np.arange(-64, 65) * np.pi / 4
    edges = np.concatenate([octants, np.nextafter(octants, np.inf), np.nextafter(octants, -np.inf)])
    rng = np.random.default_rng(0)
    wide = np.concatenate([rng.normal(0, s, 20_000) for s in (1e-6, 0.05, 1.0, 10.0, 1e3, 1e6)])
    x = np.concatenate([np.linspace(-7, 7, 200_001), edges, wide, [0.0, -0.0, 1e-300, -1e-300]])
    for e in _trig_errors(x):
        assert e < 5e-16


def test_tan_keeps_the_sign_and_size_next_to_its_poles():
    poles = (np.arange(-5, 6) + 0.5) * np.pi
    for x in (np.nextafter(poles, np.inf), np.nextafter(poles, -np.inf), poles - 1e-9, poles + 1e-9):
        got, ref = np.asarray(_tan(jnp.asarray(x))), np.tan(x)
        np.testing.assert_allclose(got, ref, rtol=1e-8)  # the pole's neighbourhood amplifies the argument's rounding
        assert np.all(np.sign(got) == np.sign(ref))


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=-1e8, max_value=1e8, allow_nan=False))
def test_sin_cos_tan_any_angle_property(x):
    s_err, c_err, _ = _trig_errors([x])
    assert s_err < 5e-16 and c_err < 5e-16
    s, c = (float(v[0]) for v in _sincos(jnp.asarray([x])))
    assert abs(s * s + c * c - 1.0) < 1e-15
