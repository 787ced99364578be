"""Norm-conditioned transition of the other vehicle: the sampling tournament (model §6.2).

For every particle and step: draw M_n candidate controls around the particle's current
controls (random walk, sd = scale x (sigma_a0, sigma_omega0)), advance each candidate one
step, project it H_n steps ahead with held controls, weight it by
``min(p_n(now), harmonic_mean(p_n(next), p_n(projected)))`` and keep one candidate drawn in
proportion to the weights. With M_n = 1 this is plain kinematic sampling. The same transition
serves the belief update (scale 1) and the H-step prediction (scale ``noise_pred_fac``).

OV arrays are (..., 7): ``x, y, theta, delta, v, a, omega`` with backward-looking controls.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from aidm.fastmath import REFERENCE_PATHS
from aidm.world.vehicle import bicycle_step, roll_held_controls


def _advance(num, dt, state5, ctrl):
    v = num.vehicle
    return bicycle_step(state5, ctrl, dt, v.lf, v.lr, v.a_max, v.w_max, v.delta_max, v.v_max)


def make_transition(p_n, n_norm: int, norm_horizon: int, dt: float, projection: str = "held-controls"):
    """Build ``transition(num, ov (..., 7), key, scale) -> ov' (..., 7)``.

    ``projection`` is what the H_n-step compliance projection holds after the candidate's
    first step: ``"held-controls"`` keeps its (a, omega) (spec §6.2), ``"held-steering-angle"``
    keeps a and the steering angle reached (omega = 0), see docs/model_choices.md.
    """
    if projection not in ("held-controls", "held-steering-angle"):
        raise ValueError(f"unknown norm projection {projection!r}")

    def with_controls(num, state5, next5, a_eff):
        w_eff = (next5[..., 3] - state5[..., 3]) / dt
        return jnp.concatenate([next5, a_eff[..., None], w_eff[..., None]], axis=-1)

    def transition(num, ov, key, scale):
        k_noise, k_pick = jax.random.split(key)
        vp = num.vehicle
        sd = jnp.stack([num.prediction.a_sd_model, num.prediction.w_sd_model]) * scale
        eps = jax.random.normal(k_noise, ov.shape[:-1] + (n_norm, 2)) * sd
        ctrl = ov[..., None, 5:7] + eps
        ctrl = jnp.stack([jnp.clip(ctrl[..., 0], -vp.a_max, vp.a_max), jnp.clip(ctrl[..., 1], -vp.w_max, vp.w_max)], -1)
        state5 = jnp.broadcast_to(ov[..., None, :5], ctrl.shape[:-1] + (5,))
        nxt5, a_eff = _advance(num, dt, state5, ctrl)
        cand = with_controls(num, state5, nxt5, a_eff)  # (..., M_n, 7)
        if n_norm == 1:
            return cand[..., 0, :]

        if REFERENCE_PATHS:  # the plain loop of bicycle steps that roll_held_controls equals
            held = ctrl if projection == "held-controls" else ctrl.at[..., 1].set(0.0)

            def hold(_, s5):
                return _advance(num, dt, s5, held)[0]

            projected = jax.lax.fori_loop(0, norm_horizon - 1, hold, nxt5, unroll=True)
        else:
            omega = ctrl[..., 1] if projection == "held-controls" else None
            projected = roll_held_controls(nxt5, ctrl[..., 0], omega, norm_horizon - 1, dt, vp.lf, vp.lr, vp.a_max,
                                           vp.w_max, vp.delta_max, vp.v_max)
        w_now = p_n(num, ov)[..., None]
        w_next = p_n(num, nxt5)
        w_long = p_n(num, projected)
        w_fut = 2 * w_next * w_long / (w_next + w_long)
        w = jnp.minimum(w_now, w_fut)
        idx = jax.random.categorical(k_pick, jnp.log(w), axis=-1)
        return jnp.take_along_axis(cand, idx[..., None, None], axis=-2)[..., 0, :]

    return transition


def make_predict(transition, horizon: int):
    """Build ``predict(num, ov (N, 7), key) -> (H, N, 7)`` (OV states at t+1 .. t+H)."""

    def predict(num, ov, key):
        keys = jax.random.split(key, horizon)

        def body(state, k):
            nxt = transition(num, state, k, num.prediction.noise_pred_fac)
            return nxt, nxt

        _, traj = jax.lax.scan(body, ov, keys)
        return traj

    return predict
