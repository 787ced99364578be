"""aidm.fastmath: the exact float64 replacements used on the hot path."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import aidm  # noqa: F401  (float64)
from aidm.fastmath import atan, cummin

_atan = jax.jit(atan)
_cummin0 = jax.jit(lambda x: cummin(x, axis=0))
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


@pytest.mark.parametrize("shape,axis", [((17,), 0), ((5, 9), 0), ((5, 9), 1), ((3, 8, 4), 1), ((3, 8, 4), 2), ((3, 8, 4), 0)])
def test_cummin_equals_lax_cummin(shape, axis):
    rng = np.random.default_rng(sum(shape) + axis)
    x = rng.normal(size=shape) * 1e4
    x[rng.random(shape) < 0.1] = -np.inf
    x[rng.random(shape) < 0.1] = np.inf
    x[rng.random(shape) < 0.2] = 0.0  # ties
    x = jnp.asarray(x)
    got = np.asarray(jax.jit(cummin, static_argnums=1)(x, axis))
    want = np.asarray(jax.lax.cummin(x, axis=axis))
    assert np.array_equal(got, want)


@settings(deadline=None, max_examples=100)
@given(st.lists(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_subnormal=False), min_size=24, max_size=24))
def test_cummin_property(values):
    # Fixed length: one compilation (hypothesis varies values, not shapes).
    x = jnp.asarray(np.asarray(values, dtype=np.float64))
    got = np.asarray(_cummin0(x))
    assert np.array_equal(got, np.asarray(jax.lax.cummin(x, axis=0)))
    assert np.array_equal(got, np.minimum.accumulate(np.asarray(values, dtype=np.float64)))
