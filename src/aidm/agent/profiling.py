"""Breakdown of one driver step into its stages, for ``aidm bench --profile``.

Each stage is compiled on its own from the same building blocks the driver uses and timed on
realistic inputs (a front-to-rear state with the lead ahead); medians over ``repeats`` calls,
compile time excluded. Stage times do not add up exactly to a fused step (the driver compiles
stages together and shares intermediate results), but they show where the time goes.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from aidm.agent import layout as L
from aidm.agent.bundle import numeric
from aidm.agent.driver import Driver, model_parts
from aidm.agent.epistemic import epistemic_per_step
from aidm.agent.params import DriverParams
from aidm.agent.perception import planning_sds
from aidm.agent.preferences import shared_terms


def _median_time(fn, *args, repeats: int = 7) -> float:
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def profile_step(params: DriverParams, scenario, repeats: int = 7) -> dict[str, float]:
    """Median wall time [s] of each stage of one step, for ``scenario`` (its initial state)."""
    num = numeric(params)
    pl = params.planner
    dt, n, h = scenario.dt, params.belief.n_particles, params.prediction.horizon
    parts = model_parts(params, scenario.road, scenario.other_norms, dt)
    predict, update, prag = jax.jit(parts.predict), jax.jit(parts.update), parts.pragmatic
    e, o = scenario.ego, scenario.other
    obs = jnp.array([e.x, e.y, e.theta, e.delta, e.v, o.x, o.y, o.theta, o.delta, o.v, 0.0, 0.0])
    key = jax.random.key(0)
    particles = jnp.tile(obs, (n, 1)).at[:, L.OV_A].add(jax.random.normal(key, (n,)) * 0.2)
    ov_pred = predict(num, particles[:, L.OV], key)
    sd = planning_sds(num)
    ctx = {"ego0": obs[:5], "ego_noise": jax.random.normal(key, (h, n, 5)) * sd[L.EGO], "ov_obs": ov_pred,
           "desired_speed": obs[4], "epistemic": 0.0}
    ctx["shared"] = shared_terms(ctx["ov_obs"], ctx["ego_noise"])
    policies = jax.random.normal(key, (pl.n_policies, h, 2)) * jnp.array([2.0, 0.05])
    full = jax.jit(lambda num, ctx, p: prag(num, ctx, p))
    prefix = jax.jit(lambda num, ctx, p: prag.prefix(num, ctx, p))
    pre = prefix(num, ctx, policies[0, :-1])
    last = jax.jit(lambda num, ctx, pre, p: prag.last_step(num, ctx, pre, p))
    epist = jax.jit(epistemic_per_step)
    out = {
        "belief_update": _median_time(update, num, particles, obs, jnp.zeros(2), key, repeats=repeats),
        "prediction_tournament": _median_time(predict, num, particles[:, L.OV], key, repeats=repeats),
        "epistemic": _median_time(epist, ov_pred, ov_pred, sd[L.OV], ctx["ego_noise"], sd[L.EGO], repeats=repeats),
        "preferences_full_M_policies": _median_time(full, num, ctx, policies, repeats=repeats),
        "preferences_prefix": _median_time(prefix, num, ctx, policies[0, :-1], repeats=repeats),
        "preferences_last_step_M": _median_time(last, num, ctx, pre, policies[:, -1], repeats=repeats),
    }
    out["cem_extend_estimate"] = out["preferences_prefix"] + pl.iterations_extend * out["preferences_last_step_M"]
    out["cem_replan_estimate"] = pl.iterations_replan * out["preferences_full_M_policies"]
    # The driver's own compiled stages (update + prediction + extension; re-plan).
    drv = Driver(params, scenario.road, scenario.other_norms, dt)
    st = drv.init(obs, key)
    st = st._replace(t=jnp.asarray(1))
    prep = lambda: drv._prepare(drv.num, st, obs, key)  # noqa: E731
    out["driver_prepare_update_predict_extend"] = _median_time(lambda: prep(), repeats=repeats)
    _, ctx2, _, _, _ = prep()
    out["driver_replan"] = _median_time(lambda: drv._replan(drv.num, st, ctx2, key), repeats=repeats)
    return out
