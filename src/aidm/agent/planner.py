"""Policy selection by the cross-entropy method over pedal-projected policies (model §7.3–7.4).

``make_cem(...)`` returns ``cem(num, key, efe, mean0, sd0, fixed, free, a_prev, count)``:
``iterations`` rounds of sampling M policies (H, 2) from a diagonal Gaussian (only the steps
where ``free`` is True are sampled; the others keep ``fixed``), clipping to the action limits,
projecting the accelerations through the pedal constraints from the applied acceleration,
scoring with ``efe`` (lower is better) and refitting mean and sd to the beta*M best projected
samples. Returns the best policy seen over all iterations (the paper picks the best sample;
whether "best" spans all iterations is not reported, and keeping the best can only help), its
EFE and its components.

A full re-plan samples all H steps from N(0, 5^2) x N(0, 0.1^2) (K = 20); the extension keeps
the shifted previous policy and samples only the new last action (K = 10).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from aidm.agent.pedals import project


def make_cem(n_policies: int, n_elite: int, iterations: int, pedals_enabled: bool, hold_steps: int):
    def cem(num, key, evaluate, mean0, sd0, fixed, free, a_prev, count):
        vp = num.vehicle
        horizon = mean0.shape[0]

        def sample(k, mean, sd):
            z = jax.random.normal(k, (n_policies, horizon, 2))
            raw = jnp.where(free[None, :, None], mean + sd * z, fixed)
            a = jnp.clip(raw[..., 0], -vp.a_max, vp.a_max)
            w = jnp.clip(raw[..., 1], -vp.w_max, vp.w_max)
            a, _ = project(num, pedals_enabled, hold_steps, a, a_prev, count)
            return jnp.stack([a, w], axis=-1)

        def body(carry, k):
            mean, sd, best_g, best_pol, best_comp = carry
            pols = sample(k, mean, sd)
            g, comps = evaluate(pols)
            _, elite = jax.lax.top_k(-g, n_elite)
            e = pols[elite]
            mean = e.mean(axis=0)
            sd = jnp.maximum(e.std(axis=0), num.planner.min_sd)
            i = jnp.argmin(g)
            better = g[i] < best_g
            best_g = jnp.where(better, g[i], best_g)
            best_pol = jnp.where(better, pols[i], best_pol)
            best_comp = jnp.where(better, comps[i], best_comp)
            return (mean, sd, best_g, best_pol, best_comp), None

        n_comp = 8
        init = (mean0, sd0, jnp.inf, fixed, jnp.zeros(n_comp))
        (_, _, g, pol, comp), _ = jax.lax.scan(body, init, jax.random.split(key, iterations))
        return pol, g, comp

    return cem
