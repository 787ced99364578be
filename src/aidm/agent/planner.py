"""Policy selection by the cross-entropy method (docs/model.md §5.2–5.4).

``make_cem(n_policies, n_elite, iterations)`` returns ``cem(num, key, evaluate, mean0, sd0)``
over decision arrays (T, 2) of ``a [m/s^2], omega [rad/s]``: ``iterations`` rounds of sampling
M decisions from a diagonal Gaussian, clipping to the action limits, scoring with
``evaluate(raw (M, T, 2)) -> (efe (M,), components (M, 8), projected (M, T, 2))`` (the
evaluator applies the pedal projection), and refitting mean and sd to the beta*M best
samples (``elite_statistics``: their pedal-projected versions by default, or the raw samples). Returns the best projected decision seen over all iterations (the paper
picks the best sample; whether "best" spans all iterations is not reported, and keeping the
best can only help), its EFE and its components.

A full re-plan decides all H actions from N(0, 5^2) x N(0, 0.1^2) (K = 20); the extension
decides only the new last action (T = 1, K = 10) behind the shifted previous plan.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def make_cem(n_policies: int, n_elite: int, iterations: int, elite_statistics: str = "projected"):
    def cem(num, key, evaluate, mean0, sd0):
        vp = num.vehicle
        shape = (n_policies,) + mean0.shape

        def body(carry, unit):
            mean, sd, best_g, best_dec, best_comp = carry
            raw = mean + sd * unit
            raw = jnp.stack([jnp.clip(raw[..., 0], -vp.a_max, vp.a_max), jnp.clip(raw[..., 1], -vp.w_max, vp.w_max)], axis=-1)
            g, comps, dec = evaluate(raw)
            _, elite = jax.lax.top_k(-g, n_elite)
            e = (raw if elite_statistics == "raw" else dec)[elite]
            mean = e.mean(axis=0)
            sd = jnp.maximum(e.std(axis=0), num.planner.min_sd)
            i = jnp.argmin(g)
            better = g[i] < best_g
            best_g = jnp.where(better, g[i], best_g)
            best_dec = jnp.where(better, dec[i], best_dec)
            best_comp = jnp.where(better, comps[i], best_comp)
            return (mean, sd, best_g, best_dec, best_comp), None

        init = (mean0, sd0, jnp.inf, mean0, jnp.zeros(8))
        # Every iteration's unit normals at once (each from its own key, the same numbers as
        # drawing inside the loop, which costs more on XLA-CPU).
        units = jax.vmap(lambda k: jax.random.normal(k, shape))(jax.random.split(key, iterations))
        (_, _, g, dec, comp), _ = jax.lax.scan(body, init, units)
        return dec, g, comp

    return cem
