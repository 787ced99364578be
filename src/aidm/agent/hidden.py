"""A road user that may be hidden behind an occluder (issue 25): the driver's model of it.

The driver knows the static occluders (it sees the bus) and expects that someone *may* wait
in a region it cannot see (``HiddenPrior.region``, e.g. the pavement in front of a bus). It
holds a belief over that road user of its own, beside its other-vehicle slots:

- **Particles with presence.** N particles in the usual 12-vector layout (the ego part and the
  road user's x, y, theta, delta, v, a, omega; delta, a, omega stay 0 for a pedestrian) and a
  presence flag per particle (1 present, 0 absent). The first belief places every particle
  uniformly in the region, standing, facing the road (``heading``), and marks the first
  round(``presence_prior`` N) present: a share "absent" that carries a position too (where it
  would be), so that "nobody seen there" can be weighed against "somebody hidden there".
- **Walking model (a pedestrian is not a car).** No lane norms. Kerb norm: a waiting
  pedestrian stays where it is (speed 0); it steps out at the constant hazard rate
  ``step_out_rate`` [1/s] (memoryless: no clock in the state) and then walks straight along
  ``heading`` at a walking speed drawn from N(``walking_speed``, ``walking_speed_sd``^2)
  (floored at ``min_walking_speed``). The same model advances the belief and predicts the
  horizon.
- **Observation.** From the ego's eye point (``aidm.world.visibility.eye_point``) a particle is
  visible when the segment to its centre crosses no occluder. The world hands the driver the
  road user's state (plus the usual tiny noise) when it exists and is visible, else nothing
  (NaN): an occluded road user's observation carries no information about it.
- **Belief update** (per step): advance every particle by the walking model; then
  (a) an observation: the road user is there, where it is seen: every particle is rebuilt
  from the observation (``aidm.agent.belief.initial_particles``: the observation plus the
  state-layout noise) and marked present; (b) no observation: the particles that are present
  *and* visible from the observed eye point contradict it (weight 0); the others (absent, or
  present but hidden) keep weight 1 and N are resampled from them, so the presence share
  becomes P(present | not seen). When none is left (cannot happen with an absent share > 0)
  every particle is marked absent.
- **Planning.** The predicted particles enter the conflict terms as one more slot (absent
  particles are moved ``ABSENT_BEHIND`` m behind the ego, outside every conflict term).
  Their predicted observation has the visibility-dependent noise of the ego's *rolled-out*
  eye point: the planning sd where the particle is visible from the policy's state at that
  step, the sd x ``occluded_noise_factor`` where it is hidden (practically no information);
  an absent particle that would be visible is predicted as "nobody there" (its mean shifted
  ``ABSENT_SHIFT`` m, far outside the particles' spread). The epistemic estimator
  (``aidm.agent.epistemic.estimator_varying``, in its
  per-particle-factor form ``estimator_scaled``) is then evaluated per policy, on the first
  ``epistemic_particles`` particles (particles are exchangeable; the N x N estimator per
  policy and step is the cost), and added to that policy's EFE. With no occluder everything
  is visible and the per-policy term does not depend on the policy.

The conflict geometry of the planner is the vehicle box for this slot too (the pragmatic
terms have one box for every slot): conservative for a pedestrian, whose own body
(``body_length`` x ``body_width``) is used by the world's collision check.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from pydantic import model_validator

from aidm._model import StrictModel, param
from aidm.agent import layout as L
from aidm.agent.epistemic import estimator_scaled
from aidm.world.visibility import HiddenPrior, Occluder, eye_point, visible  # noqa: F401  (HiddenPrior re-exported)

ABSENT_BEHIND = 1000.0
"""m: an absent particle is placed this far behind the ego in the planner's conflict terms."""
ABSENT_SHIFT = 1000.0
"""m: the x shift of the predicted observation "nobody there" of a visible absent particle."""
STANDING = 1e-6
"""m/s: a particle slower than this is waiting (has not stepped out)."""


class HiddenModel(StrictModel):
    """The static part of the driver's hidden-road-user machinery: the occluders it knows and
    its prior of the road user (hashable: part of the driver's compile key)."""

    occluders: tuple[Occluder, ...] = ()
    prior: HiddenPrior

    @model_validator(mode="after")
    def _check(self) -> "HiddenModel":
        if not self.occluders:
            raise ValueError("hidden: needs at least one occluder (nothing can be hidden without one)")
        return self

    def boxes(self) -> np.ndarray:
        return np.array([o.as_array() for o in self.occluders], dtype=float).reshape(-1, 4)


def initial(model: HiddenModel, ego5, key, n: int):
    """((N, 12) particles, (N,) presence) of the first belief (module doc)."""
    pr = model.prior
    r = pr.region
    u = jax.random.uniform(key, (n, 2))
    x = r.x_min + u[:, 0] * (r.x_max - r.x_min)
    y = r.y_min + u[:, 1] * (r.y_max - r.y_min)
    zero = jnp.zeros(n)
    ped = jnp.stack([x, y, jnp.full(n, pr.heading), zero, zero, zero, zero], axis=1)
    parts = jnp.concatenate([jnp.broadcast_to(ego5, (n, 5)), ped], axis=1)
    presence = (jnp.arange(n) < round(pr.presence_prior * n)).astype(jnp.float64)
    return parts, presence


