"""The driver as an actor: ``init(observation, key) -> DriverState`` and
``step(state, observation, key) -> (action, DriverState, StepInfo)``.

The driver sees only observations (the 12-vector of ``aidm.agent.layout``) and what the
scenario hands it: the road and the other vehicle's norms. Per step (docs/model.md §6.3):
1. belief update with the action executed at t-1 (skipped at t = 0, where the belief is built
   from the first observation);
2. one prediction set for the horizon (tournament, noise x ``noise_pred_fac``) and one sampled
   planning-layout observation per particle and step, shared by every policy evaluated this
   step (common random numbers); the policy-independent epistemic value;
3. extension: shift the plan, CEM (K = 10) over the new last action (its first distribution:
   ``planner.extension_sampling``);
4. surprise of the extended plan -> evidence; if E >= 1 (or without accumulation): full
   re-plan (K = 20) and E := 0;
5. the first action of the resulting (already pedal-projected) plan is returned.
Steps 1–4 (up to the decision) are one compiled call; the re-plan is a second one.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from aidm.agent import accumulator
from aidm.agent import layout as L
from aidm.agent.belief import initial_particles, make_update
from aidm.agent.bundle import numeric, static_key
from aidm.agent.epistemic import epistemic_per_step
from aidm.agent.norms import make_normative_probability
from aidm.agent.params import DriverParams
from aidm.agent.pedals import pedal_step, project
from aidm.agent.perception import planning_sds
from aidm.agent.planner import make_cem
from aidm.agent.prediction import make_predict, make_transition
from aidm.agent.preferences import COMPONENTS, ego_rollout, make_pragmatic, shared_terms
from aidm.fastmath import REFERENCE_PATHS
from aidm.world.norms import split_norms


class DriverState(NamedTuple):
    """Internal state of the driver (all JAX arrays)."""

    t: jnp.ndarray  # () int, step index
    particles: jnp.ndarray  # (N, 12) belief particles
    policy: jnp.ndarray  # (H, 2) plan whose first action was applied last
    applied_accel: jnp.ndarray  # () acceleration applied over the last step [m/s^2]
    neutral_count: jnp.ndarray  # () consecutive steps held at a_neutral
    evidence: jnp.ndarray  # () accumulated evidence E
    desired_speed: jnp.ndarray  # () mu_v [m/s]
    prev_action: jnp.ndarray  # (2,) action applied over the last step


class StepInfo(NamedTuple):
    """What the driver believed and why it acted, for one step (NumPy arrays)."""

    surprise: float
    evidence: float  # after accumulation, before any reset
    replanned: bool
    components_reference: np.ndarray  # (8,) extended reference plan
    components_executed: np.ndarray  # (8,) plan actually followed
    belief_mean: np.ndarray  # (12,)
    belief_sd: np.ndarray  # (12,)
    predicted_ov_xy: np.ndarray  # (H, N, 2) predicted OV centre positions
    planned_ego: np.ndarray  # (H, 5) planned ego states
    policy: np.ndarray  # (H, 2)
    particles: np.ndarray  # (N, 12) belief particles after the update


_CACHE: dict = {}


def _n_elite(params: DriverParams) -> int:
    return max(1, int(round(params.planner.elite_fraction * params.planner.n_policies)))


def _compiled(params: DriverParams, road, norms, dt: float):
    """Compiled step functions, cached per static configuration (floats are traced arguments,
    so runs that differ only in float parameters share one compilation)."""
    key = (static_key(params, exclude=accumulator.HOST_SIDE_SECTIONS), _n_elite(params), road, norms, dt)
    if key not in _CACHE:
        _CACHE[key] = _build(params, road, norms, dt)
    return _CACHE[key]


class ModelParts(NamedTuple):
    """The driver's uncompiled building blocks for one static configuration (shared by the
    driver's compiled stages and ``aidm.agent.profiling``)."""

    transition: object  # make_transition(...)
    predict: object  # make_predict(...)
    update: object  # make_update(...)
    pragmatic: object  # make_pragmatic(...)


def model_parts(params: DriverParams, road, norms, dt: float) -> ModelParts:
    pp, pr, pe, be = params.prediction, params.preferences, params.perception, params.belief
    p_n = make_normative_probability(norms)
    path, motion = split_norms(norms)
    transition = make_transition(p_n, pp.n_norm, pp.norm_horizon, dt, pp.norm_projection, pp.norm_projection_speed,
                                 p_path=make_normative_probability(path) if path else None,
                                 p_motion=make_normative_probability(motion) if motion else None)
    return ModelParts(
        transition=transition,
        predict=make_predict(transition, pp.horizon),
        update=make_update(transition, dt, be.n_particles, pe.looming, be.bandwidth_rule, pe.subthreshold_ddphi_mode,
                           pe.subthreshold_ddphi_sd_space),
        pragmatic=make_pragmatic(
            dt, road, pr.inverse_tau_one_sided, pr.effort_total_acceleration, pr.lane_change_bookkeeping,
            pr.heading_penalty, pr.collision_running_min, pr.severity_form, pr.aborted_min_steps, pr.linger_free_steps,
            pr.collision_geometry, pr.collision_gate, pr.safety_after_collision, pr.off_road_adds_lane_cost,
            pr.horizon_states, pr.linger_growth, pr.edge_lane_cost,
        ),
    )


