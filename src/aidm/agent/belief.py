"""Belief over the world state: particles updated by KDE -> Gaussian mixture -> resample (docs/model.md §2).

Per step: (1) advance every particle once (ego with its executed action, deterministic; OV by
the tournament with belief-update noise, scale 1); (2) place a Gaussian kernel on every
propagated particle, covariance ``h^2 diag(var)`` + a tiny floor (Scott's or Silverman's
factor with D = the number of non-degenerate dimensions, so zero-spread dimensions stay
degenerate); (3) update every kernel with the observation by a Kalman step linearised at its
centre, weight it by its predictive likelihood (the joint likelihood of all 12 channels); (4)
draw N components by weight and one exact sample of each linear-Gaussian posterior
(perturbed-observation form: no covariance factorisation needed); weights become uniform.

Particles are (N, 12) in the layout of ``aidm.agent.layout``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from aidm.agent import layout as L
from aidm.agent.perception import looming_applicable, perceive, state_sds
from aidm.world.vehicle import bicycle_step


def initial_particles(num, obs, key, n: int):
    """(N, 12): ego exactly as observed; OV = observation + N(0, state-layout sd^2) (docs/model.md §2.1)."""
    sd = state_sds(num).at[L.EGO].set(0.0)
    return obs[None, :] + jax.random.normal(key, (n, L.DIM)) * sd


def bandwidth_factor(var, n: int, degenerate: float, rule: str):
    d = jnp.sum(var > degenerate)
    if rule == "scott":
        return n ** (-1.0 / (d + 4))
    return (4.0 / (d + 2)) ** (1.0 / (d + 4)) * n ** (-1.0 / (d + 4))


def make_update(transition, dt: float, n: int, use_looming: bool, rule: str, ddphi_mode: str = "zero-velocity",
                sd_space: str = "angle"):
    """Build ``update(num, particles, obs, prev_action, key) -> (particles, diagnostics)``."""

    def update(num, particles, obs, prev_action, key):
        k_tr, k_pick, k_x, k_y = jax.random.split(key, 4)
        vp = num.vehicle
        ego_next, _ = bicycle_step(particles[:, L.EGO], prev_action, dt, vp.lf, vp.lr, vp.a_max, vp.w_max, vp.delta_max, vp.v_max)
        ov_next = transition(num, particles[:, L.OV], k_tr, 1.0)
        prior = jnp.concatenate([ego_next, ov_next], axis=1)

        var = prior.var(axis=0)
        h = bandwidth_factor(var, n, num.belief.degenerate_variance, rule)
        # Degenerate dimensions (the ego's) keep zero kernel variance so they stay exact.
        kernel_var = jnp.where(var > num.belief.degenerate_variance, h**2 * var + num.belief.variance_floor, 0.0)  # (12,)

        width = vp.width
        a_ego = prev_action[0]
        applicable = looming_applicable(obs, num, width)
        o, _ = perceive(obs, a_ego, num, width, use_looming, applicable, observation=True)

        def predicted(s):
            return perceive(s, a_ego, num, width, use_looming, applicable, ddphi_mode=ddphi_mode, sd_space=sd_space)

        means, sds = jax.vmap(predicted)(prior)
        jac = jax.vmap(jax.jacfwd(lambda s: predicted(s)[0]))(prior)  # (N, 12, 12)
        cov_o = jnp.einsum("nij,j,nkj->nik", jac, kernel_var, jac) + jax.vmap(jnp.diag)(sds**2)
        chol = jnp.linalg.cholesky(cov_o)
        innov = o[None, :] - means
        white = jax.scipy.linalg.solve_triangular(chol, innov[..., None], lower=True)[..., 0]
        log_det = 2 * jnp.sum(jnp.log(jnp.diagonal(chol, axis1=1, axis2=2)), axis=1)
        log_w = -0.5 * jnp.sum(white**2, axis=1) - 0.5 * log_det
        # Kalman gain K = Sigma J^T S^-1, via two triangular solves per component.
        cross = jac * kernel_var[None, None, :]  # J Sigma, (N, 12obs, 12state)
        tmp = jax.scipy.linalg.solve_triangular(chol, cross, lower=True)
        gain_t = jax.scipy.linalg.solve_triangular(jnp.swapaxes(chol, 1, 2), tmp, lower=False)  # S^-1 J Sigma
        gain = jnp.swapaxes(gain_t, 1, 2)  # (N, 12state, 12obs)

        idx = jax.random.categorical(k_pick, log_w, shape=(n,))
        centre = prior[idx]
        x = centre + jax.random.normal(k_x, (n, L.DIM)) * jnp.sqrt(kernel_var)
        y = jax.random.normal(k_y, (n, L.DIM)) * sds[idx]
        resid = o[None, :] - means[idx] - jnp.einsum("nij,nj->ni", jac[idx], x - centre) - y
        posterior = x + jnp.einsum("nij,nj->ni", gain[idx], resid)

        w = jax.nn.softmax(log_w)
        diagnostics = {"ess": 1.0 / jnp.sum(w**2), "looming_applicable": applicable}
        return posterior, diagnostics

    return update
