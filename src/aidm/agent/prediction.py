"""Norm-conditioned transition of the other vehicle: the sampling tournament (docs/model.md §3.1–3.2).

For every particle and step: draw M_n candidate controls around the particle's current
controls (random walk, sd = scale x (sigma_a0, sigma_omega0)), advance each candidate one
step, project it H_n steps ahead holding what ``projection`` / ``projection_speed`` say
(docs/model.md §3.3), weight it by
``min(p_n(now), harmonic_mean(p_n(next), p_n(projected)))`` and keep one candidate drawn in
proportion to the weights. With M_n = 1 this is plain kinematic sampling. The same transition
serves the belief update (scale 1) and the H-step prediction (scale ``noise_pred_fac``).

The draw is the Gumbel-max form of ``jax.random.categorical`` (the winner maximises
``g_k + log w_k`` with ``g`` standard Gumbel noise from the same key). Under the default
projection (held steering angle, held speed: a closed-form arc) every candidate is projected
and one argmax picks the winner (``draw="full"``, what ``"auto"`` chooses there). Under a
stepped projection the draw is evaluated lazily (``draw="lazy"``): the H_n-step projection,
which is then most of the tournament's cost, is computed only where it can change the draw.
Every ``p_n`` is at most 1, so ``w_k <= min(p_n(now), hm(p_n(next), 1))`` bounds each score
before its projection is known; the candidate with the best bound is projected first, and it
wins if its exact score beats every other candidate's bound; otherwise that particle's 32
candidates are all projected. The winner is the same candidate
the full evaluation picks (equal scores go to the full evaluation); ``AIDM_REFERENCE_PATHS=1``
computes every projection and calls ``jax.random.categorical``, and
tests/test_reference_paths.py checks the two give identical draws.

OV arrays are (..., 7): ``x, y, theta, delta, v, a, omega`` with backward-looking controls.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from aidm.fastmath import REFERENCE_PATHS
from aidm.world.vehicle import bicycle_step, bicycle_step_candidates, roll_held_controls, roll_held_speed_and_angle

#: Particles whose draw neither the first nor the next few candidates decide are evaluated in
#: full, this many at a time (a bounded gather keeps the shapes static). In the front-to-rear
#: prediction 0-5 of the 75 particles per step need it (measured 2026-12-15, after stage 2);
#: where most candidates violate their norm (the oncoming lane with held steering rate) most
#: particles do, and the cost approaches the full evaluation.
LAZY_BATCH = 4
#: Best-bound candidates projected for every particle before the full fallback (1 measured
#: fastest in the front-to-rear and lateral-incursion predictions, 2026-12-15).
LAZY_FIRST = 1
#: Next best-bound candidates tried for an undecided particle before the full evaluation, and
#: how many particles at a time. In the front-to-rear prediction 10-21 of 75 particles per step
#: are undecided after the first candidate and 0-5 after these (measured 2026-12-15).
LAZY_SECOND = 3
LAZY_SECOND_BATCH = 16

#: Upper bound of every normative probability (each norm level is <= 1: the marginal and
#: violation levels are validated to be <= 1 and the speed factor is clipped to <= 1).
P_N_MAX = 1.0


def _advance(num, dt, state5, ctrl):
    v = num.vehicle
    return bicycle_step(state5, ctrl, dt, v.lf, v.lr, v.a_max, v.w_max, v.delta_max, v.v_max)


def _log_weight(w_now, w_next, w_long):
    """log min(w_now, harmonic_mean(w_next, w_long)), the tournament's log weight."""
    w_fut = 2 * w_next * w_long / (w_next + w_long)
    return jnp.log(jnp.minimum(w_now, w_fut))


def _take(a, idx):
    """``a`` (..., M, *rest) gathered along the candidate axis at ``idx`` (..., K)."""
    extra = a.ndim - idx.ndim
    return jnp.take_along_axis(a, idx.reshape(idx.shape + (1,) * extra), axis=idx.ndim - 1)