def _build(params: DriverParams, road, norms, dt: float):
    pl = params.planner
    n, horizon = params.belief.n_particles, params.prediction.horizon
    _, predict, update, pragmatic = model_parts(params, road, norms, dt)
    n_elite = _n_elite(params)
    cem_extend = make_cem(pl.n_policies, n_elite, pl.iterations_extend, pl.elite_statistics)
    cem_replan = make_cem(pl.n_policies, n_elite, pl.iterations_replan, pl.elite_statistics)
    pedals_on, hold = pl.pedals.enabled, pl.pedals.hold_steps
    before = params.preferences.horizon_states == "before-action"
    ext_sampling = pl.extension_sampling

    def efe(num, ctx, comps):
        """EFE (M,) and the 8 components (M, 8) from the 7 pragmatic sums (M, 7)."""
        ep = num.planner.epistemic_weight * ctx["epistemic"]
        g = -comps.sum(axis=-1) - ep
        return g, jnp.concatenate([comps, jnp.broadcast_to(ep, comps.shape[:1] + (1,))], axis=-1)

    def init_sd(num, steps):
        return jnp.broadcast_to(jnp.stack([num.planner.a_sd_init, num.planner.w_sd_init]), (steps, 2))

    # Three compiled stages called in sequence from the host: XLA's compile time grows faster
    # than linearly with module size (one fused module took ~4x the sum of its parts), and the
    # extra dispatches cost microseconds against a step of tens of milliseconds.
    @jax.jit
    def believe(num, st, obs, key):
        updated, diag = update(num, st.particles, obs, st.prev_action, key)
        particles = jnp.where(st.t == 0, st.particles, updated)
        return particles, diag["ess"]

    @jax.jit
    def foresee(num, st, particles, key):
        k_pred, k_ov, k_ego = jax.random.split(key, 3)
        ego0 = particles[:, L.EGO].mean(axis=0)
        ov_pred = predict(num, particles[:, L.OV], k_pred)  # (H, N, 7): t+1 .. t+H
        # the OV at the times of the scored ego states (preferences.horizon_states)
        ov_scored = jnp.concatenate([particles[None, :, L.OV], ov_pred[:-1]], axis=0) if before else ov_pred
        sd = planning_sds(num)
        ov_obs = ov_scored + jax.random.normal(k_ov, ov_pred.shape) * sd[L.OV]
        ego_noise = jax.random.normal(k_ego, (horizon, n, 5)) * sd[L.EGO]
        epistemic = epistemic_per_step(ov_scored, ov_obs, sd[L.OV], ego_noise, sd[L.EGO]).sum()
        ctx = {"ego0": ego0, "ego_noise": ego_noise, "ov_obs": ov_obs, "desired_speed": st.desired_speed, "epistemic": epistemic,
               "shared": shared_terms(ov_obs, ego_noise)}
        summary = {"belief_mean": particles.mean(axis=0), "belief_sd": particles.std(axis=0), "predicted_ov_xy": ov_pred[..., :2]}
        return ctx, summary

    @jax.jit
    def extend(num, st, ctx, key):
        # Extension: the previous plan without its executed first action is already
        # pedal-feasible from the applied acceleration; score it once, then only the new last
        # action of each candidate (equal to scoring the whole policies, tested).
        prefix = st.policy[1:]
        _, (a_end, count_end) = project(num, pedals_on, hold, prefix[:, 0], st.applied_accel, st.neutral_count)
        prefix_out = pragmatic.prefix(num, ctx, prefix)

        prev_last = st.policy[-1:]  # (1, 2) the previous plan's last action

        def evaluate_last(raw):
            a, _ = project(num, pedals_on, hold, raw[..., 0], a_end, count_end)
            w = jnp.broadcast_to(prev_last[..., 1], raw[..., 1].shape) if ext_sampling == "acceleration-only" else raw[..., 1]
            dec = jnp.stack([a, w], axis=-1)
            if REFERENCE_PATHS:  # score the whole policies (what the prefix shortcut equals)
                full = jnp.concatenate([jnp.broadcast_to(prefix, (dec.shape[0],) + prefix.shape), dec], axis=1)
                g, comps = efe(num, ctx, pragmatic(num, ctx, full))
            else:
                g, comps = efe(num, ctx, pragmatic.last_step(num, ctx, prefix_out, dec[:, 0, :]))
            return g, comps, dec

        mean0 = prev_last if ext_sampling == "around-previous" else jnp.zeros((1, 2))
        last, _, comp = cem_extend(num, key, evaluate_last, mean0, init_sd(num, 1))
        pol = jnp.concatenate([prefix, last], axis=0)
        return pol, comp, ego_rollout(num, dt, ctx["ego0"], pol[None])[0]

    def prepare(num, st, obs, key):
        k_upd, k_pred, k_ext = jax.random.split(key, 3)
        particles, ess = believe(num, st, obs, k_upd)
        ctx, summary = foresee(num, st, particles, k_pred)
        pol, comp, planned = extend(num, st, ctx, k_ext)
        summary = {**summary, "planned_ego": planned, "ess": ess}
        return particles, ctx, pol, comp, summary

    @jax.jit
    def replan(num, st, ctx, key):
        def evaluate(raw):
            a, _ = project(num, pedals_on, hold, raw[..., 0], st.applied_accel, st.neutral_count)
            dec = jnp.stack([a, raw[..., 1]], axis=-1)
            g, comps = efe(num, ctx, pragmatic(num, ctx, dec))
            return g, comps, dec

        pol, _, comp = cem_replan(num, key, evaluate, jnp.zeros((horizon, 2)), init_sd(num, horizon))
        return pol, comp, ego_rollout(num, dt, ctx["ego0"], pol[None])[0]

    @jax.jit
    def initial(num, obs, key):
        return initial_particles(num, obs, key, n)

    @jax.jit
    def next_count(num, a_prev, count, a):
        return pedal_step(num, pl.pedals.hold_steps, a_prev, count, a)[1]

    return prepare, replan, initial, next_count


