"""Epistemic value: the paper's particle estimator of the information gain (docs/model.md §4.12).

Per predicted step tau, with N particles s_k and one sampled observation o_j per particle:

    g_epist = -1/N sum_j ln( 1/N sum_k p(o_j | s_k) ) - 1/N sum_k H[p(o | s_k)]

in the planning layout (diagonal Gaussian, state-independent sds). Because the ego belief is
degenerate (every particle carries the same ego state: the ego's own state is observed and
advanced with its known action) and the sds do not depend on the state, the ego factor of
p(o_j | s_k) is the same for every k and cancels against its entropy up to the policy-
independent noise draw; the estimator therefore does not depend on the policy. It is computed
once per time step (an N x N matrix per step for the OV channels) and added to every policy's
EFE; ``estimator_full`` is the direct 12-channel form used to test that reduction.

With an occluder (issue 25, ``aidm.agent.hidden``) the observation noise of a possibly hidden
road user depends on the state: on whether the ego's *rolled-out* eye point sees the
particle's position. ``estimator_varying`` is the same estimator with a per-step,
per-particle sd (H, N, D); it is then evaluated per policy, and it equals ``estimator_full``
when the sd is the same for every particle (tested).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax.scipy.special import logsumexp

from aidm.agent.layout import per_vehicle


def _log_gauss(diff, sd):
    return -0.5 * jnp.sum((diff / sd) ** 2, axis=-1) - jnp.sum(jnp.log(sd)) - 0.5 * diff.shape[-1] * jnp.log(2 * jnp.pi)


def _entropy(sd):
    return 0.5 * jnp.sum(jnp.log(2 * jnp.pi * jnp.e * sd**2))


def estimator_full(states, obs, sd):
    """Per-step estimator, direct form.

    Args:
      states: (H, N, D) predicted particle states; obs: (H, N, D) one observation per
      particle; sd: (D,) observation sds.
    Returns: (H,) information gain [nats] per step.
    """
    n = states.shape[1]
    diff = obs[:, :, None, :] - states[:, None, :, :]  # (H, N_obs, N_state, D)
    log_p = _log_gauss(diff, sd)
    mixture = logsumexp(log_p, axis=2) - jnp.log(n)
    return -mixture.mean(axis=1) - _entropy(sd)


def estimator_varying(states, obs, sd):
    """Per-step estimator with state-dependent observation noise.

    Args:
      states: (..., H, N, D) predicted particle means of the observation; obs: (..., H, N, D)
        one observation per particle (o_j drawn from p(o | s_j), i.e. with sd[..., j, :]);
        sd: (..., H, N, D) the observation sd of each particle and step.
    Returns: (..., H) information gain [nats] per step,
      -1/N sum_j ln(1/N sum_k N(o_j; s_k, sd_k^2)) - 1/N sum_k H[N(s_k, sd_k^2)].
    """
    n = states.shape[-2]
    diff = obs[..., :, None, :] - states[..., None, :, :]  # (..., H, N_obs, N_state, D)
    sd_k = sd[..., None, :, :]
    log_p = (-0.5 * jnp.sum((diff / sd_k) ** 2, axis=-1) - jnp.sum(jnp.log(sd_k), axis=-1)
             - 0.5 * diff.shape[-1] * jnp.log(2 * jnp.pi))
    mixture = logsumexp(log_p, axis=-1) - jnp.log(n)  # (..., H, N_obs)
    entropy = 0.5 * jnp.sum(jnp.log(2 * jnp.pi * jnp.e * sd**2), axis=-1)  # (..., H, N)
    return -mixture.mean(axis=-1) - entropy.mean(axis=-1)


def estimator_scaled(states, obs, sd, factor):
    """``estimator_varying(states, obs, sd * factor[..., None])`` for a per-particle scalar
    factor on a common sd, without the (..., N, N, D) difference tensor: the squared
    distances of the sd-scaled, per-step-centred points come from one matrix product.

    states, obs: (..., H, N, D); sd: (D,); factor: (..., H, N) > 0. Returns (..., H).
    """
    n, d = states.shape[-2], states.shape[-1]
    v = states / sd
    u = obs / sd
    c = v.mean(axis=-2, keepdims=True)  # centring keeps the expanded squares well conditioned
    u, v = u - c, v - c
    d2 = (jnp.sum(u * u, axis=-1)[..., :, None] + jnp.sum(v * v, axis=-1)[..., None, :]
          - 2.0 * jnp.einsum("...jd,...kd->...jk", u, v))
    d2 = jnp.maximum(d2, 0.0)
    log_f = jnp.log(factor)  # (..., H, N)
    log_p = -0.5 * d2 / (factor**2)[..., None, :] - d * log_f[..., None, :] - jnp.sum(jnp.log(sd)) - 0.5 * d * jnp.log(2 * jnp.pi)
    mixture = logsumexp(log_p, axis=-1) - jnp.log(n)
    entropy = _entropy(sd) + d * log_f
    return -mixture.mean(axis=-1) - entropy.mean(axis=-1)


def epistemic_per_step(ov_states, ov_obs, ov_sd, ego_noise, ego_sd, active=None):
    """(H,) estimator with the degenerate ego factor taken out of the N x N sum.

    ov_states, ov_obs: (H, N, 7), or tuples of K of them (one per other-vehicle slot); ov_sd:
    (7,); ego_noise: (H, N, 5) the ego observation noise draws; ego_sd: (5,); active: (K,)
    bool or None (every slot active).

    With K slots the OV parts add up: the belief factorises over the other vehicles and each
    is observed through its own channels, so the information gain of the joint observation
    is the sum of the per-vehicle gains (mutual information of independent pairs adds); an
    inactive slot adds 0. The ego factor is counted once.
    """
    parts = [estimator_full(s, o, ov_sd) for s, o in zip(per_vehicle(ov_states), per_vehicle(ov_obs))]
    if active is not None:
        parts = [jnp.where(active[k], p, 0.0) for k, p in enumerate(parts)]
    ov_part = parts[0]
    for p in parts[1:]:
        ov_part = ov_part + p
    ego_log_p = _log_gauss(ego_noise, ego_sd)  # (H, N)
    return ov_part - ego_log_p.mean(axis=1) - _entropy(ego_sd)