def advance(model: HiddenModel, ped, key, dt: float):
    """One walking-model step of (N, 7) road-user states (module doc)."""
    pr = model.prior
    k_go, k_v = jax.random.split(key)
    n = ped.shape[0]
    waiting = ped[:, 4] < STANDING
    go = jax.random.uniform(k_go, (n,)) < 1.0 - jnp.exp(-pr.step_out_rate * dt)
    v_new = jnp.maximum(pr.walking_speed + pr.walking_speed_sd * jax.random.normal(k_v, (n,)), pr.min_walking_speed)
    v = jnp.where(waiting, jnp.where(go, v_new, 0.0), ped[:, 4])
    th = ped[:, 2]
    x = ped[:, 0] + v * jnp.cos(th) * dt
    y = ped[:, 1] + v * jnp.sin(th) * dt
    return ped.at[:, 0].set(x).at[:, 1].set(y).at[:, 4].set(v)


def predict(model: HiddenModel, ped, key, horizon: int, dt: float):
    """(H, N, 7) predicted road-user states at t+1 .. t+H."""
    def body(p, k):
        nxt = advance(model, p, k, dt)
        return nxt, nxt

    _, out = jax.lax.scan(body, ped, jax.random.split(key, horizon))
    return out


def update(model: HiddenModel, particles, presence, obs, ego_next, key, dt: float, rebuild):
    """The belief update of the module doc.

    particles (N, 12), presence (N,), obs (12,) the observation (ego part finite; road-user
    part NaN when nothing is seen), ego_next (N, 5) the particles' advanced ego states,
    ``rebuild(obs, key) -> (N, 12)`` the first-look builder. Returns (particles, presence).
    """
    pr = model.prior
    k_adv, k_pick, k_new = jax.random.split(key, 3)
    n = particles.shape[0]
    ped = advance(model, particles[:, L.OV], k_adv, dt)
    prior = jnp.concatenate([ego_next, ped], axis=1)
    seen = jnp.all(jnp.isfinite(obs[L.OV]))
    ex, ey = eye_point(obs[L.EGO_X], obs[L.EGO_Y], obs[L.EGO_TH], pr.eye_forward, pr.eye_left, jnp)
    vis = visible(ex, ey, ped[:, 0], ped[:, 1], model.boxes(), jnp)
    keep = (presence < 0.5) | ~vis
    idx = jax.random.categorical(k_pick, jnp.where(keep, 0.0, -jnp.inf), shape=(n,))
    unseen = prior[idx]
    unseen_presence = jnp.where(jnp.any(keep), presence[idx], 0.0)
    fresh = rebuild(jnp.where(jnp.isfinite(obs), obs, 0.0), k_new)
    return jnp.where(seen, fresh, unseen), jnp.where(seen, jnp.ones(n), unseen_presence)


def planning_observation(ped_scored, presence, noise, ego_x):
    """(H, N, 7) the predicted observations the conflict terms read: ``ped_scored`` plus the
    shared noise draws, absent particles moved ``ABSENT_BEHIND`` m behind the ego."""
    obs = ped_scored + noise
    return obs.at[..., 0].set(jnp.where(presence[None, :] > 0.5, obs[..., 0], ego_x - ABSENT_BEHIND))


def epistemic(model: HiddenModel, ped_pred, presence, z, sd, ego_states):
    """(M,) the hidden road user's information gain [nats] summed over the steps, per policy.

    ped_pred (T, N, 7) predicted states; presence (N,); z (T, N, 7) standard-normal draws
    shared by every policy (common random numbers); sd (7,) the planning sds of the road
    user's channels; ego_states (M, T, 5) the policies' roll-outs at the same times.
    """
    pr = model.prior
    ne = min(pr.epistemic_particles, ped_pred.shape[1])
    ped, pres, z = ped_pred[:, :ne], presence[:ne], z[:, :ne]
    ex, ey = eye_point(ego_states[..., 0], ego_states[..., 1], ego_states[..., 2], pr.eye_forward, pr.eye_left, jnp)
    vis = visible(ex[..., None], ey[..., None], ped[None, ..., 0], ped[None, ..., 1], model.boxes(), jnp)  # (M, T, ne)
    absent_seen = vis & (pres[None, None, :] < 0.5)
    mean = jnp.broadcast_to(ped, vis.shape + (7,))
    mean = mean.at[..., 0].add(jnp.where(absent_seen, ABSENT_SHIFT, 0.0))
    factor = jnp.where(vis, 1.0, pr.occluded_noise_factor)  # (M, T, ne): the sd is sd x factor
    return estimator_scaled(mean, mean + z * sd * factor[..., None], sd, factor).sum(axis=-1)
