"""The driver as an actor: ``init(observation, key) -> DriverState`` and
``step(state, observation, key) -> (action, DriverState, StepInfo)``.

The driver sees only observations (the 12-vector of ``aidm.agent.layout``, or one per
other-vehicle slot, (K, 12)) and what the scenario hands it: the road and the other vehicles'
norms. K (``n_others``) is static per compiled driver; every slot has its own belief filter,
looming perception and prediction tournament, and the slots' conflict terms are combined in the
one shared EFE (docs/model.md §7). Per step (docs/model.md §6.3):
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

Diagnostic, off by default (``Driver.attribution``): which other vehicle carries the surprise.
The surprise stays one scalar per step; with ``attribution`` set, each step also reports
``StepInfo.conflict_by_slot`` (K,) [nats]: minus the collision-and-safety component of the
extended reference plan (the plan whose surprise decides the re-plan) scored with only slot k
active, on the step's own observation draws. The vehicle-dependent part of the surprise is that
component (the other six are ego-only); with the ``min`` combination the combined part lies
between the largest slot's value and the slots' sum. It is a third compiled call (K scorings of
one policy), made only when asked for, so the default step costs nothing more.

With ``hidden`` (an ``aidm.agent.hidden.HiddenModel``: static occluders and a road user that may
be hidden behind them) the driver also keeps that road user's belief (particles with a presence
flag, ``DriverState.hidden`` / ``presence``), scores it as one more conflict slot, and adds its
policy-dependent epistemic value to each policy's EFE (docs/model.md §4.12). Without it the
compiled program is the one it was (no extra inputs, keys or terms).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from aidm.agent import accumulator
from aidm.agent import hidden as hid
from aidm.agent import layout as L
from aidm.agent.belief import initial_particles, make_update
from aidm.agent.bundle import numeric, static_key
from aidm.agent.epistemic import epistemic_per_step
from aidm.agent.norms import make_normative_probability
from aidm.agent.params import DriverParams
from aidm.agent.layout import MAX_OTHERS
from aidm.agent.pedals import pedal_step, project
from aidm.agent.perception import planning_sds
from aidm.agent.planner import make_cem
from aidm.agent.prediction import make_predict, make_transition
from aidm.agent.preferences import COMPONENTS, ego_rollout, make_pragmatic, shared_terms
from aidm.fastmath import REFERENCE_PATHS
from aidm.world.norms import split_norms
from aidm.world.vehicle import bicycle_step


class DriverState(NamedTuple):
    """Internal state of the driver (all JAX arrays)."""

    t: jnp.ndarray  # () int, step index
    particles: jnp.ndarray  # (N, 12) belief particles; (K, N, 12) with K > 1 other-vehicle slots
    policy: jnp.ndarray  # (H, 2) plan whose first action was applied last
    applied_accel: jnp.ndarray  # () acceleration applied over the last step [m/s^2]
    neutral_count: jnp.ndarray  # () consecutive steps held at a_neutral
    evidence: jnp.ndarray  # () accumulated evidence E
    desired_speed: jnp.ndarray  # () mu_v [m/s]
    prev_action: jnp.ndarray  # (2,) action applied over the last step
    active: jnp.ndarray  # (K,) bool, the slots that held a vehicle at the last step
    hidden: jnp.ndarray | None = None  # (N, 12) belief particles of a possibly hidden road user (aidm.agent.hidden)
    presence: jnp.ndarray | None = None  # (N,) their presence flags (1 present, 0 absent)


class StepInfo(NamedTuple):
    """What the driver believed and why it acted, for one step (NumPy arrays)."""

    surprise: float
    evidence: float  # after accumulation, before any reset
    replanned: bool
    components_reference: np.ndarray  # (8,) extended reference plan
    components_executed: np.ndarray  # (8,) plan actually followed
    belief_mean: np.ndarray  # (12,) of slot 0 (the one other vehicle when K = 1)
    belief_sd: np.ndarray  # (12,) of slot 0
    predicted_ov_xy: np.ndarray  # (H, N, 2) predicted centre positions of slot 0's vehicle
    planned_ego: np.ndarray  # (H, 5) planned ego states
    policy: np.ndarray  # (H, 2)
    particles: np.ndarray  # (N, 12) slot 0's belief particles after the update
    belief_mean_all: np.ndarray | None = None  # (K, 12) every slot's
    belief_sd_all: np.ndarray | None = None  # (K, 12)
    predicted_xy_all: np.ndarray | None = None  # (K, H, N, 2)
    particles_all: np.ndarray | None = None  # (K, N, 12)
    active: np.ndarray | None = None  # (K,) bool, the slots that held a vehicle this step
    conflict_by_slot: np.ndarray | None = None  # (K,) [nats] with Driver.attribution (module doc), else None
    hidden_presence: float | None = None  # share of the hidden road user's particles marked present (aidm.agent.hidden)


_CACHE: dict = {}


def _n_elite(params: DriverParams) -> int:
    return max(1, int(round(params.planner.elite_fraction * params.planner.n_policies)))


def _compiled(params: DriverParams, road, slot_norms: tuple, dt: float, hidden=None):
    """Compiled step functions, cached per static configuration (floats are traced arguments,
    so runs that differ only in float parameters share one compilation). ``slot_norms``: one
    norm tuple per other-vehicle slot; ``hidden``: an ``aidm.agent.hidden.HiddenModel`` or None."""
    key = (static_key(params, exclude=accumulator.HOST_SIDE_SECTIONS), _n_elite(params), road, slot_norms, dt)
    if hidden is not None:  # the key of a driver without one stays what it was
        key = key + (hidden,)
    if key not in _CACHE:
        _CACHE[key] = _build(params, road, slot_norms, dt, hidden)
    return _CACHE[key]


def slot_norms_of(norms, n_others: int) -> tuple:
    """One norm tuple per slot: ``norms`` is one vehicle's norms (every slot expects them) or,
    with ``n_others`` > 1, a sequence of ``n_others`` norm sequences (slot k expects the k-th)."""
    if isinstance(n_others, bool) or not isinstance(n_others, int) or not 1 <= n_others <= MAX_OTHERS:
        raise ValueError(f"n_others must be an integer in 1..{MAX_OTHERS}, got {n_others!r}")
    norms = tuple(norms)
    if n_others > 1 and len(norms) == n_others and all(isinstance(x, (tuple, list)) for x in norms):
        return tuple(tuple(x) for x in norms)
    if any(isinstance(x, (tuple, list)) for x in norms):
        raise ValueError(f"per-slot norms need one norm sequence per slot ({n_others}), got {len(norms)}")
    return (norms,) * n_others


HIDDEN_KEY = 2_000_003
"""fold_in index of the keys of the hidden road user's belief update and prediction."""
PLACEHOLDER_BEHIND = 1000.0
"""m: an empty slot's observation row is replaced by a vehicle this far behind the ego."""
ENTER_KEY = 1_000_003
"""fold_in index of the key that builds the belief of a vehicle entering an empty slot."""


