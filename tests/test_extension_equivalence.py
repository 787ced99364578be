"""The extension's shared-prefix evaluation equals scoring the whole policies (exactness of the
hot-path shortcut in aidm.agent.driver)."""

import jax
import jax.numpy as jnp
import numpy as np

import aidm  # noqa: F401  (float64)
from aidm.agent.bundle import numeric
from aidm.agent.presets import resolve
from aidm.agent.preferences import make_pragmatic
from aidm.world.scenarios_lib import front_to_rear


def _setup(h=8, n=6, m=5, seed=0):
    sc = front_to_rear(15, 1.0)
    num = numeric(resolve(scenario_overrides=sc.driver_overrides))
    prag = make_pragmatic(0.2, sc.road, True, True, True, True, True, "code", 2, 3)
    k = jax.random.split(jax.random.key(seed), 4)
    ego0 = jnp.array([0.0, 0.4, 0.02, 0.0, 15.0])
    ov = jnp.zeros((h, n, 7)).at[..., 0].set(20.0 + jnp.arange(h)[:, None] * 2.5 + jax.random.normal(k[0], (h, n)) * 3)
    ov = ov.at[..., 1].set(jax.random.normal(k[1], (h, n)) * 1.5).at[..., 4].set(12.5).at[..., 5].set(-2.0)
    ctx = {"ego0": ego0, "ego_noise": jax.random.normal(k[2], (h, n, 5)) * 0.01, "ov_obs": ov, "desired_speed": 15.0, "epistemic": 0.0}
    prefix = jnp.stack([jnp.linspace(0.5, -3, h - 1), jnp.linspace(0.05, -0.08, h - 1)], -1)
    last = jax.random.normal(k[3], (m, 2)) * jnp.array([3.0, 0.1])
    return num, prag, ctx, prefix, last


def test_prefix_plus_last_step_equals_full_policy():
    num, prag, ctx, prefix, last = _setup()
    full = jnp.concatenate([jnp.broadcast_to(prefix, (last.shape[0],) + prefix.shape), last[:, None, :]], axis=1)
    direct = np.asarray(prag(num, ctx, full))
    shortcut = np.asarray(prag.last_step(num, ctx, prag.prefix(num, ctx, prefix), last))
    np.testing.assert_allclose(shortcut, direct, rtol=1e-12, atol=1e-9)
    assert np.any(direct[:, 6] < -1.0)  # the conflict term is active in this set-up


def test_prefix_equivalence_with_straddling_history():
    num, prag, ctx, prefix, last = _setup(seed=3)
    # A prefix that steers onto the lane line so the bookkeeping carry matters.
    prefix = prefix.at[:, 1].set(jnp.where(jnp.arange(prefix.shape[0]) < 3, 0.3, -0.3))
    full = jnp.concatenate([jnp.broadcast_to(prefix, (last.shape[0],) + prefix.shape), last[:, None, :]], axis=1)
    np.testing.assert_allclose(
        np.asarray(prag.last_step(num, ctx, prag.prefix(num, ctx, prefix), last)),
        np.asarray(prag(num, ctx, full)), rtol=1e-12, atol=1e-9,
    )