def lazy_gumbel_argmax(gumbel, upper, exact_log_weight, first: int = LAZY_FIRST, batch: int = LAZY_BATCH,
                       second: int = LAZY_SECOND, second_batch: int = LAZY_SECOND_BATCH):
    """Index maximising ``gumbel + log w`` over the candidates without evaluating every ``w``.

    Three stages, each only for the particles the previous one left undecided:
    1. the ``first`` best-bound candidates of every particle;
    2. the next ``second`` best-bound candidates, ``second_batch`` particles at a time;
    3. all candidates, ``batch`` particles at a time.
    A particle is decided when the best exact score found beats (strictly) every bound not yet
    evaluated, so the remaining candidates cannot win; equal scores among evaluated candidates
    go to the lowest index, as ``argmax``.

    Args:
      gumbel: (P, M) Gumbel noise per particle and candidate.
      upper: (P, M) an upper bound of ``gumbel + log w``.
      exact_log_weight: ``f(rows (R,), cands (R, K)) -> (R, K)`` the exact ``log w`` of the
        candidates ``cands`` of the particles ``rows`` (``rows`` may hold the out-of-range
        index P as padding; its values are ignored).
      first: best-bound candidates evaluated for every particle first.
      batch: particles per full evaluation (stage 3).
      second: further best-bound candidates per undecided particle in stage 2 (0: no stage 2).
      second_batch: particles per stage-2 evaluation.

    Returns:
      (P,) int32: ``argmax(gumbel + log w, -1)``.
    """
    p, m = upper.shape
    rows = jnp.arange(p)
    # the `first` best-bound candidates by repeated argmax (a sort of the (P, M) bounds costs more)
    order, masked = [], upper
    for _ in range(min(first, m)):
        j = jnp.argmax(masked, axis=-1)
        order.append(j)
        masked = jnp.where(jnp.arange(m) == j[:, None], -jnp.inf, masked)
    order = jnp.stack(order, -1)  # (P, first)
    runner_up = jnp.max(masked, axis=-1)  # the best bound not evaluated
    score = jnp.take_along_axis(gumbel, order, -1) + exact_log_weight(rows, order)
    k = jnp.argmax(score, axis=-1)
    winner = jnp.take_along_axis(order, k[:, None], -1)[:, 0].astype(jnp.int32)
    best = jnp.take_along_axis(score, k[:, None], -1)[:, 0]
    decided = best > runner_up

    n_second = min(second, m - first)
    if n_second > 0:
        # Stage 2: the next best-bound candidates of the undecided particles. In the
        # front-to-rear prediction ~10 % of the candidates leave the lane within H_n, so a
        # best-bound candidate is sometimes worth 1e-3; the winner is then almost always among
        # the next few, which costs far less than projecting all M_n candidates.
        def second_batch_step(carry):
            winner, best, decided, visited = carry
            sel = jnp.nonzero(~decided & ~visited, size=second_batch, fill_value=p)[0]
            # the next best bounds by repeated argmax (ties: lower index first, as argmax; a
            # sort costs more on XLA-CPU), with the candidates already evaluated masked out
            u = jnp.take(masked, sel, axis=0, mode="clip")  # (B, M)
            picked = []
            for _ in range(n_second):
                j = jnp.argmax(u, axis=-1)
                picked.append(j)
                u = jnp.where(jnp.arange(m) == j[:, None], -jnp.inf, u)
            cands = jnp.stack(picked, -1)
            s = jnp.take_along_axis(jnp.take(gumbel, sel, axis=0, mode="clip"), cands, -1) + exact_log_weight(sel, cands)
            all_s = jnp.concatenate([jnp.take(best, sel, mode="clip")[:, None], s], -1)
            all_c = jnp.concatenate([jnp.take(winner, sel, mode="clip")[:, None], cands.astype(jnp.int32)], -1)
            top = jnp.max(all_s, -1)
            win = jnp.min(jnp.where(all_s == top[:, None], all_c, m), -1).astype(jnp.int32)
            runner = jnp.max(u, axis=-1)  # the best bound not evaluated (-inf when none is left)
            return (winner.at[sel].set(win, mode="drop"), best.at[sel].set(top, mode="drop"),
                    decided.at[sel].set(top > runner, mode="drop"), visited.at[sel].set(True, mode="drop"))

        winner, best, decided, _ = jax.lax.while_loop(lambda c: jnp.any(~c[2] & ~c[3]), second_batch_step,
                                                      (winner, best, decided, decided))
    every = jnp.broadcast_to(jnp.arange(m), (batch, m))

    def full_batch(carry):
        winner, decided = carry
        sel = jnp.nonzero(~decided, size=batch, fill_value=p)[0]  # (batch,), padded with p
        g = jnp.take(gumbel, sel, axis=0, mode="clip")
        best = jnp.argmax(g + exact_log_weight(sel, every), axis=-1).astype(jnp.int32)
        return winner.at[sel].set(best, mode="drop"), decided.at[sel].set(True, mode="drop")

    winner, _ = jax.lax.while_loop(lambda c: jnp.any(~c[1]), full_batch, (winner, decided))
    return winner


