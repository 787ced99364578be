"""Pragmatic value: the log-preferences of docs/model.md §4, each with maximum 0.

``make_pragmatic(static)`` returns ``pragmatic(num, ctx, policies) -> (M, 7)``: for each policy
the components speed, effort, steering rate, lateral (lane structure + lane-change
bookkeeping), heading, gaze (always 0; inert in all published runs) and collision-and-safety,
each summed over the horizon and averaged (unweighted) over the particles.

Inputs shared by all policies (``ctx``, computed once per time step):
  ego0 (5,) believed ego state; a_prev, pedal count (scalars); desired_speed [m/s];
  ov_obs (H, N, 7) sampled planning-layout observations of the predicted OV, or a tuple of
  K of them, one per other-vehicle slot (their conflict terms combine per step and particle,
  ``COMBINATIONS``), with active (K,) bool masking padded slots;
  ego_noise (H, N, 5) observation noise added to every policy's ego roll-out (common random
  numbers, so policy comparisons are not blurred by noise).
Policies are (M, H, 2) ``a [m/s^2], omega [rad/s]`` already pedal-projected.

Ego-only lateral terms (lane, heading, bookkeeping) are evaluated on the noise-free roll-out:
the planning layout clamps the ego's lateral observation noise to 1e-6 (x 0.01), far below
anything these terms resolve.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from aidm.agent.layout import per_vehicle
from aidm.agent.perception import looming
from aidm.fastmath import REFERENCE_PATHS, running_min_mean_sum, sincos
from aidm.world.vehicle import bicycle_step, lateral_acceleration, side_slip

COMPONENTS = ("speed", "effort", "steering", "lateral", "heading", "gaze", "collision_safety", "epistemic")


def ego_rollout(num, dt, ego0, policies, step_major: bool = False):
    """(M, H, 5) ego states after each action of (M, H, 2) policies from ego0 (5,).

    With ``step_major`` also returns a dict of step-major (H, M) arrays: ``sin``, ``cos``
    of the headings and ``x``, ``y``, ``v`` (what the conflict terms need). The sin/cos are
    computed inside the heading scan so that they come out as materialised arrays: left as
    expressions, XLA-CPU fused the (polynomial) sin/cos into each (T, M, N) conflict-term kernel
    and so evaluated it once per particle; and contiguous component arrays keep those kernels'
    loads unstrided (measured 2026-12-15).

    The same numbers as H calls of ``bicycle_step`` (tested to 1e-12), arranged so that only
    cheap additions are sequential: the speed and steering-angle recursions (clipped) run in
    one light scan, the side slip and heading trigonometry of all (M, H) states are then
    evaluated at once, and heading and position are accumulated by further light scans. A
    scan of whole bicycle steps costs ~4 ms per 100 policies on XLA-CPU (30 dependent steps of
    small kernels), a large share of a CEM iteration.
    """
    vp = num.vehicle
    if REFERENCE_PATHS:  # the plain loop of bicycle steps
        def step(state, action):
            nxt, _ = bicycle_step(state, action, dt, vp.lf, vp.lr, vp.a_max, vp.w_max, vp.delta_max, vp.v_max)
            return nxt, nxt

        start = jnp.broadcast_to(ego0, policies.shape[:1] + (5,))
        _, traj = jax.lax.scan(step, start, jnp.swapaxes(policies, 0, 1), unroll=5)
        if step_major:
            return jnp.swapaxes(traj, 0, 1), {"sin": jnp.sin(traj[..., 2]), "cos": jnp.cos(traj[..., 2]),
                                              "x": traj[..., 0], "y": traj[..., 1], "v": traj[..., 4]}
        return jnp.swapaxes(traj, 0, 1)
    m = policies.shape[0]
    lr, ratio = vp.lr, vp.lr / (vp.lf + vp.lr)
    a = jnp.clip(policies[..., 0], -vp.a_max, vp.a_max).T  # (H, M)
    w = jnp.clip(policies[..., 1], -vp.w_max, vp.w_max).T

    def speed_and_angle(carry, aw):
        v, de = carry
        a_eff = jnp.maximum(aw[0], -v / dt)  # never reverse (as bicycle_step)
        v1 = jnp.clip(v + a_eff * dt, 0.0, vp.v_max)
        de1 = jnp.clip(de + aw[1] * dt, -vp.delta_max, vp.delta_max)
        return (v1, de1), (v1, de1)

    v0, de0 = jnp.broadcast_to(ego0[4], (m,)), jnp.broadcast_to(ego0[3], (m,))
    _, (v, de) = jax.lax.scan(speed_and_angle, (v0, de0), (a, w))
    v_all, de_all = jnp.concatenate([v0[None], v]), jnp.concatenate([de0[None], de])  # (H + 1, M)
    sb, cb = side_slip(de_all, ratio)
    d_th = 0.5 * dt * (v_all[:-1] * sb[:-1] + v_all[1:] * sb[1:]) / lr

    def accumulate(total, step):
        total = total + step
        return total, total

    def heading(total, step):
        total = total + step
        return total, (total, *sincos(total))

    th0 = jnp.broadcast_to(ego0[2], (m,))
    _, (th, s_h, c_h) = jax.lax.scan(heading, th0, d_th)  # (H, M) each
    s0, c0 = sincos(th0)
    s, c = jnp.concatenate([s0[None], s_h]), jnp.concatenate([c0[None], c_h])
    d_x = 0.5 * dt * (v_all[:-1] * (c[:-1] * cb[:-1] - s[:-1] * sb[:-1]) + v_all[1:] * (c[1:] * cb[1:] - s[1:] * sb[1:]))
    d_y = 0.5 * dt * (v_all[:-1] * (s[:-1] * cb[:-1] + c[:-1] * sb[:-1]) + v_all[1:] * (s[1:] * cb[1:] + c[1:] * sb[1:]))
    def position(total, step):
        total = (total[0] + step[0], total[1] + step[1])
        return total, total

    _, (x, y) = jax.lax.scan(position, (jnp.broadcast_to(ego0[0], (m,)), jnp.broadcast_to(ego0[1], (m,))), (d_x, d_y))
    states = jnp.stack([x, y, th, de, v], axis=-1).swapaxes(0, 1)
    return (states, {"sin": s_h, "cos": c_h, "x": x, "y": y, "v": v}) if step_major else states


def lane_cost(num, road, y, edge_linear: bool = False):
    """Lane-structured lateral log-preference of centre positions y (...); docs/model.md §4.6.

    ``road`` = (centres (L,), directions (L,), lane width [m]). Returns (cost, nearest lane
    index, straddling a lane marker), each shaped like ``y``. With ``edge_linear``
    (``preferences.edge_lane_cost = "linear"``) the cost beyond x0 on the outer side of an
    outermost lane keeps growing as |y_rel| / x0 x g_LC instead of staying at g_LC.
    """
    pr = num.preferences
    centres, dirs, w = road
    x0 = (w - num.vehicle.width) / 2
    dist = jnp.abs(y[..., None] - centres)
    nearest = jnp.argmin(dist, axis=-1)
    dn = jnp.min(dist, axis=-1)
    opposing = dirs[nearest] < 0
    in_lane = jnp.where(dn <= x0, dn / x0 * pr.g_lane_change, pr.g_lane_change)
    if edge_linear:
        outside = (y < jnp.min(centres) - x0) | (y > jnp.max(centres) + x0)
        in_lane = jnp.where(outside, dn / x0 * pr.g_lane_change, in_lane)
    return jnp.where(opposing, pr.g_lane_change, in_lane), nearest, dn > x0


def shared_terms(ov_obs, ego_noise):
    """Policy-independent per-(step, particle) terms of the conflict and speed components.

    ov_obs (T, N, 7) and ego_noise (T, N, 5) are the step's shared observation draws. Returns a
    dict of cos/sin of the OV's observed heading and of the ego heading noise (T, N), and the
    mean and mean square of the ego speed noise over the particles (T,), and the OV position,
    speed and acceleration and the ego position and speed noise as separate (T, N) arrays.
    """
    v_noise = ego_noise[..., 4]
    sin_ov, cos_ov = sincos(ov_obs[..., 2])
    sin_noise, cos_noise = sincos(ego_noise[..., 2])
    # the components the conflict terms read, as contiguous (T, N) arrays (strided reads of
    # the (..., 7) layout inside the (T, M, N) kernels cost more than these copies)
    return {"cos_ov": cos_ov, "sin_ov": sin_ov, "cos_noise": cos_noise, "sin_noise": sin_noise,
            "ov_x": ov_obs[..., 0], "ov_y": ov_obs[..., 1], "ov_v": ov_obs[..., 4], "ov_a": ov_obs[..., 5],
            "noise_x": ego_noise[..., 0], "noise_y": ego_noise[..., 1], "noise_v": v_noise,
            "v_noise_mean": v_noise.mean(-1), "v_noise_sq_mean": (v_noise * v_noise).mean(-1)}


COMBINATIONS = ("min", "sum")
"""How the conflict terms of several other vehicles combine per (step, policy, particle)
(``preferences.others_conflict_combination`` / ``others_safety_combination``): ``min`` keeps the
worst vehicle's log-preference (SI Eq. 47's min over the agents nu), ``sum`` adds them."""


def _combine(values, active, rule: str):
    """Combine per-slot (T, M, N) log-preferences (each <= 0) into one (T, M, N).

    ``active`` (K,) bool or None (every slot active): an inactive (padded) slot contributes 0,
    the identity of both rules on values <= 0, so it costs nothing. One slot is returned
    untouched (no select, no min: the one-vehicle program exactly).
    """
    if len(values) == 1 and active is None:
        return values[0]
    if active is not None:
        values = [jnp.where(active[k], v, 0.0) for k, v in enumerate(values)]
    out = values[0]
    for v in values[1:]:
        out = jnp.minimum(out, v) if rule == "min" else out + v
    return out


def _combine_axis(values, active, rule: str):
    """``_combine`` of (T, M, K, N) slots side by side on axis 2 -> (T, M, N)."""
    if active is not None:
        values = jnp.where(active[None, None, :, None], values, 0.0)
    return values.min(axis=2) if rule == "min" else values.sum(axis=2)


def make_pragmatic(dt: float, road, one_sided: bool,
                   effort_total: bool, bookkeeping: bool, heading_penalty: bool, running_min: bool,
                   severity_form: str, aborted_min_steps: int, linger_free_steps: int,
                   collision_geometry: str = "heading-aware", conflict_combination: str = "min",
                   safety_combination: str = "min", collision_gate: str = "none",
                   safety_after_collision: bool = True, off_road_adds_lane_cost: bool = False,
                   horizon_states: str = "after-action", linger_growth: str = "constant",
                   edge_lane_cost: str = "clamped"):
    """Build the pragmatic-value function for a road (``aidm.world.road.StraightRoad``, static).

    ``ctx["ov_obs"]`` / ``ctx["shared"]`` hold one other vehicle's (H, N, 7) observations /
    shared terms, or a tuple of K of them (one per slot, K static); ``ctx["active"]`` (K,) bool,
    optional, masks padded slots (they cost nothing). The K slots' conflict terms combine by
    ``conflict_combination`` / ``safety_combination`` (``COMBINATIONS``).

    The switches after ``safety_combination`` are the readings of issue 28 (docs/identification.md;
    each a ``PreferenceParams`` field of the same name, whose defaults keep the earlier behaviour):
    ``collision_gate`` ("none" | "path-and-heading"), ``safety_after_collision``,
    ``off_road_adds_lane_cost``, ``linger_growth`` ("constant" | "linear"), ``edge_lane_cost``
    ("clamped" | "linear") and ``horizon_states`` ("after-action": a policy of H actions is
    scored on the H states after them; "before-action": on the current state and the states before
    each later action, so the last action's consequence is not scored; the caller aligns the OV's
    predicted observations, ``ctx["ov_obs"]``, with the same times, per slot). The conflict
    readings (``collision_gate``, ``severity_form``, ``safety_after_collision``) act per slot:
    each slot's vehicle is gated and graded as the one vehicle was, and the 'hit' carry of
    ``safety_after_collision`` is kept per slot and particle (a particle stops paying the safety
    cost of slot k from the step its roll-out first collides with slot k's vehicle; the other
    slots still charge theirs) before the slots' terms are combined.
    """
    for rule in (conflict_combination, safety_combination):
        if rule not in COMBINATIONS:
            raise ValueError(f"unknown combination over the other vehicles {rule!r}; choose one of {', '.join(COMBINATIONS)}")
    before = horizon_states == "before-action"
    if horizon_states not in ("after-action", "before-action"):
        raise ValueError(f"horizon_states: unknown reading {horizon_states!r}")
    if linger_growth not in ("constant", "linear") or edge_lane_cost not in ("clamped", "linear"):
        raise ValueError(f"linger_growth / edge_lane_cost: unknown reading {linger_growth!r} / {edge_lane_cost!r}")
    c_np, d_np = road.lane_arrays()
    lanes = (jnp.asarray(c_np), jnp.asarray(d_np), road.lane_width)
    edge_right, edge_left = road.edge_right_y, road.edge_left_y

    def initial_carry(num, y0, m: int, n: int, k: int = 1):
        """Carry at the start of a roll-out: running collision minimum (M, N) = 0 (the
        identity, every value is <= 0), straddle count (M,), lane before the straddle (M,),
        whether the particle's roll-out has collided yet with each slot's vehicle, (M, N) with
        one slot and (M, K, N) with K (``safety_after_collision``; all False, and only passed
        through with the default). With ``before-action`` the current state is the window's
        first scored state and is counted there, not here."""
        _, lane0, straddle0 = lane_cost(num, lanes, y0)
        count = jnp.where(straddle0 & (not before), 1, 0) * jnp.ones(m, dtype=jnp.int32)
        hit = jnp.zeros((m, n) if k == 1 else (m, k, n), dtype=bool)
        return jnp.zeros((m, n)), count, jnp.broadcast_to(lane0, (m,)), hit

    def bookkeeping_cost(num, straddle, lane, count, lane_before):
        """(M, T) aborted-lane-change and lingering penalties; returns (cost, count, lane)."""
        pr = num.preferences

        def body(carry, inp):
            count, lane_before = carry
            s, ln = inp
            if linger_growth == "linear":
                over = count + 1 - linger_free_steps
                linger = jnp.where(s & (over > 0), pr.linger_factor * pr.g_lane_change * over, 0.0)
            else:
                linger = jnp.where(s & (count + 1 > linger_free_steps), pr.linger_factor * pr.g_lane_change, 0.0)
            aborted = (~s) & (count >= aborted_min_steps) & (ln == lane_before)
            abort_cost = jnp.where(aborted, pr.aborted_lane_change_factor * pr.g_lane_change, 0.0)
            new_count = jnp.where(s, count + 1, 0)
            new_lane = jnp.where(s, lane_before, ln)
            return (new_count, new_lane), linger + abort_cost

        (count, lane_before), cost = jax.lax.scan(body, (count, lane_before), (straddle.T, lane.T), unroll=5)
        return cost.T, count, lane_before

    def conflict_terms(num, sh, cos_e, sin_e, ex, ey, ev, a_e, hit_in):
        """Collision-and-inverse-tau term and safety term of one other vehicle, each (T, M, N),
        and the carry of whether each particle's roll-out has collided with it (M, N).

        ``sh``: that vehicle's ``shared_terms`` (T, N); cos_e, sin_e, ex, ey, ev: the observed
        ego heading, position and speed (T, M, N) (the policies' roll-outs plus the shared ego
        noise); a_e: the policies' braking min(a, 0) (T, M, 1) [m/s^2]; hit_in (M, N): collided
        in an earlier segment (read only with ``safety_after_collision`` False; otherwise
        returned as it is). Elementwise over every axis but the leading step axis, so K slots at
        once work the same way: ``sh``'s arrays (T, K, N), the ego's (T, M, 1, N), a_e
        (T, M, 1, 1), hit_in (M, K, N) give (T, M, K, N) terms and an (M, K, N) carry (one 'hit'
        per slot and particle).
        """
        pr, vp = num.preferences, num.vehicle
        row = lambda name: sh[name][:, None]  # noqa: E731  (T, 1, N)
        cos_o, sin_o = row("cos_ov"), row("sin_ov")
        dx, dy = row("ov_x") - ex, row("ov_y") - ey
        lon = dx * cos_e + dy * sin_e
        lat = dy * cos_e - dx * sin_e
        rel = cos_o * cos_e + sin_o * sin_e  # cos(theta_o - theta_e)
        v_o = row("ov_v")
        v_c = ev - v_o * rel
        length = vp.lf + vp.lr
        d = vp.width
        box = pr.collision_box_factor
        if collision_geometry == "heading-aware":
            # Half extents of the OV's box along the ego's lateral and longitudinal axes; for
            # aligned or opposing vehicles (|cos| = 1) they are d/2 and L/2, the code's box.
            sin_rel = jnp.abs(sin_o * cos_e - cos_o * sin_e)
            abs_rel = jnp.abs(rel)
            half_lat = 0.5 * d + 0.5 * (length * sin_rel + d * abs_rel)
            half_lon = 0.5 * length + 0.5 * (length * abs_rel + d * sin_rel)
        else:
            half_lat, half_lon = d, length
        collide = (jnp.abs(lat) <= box * half_lat) & (jnp.abs(lon) <= box * half_lon)
        if severity_form in ("code", "handbook"):
            rel_speed = jnp.abs(ev * cos_e - v_o * cos_o)
        else:
            # SI Eq. 48 is unfloored; floored at 0 so no component can exceed 0 (our choice).
            rel_speed = jnp.maximum(ev - v_o * rel, 0.0)
        if severity_form == "handbook":
            sev = jnp.maximum(rel_speed / pr.severity_ref_speed, pr.severity_floor)
        else:
            sev = pr.severity_floor + (1 - pr.severity_floor) * rel_speed / pr.severity_ref_speed
        in_path = (lon > 0) & (jnp.abs(lat) < pr.conflict_gate_widths * half_lat)
        if collision_gate == "path-and-heading":
            collide = collide & (jnp.abs(lat) < pr.conflict_gate_widths * half_lat) & (rel > 0)
        phi, dphi, _ = looming(lon, v_c, 0.0, d)
        inv_tau = dphi / phi
        if one_sided:
            inv_tau = jnp.maximum(inv_tau, pr.inverse_tau_mean)
        tau_term = -0.5 * ((inv_tau - pr.inverse_tau_mean) / pr.inverse_tau_sd) ** 2
        f_coll = jnp.where(collide, pr.g_collision * sev, jnp.where(in_path, tau_term, 0.0))  # (T, M, N)
        brake_ok = (lon >= length) & (jnp.abs(lat) <= box * d) & (rel > 0)
        a_test = jnp.minimum(row("ov_a"), pr.a_ov_min)
        v_ov_lon = v_o * rel
        v_react = ev + a_e * pr.t_react
        d_react = lon - v_ov_lon**2 / (2 * a_test) - ev * pr.t_react - 0.5 * a_e * pr.t_react**2
        room = jnp.maximum(d_react - box * length, 0.0)
        unsafe = jnp.maximum(v_react, 0.0) ** 2 > 2 * pr.ego_max_brake * room
        charged = brake_ok & unsafe
        hit_out = hit_in
        if not safety_after_collision:
            # collided at this step or earlier in the roll-out (the carry holds earlier segments)
            hit = (jnp.cumsum(collide.astype(jnp.int32), axis=0) > 0) | hit_in[None]
            charged = charged & ~hit
            hit_out = hit[-1]
        safety = jnp.where(charged, pr.safety_factor * pr.g_collision * sev, 0.0)
        return f_coll, safety, hit_out

    def segment(num, desired_speed, noise, shared, ego, actions, carry, ego_tm, active=None):
        """Component sums over a segment of T consecutive steps.

        ego (M, T, 5) states after each action and ego_tm their step-major components
        each (T, M) (``ego_rollout(..., step_major=True)``), actions (M, T, 2), noise (T, N, 5)
        the shared ego-observation noise of those steps, ``shared`` the policy-independent terms
        of the steps' shared draws, the OV observation included (``shared_terms``), a tuple of
        one dict per other-vehicle slot, ``active`` (K,) bool or None (every slot active), carry
        from ``initial_carry`` or a previous segment. Returns ((M, 7) sums, carry).
        """
        pr, vp = num.preferences, num.vehicle
        cm_in, count_in, lane_in, hit_in = carry
        a, w = actions[..., 0], actions[..., 1]

        # Speed term averaged over the particles' noise draws n: mean_N (v + n - v_d)^2 =
        # (v - v_d)^2 + 2 (v - v_d) mean(n) + mean(n^2), exact, so no (M, T, N) work.
        if REFERENCE_PATHS:
            v_obs = ego[..., None, 4] + noise[None, ..., 4]  # (M, T, N)
            speed = (-0.5 * ((v_obs - desired_speed) / pr.speed_sd) ** 2).mean(-1).sum(-1)
        else:
            dv = ego[..., 4] - desired_speed  # (M, T)
            sq = dv * dv + 2.0 * dv * shared[0]["v_noise_mean"] + shared[0]["v_noise_sq_mean"]
            speed = (-0.5 * sq / pr.speed_sd**2).sum(-1)

        a_long = jnp.where(a > 0, pr.positive_accel_factor * a, a)
        if effort_total:
            a_lat = lateral_acceleration(ego, vp.lf, vp.lr)
            a_long = jnp.sqrt(a_lat**2 + a_long**2)
        effort = (-0.5 * (a_long / pr.accel_sd) ** 2).sum(-1)
        steering = (-0.5 * (w / pr.steer_rate_sd) ** 2).sum(-1)

        y = ego[..., 1]
        lane, nearest, straddle = lane_cost(num, lanes, y, edge_lane_cost == "linear")
        half_d = vp.width / 2
        off_road = (y - half_d < edge_right) | (y + half_d > edge_left)
        lateral = jnp.where(off_road, pr.g_leave_road + lane if off_road_adds_lane_cost else pr.g_leave_road, lane)
        count, lane_before = count_in, lane_in
        if bookkeeping:
            extra, count, lane_before = bookkeeping_cost(num, straddle & ~off_road, nearest, count_in, lane_in)
            lateral = lateral + extra
        lateral = lateral.sum(-1)

        if heading_penalty:
            free, full = math.radians(1.0) * pr.heading_free_deg, math.radians(1.0) * pr.heading_full_deg
            excess = jnp.clip((jnp.abs(ego[..., 2]) - free) / (full - free), 0.0, 1.0)
            heading = (pr.g_leave_road * excess).sum(-1)
        else:
            heading = jnp.zeros(actions.shape[0])

        # Conflict terms per (step, policy, particle) on sampled observations, laid out step-major
        # (T, M, N): the running minimum scans the step axis, and computing the terms in the
        # (M, T, N) layout made XLA-CPU emit them in one transposing, unvectorised kernel
        # (measured 2026-12-15: ~40 % of a re-plan). Trigonometry is taken per (step, policy)
        # and per (step, particle) and combined by the angle-sum identities (exact), so the
        # (T, M, N) work is arithmetic plus one arctan.
        col = lambda name: ego_tm[name][..., None]  # noqa: E731  (T, M, 1)
        noise_row = lambda name: shared[0][name][:, None]  # noqa: E731  (T, 1, N), ego noise: the same in every slot
        if REFERENCE_PATHS:
            th_e = jnp.swapaxes(ego, 0, 1)[..., 2, None] + noise[:, None, :, 2]
            cos_e, sin_e = jnp.cos(th_e), jnp.sin(th_e)
        else:
            s_p, c_p = col("sin"), col("cos")
            c_n, s_n = noise_row("cos_noise"), noise_row("sin_noise")
            cos_e = c_p * c_n - s_p * s_n
            sin_e = s_p * c_n + c_p * s_n
        ex = col("x") + noise_row("noise_x")
        ey = col("y") + noise_row("noise_y")
        ev = col("v") + noise_row("noise_v")
        a_e = jnp.minimum(a, 0.0).T[..., None]  # (T, M, 1)
        # One (f_coll, safety) pair (T, M, N) per other-vehicle slot on the shared ego roll-out,
        # combined per (step, policy, particle) before the running minimum (SI Eq. 47's min over
        # the agents nu). Particle n of every slot is one joint sample of the factorised belief.
        # With one slot nothing is combined or masked: the one-vehicle program exactly.
        if len(shared) == 1:
            f_coll, safety, hit_out = conflict_terms(num, shared[0], cos_e, sin_e, ex, ey, ev, a_e, hit_in)
            if active is not None:
                f_coll, safety = _combine([f_coll], active, conflict_combination), _combine([safety], active, safety_combination)
        else:
            # The K slots side by side on an axis of their own, (T, M, K, N): one fused kernel
            # over every slot instead of K kernels that each re-read the ego roll-out.
            ov_names = ("cos_ov", "sin_ov", "ov_x", "ov_y", "ov_v", "ov_a")
            stacked = {name: jnp.stack([sh[name] for sh in shared], axis=1) for name in ov_names}  # (T, K, N)
            by_slot = lambda x: x[:, :, None, :]  # noqa: E731  (T, M, N) -> (T, M, 1, N)
            f_all, sf_all, hit_out = conflict_terms(num, stacked, by_slot(cos_e), by_slot(sin_e), by_slot(ex), by_slot(ey),
                                                    by_slot(ev), a_e[..., None], hit_in)
            f_coll = _combine_axis(f_all, active, conflict_combination)
            safety = _combine_axis(sf_all, active, safety_combination)
        cm_out = cm_in
        if running_min:
            coll_sum, cm_out = running_min_mean_sum(f_coll, cm_in)
        else:
            coll_sum = f_coll.mean(-1).sum(0)
        coll_safety = coll_sum + safety.mean(-1).sum(0)

        gaze = jnp.zeros_like(speed)
        sums = jnp.stack([speed, effort, steering, lateral, heading, gaze, coll_safety], axis=-1)
        return sums, (cm_out, count, lane_before, hit_out)

    def shared_of(ctx):
        # Computed once per time step when the caller put them in ctx (the driver does);
        # otherwise here, inside whatever is being compiled. One dict per slot.
        if "shared" in ctx:
            return per_vehicle(ctx["shared"])
        return tuple(shared_terms(o, ctx["ego_noise"]) for o in per_vehicle(ctx["ov_obs"]))

    def n_particles(ctx):
        return ctx["ego_noise"].shape[1]

    def n_slots(ctx):
        return len(per_vehicle(ctx["ov_obs"]))

    def scored_states(ego0, ego, ego_tm):
        """The scored states of roll-outs ego (M, T, 5) / ego_tm (T, M) from ego0 (5,): the
        states after each action ('after-action'), or ego0 and the states before each later
        action ('before-action': ego0, ego[:, :-1])."""
        if not before:
            return ego, ego_tm
        m = ego.shape[0]
        start = jnp.broadcast_to(ego0, (m, 1, 5))
        ego_b = jnp.concatenate([start, ego[:, :-1]], axis=1)
        s0, c0 = sincos(ego0[2])
        first = {"sin": s0, "cos": c0, "x": ego0[0], "y": ego0[1], "v": ego0[4]}
        tm_b = {k: jnp.concatenate([jnp.broadcast_to(first[k], (1, m)), v[:-1]], axis=0) for k, v in ego_tm.items()}
        return ego_b, tm_b

    def pragmatic(num, ctx, policies):
        """(M, 7) components of full (M, H, 2) policies."""
        ego, ego_tm = scored_states(ctx["ego0"], *ego_rollout(num, dt, ctx["ego0"], policies, step_major=True))
        carry = initial_carry(num, ctx["ego0"][1], policies.shape[0], n_particles(ctx), n_slots(ctx))
        sums, _ = segment(num, ctx["desired_speed"], ctx["ego_noise"], shared_of(ctx), ego, policies, carry, ego_tm,
                          ctx.get("active"))
        return sums

    def prefix(num, ctx, actions):
        """Score the shared first H-1 actions (H-1, 2) once: (sums (7,), carry, last ego state)."""
        pols = actions[None]
        ego_after, ego_tm = ego_rollout(num, dt, ctx["ego0"], pols, step_major=True)
        ego, ego_tm = scored_states(ctx["ego0"], ego_after, ego_tm)
        carry = initial_carry(num, ctx["ego0"][1], 1, n_particles(ctx), n_slots(ctx))
        sh = jax.tree_util.tree_map(lambda x: x[:-1], shared_of(ctx))
        sums, carry = segment(num, ctx["desired_speed"], ctx["ego_noise"][:-1], sh, ego, pols, carry, ego_tm, ctx.get("active"))
        return sums[0], carry, ego_after[0, -1]

    def last_step(num, ctx, prefix_out, last):
        """(M, 7) components of the policies prefix + last (M, 2); equal to ``pragmatic`` on them."""
        sums0, (cm, count, lane_before, hit), ego_end = prefix_out
        m = last.shape[0]
        pols = last[:, None, :]
        ego, ego_tm = scored_states(ego_end, *ego_rollout(num, dt, ego_end, pols, step_major=True))
        carry = (jnp.broadcast_to(cm, (m,) + cm.shape[1:]), jnp.broadcast_to(count, (m,)), jnp.broadcast_to(lane_before, (m,)),
                 jnp.broadcast_to(hit, (m,) + hit.shape[1:]))
        sh = jax.tree_util.tree_map(lambda x: x[-1:], shared_of(ctx))
        sums, _ = segment(num, ctx["desired_speed"], ctx["ego_noise"][-1:], sh, ego, pols, carry, ego_tm, ctx.get("active"))
        return sums + sums0[None, :]

    pragmatic.prefix = prefix
    pragmatic.last_step = last_step
    return pragmatic
