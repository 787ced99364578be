"""The hot-path rewrites (issue 5) equal the plain formulas they replaced, and the norm
projection choice (``prediction.norm_projection``) does what docs/model_choices.md says.

``AIDM_REFERENCE_PATHS`` is read at import; the modules look the flag up when a function is
traced, so these tests flip it per call with monkeypatch and trace un-jitted functions.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import aidm.agent.preferences as prefs
import aidm.fastmath as fm
import aidm.world.vehicle as veh
from aidm.agent.bundle import numeric
from aidm.agent.norms import make_normative_probability
from aidm.agent.prediction import make_predict, make_transition
from aidm.agent.presets import resolve
from aidm.world.scenarios_lib import build

from conftest import make_ctx


def _both(monkeypatch, module, fn):
    monkeypatch.setattr(module, "REFERENCE_PATHS", False)
    fast = np.asarray(fn())
    monkeypatch.setattr(module, "REFERENCE_PATHS", True)
    ref = np.asarray(fn())
    monkeypatch.setattr(module, "REFERENCE_PATHS", False)
    return fast, ref


def test_atan_and_running_min_equal_the_library_versions(monkeypatch):
    x = jnp.asarray(np.random.default_rng(0).normal(0, 5, (40, 30)))
    fast, ref = _both(monkeypatch, fm, lambda: fm.atan(x))
    np.testing.assert_allclose(fast, ref, rtol=1e-15, atol=0)
    start = jnp.minimum(x[0] * 0.5, 0.0)  # (M,) = (30,)
    x3 = jnp.stack([x, x * 0.5, -x], axis=-1)  # (T, M, N) = (40, 30, 3)
    fast, ref = _both(monkeypatch, fm, lambda: jnp.concatenate(
        [fm.running_min_mean_sum(x3, jnp.stack([start] * 3, -1))[0], fm.running_min_mean_sum(x3, jnp.stack([start] * 3, -1))[1].ravel()]))
    np.testing.assert_allclose(fast, ref, rtol=1e-13, atol=1e-12)


def test_bicycle_algebraic_trig_equals_atan_formula(monkeypatch):
    rng = np.random.default_rng(1)
    n = 500
    state = jnp.asarray(np.stack([rng.normal(0, 50, n), rng.normal(0, 5, n), rng.uniform(-3.1, 3.1, n),
                                  rng.uniform(-0.7, 0.7, n), rng.uniform(0, 30, n)], -1))
    ctrl = jnp.asarray(np.stack([rng.normal(0, 4, n), rng.normal(0, 0.5, n)], -1))
    vp = veh.VehicleParams()

    def step():
        s, a = veh.bicycle_step(state, ctrl, 0.2, vp.lf, vp.lr, vp.a_max, vp.w_max, vp.delta_max, vp.v_max)
        return jnp.concatenate([s, a[:, None]], -1)

    fast, ref = _both(monkeypatch, veh, step)
    np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)


def test_candidate_bicycle_step_equals_broadcast_bicycle_step():
    """The tournament's first step computes the start's trig once per particle."""
    rng = np.random.default_rng(4)
    p, k = 60, 32
    state = jnp.asarray(np.stack([rng.normal(0, 50, p), rng.normal(0, 5, p), rng.uniform(-3.1, 3.1, p),
                                  rng.uniform(-0.78, 0.78, p), rng.uniform(0, 30, p)], -1))
    ctrl = jnp.asarray(np.stack([rng.normal(0, 6, (p, k)), rng.normal(0, 0.8, (p, k))], -1))  # some beyond the limits
    vp = veh.VehicleParams()
    args = (0.2, vp.lf, vp.lr, vp.a_max, vp.w_max, vp.delta_max, vp.v_max)
    fast, a_fast = veh.bicycle_step_candidates(state, ctrl, *args)
    slow, a_slow = veh.bicycle_step(jnp.broadcast_to(state[:, None, :], (p, k, 5)), ctrl, *args)
    np.testing.assert_allclose(np.asarray(fast), np.asarray(slow), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(a_fast), np.asarray(a_slow), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("hold_angle", [True, False])
def test_held_control_roll_equals_repeated_bicycle_steps(hold_angle):
    rng = np.random.default_rng(2)
    n = 400
    state = jnp.asarray(np.stack([rng.normal(0, 50, n), rng.normal(0, 5, n), rng.uniform(-3.1, 3.1, n),
                                  rng.uniform(-0.9, 0.9, n), rng.uniform(0, 30, n)], -1))
    accel = jnp.asarray(rng.normal(0, 6, n))  # some beyond a_max, some stopping the car
    omega = jnp.asarray(rng.normal(0, 0.8, n))  # some beyond w_max, some reaching delta_max
    vp = veh.VehicleParams()
    state = state.at[:, 3].set(jnp.clip(state[:, 3], -vp.delta_max, vp.delta_max))  # as after a first step
    ctrl = jnp.stack([accel, jnp.zeros(n) if hold_angle else omega], -1)
    for steps in (0, 1, 19):
        fast = veh.roll_held_controls(state, accel, None if hold_angle else omega, steps, 0.2, vp.lf, vp.lr, vp.a_max,
                                      vp.w_max, vp.delta_max, vp.v_max)
        slow = state
        for _ in range(steps):
            slow = veh.bicycle_step(slow, ctrl, 0.2, vp.lf, vp.lr, vp.a_max, vp.w_max, vp.delta_max, vp.v_max)[0]
        np.testing.assert_allclose(np.asarray(fast), np.asarray(slow), rtol=1e-12, atol=1e-10)


def test_tournament_projection_shortcut_equals_plain_loop(monkeypatch):
    import aidm.agent.prediction as pred_mod

    for projection in ("held-controls", "held-steering-angle"):
        fast, ref = _both(monkeypatch, pred_mod, lambda: _predict_benign(projection, particles=100))
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-9)


def test_pragmatic_shortcuts_equal_plain_formulas(monkeypatch, published, f2r):
    """Speed term from noise moments, angle-sum headings and shared trig vs the direct forms."""
    rng = np.random.default_rng(2)
    h, n, m = 30, 75, 40
    num = numeric(published)
    ov = np.zeros((h, n, 7))
    ov[..., 0] = 25 + rng.normal(0, 3, (h, n))
    ov[..., 1] = rng.normal(0, 0.8, (h, n))
    ov[..., 2] = rng.normal(0, 0.05, (h, n))
    ov[..., 4] = 12 + rng.normal(0, 2, (h, n))
    ov[..., 5] = rng.normal(-3, 2, (h, n))
    noise = rng.normal(0, 1, (h, n, 5)) * np.array([0.3, 1e-3, 1e-2, 1e-3, 0.4])
    ctx = make_ctx([0.0, 0.0, 0.0, 0.0, 15.0], ov, noise, 15.0)
    pols = jnp.asarray(rng.normal(0, 1, (m, h, 2)) * np.array([3.0, 0.05]))
    pragmatic = prefs.make_pragmatic(0.2, f2r.road, True, True, True, True, True, "code", 2, 9, "aligned")
    fast, ref = _both(monkeypatch, prefs, lambda: pragmatic(num, ctx, pols))
    np.testing.assert_allclose(fast, ref, rtol=1e-10, atol=1e-9)
    with_shared = np.asarray(pragmatic(num, {**ctx, "shared": prefs.shared_terms(ctx["ov_obs"], ctx["ego_noise"])}, pols))
    np.testing.assert_allclose(with_shared, fast, rtol=1e-13, atol=1e-10)


# ----------------------------------------------------------------------------------------------
# Norm projection (docs/model_choices.md, "Tournament projection")
# ----------------------------------------------------------------------------------------------


def _predict_benign(projection, n_norm=32, particles=1000):
    sc = build("benign")
    num = numeric(resolve("published", "full"))
    p_n = make_normative_probability(sc.other_norms)
    o = sc.other
    ov = jnp.tile(jnp.array([o.x, o.y, o.theta, o.delta, o.v, 0.0, 0.0]), (particles, 1))
    pred = jax.jit(make_predict(make_transition(p_n, n_norm, 20, sc.dt, projection), 30))
    return np.asarray(pred(num, ov, jax.random.key(0)))


def test_held_steering_angle_projection_keeps_oncoming_predictions_in_lane():
    held_ctrl = _predict_benign("held-controls")
    held_angle = _predict_benign("held-steering-angle")
    out = {k: np.mean(np.abs(t[9, :, 1] - 3.65) > 0.965) for k, t in (("ctrl", held_ctrl), ("angle", held_angle))}
    # measured (1000 particles, key 0): ~0.85 vs ~0.13 of the particles outside the normal band after 2 s
    assert out["angle"] < 0.3 < 0.7 < out["ctrl"]


def test_projection_choice_is_inert_without_norm_conditioning():
    np.testing.assert_array_equal(_predict_benign("held-controls", n_norm=1, particles=200),
                                  _predict_benign("held-steering-angle", n_norm=1, particles=200))


def test_unknown_projection_is_refused():
    with pytest.raises(ValueError, match="norm projection"):
        make_transition(make_normative_probability(()), 32, 20, 0.2, "held-nothing")


# ----------------------------------------------------------------------------------------------
# Lazy tournament draw (aidm.agent.prediction.lazy_gumbel_argmax)
# ----------------------------------------------------------------------------------------------


def test_lazy_gumbel_argmax_equals_argmax_with_levels_infinities_and_ties():
    import aidm.agent.prediction as pred_mod

    rng = np.random.default_rng(5)
    p, m = 300, 32
    g = rng.gumbel(size=(p, m))
    levels = np.array([1.0, 1e-3, 1e-5, 2e-3, 0.0])
    with np.errstate(divide="ignore"):
        log_w = np.log(rng.choice(levels, size=(p, m), p=[0.7, 0.1, 0.1, 0.05, 0.05]))
    log_w[:5] = -np.inf  # every weight 0: argmax's first index
    g[5:10] = 0.0  # equal scores inside a row: first index too
    log_w[5:10] = 0.0
    upper = g + np.maximum(log_w, np.log(rng.choice([1.0, 0.5], size=(p, m))))  # any valid bound >= exact
    def exact(rows, cands):
        lw = jnp.asarray(log_w)
        return jnp.take_along_axis(jnp.take(lw, rows, axis=0, mode="clip"), cands, axis=-1)

    for first, second, second_batch in [(1, 0, 16), (2, 0, 16), (3, 0, 16), (1, 3, 16), (1, 3, 5), (2, 2, 7), (1, 31, 16), (1, 40, 3)]:
        got = np.asarray(pred_mod.lazy_gumbel_argmax(jnp.asarray(g), jnp.asarray(upper), exact, first=first, batch=8,
                                                     second=second, second_batch=second_batch))
        np.testing.assert_array_equal(got, np.argmax(g + log_w, axis=-1), err_msg=f"{first=} {second=} {second_batch=}")


@pytest.mark.parametrize("scenario", ["front-to-rear", "lateral-incursion", "intersection"])
def test_lazy_tournament_draws_the_same_particles_as_the_full_draw(monkeypatch, scenario):
    """The lazy draw against every projection + jax.random.categorical, over a 30-step prediction
    (the winners must coincide, so the trajectories are equal to rounding)."""
    import aidm.agent.prediction as pred_mod

    sc = build(scenario, **({"speed": 15.0, "gap": 1.5} if scenario == "front-to-rear" else {}))
    num = numeric(resolve("published", "full", None, sc.driver_overrides))
    p_n = make_normative_probability(sc.other_norms)
    o = sc.other
    ov = jnp.tile(jnp.array([o.x, o.y, o.theta, o.delta, o.v, 0.0, 0.0]), (75, 1))

    def run():
        return np.asarray(jax.jit(make_predict(make_transition(p_n, 32, 20, sc.dt), 30))(num, ov, jax.random.key(3)))

    fast, ref = _both(monkeypatch, pred_mod, run)
    np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("scenario", ["front-to-rear", "lateral-incursion"])
def test_prediction_draws_each_step_from_its_own_key(scenario):
    """The prediction draws all its steps' random numbers before the loop; the trajectories
    equal a loop of transitions that draw inside each step from the same keys (to rounding:
    XLA may contract the noise scaling into a fused multiply-add differently)."""
    sc = build(scenario, **({"speed": 15.0, "gap": 1.5} if scenario == "front-to-rear" else {}))
    num = numeric(resolve("published", "full", None, sc.driver_overrides))
    p_n = make_normative_probability(sc.other_norms)
    o = sc.other
    ov = jnp.tile(jnp.array([o.x, o.y, o.theta, o.delta, o.v, 0.0, 0.0]), (75, 1))
    ov = ov.at[:, 5].add(jax.random.normal(jax.random.key(1), (75,)) * 0.3)
    transition = make_transition(p_n, 32, 20, sc.dt)
    key = jax.random.key(5)
    batched = np.asarray(jax.jit(make_predict(transition, 30))(num, ov, key))

    def in_loop(num, ov, key):
        def body(state, k):
            nxt = transition(num, state, k, num.prediction.noise_pred_fac)
            return nxt, nxt

        return jax.lax.scan(body, ov, jax.random.split(key, 30))[1]

    looped = np.asarray(jax.jit(in_loop)(num, ov, key))
    np.testing.assert_allclose(batched, looped, rtol=1e-12, atol=1e-9)


def test_normative_probability_never_exceeds_the_lazy_bound():
    """The lazy draw bounds every p_n by prediction.P_N_MAX; every norm kind of every shipped
    scenario, at extreme parameter values, stays below it."""
    import aidm.agent.prediction as pred_mod

    rng = np.random.default_rng(7)
    states = jnp.asarray(np.stack([rng.uniform(-300, 300, 5000), rng.uniform(-30, 30, 5000), rng.uniform(-4, 4, 5000),
                                   rng.uniform(-0.8, 0.8, 5000), rng.uniform(0, 60, 5000)], -1))
    for name in ("front-to-rear", "lateral-incursion", "benign", "intersection"):
        sc = build(name, **({"speed": 15.0, "gap": 1.5} if name == "front-to-rear" else {}))
        p_n = make_normative_probability(sc.other_norms)
        for marginal, factor in ((1e-3, 1e-2), (1.0, 1.0), (1e-9, 1e-9)):
            num = numeric(resolve("published", "full", {"prediction": {"marginal_level": marginal, "violation_factor": factor}},
                                  sc.driver_overrides))
            assert float(jnp.max(p_n(num, states))) <= pred_mod.P_N_MAX


@pytest.mark.parametrize("ego0", [[0.0, 0.0, 0.0, 0.0, 15.0], [3.0, -1.0, 0.4, 0.2, 2.0]])
def test_ego_rollout_by_light_scans_equals_bicycle_steps(monkeypatch, published, ego0):
    """Policies reaching the acceleration, steering-rate and steering-angle limits and stopping
    the car: the rearranged roll-out equals the scan of bicycle steps."""
    rng = np.random.default_rng(11)
    pols = jnp.asarray(rng.normal(size=(60, 30, 2)) * np.array([6.0, 0.8]))
    num = numeric(published)
    fast, ref = _both(monkeypatch, prefs, lambda: prefs.ego_rollout(num, 0.2, jnp.asarray(ego0), pols))
    assert fast.shape == (60, 30, 5)
    np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)


def test_closed_form_held_speed_arc_equals_the_stepped_projection():
    """The tournament's default projection (held steering angle, held speed) in closed form
    against H_n - 1 stepped bicycle steps, from random states (straight, nearly straight,
    turning at the limit, standing)."""
    from aidm.world.vehicle import roll_held_controls, roll_held_speed_and_angle

    rng = np.random.default_rng(0)
    n = 4000
    de = np.concatenate([rng.normal(0, 0.3, n // 2), rng.normal(0, 1e-9, n // 4), np.zeros(n - n // 2 - n // 4)])
    de[:50] = np.pi / 4
    st = np.stack([rng.normal(0, 50, n), rng.normal(0, 5, n), rng.normal(0, 1, n), de, np.abs(rng.normal(15, 10, n))], 1)
    st[::7, 4] = 0.0
    stepped = roll_held_controls(jnp.asarray(st), jnp.zeros(n), None, 19, 0.2, 2.1, 2.1, 8.0, 1.22, np.pi / 4, 60.0)
    closed = roll_held_speed_and_angle(jnp.asarray(st), 19, 0.2, 2.1, 2.1, np.pi / 4)
    np.testing.assert_allclose(np.asarray(closed), np.asarray(stepped), rtol=0, atol=1e-10)


@pytest.mark.parametrize("scenario", ["front-to-rear", "lateral-incursion"])
def test_default_projection_prediction_equals_the_stepped_reference(monkeypatch, scenario):
    """A 30-step prediction under the default projection: the closed-form arc and the lazy draw
    against stepped bicycle projections and jax.random.categorical (same winners)."""
    import aidm.agent.prediction as pred_mod

    sc = build(scenario, **({"speed": 15.0, "gap": 1.5} if scenario == "front-to-rear" else {}))
    num = numeric(resolve("published", "full", None, sc.driver_overrides))
    p_n = make_normative_probability(sc.other_norms)
    o = sc.other
    ov = jnp.tile(jnp.array([o.x, o.y, o.theta, o.delta, o.v, 0.0, 0.0]), (75, 1))

    def run():
        tr = make_transition(p_n, 32, 20, sc.dt, "held-steering-angle", "held-speed")
        return np.asarray(jax.jit(make_predict(tr, 30))(num, ov, jax.random.key(3)))

    fast, ref = _both(monkeypatch, pred_mod, run)
    np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("scenario", ["front-to-rear", "lateral-incursion", "intersection"])
def test_lazy_and_full_draws_pick_the_same_winners_under_the_closed_form_projection(scenario):
    """``draw="auto"`` projects every candidate when the projection is the closed-form arc and
    takes one argmax; the lazy draw must give the same 30-step prediction (the same winners;
    states equal to rounding, since XLA fuses the two programs differently)."""
    sc = build(scenario, **({"speed": 15.0, "gap": 1.5} if scenario == "front-to-rear" else {}))
    num = numeric(resolve("published", "full", None, sc.driver_overrides))
    p_n = make_normative_probability(sc.other_norms)
    o = sc.other
    ov = jnp.tile(jnp.array([o.x, o.y, o.theta, o.delta, o.v, 0.0, 0.0]), (75, 1))
    ov = ov.at[:, 1].add(jax.random.normal(jax.random.key(2), (75,)) * 0.4).at[:, 5].add(jax.random.normal(jax.random.key(1), (75,)))
    out = {}
    for draw in ("lazy", "full", "auto"):
        tr = make_transition(p_n, 32, 20, sc.dt, "held-steering-angle", "held-speed", draw=draw)
        out[draw] = np.asarray(jax.jit(make_predict(tr, 30))(num, ov, jax.random.key(4)))
    np.testing.assert_allclose(out["full"], out["lazy"], rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(out["auto"], out["full"])


def test_unknown_tournament_draw_is_refused():
    with pytest.raises(ValueError, match="tournament draw 'greedy'"):
        make_transition(make_normative_probability(()), 32, 20, 0.2, draw="greedy")