def slot_key(key, k: int):
    """The key of slot k from a stage's key: the key itself for slot 0 (so one slot draws the
    one-vehicle driver's numbers), ``fold_in(key, k)`` for the others."""
    return key if k == 0 else jax.random.fold_in(key, k)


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
            pr.collision_geometry, pr.others_conflict_combination, pr.others_safety_combination,
            pr.collision_gate, pr.safety_after_collision, pr.off_road_adds_lane_cost,
            pr.horizon_states, pr.linger_growth, pr.edge_lane_cost,
        ),
    )


def _build(params: DriverParams, road, slot_norms: tuple, dt: float, hidden=None):
    """The compiled stages for K = len(slot_norms) other-vehicle slots. Per-slot work is a
    Python loop over the slots (K is small and static, and each slot may expect other norms,
    so its tournament is another function); with K = 1 the traced program is the one-vehicle
    driver's exactly (no masks, no combinations, the same keys)."""
    pl = params.planner
    n, horizon = params.belief.n_particles, params.prediction.horizon
    n_slots = len(slot_norms)
    parts = [model_parts(params, road, nm, dt) for nm in slot_norms]
    pragmatic = parts[0].pragmatic  # the road's preferences: the same for every slot
    n_elite = _n_elite(params)
    cem_extend = make_cem(pl.n_policies, n_elite, pl.iterations_extend, pl.elite_statistics)
    cem_replan = make_cem(pl.n_policies, n_elite, pl.iterations_replan, pl.elite_statistics)
    pedals_on, hold = pl.pedals.enabled, pl.pedals.hold_steps
    before = params.preferences.horizon_states == "before-action"
    ext_sampling = pl.extension_sampling

    def efe(num, ctx, comps, ep_policy=None):
        """EFE (M,) and the 8 components (M, 8) from the 7 pragmatic sums (M, 7); ``ep_policy``
        (M,): the policy-dependent epistemic value of a hidden road user (None without one)."""
        ep = ctx["epistemic"] if ep_policy is None else ctx["epistemic"] + ep_policy
        ep = num.planner.epistemic_weight * ep
        g = -comps.sum(axis=-1) - ep
        return g, jnp.concatenate([comps, jnp.broadcast_to(ep, comps.shape[:1])[:, None]], axis=-1)

    def hidden_ep(num, ctx, ego_states, steps):
        """(M,) the hidden road user's epistemic value of roll-outs ego_states (M, T, 5) at the
        prediction steps ``steps`` (a slice of 0..H-1); None without a hidden road user."""
        if hidden is None:
            return None
        h = ctx["hidden"]
        return hid.epistemic(hidden, h["pred"][steps], h["presence"], h["z"][steps], planning_sds(num)[L.OV], ego_states)

    def init_sd(num, steps):
        return jnp.broadcast_to(jnp.stack([num.planner.a_sd_init, num.planner.w_sd_init]), (steps, 2))

    def slot_of(a, k):
        """Slot k's part of a per-slot array: the array itself with one slot, else a[k] (the
        one-slot driver's arrays have no slot axis: its program is the one-vehicle program)."""
        return a if n_slots == 1 else a[k]

    def stacked(xs):
        return xs[0] if n_slots == 1 else jnp.stack(xs)

    # Three compiled stages called in sequence from the host: XLA's compile time grows faster
    # than linearly with module size (one fused module took ~4x the sum of its parts), and the
    # extra dispatches cost microseconds against a step of tens of milliseconds.
    @jax.jit
    def believe_hidden(num, st, obs_hidden, key):
        """The hidden road user's belief update (``aidm.agent.hidden.update``); kept at t = 0."""
        vp = num.vehicle
        ego_next, _ = bicycle_step(st.hidden[:, L.EGO], st.prev_action, dt, vp.lf, vp.lr, vp.a_max, vp.w_max, vp.delta_max,
                                   vp.v_max)
        parts_h, pres = hid.update(hidden, st.hidden, st.presence, obs_hidden, ego_next, key, dt,
                                   lambda o, k: initial_particles(num, o, k, n))
        return jnp.where(st.t == 0, st.hidden, parts_h), jnp.where(st.t == 0, st.presence, pres)

    @jax.jit
    def believe(num, st, obs, key, fresh=None):
        """Every slot's belief update; ``fresh`` (K,) bool: slots whose belief was just built
        from this observation (a vehicle that entered a padded slot), left as they are."""
        out, ess = [], []
        for k in range(n_slots):
            prior = slot_of(st.particles, k)
            updated, diag = parts[k].update(num, prior, slot_of(obs, k), st.prev_action, slot_key(key, k))
            keep = st.t == 0 if fresh is None else (st.t == 0) | fresh[k]
            out.append(jnp.where(keep, prior, updated))
            ess.append(diag["ess"])
        return stacked(out), stacked(ess)

    @jax.jit
    def foresee(num, st, particles, key, active=None, hidden_belief=None):
        k_pred, k_ov, k_ego = jax.random.split(key, 3)
        ego0 = slot_of(particles, 0)[:, L.EGO].mean(axis=0)  # the ego part is the same in every slot
        sd = planning_sds(num)
        # per slot (H, N, 7): t+1 .. t+H
        ov_pred = tuple(parts[k].predict(num, slot_of(particles, k)[:, L.OV], slot_key(k_pred, k)) for k in range(n_slots))
        # each slot's vehicle at the times of the scored ego states (preferences.horizon_states)
        if before:
            ov_scored = tuple(jnp.concatenate([slot_of(particles, k)[None, :, L.OV], p[:-1]], axis=0) for k, p in enumerate(ov_pred))
        else:
            ov_scored = ov_pred
        ov_obs = tuple(p + jax.random.normal(slot_key(k_ov, k), p.shape) * sd[L.OV] for k, p in enumerate(ov_scored))
        ego_noise = jax.random.normal(k_ego, (horizon, n, 5)) * sd[L.EGO]
        epistemic = epistemic_per_step(ov_scored, ov_obs, sd[L.OV], ego_noise, sd[L.EGO], active).sum()
        ctx = {"ego0": ego0, "ego_noise": ego_noise, "ov_obs": ov_obs, "desired_speed": st.desired_speed, "epistemic": epistemic,
               "shared": tuple(shared_terms(o, ego_noise) for o in ov_obs)}
        if active is not None:
            ctx["active"] = active
        if hidden is not None:
            # the hidden road user: one more conflict slot, and its policy-dependent epistemic
            # inputs (its own keys, folded from this stage's: the other slots' draws unchanged)
            parts_h, pres = hidden_belief
            k_hp, k_hz = jax.random.split(jax.random.fold_in(key, HIDDEN_KEY))
            pred_h = hid.predict(hidden, parts_h[:, L.OV], k_hp, horizon, dt)
            scored_h = jnp.concatenate([parts_h[None, :, L.OV], pred_h[:-1]], axis=0) if before else pred_h
            z = jax.random.normal(k_hz, pred_h.shape)
            obs_h = hid.planning_observation(scored_h, pres, z * sd[L.OV], ego0[0])
            ctx["ov_obs"] = ov_obs + (obs_h,)
            ctx["shared"] = ctx["shared"] + (shared_terms(obs_h, ego_noise),)
            ctx["active"] = jnp.concatenate([jnp.ones(n_slots, bool) if active is None else active, jnp.ones(1, bool)])
            ctx["hidden"] = {"pred": pred_h, "presence": pres, "z": z}
        summary = {"belief_mean": particles.mean(axis=-2), "belief_sd": particles.std(axis=-2),
                   "predicted_ov_xy": stacked([p[..., :2] for p in ov_pred])}
        return ctx, summary

    @jax.jit
    def extend(num, st, ctx, key):
        # Extension: the previous plan without its executed first action is already
        # pedal-feasible from the applied acceleration; score it once, then only the new last
        # action of each candidate (equal to scoring the whole policies, tested).
        prefix = st.policy[1:]
        _, (a_end, count_end) = project(num, pedals_on, hold, prefix[:, 0], st.applied_accel, st.neutral_count)
        prefix_out = pragmatic.prefix(num, ctx, prefix)
        # the hidden road user's epistemic value of the shared prefix (steps 0 .. H-2), once
        ep_prefix = hidden_ep(num, ctx, ego_rollout(num, dt, ctx["ego0"], prefix[None]), slice(0, horizon - 1))

        prev_last = st.policy[-1:]  # (1, 2) the previous plan's last action

        def evaluate_last(raw):
            a, _ = project(num, pedals_on, hold, raw[..., 0], a_end, count_end)
            w = jnp.broadcast_to(prev_last[..., 1], raw[..., 1].shape) if ext_sampling == "acceleration-only" else raw[..., 1]
            dec = jnp.stack([a, w], axis=-1)
            if REFERENCE_PATHS:  # score the whole policies (what the prefix shortcut equals)
                full = jnp.concatenate([jnp.broadcast_to(prefix, (dec.shape[0],) + prefix.shape), dec], axis=1)
                ep_h = hidden_ep(num, ctx, ego_rollout(num, dt, ctx["ego0"], full), slice(0, horizon))
                g, comps = efe(num, ctx, pragmatic(num, ctx, full), ep_h)
            else:
                ep_h = None
                if hidden is not None:
                    ego_last = ego_rollout(num, dt, prefix_out[2], dec)  # (M, 1, 5) after the last action
                    ep_h = ep_prefix + hidden_ep(num, ctx, ego_last, slice(horizon - 1, horizon))
                g, comps = efe(num, ctx, pragmatic.last_step(num, ctx, prefix_out, dec[:, 0, :]), ep_h)
            return g, comps, dec

        mean0 = prev_last if ext_sampling == "around-previous" else jnp.zeros((1, 2))
        last, _, comp = cem_extend(num, key, evaluate_last, mean0, init_sd(num, 1))
        pol = jnp.concatenate([prefix, last], axis=0)
        return pol, comp, ego_rollout(num, dt, ctx["ego0"], pol[None])[0]

    def prepare(num, st, obs, key, active=None, fresh=None, obs_hidden=None):
        k_upd, k_pred, k_ext = jax.random.split(key, 3)
        particles, ess = believe(num, st, obs, k_upd, fresh)
        hidden_belief = None
        if hidden is not None:
            hidden_belief = believe_hidden(num, st, obs_hidden, jax.random.fold_in(k_upd, HIDDEN_KEY))
        ctx, summary = foresee(num, st, particles, k_pred, active, hidden_belief)
        pol, comp, planned = extend(num, st, ctx, k_ext)
        summary = {**summary, "planned_ego": planned, "ess": ess}
        if hidden is not None:
            summary["hidden"] = hidden_belief
        return particles, ctx, pol, comp, summary

    @jax.jit
    def replan(num, st, ctx, key):
        def evaluate(raw):
            a, _ = project(num, pedals_on, hold, raw[..., 0], st.applied_accel, st.neutral_count)
            dec = jnp.stack([a, raw[..., 1]], axis=-1)
            ep_h = hidden_ep(num, ctx, ego_rollout(num, dt, ctx["ego0"], dec), slice(0, horizon)) if hidden is not None else None
            g, comps = efe(num, ctx, pragmatic(num, ctx, dec), ep_h)
            return g, comps, dec

        pol, _, comp = cem_replan(num, key, evaluate, jnp.zeros((horizon, 2)), init_sd(num, horizon))
        return pol, comp, ego_rollout(num, dt, ctx["ego0"], pol[None])[0]

    @jax.jit
    def attribute(num, ctx, policy):
        """(K,) minus the collision-and-safety component of ``policy`` (H, 2) scored with only
        slot k active (padded slots stay inactive): slot k's share of the surprise."""
        i_cs = COMPONENTS.index("collision_safety")
        out = []
        for k in range(n_slots):
            one = jnp.arange(n_slots) == k
            active = one if "active" not in ctx else one & ctx["active"]
            out.append(-pragmatic(num, {**ctx, "active": active}, policy[None])[0, i_cs])
        return jnp.stack(out)

    @jax.jit
    def initial(num, obs, key):
        return initial_particles(num, obs, key, n)

    if hidden is not None:
        prepare.initial_hidden = jax.jit(lambda obs, key: hid.initial(hidden, obs[L.EGO], key, n))

    @jax.jit
    def next_count(num, a_prev, count, a):
        return pedal_step(num, pl.pedals.hold_steps, a_prev, count, a)[1]

    return prepare, replan, initial, next_count, attribute