PROJECTION_SPEEDS = ("held-acceleration", "held-speed", "per-norm")
DRAWS = ("auto", "lazy", "full")
"""How the tournament finds the Gumbel-max winner (the same winner every way): ``lazy``
(:func:`lazy_gumbel_argmax`: project only the candidates that can still win), ``full``
(project every candidate, then one argmax), ``auto`` (``full`` where the projection is the
closed-form arc, whose cost per candidate is a few trigonometric evaluations, so the lazy
stages' small gathers and loops cost more than they save; ``lazy`` where it is a stepped loop)."""


def make_transition(p_n, n_norm: int, norm_horizon: int, dt: float, projection: str = "held-controls",
                    projection_speed: str = "held-acceleration", p_path=None, p_motion=None, draw: str = "auto"):
    """Build ``transition(num, ov (..., 7), key, scale) -> ov' (..., 7)``.

    ``projection`` is what the H_n-step compliance projection holds after the candidate's
    first step: ``"held-controls"`` keeps its (a, omega) (the first reading), ``"held-steering-angle"``
    keeps a and the steering angle reached (omega = 0), see docs/model.md §3.3.
    ``projection_speed`` is what it does with the speed: ``"held-acceleration"`` keeps the
    candidate's acceleration (the speed changes linearly, stopping at 0), ``"held-speed"``
    keeps the speed the candidate reached (a = 0 in the projection), ``"per-norm"`` judges each
    norm on the projection of what it constrains: the path norms ``p_path`` (lane, paved area,
    regions: where the heading takes the vehicle) with the speed held, the motion norms
    ``p_motion`` (reference speed, yielding at a stop line: whether the vehicle slows) with the
    acceleration held; their product is the projected compliance (docs/model_choices.md).
    ``p_path`` / ``p_motion`` are normative probabilities of those norm subsets (None: none).
    ``draw``: how the winner is found, one of ``DRAWS`` (the same winner every way).
    """
    if projection not in ("held-controls", "held-steering-angle"):
        raise ValueError(f"unknown norm projection {projection!r}")
    if projection_speed not in PROJECTION_SPEEDS:
        raise ValueError(f"unknown norm projection speed {projection_speed!r}")
    if draw not in DRAWS:
        raise ValueError(f"unknown tournament draw {draw!r}; choose one of {', '.join(DRAWS)}")
    # the closed-form arc is the only projection used: held speed, or per norm with no motion norm
    closed_form = projection == "held-steering-angle" and (
        projection_speed == "held-speed" or (projection_speed == "per-norm" and p_motion is None))
    lazy = draw == "lazy" or (draw == "auto" and not closed_form)

    def with_controls(state5, next5, a_eff):
        w_eff = (next5[..., 3] - state5[..., 3]) / dt
        return jnp.concatenate([next5, a_eff[..., None], w_eff[..., None]], axis=-1)

    def project(num, nxt5, ctrl, speed_mode):
        """(..., K, 5) candidates after their first step -> after the H_n-step projection."""
        vp = num.vehicle
        if speed_mode == "held-speed":
            ctrl = ctrl.at[..., 0].set(0.0)
        if REFERENCE_PATHS:  # the plain loop of bicycle steps that roll_held_controls equals
            held = ctrl if projection == "held-controls" else ctrl.at[..., 1].set(0.0)

            def hold(_, s5):
                return _advance(num, dt, s5, held)[0]

            return jax.lax.fori_loop(0, norm_horizon - 1, hold, nxt5)
        if projection == "held-steering-angle" and speed_mode == "held-speed":
            # a constant-speed arc: closed form, no loop (equal to the stepped projection to rounding)
            return roll_held_speed_and_angle(nxt5, norm_horizon - 1, dt, vp.lf, vp.lr, vp.delta_max)
        omega = ctrl[..., 1] if projection == "held-controls" else None
        return roll_held_controls(nxt5, ctrl[..., 0], omega, norm_horizon - 1, dt, vp.lf, vp.lr, vp.a_max,
                                  vp.w_max, vp.delta_max, vp.v_max)

    def projected_compliance(num, nxt5, ctrl):
        """p_n of the candidates' H_n-step projections (..., K)."""
        if projection_speed != "per-norm":
            return p_n(num, project(num, nxt5, ctrl, projection_speed))
        w = None
        for p_sub, mode in ((p_path, "held-speed"), (p_motion, "held-acceleration")):
            if p_sub is not None:
                part = p_sub(num, project(num, nxt5, ctrl, mode))
                w = part if w is None else w * part
        return jnp.ones(nxt5.shape[:-1]) if w is None else w

    def draws(key, batch_shape):
        """The tournament's random numbers for one transition of particles ``batch_shape``:
        unit normal candidate noise (..., M_n, 2) and the draw's Gumbel noise (..., M_n)."""
        k_noise, k_pick = jax.random.split(key)
        eps = jax.random.normal(k_noise, batch_shape + (n_norm, 2))
        gumbel = jax.random.gumbel(k_pick, batch_shape + (n_norm,)) if n_norm > 1 else None
        return eps, gumbel

    def transition(num, ov, key, scale, pre_drawn=None):
        """One tournament step of ``ov`` (..., 7). ``pre_drawn`` = ``draws(key, ...)`` computed
        earlier (the prediction draws all its steps at once, which is cheaper on XLA-CPU
        than drawing inside the loop and gives the same numbers)."""
        vp = num.vehicle
        unit_eps, gumbel = draws(key, ov.shape[:-1]) if pre_drawn is None else pre_drawn
        sd = jnp.stack([num.prediction.a_sd_model, num.prediction.w_sd_model]) * scale
        eps = unit_eps * sd
        ctrl = ov[..., None, 5:7] + eps
        ctrl = jnp.stack([jnp.clip(ctrl[..., 0], -vp.a_max, vp.a_max), jnp.clip(ctrl[..., 1], -vp.w_max, vp.w_max)], -1)
        state5 = jnp.broadcast_to(ov[..., None, :5], ctrl.shape[:-1] + (5,))
        if REFERENCE_PATHS:
            nxt5, a_eff = _advance(num, dt, state5, ctrl)
        else:  # the same step, with the start's trigonometry once per particle
            nxt5, a_eff = bicycle_step_candidates(ov[..., :5], ctrl, dt, vp.lf, vp.lr, vp.a_max, vp.w_max, vp.delta_max,
                                                  vp.v_max)
        if n_norm == 1:
            return with_controls(state5, nxt5, a_eff)[..., 0, :]

        w_now = p_n(num, ov)[..., None]
        w_next = p_n(num, nxt5)
        if REFERENCE_PATHS:  # every projection, then the library's draw
            log_w = _log_weight(w_now, w_next, projected_compliance(num, nxt5, ctrl))
            idx = jax.random.categorical(jax.random.split(key)[1], log_w, axis=-1)
        elif not lazy:  # every projection (cheap in closed form), then the Gumbel-max rule
            idx = jnp.argmax(gumbel + _log_weight(w_now, w_next, projected_compliance(num, nxt5, ctrl)), axis=-1)
        else:
            batch_shape = w_next.shape[:-1]
            flat = lambda a: a.reshape((-1, n_norm) + a.shape[len(batch_shape) + 1:])  # noqa: E731
            nxt_f, ctrl_f, w_next_f = flat(nxt5), flat(ctrl), flat(w_next)
            w_now_f = w_now.reshape(-1, 1)
            gumbel = gumbel.reshape(-1, n_norm)  # the noise jax.random.categorical adds
            upper = gumbel + _log_weight(w_now_f, w_next_f, P_N_MAX)

            def exact(rows, cands):
                pick = lambda a: _take(jnp.take(a, rows, axis=0, mode="clip"), cands)  # noqa: E731
                w_long = projected_compliance(num, pick(nxt_f), pick(ctrl_f))
                return _log_weight(jnp.take(w_now_f, rows, axis=0, mode="clip"), pick(w_next_f), w_long)

            idx = lazy_gumbel_argmax(gumbel, upper, exact).reshape(batch_shape)
        pick = idx[..., None]
        return with_controls(_take(state5, pick), _take(nxt5, pick), _take(a_eff, pick))[..., 0, :]

    transition.draws = draws
    return transition


def make_predict(transition, horizon: int):
    """Build ``predict(num, ov (N, 7), key) -> (H, N, 7)`` (OV states at t+1 .. t+H) from a
    ``transition`` of :func:`make_transition` (it uses its ``draws``)."""

    def predict(num, ov, key):
        keys = jax.random.split(key, horizon)
        scale = num.prediction.noise_pred_fac
        if REFERENCE_PATHS:  # draw inside every step
            def body(state, k):
                nxt = transition(num, state, k, scale)
                return nxt, nxt

            _, traj = jax.lax.scan(body, ov, keys)
            return traj
        # Every step's random numbers at once (the same numbers: each step's come from its own
        # key), then the steps.
        drawn = jax.vmap(lambda k: transition.draws(k, ov.shape[:-1]))(keys)

        def body(state, xs):
            k, pre = xs
            nxt = transition(num, state, k, scale, pre)
            return nxt, nxt

        _, traj = jax.lax.scan(body, ov, (keys, drawn))
        return traj

    return predict