class Driver:
    """Active-inference driver for one road and one set of OV norms."""

    def __init__(self, params: DriverParams, road, norms, dt: float = 0.2):
        self.params = params
        self.road = road
        self.norms = tuple(norms)
        self.dt = float(dt)
        self.num = numeric(params)
        self._prepare, self._replan, self._initial, self._next_count = _compiled(params, road, self.norms, self.dt)
        self._rate_log10 = params.accumulator.log10_rate
        self.components = COMPONENTS

    def init(self, observation, key) -> DriverState:
        obs = jnp.asarray(observation, dtype=jnp.float64)
        p = self.params
        return DriverState(
            t=jnp.asarray(0, dtype=jnp.int64),
            particles=self._initial(self.num, obs, key),
            policy=jnp.zeros((p.prediction.horizon, 2)),
            applied_accel=jnp.asarray(0.0, dtype=jnp.float64),
            neutral_count=jnp.asarray(0, dtype=jnp.int64),
            evidence=jnp.asarray(0.0, dtype=jnp.float64),
            desired_speed=jnp.asarray(float(obs[L.EGO_V]) + p.preferences.speed_offset),
            prev_action=jnp.zeros(2),
        )

    def step(self, state: DriverState, observation, key):
        obs = jnp.asarray(observation, dtype=jnp.float64)
        k_prep, k_replan = jax.random.split(key)
        particles, ctx, pol, comp_ref, summary = self._prepare(self.num, state, obs, k_prep)
        comp_ref = np.asarray(comp_ref)
        eps = accumulator.surprise(comp_ref)
        acc = self.params.accumulator
        evidence = accumulator.accumulate(float(state.evidence), eps, self._rate_log10)
        replanned = accumulator.must_replan(evidence, acc.threshold, acc.enabled)
        planned_ego = summary["planned_ego"]
        comp_exec = comp_ref
        if replanned:
            pol, comp_exec, planned_ego = self._replan(self.num, state, ctx, k_replan)
            comp_exec = np.asarray(comp_exec)
        action = pol[0]
        count = self._next_count(self.num, state.applied_accel, state.neutral_count, action[0])
        new_state = DriverState(
            t=state.t + 1,
            particles=particles,
            policy=pol,
            applied_accel=action[0],
            neutral_count=count,
            evidence=jnp.asarray(0.0 if replanned else evidence, dtype=jnp.float64),
            desired_speed=state.desired_speed,
            prev_action=action,
        )
        info = StepInfo(
            surprise=eps,
            evidence=evidence,
            replanned=replanned,
            components_reference=comp_ref,
            components_executed=comp_exec,
            belief_mean=np.asarray(summary["belief_mean"]),
            belief_sd=np.asarray(summary["belief_sd"]),
            predicted_ov_xy=np.asarray(summary["predicted_ov_xy"]),
            planned_ego=np.asarray(planned_ego),
            policy=np.asarray(pol),
            particles=np.asarray(particles),
        )
        return np.asarray(action), new_state, info