class Driver:
    """Active-inference driver for one road and K = ``n_others`` other-vehicle slots.

    ``norms``: the norms every slot's vehicle is expected to follow, or (K > 1) one norm
    sequence per slot. Observations are (12,) with one slot and (K, 12) with K (row k: the
    ego part and slot k's vehicle, layout of ``aidm.agent.layout``); a row whose other-vehicle
    part (columns 5-11) is NaN is an empty slot: it costs nothing (its conflict and epistemic
    terms are masked to 0), and when a vehicle appears in it the slot's belief is built from
    that first look. The driver still sees only observations.

    ``attribution`` (default False; may be set at any time): report ``StepInfo.conflict_by_slot``,
    the per-slot part of the surprise (module doc); a diagnostic that changes no number of the run.
    """

    def __init__(self, params: DriverParams, road, norms, dt: float = 0.2, n_others: int = 1, hidden=None,
                 attribution: bool = False):
        self.params = params
        self.road = road
        self.n_others = n_others
        self.slot_norms = slot_norms_of(norms, n_others)
        self.norms = tuple(norms)
        self.dt = float(dt)
        self.num = numeric(params)
        self.hidden = hidden  # aidm.agent.hidden.HiddenModel or None
        self._prepare, self._replan, self._initial, self._next_count, self._attribute = _compiled(
            params, road, self.slot_norms, self.dt, hidden)
        self.attribution = bool(attribution)
        self._rate_log10 = params.accumulator.log10_rate
        self.components = COMPONENTS

    def _observation(self, observation):
        """(observation as the compiled stages take it, (K,) bool active slots)."""
        obs = np.asarray(observation, dtype=np.float64)
        want = (L.DIM,) if self.n_others == 1 else (self.n_others, L.DIM)
        if obs.shape != want:
            raise ValueError(f"observation must have shape {want} for {self.n_others} other-vehicle slot(s), got {obs.shape}")
        if self.n_others == 1:
            return jnp.asarray(obs), np.ones(1, bool)
        active = ~np.isnan(obs[:, L.OV]).any(axis=1)
        if np.isnan(obs[:, L.EGO]).any():
            raise ValueError("observation: the ego part (columns 0-4) must be finite in every row")
        # an empty slot's row: a placeholder vehicle far behind the ego, outside every
        # conflict term (masked anyway), so its filter runs on finite numbers
        ego = obs[:, L.EGO]
        placeholder = np.stack([ego[:, 0] - PLACEHOLDER_BEHIND, ego[:, 1], ego[:, 2], np.zeros(len(obs)), ego[:, 4],
                                np.zeros(len(obs)), np.zeros(len(obs))], axis=1)
        obs = obs.copy()
        obs[~active, L.OV] = placeholder[~active]
        return jnp.asarray(obs), active

    def init(self, observation, key) -> DriverState:
        obs, active = self._observation(observation)
        p = self.params
        if self.n_others == 1:
            particles = self._initial(self.num, obs, key)
        else:
            particles = jnp.stack([self._initial(self.num, obs[k], slot_key(key, k)) for k in range(self.n_others)])
        return DriverState(
            t=jnp.asarray(0, dtype=jnp.int64),
            particles=particles,
            policy=jnp.zeros((p.prediction.horizon, 2)),
            applied_accel=jnp.asarray(0.0, dtype=jnp.float64),
            neutral_count=jnp.asarray(0, dtype=jnp.int64),
            evidence=jnp.asarray(0.0, dtype=jnp.float64),
            desired_speed=jnp.asarray(float(obs[..., L.EGO_V].reshape(-1)[0]) + p.preferences.speed_offset),
            prev_action=jnp.zeros(2),
            active=jnp.asarray(active),
            **self._hidden_init(obs, key),
        )

    def _hidden_init(self, obs, key) -> dict:
        """The hidden road user's first belief (its prior: nothing of it is seen at t = 0)."""
        if self.hidden is None:
            return {}
        row = obs if self.n_others == 1 else obs[0]
        parts, presence = self._prepare.initial_hidden(row, jax.random.fold_in(key, HIDDEN_KEY))
        return {"hidden": parts, "presence": presence}

    def _hidden_observation(self, observation, hidden_observation):
        """(12,) the hidden road user's observation: the ego part of ``observation`` and its
        7 values, or NaN where it is not seen (``hidden_observation`` None or NaN)."""
        obs = np.asarray(observation, dtype=np.float64)
        row = obs if self.n_others == 1 else obs[0]
        ov = np.full(7, np.nan) if hidden_observation is None else np.asarray(hidden_observation, dtype=np.float64)
        if ov.shape != (7,):
            raise ValueError(f"hidden_observation must have shape (7,), got {ov.shape}")
        return jnp.asarray(np.concatenate([row[L.EGO], ov]))

    def step(self, state: DriverState, observation, key, hidden_observation=None):
        """``hidden_observation``: (7,) the hidden road user's observed state, or None / NaN
        where it is not seen (only with ``hidden``)."""
        obs_hidden = None if self.hidden is None else self._hidden_observation(observation, hidden_observation)
        obs, active_np = self._observation(observation)
        active = fresh = None
        if self.n_others > 1:
            fresh_np = active_np & ~np.asarray(state.active)
            if fresh_np.any():  # a vehicle entered an empty slot: a belief from this first look
                k_enter = jax.random.fold_in(key, ENTER_KEY)
                parts = state.particles
                for k in np.flatnonzero(fresh_np):
                    parts = parts.at[k].set(self._initial(self.num, obs[k], jax.random.fold_in(k_enter, int(k))))
                state = state._replace(particles=parts)
            active, fresh = jnp.asarray(active_np), jnp.asarray(fresh_np)
        k_prep, k_replan = jax.random.split(key)
        particles, ctx, pol, comp_ref, summary = self._prepare(self.num, state, obs, k_prep, active, fresh, obs_hidden)
        comp_ref = np.asarray(comp_ref)
        eps = accumulator.surprise(comp_ref)
        acc = self.params.accumulator
        evidence = accumulator.accumulate(float(state.evidence), eps, self._rate_log10)
        replanned = accumulator.must_replan(evidence, acc.threshold, acc.enabled)
        planned_ego = summary["planned_ego"]
        by_slot = np.asarray(self._attribute(self.num, ctx, pol)) if self.attribution else None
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
            active=state.active if active is None else active,
            hidden=summary["hidden"][0] if self.hidden is not None else None,
            presence=summary["hidden"][1] if self.hidden is not None else None,
        )
        bm, bs = np.asarray(summary["belief_mean"]), np.asarray(summary["belief_sd"])
        pred, parts = np.asarray(summary["predicted_ov_xy"]), np.asarray(particles)
        one = self.n_others == 1
        first = (lambda a: a) if one else (lambda a: a[0])  # noqa: E731
        every = (lambda a: a[None]) if one else (lambda a: a)  # noqa: E731  (a view when K = 1)
        info = StepInfo(
            surprise=eps,
            evidence=evidence,
            replanned=replanned,
            components_reference=comp_ref,
            components_executed=comp_exec,
            belief_mean=first(bm),
            belief_sd=first(bs),
            predicted_ov_xy=first(pred),
            planned_ego=np.asarray(planned_ego),
            policy=np.asarray(pol),
            particles=first(parts),
            belief_mean_all=every(bm),
            belief_sd_all=every(bs),
            predicted_xy_all=every(pred),
            particles_all=every(parts),
            active=active_np,
            conflict_by_slot=by_slot,
            hidden_presence=float(np.mean(np.asarray(summary["hidden"][1]))) if self.hidden is not None else None,
        )
        return np.asarray(action), new_state, info
