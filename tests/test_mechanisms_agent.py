"""Mechanisms of the driver (aidm.agent), each tested in isolation.

Model: docs/model.md §1 (observation model, looming threshold), §2 (belief), §3 (tournament),
§5 (CEM, pedal constraints; published values from the paper's Source Data), §4
(preferences, epistemic value), §6 (evidence accumulation). Shapes are kept small: JAX
compilation dominates the run time.
"""

from __future__ import annotations

import ast
import functools
import inspect
import math
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

import aidm  # noqa: F401  (float64)
from aidm.agent import accumulator
from aidm.agent import layout as L
from aidm.agent.belief import initial_particles, make_update
from aidm.agent.bundle import numeric
from aidm.agent.params import DriverParams
from aidm.agent.epistemic import epistemic_per_step as _epistemic_per_step
from aidm.agent.epistemic import estimator_full as _estimator_full
from aidm.agent.norms import make_normative_probability
from aidm.agent.pedals import project
from aidm.agent.perception import looming, looming_applicable, perceive, planning_sds, state_sds
from aidm.agent.planner import make_cem
from aidm.agent.prediction import make_transition
from aidm.agent.presets import VARIANTS, ConfigError, resolve
from aidm.world.norms import LaneNorm
from aidm.world.scripts import ConstantScript
from aidm.world.vehicle import bicycle_step
from aidm.world.world import World

estimator_full = jax.jit(_estimator_full)
epistemic_per_step = jax.jit(_epistemic_per_step)

DT = 0.2
D_WIDTH = 1.72
PHI0 = 0.00215


# module level: hypothesis probes a test's first argument with hasattr() (see the Bundle xfail)
NUM_PUB = numeric(resolve("published"))
NUM_DOC = numeric(resolve("documented"))


def floats(lo, hi):
    # XLA-CPU flushes subnormals to zero; they are irrelevant to the model.
    return st.floats(lo, hi, allow_nan=False, allow_subnormal=False)


# ==============================================================================================
# Presets (aidm.agent.presets)
# ==============================================================================================


@pytest.mark.parametrize(
    "overrides,field",
    [
        ({"planner": {"bogus": 1}}, "planner.bogus"),
        ({"nonsense": {}}, "nonsense"),
        ({"planner": {"pedals": {"a_neutrl": -0.2}}}, "planner.pedals.a_neutrl"),
        ({"prediction": {"n_norm": 0}}, "prediction.n_norm"),
        ({"perception": {"looming_threshold": -1.0}}, "perception.looming_threshold"),
        ({"planner": {"pedals": {"a_neutral": 0.5}}}, "planner.pedals.a_neutral"),
        ({"accumulator": {"log10_rate": 99.0}}, "accumulator.log10_rate"),
        ({"planner": {"elite_fraction": 1.5}}, "planner.elite_fraction"),
        ({"belief": {"bandwidth_rule": "magic"}}, "belief.bandwidth_rule"),
        # wrong types are refused, not coerced (lax mode made `true` one particle)
        ({"belief": {"n_particles": True}}, "belief.n_particles"),
        ({"belief": {"n_particles": "75"}}, "belief.n_particles"),
        ({"perception": {"looming_threshold": "0.002"}}, "perception.looming_threshold"),
        ({"planner": {"pedals": {"enabled": "no"}}}, "planner.pedals.enabled"),
        ({"planner": {"pedals": {"enabled": 1}}}, "planner.pedals.enabled"),
    ],
)
def test_resolve_rejects_bad_fields_naming_them(overrides, field):
    with pytest.raises(ConfigError) as err:
        resolve("published", overrides=overrides)
    msg = str(err.value)
    assert field in msg
    assert "\n" not in msg


def test_a_json_record_of_the_parameters_reads_back_identical():
    """JSON has no infinity: json_safe writes "inf", the strict models read exactly that back."""
    import json

    from aidm._model import json_safe

    params = resolve("published")
    assert math.isinf(params.planner.pedals.brake_apply_step)
    record = json.loads(json.dumps(json_safe(params.model_dump())))
    assert record["planner"]["pedals"]["brake_apply_step"] == "inf"
    assert DriverParams.model_validate(record) == params
    with pytest.raises(Exception, match="brake_apply_step"):
        DriverParams.model_validate({"planner": {"pedals": {"brake_apply_step": "infinite"}}})


def test_resolve_accepts_an_int_where_a_float_is_expected():
    params = resolve("published", overrides={"perception": {"looming_threshold": 1}})
    assert params.perception.looming_threshold == 1.0


def test_resolve_rejects_unknown_variant_and_preset():
    with pytest.raises(ConfigError, match=r"^variant: .*no-such-variant"):
        resolve("published", "no-such-variant")
    with pytest.raises(ConfigError, match=r"^preset: .*paper"):
        resolve("paper")


@pytest.mark.parametrize("variant", sorted(VARIANTS))
@pytest.mark.parametrize("preset", ["published", "documented"])
def test_every_variant_resolves_and_applies_its_override(preset, variant):
    params = resolve(preset, variant)

    def check(model, over):
        for k, v in over.items():
            if isinstance(v, dict):
                check(getattr(model, k), v)
            else:
                assert getattr(model, k) == v, (variant, k)

    check(params, VARIANTS[variant])


def test_documented_preset_values(documented, published):
    assert documented.planner.pedals.a_neutral == -0.1
    assert documented.preferences.g_leave_road == -5000.0
    assert published.planner.pedals.a_neutral == -0.2
    assert published.preferences.g_leave_road == -15000.0


def test_scenario_overrides_apply_to_published_only(f2r):
    pub = resolve("published", scenario_overrides=f2r.driver_overrides)
    doc = resolve("documented", scenario_overrides=f2r.driver_overrides)
    assert pub.prediction.w_sd_model == 0.0045
    assert doc.prediction.w_sd_model == 0.4575
    # user overrides win over the variant
    assert resolve("published", "no-norms", overrides={"prediction": {"n_norm": 3}}).prediction.n_norm == 3


def test_numeric_bundle_holds_every_float_and_no_switch(published):
    num = numeric(published)
    assert float(num.planner.pedals.a_neutral) == -0.2
    assert float(num.perception.looming_threshold) == PHI0
    assert "n_norm" not in num.prediction and "enabled" not in num.accumulator
    assert all(x.dtype == jnp.float64 for x in jax.tree_util.tree_leaves(num))


def test_bundle_missing_attribute_is_attribute_error(num_published):
    import copy

    assert not hasattr(num_published, "no_such_field")
    clone = copy.deepcopy(num_published)
    assert float(clone.planner.pedals.a_neutral) == -0.2


# ==============================================================================================
# Looming perception (docs/model.md §1.2, §1.5)
# ==============================================================================================

_looming = jax.jit(looming)


def _lon_vc(t, lon0, vc0, ac):
    return lon0 - vc0 * t - 0.5 * ac * t**2, vc0 + ac * t


@settings(deadline=None, max_examples=60)
@given(lon0=floats(3.0, 150.0), vc0=floats(-20.0, 20.0), ac=floats(-8.0, 8.0))
def test_looming_rates_match_finite_differences(lon0, vc0, ac):
    h = 1e-4
    ts = jnp.asarray([-h, 0.0, h])
    lon, vc = _lon_vc(ts, lon0, vc0, ac)
    phi, dphi, ddphi = (np.asarray(a) for a in _looming(lon, vc, jnp.full(3, ac), D_WIDTH))
    fd_dphi = (phi[2] - phi[0]) / (2 * h)
    fd_ddphi = (dphi[2] - dphi[0]) / (2 * h)
    assert dphi[1] == pytest.approx(fd_dphi, rel=1e-5, abs=1e-9)
    assert ddphi[1] == pytest.approx(fd_ddphi, rel=1e-5, abs=1e-8)
    # closed forms of docs/model.md §1.2
    den = lon0**2 + D_WIDTH**2 / 4
    assert phi[1] == pytest.approx(2 * math.atan(D_WIDTH / (2 * lon0)), rel=1e-14)
    assert dphi[1] == pytest.approx(D_WIDTH * vc0 / den, rel=1e-12, abs=1e-15)


def _obs(ego_x=0.0, ego_v=15.0, ov_x=30.0, ov_y=0.0, ov_v=15.0, ov_a=0.0):
    return jnp.asarray([ego_x, 0.0, 0.0, 0.0, ego_v, ov_x, ov_y, 0.0, 0.0, ov_v, ov_a, 0.0])


_PERCEIVE_KW = set(inspect.signature(perceive).parameters)


def _perc(num, s, a_ego=0.0, use_looming=True, observation=True, ddphi_mode=None):
    """perceive() of a physical observation (``observation=True``) or of a particle's
    predicted observation. The keyword switches are passed where ``perceive`` has them."""
    app = looming_applicable(s, num, D_WIDTH)
    m, sd = _perceive_fn(use_looming, observation, ddphi_mode)(s, a_ego, num, app)
    return np.asarray(m), np.asarray(sd), bool(app)


@functools.lru_cache(maxsize=None)
def _perceive_fn(use_looming, observation, ddphi_mode):
    kw = {}
    if "observation" in _PERCEIVE_KW:
        kw["observation"] = observation
    if ddphi_mode is not None and "ddphi_mode" in _PERCEIVE_KW:
        kw["ddphi_mode"] = ddphi_mode
    return jax.jit(lambda s, a, num, app: perceive(s, a, num, D_WIDTH, use_looming, app, **kw))


_SUB = [(30.0, 0.5), (30.0, -0.5), (60.0, 3.0), (90.0, 5.0), (15.0, 0.05)]


def _sub_case(dx, v_c):
    den = dx**2 + D_WIDTH**2 / 4
    assert abs(D_WIDTH * v_c / den) < PHI0  # the cases are below threshold
    return _obs(ov_x=dx, ov_v=15.0 - v_c, ov_a=-3.0), den


@pytest.mark.parametrize("dx,v_c", _SUB)
def test_threshold_zeroes_subthreshold_observation(num_published, dx, v_c):
    s, _ = _sub_case(dx, v_c)
    m, sd, app = _perc(num_published, s, a_ego=1.0, observation=True)
    assert app
    assert m[6] == 0.0 and m[7] == 0.0  # dphi, ddphi means: nothing of the relative motion is seen
    assert sd[6] == pytest.approx(2 * PHI0)  # 2 dphi_0 below threshold
    assert sd[7] == pytest.approx(float(num_published.perception.subthreshold_ddphi_sd))
    assert m[5] == pytest.approx(2 * math.atan(D_WIDTH / (2 * dx)), rel=1e-14)  # phi always true
    np.testing.assert_array_equal(m[:5], np.asarray(s[:5]))


@pytest.mark.parametrize("dx,v_c", _SUB)
def test_threshold_subthreshold_particle_prediction(num_published, dx, v_c):
    """A particle's predicted observation below threshold: dphi mean 0; ddphi mean 0 ('zero')
    or its value at zero relative velocity d a_c / D ('zero-velocity', the default)."""
    s, den = _sub_case(dx, v_c)
    a_ego, a_ov = 1.0, -3.0
    m, sd, _ = _perc(num_published, s, a_ego=a_ego, observation=False, ddphi_mode="zero")
    assert m[6] == 0.0 and m[7] == 0.0
    assert sd[6] == pytest.approx(2 * PHI0)
    if "ddphi_mode" in _PERCEIVE_KW:
        m, _, _ = _perc(num_published, s, a_ego=a_ego, observation=False, ddphi_mode="zero-velocity")
        assert m[6] == 0.0
        assert m[7] == pytest.approx(D_WIDTH * (a_ego - a_ov) / den, rel=1e-12)


def test_subthreshold_ddphi_sd_in_angle_or_acceleration_space(num_published):
    """'angle': one sd at every distance, so the lead-acceleration spread it allows grows as
    D/d; 'acceleration': subthreshold_accel_sd at every distance once mapped back by D/d.
    The particle's distance sets the sd (here through perceive, centre distance dx)."""
    from aidm.agent.perception import subthreshold_ddphi_sd

    p = num_published.perception
    for dx, v_c in _SUB:
        s, den = _sub_case(dx, v_c)
        _, sd_angle, _ = _perc(num_published, s, a_ego=0.0, observation=False, ddphi_mode="zero")
        assert sd_angle[7] == pytest.approx(float(p.subthreshold_ddphi_sd))
        # the ego is at x = 0, the OV's centre at dx: lon = dx
        got = float(subthreshold_ddphi_sd(num_published, jnp.asarray(dx), D_WIDTH, "acceleration"))
        assert got * den / D_WIDTH == pytest.approx(float(p.subthreshold_accel_sd), rel=1e-12)
        _, sd_acc = jax.jit(lambda s, num: perceive(s, 0.0, num, D_WIDTH, True, True, sd_space="acceleration"))(s, num_published)
        assert float(sd_acc[7]) == pytest.approx(got, rel=1e-12)
    # the calibrated angle-space sd and the 0.2 m/s^2 spread agree at the 15 m/s, 1.5 s distance
    d26 = 26.7**2 + D_WIDTH**2 / 4
    assert float(p.subthreshold_ddphi_sd) * d26 / D_WIDTH == pytest.approx(0.2, rel=0.05)
    with pytest.raises(ValueError, match="subthreshold_ddphi_sd_space"):
        subthreshold_ddphi_sd(num_published, jnp.asarray(10.0), D_WIDTH, "distance")


@pytest.mark.parametrize("observation", [True, False])
@pytest.mark.parametrize("dx,v_c,a_ov,a_ego", [(30.0, 2.0, -3.0, 0.0), (60.0, 6.0, 0.0, -1.0), (15.0, -1.0, 2.0, 0.5), (10.0, 3.0, -6.0, -2.0)])
def test_threshold_passes_true_values_above(num_published, dx, v_c, a_ov, a_ego, observation):
    den = dx**2 + D_WIDTH**2 / 4
    assert abs(D_WIDTH * v_c / den) > PHI0
    s = _obs(ov_x=dx, ov_v=15.0 - v_c, ov_a=a_ov)
    m, sd, _ = _perc(num_published, s, a_ego=a_ego, observation=observation)
    phi, dphi, ddphi = (float(x) for x in looming(dx, v_c, a_ego - a_ov, D_WIDTH))
    assert m[6] == pytest.approx(dphi, rel=1e-13) and m[6] != 0
    assert m[7] == pytest.approx(ddphi, rel=1e-13)
    assert m[6] == pytest.approx(D_WIDTH * v_c / den, rel=1e-12)
    assert sd[6] == pytest.approx(1e-3 * 0.01)  # d_LA_sd x perc_noise_factor
    # the OV lateral channels are observed directly
    np.testing.assert_array_equal(m[8:], np.asarray(s)[[L.OV_Y, L.OV_TH, L.OV_DE, L.OV_W]])


def test_state_layout_when_looming_off_or_not_applicable(num_published):
    s = _obs(ov_x=30.0, ov_v=10.0)
    m, sd, _ = _perc(num_published, s, use_looming=False)
    np.testing.assert_array_equal(m, np.asarray(s))
    np.testing.assert_allclose(sd, np.asarray(state_sds(num_published)))
    behind = _obs(ov_x=-30.0, ov_v=10.0)
    m, sd, app = _perc(num_published, behind)
    assert not app
    np.testing.assert_array_equal(m, np.asarray(behind))
    beside = _obs(ov_x=30.0, ov_y=3 * D_WIDTH + 0.01)
    assert not _perc(num_published, beside)[2]
    assert _perc(num_published, _obs(ov_x=30.0, ov_y=3 * D_WIDTH - 0.01))[2]


def test_perception_delay_front_to_rear_15ms_gap_1p5(num_published, f2r):
    """Detection is the first step with v_c > phi0 (dx^2 + d^2/4)/d, centre-to-centre dx
    (docs/model.md §1.1, §1.5; the review's check on the deposit); at 15 m/s, 1.5 s gap that is t = 1.0 s (0.2 s after onset)."""
    world = World(f2r)
    s = world.reset()
    true_step, perceived_step = None, None
    for k in range(12):
        obs = jnp.asarray(np.concatenate([s.ego, s.other]))
        dx = s.other[0] - s.ego[0]
        v_c = s.ego[4] - s.other[4]
        exceeds = v_c > PHI0 * (dx**2 + D_WIDTH**2 / 4) / D_WIDTH
        m, sd, app = _perc(num_published, obs, a_ego=0.0)
        assert app
        if true_step is None and exceeds:
            true_step = k
        if perceived_step is None and m[6] != 0.0:
            perceived_step = k
        if perceived_step is None:
            assert m[6] == 0.0 and m[7] == 0.0
        else:  # once detected, the true looming values
            assert m[6] == pytest.approx(D_WIDTH * v_c / (dx**2 + D_WIDTH**2 / 4), rel=1e-12)
        s = world.step(s, np.zeros(2))
    assert true_step is not None and true_step == perceived_step
    assert perceived_step == 5  # t = 1.0 s; the lead starts braking on the 0.6 -> 0.8 s step


# ==============================================================================================
# Pragmatic value (docs/model.md §4): every component has maximum 0
# ==============================================================================================

H_P, N_P, M_P = 6, 4, 3  # horizon, particles, policies of the pragmatic tests (one compilation)


def _random_case(seed, near, noise_scale):
    rng = np.random.default_rng(seed)
    ego0 = np.array([0.0, rng.uniform(-3, 8), rng.uniform(-math.pi, math.pi) * rng.integers(0, 2),
                     rng.uniform(-0.7, 0.7), rng.uniform(0, 30)])
    pol = np.stack([rng.uniform(-9, 9, (M_P, H_P)), rng.uniform(-1.3, 1.3, (M_P, H_P))], axis=-1)
    spread = 6.0 if near else 60.0
    ov = np.stack([
        rng.uniform(-spread, spread, (H_P, N_P)) + ego0[4] * DT * np.arange(1, H_P + 1)[:, None],
        ego0[1] + rng.uniform(-4, 4, (H_P, N_P)),
        rng.uniform(-math.pi, math.pi, (H_P, N_P)),
        rng.uniform(-0.7, 0.7, (H_P, N_P)),
        rng.uniform(0, 30, (H_P, N_P)),
        rng.uniform(-10, 6, (H_P, N_P)),
        rng.uniform(-1, 1, (H_P, N_P)),
    ], axis=-1)
    noise = rng.normal(size=(H_P, N_P, 5)) * noise_scale
    return ego0, pol, ov, noise, rng.uniform(0, 30)


@settings(deadline=None, max_examples=60)
@given(seed=st.integers(0, 2**32 - 1), near=st.booleans(), noise_scale=st.sampled_from([0.0, 1e-3, 0.3]))
def test_pragmatic_components_have_maximum_zero(pragmatic_published, num_published, tools, seed, near, noise_scale):
    ego0, pol, ov, noise, vdes = _random_case(seed, near, noise_scale)
    comps = np.asarray(pragmatic_published(num_published, tools.make_ctx(ego0, ov, noise, vdes), jnp.asarray(pol)))
    assert comps.shape == (M_P, 7)
    assert np.all(np.isfinite(comps))
    assert np.all(comps <= 0.0), comps


def _empty_world_ctx(tools, v=15.0, ov_x=-300.0, ov_y=0.0, ov_v=15.0, y=0.0):
    ego0 = np.array([0.0, y, 0.0, 0.0, v])
    ov = np.tile(np.array([ov_x, ov_y, 0.0, 0.0, ov_v, 0.0, 0.0]), (H_P, N_P, 1))
    return tools.make_ctx(ego0, ov, np.zeros((H_P, N_P, 5)), v)


@pytest.mark.parametrize("ov_x", [-300.0, -30.0, 5000.0])
def test_zero_policy_in_empty_world_scores_exactly_zero(pragmatic_published, num_published, tools, ov_x):
    comps = np.asarray(pragmatic_published(num_published, _empty_world_ctx(tools, ov_x=ov_x), jnp.zeros((M_P, H_P, 2))))
    np.testing.assert_array_equal(comps[:, :5], 0.0)  # speed, effort, steering, lateral, heading
    assert np.all(comps[:, 5] == 0.0)  # gaze: inert
    assert np.all(comps[:, 6] == 0.0)  # OV far behind / far ahead at the same speed: no conflict


def test_pragmatic_components_react_to_their_inputs(pragmatic_published, num_published, tools):
    prag = lambda ctx, pol: np.asarray(pragmatic_published(num_published, ctx, jnp.asarray(pol)))  # noqa: E731
    zeros = np.zeros((M_P, H_P, 2))
    # speed: 1 m/s too slow, every step
    c = prag({**_empty_world_ctx(tools), "desired_speed": jnp.asarray(16.0, dtype=jnp.float64)}, zeros)
    assert c[0, 0] == pytest.approx(H_P * -0.5 * (1.0 / 0.5) ** 2)
    # effort: braking -1 m/s^2 (code form: positive accelerations doubled)
    brake = zeros.copy()
    brake[..., 0] = -1.0
    gas = zeros.copy()
    gas[..., 0] = 1.0
    c_b, c_g = prag(_empty_world_ctx(tools), brake), prag(_empty_world_ctx(tools), gas)
    assert c_b[0, 1] == pytest.approx(H_P * -0.5 * (1.0 / 0.1) ** 2)
    assert c_g[0, 1] == pytest.approx(4 * c_b[0, 1])
    # steering rate
    steer = zeros.copy()
    steer[:, 0, 1] = 0.02
    assert prag(_empty_world_ctx(tools), steer)[0, 2] == pytest.approx(-0.5)
    # lateral: triangular inside the lane, 0 at the adjacent same-direction lane centre
    x0 = (3.65 - D_WIDTH) / 2
    assert prag(_empty_world_ctx(tools, y=0.5), zeros)[0, 3] == pytest.approx(H_P * 0.5 / x0 * -1000.0)
    assert prag(_empty_world_ctx(tools, y=3.65), zeros)[0, 3] == 0.0
    assert prag(_empty_world_ctx(tools, y=-1.5), zeros)[0, 3] == pytest.approx(H_P * -15000.0)  # off road


def test_collision_component_in_path_vs_far_to_the_side(pragmatic_published, num_published, tools):
    zeros = jnp.zeros((M_P, H_P, 2))
    x_ego = 15.0 * DT * np.arange(1, H_P + 1)
    ov = np.zeros((H_P, N_P, 7))
    ov[..., 0] = x_ego[:, None] + 3.0  # 3 m ahead (centre to centre): inside the 1.15-inflated box
    ov[..., 4] = 15.0
    ctx = tools.make_ctx([0, 0, 0, 0, 15.0], ov, np.zeros((H_P, N_P, 5)), 15.0)
    in_path = np.asarray(pragmatic_published(num_published, ctx, zeros))[:, 6]
    assert np.all(in_path <= H_P * -10000.0 * 0.2)  # g_C x severity floor, every step
    for lateral in (10.0, 3.65, -3.65):  # far to the side, or alongside in the adjacent lane
        side = ov.copy()
        side[..., 1] = lateral
        ctx = tools.make_ctx([0, 0, 0, 0, 15.0], side, np.zeros((H_P, N_P, 5)), 15.0)
        assert np.all(np.asarray(pragmatic_published(num_published, ctx, zeros))[:, 6] == 0.0)


@pytest.mark.parametrize("k", range(H_P))
@pytest.mark.parametrize("dv", [0.0, 5.0])
def test_collision_running_minimum(pragmatic_published, num_published, tools, k, dv):
    """A single predicted collision at step k (0-based) costs (H - k) x g_C x severity (SI Eq. 47)."""
    v = 10.0
    x_ego = v * DT * np.arange(1, H_P + 1)
    ov = np.zeros((H_P, N_P, 7))
    ov[..., 0] = x_ego[:, None]
    ov[..., 1] = 40.0  # far to the side ...
    ov[k, :, 1] = 0.0  # ... except at step k, where it overlaps the ego (lon = 0: no safety/tau term)
    ov[..., 4] = v - dv
    ctx = tools.make_ctx([0, 0, 0, 0, v], ov, np.zeros((H_P, N_P, 5)), v)
    comps = np.asarray(pragmatic_published(num_published, ctx, jnp.zeros((M_P, H_P, 2))))
    severity = 0.2 + 0.8 * dv / 10.0
    assert comps[0, 6] == pytest.approx((H_P - k) * -10000.0 * severity, rel=1e-12)


@pytest.fixture(scope="module")
def pragmatic_documented(documented, f2r, tools):
    return tools.build_pragmatic(documented, f2r.road)


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), near=st.booleans())
def test_documented_pragmatic_non_conflict_components_have_maximum_zero(pragmatic_documented, tools, seed, near):
    ego0, pol, ov, noise, vdes = _random_case(seed, near, 1e-3)
    comps = np.asarray(pragmatic_documented(NUM_DOC, tools.make_ctx(ego0, ov, noise, vdes), jnp.asarray(pol)))
    assert np.all(np.isfinite(comps))
    assert np.all(comps[:, :6] <= 0.0)


def test_documented_collision_component_has_maximum_zero(pragmatic_documented, tools):
    v_ego, v_ov, gap = 10.0, 13.0, 5.0  # lead 5 m ahead (centre to centre), 3 m/s faster
    x_ego = v_ego * DT * np.arange(1, H_P + 1)
    ov = np.zeros((H_P, N_P, 7))
    ov[..., 0] = x_ego[:, None] + gap
    ov[..., 4] = v_ov
    ctx = tools.make_ctx([0, 0, 0, 0, v_ego], ov, np.zeros((H_P, N_P, 5)), v_ego)
    comps = np.asarray(pragmatic_documented(NUM_DOC, ctx, jnp.zeros((M_P, H_P, 2))))
    assert np.all(comps[:, 6] <= 0.0), comps[:, 6]


def test_published_safety_term_same_case_is_a_cost(pragmatic_published, num_published, tools):
    # the same situation under the code severity |v_e cos - v_o cos| >= 0 is penalised
    v_ego, v_ov, gap = 10.0, 13.0, 5.0
    ov = np.zeros((H_P, N_P, 7))
    ov[..., 0] = v_ego * DT * np.arange(1, H_P + 1)[:, None] + gap
    ov[..., 4] = v_ov
    ctx = tools.make_ctx([0, 0, 0, 0, v_ego], ov, np.zeros((H_P, N_P, 5)), v_ego)
    comps = np.asarray(pragmatic_published(num_published, ctx, jnp.zeros((M_P, H_P, 2))))
    severity = 0.2 + 0.8 * 3.0 / 10.0
    assert comps[0, 6] == pytest.approx(H_P * 0.5 * -10000.0 * severity, rel=1e-12)


# ==============================================================================================
# Pedal constraints (docs/model.md §5.5-5.6; published values from the paper's Source Data)
# ==============================================================================================

H_PED = 12
_TOL = 1e-9


@jax.jit
def _project_on(num, a, a_prev, count):
    return project(num, True, 1, a, a_prev, count)


@jax.jit
def _project_off(num, a, a_prev, count):
    return project(num, False, 1, a, a_prev, count)


def _side(a, a0):
    return np.where(a > a0 + _TOL, 1, np.where(a < a0 - _TOL, -1, 0))


_acc = floats(-12.0, 12.0)
_seq = st.lists(st.one_of(_acc, st.sampled_from([-0.2, -0.1, 0.0, -8.0, 8.0])), min_size=H_PED, max_size=H_PED)
_start = st.one_of(floats(-8.0, 8.0), st.sampled_from([-0.2, -0.1, 0.0, -6.0, 2.0]))


def _check_projection(num, a0, seq, a_prev, count):
    out, (a_last, c_last) = _project_on(num, jnp.asarray(seq), jnp.asarray(a_prev), jnp.asarray(count))
    out = np.asarray(out)
    full = np.concatenate([[a_prev], out])
    side = _side(full, a0)
    # within the limits; values at a_neutral are exactly a_neutral
    assert np.all(np.abs(out) <= 8.0)
    near = np.abs(out - a0) <= _TOL
    assert np.all(out[near] == a0)
    # never from one side of a_neutral to the other without >= 1 step exactly at a0; starting
    # at a0 with ``count`` steps already held, the side it came from is unknown: leaving needs
    # the hold served
    ref_side, run = side[0], (count if side[0] == 0 else 0)
    for s_k in side[1:]:
        if s_k == 0:
            run += 1
            continue
        if (ref_side == 0 or s_k == -ref_side) and run < 1:
            raise AssertionError(f"crossed a_neutral without the hold: {full} (count {count})")
        ref_side, run = s_k, 0
    # jerk caps (published): brake release <= 3.0, gas increase <= 1.0, any increase <= 3.0
    prev, nxt = full[:-1], full[1:]
    brake = _side(prev, a0) == -1
    gas = _side(prev, a0) == 1
    assert np.all((nxt - prev)[brake] <= 3.0 + 1e-12)
    assert np.all((nxt - prev)[gas & (_side(nxt, a0) == 1)] <= 1.0 + 1e-12)
    assert np.all(nxt - prev <= 3.0 + 1e-12)
    assert float(a_last) == out[-1]
    return out, int(c_last)


@settings(deadline=None, max_examples=200)
@given(seq=_seq, a_prev=_start, count=st.integers(0, 3))
def test_pedal_projection_properties(seq, a_prev, count):
    num_published = NUM_PUB
    a0 = -0.2
    if abs(a_prev - a0) > _TOL:
        count = 0  # the count is only meaningful while at a_neutral
    else:
        a_prev = a0
    out, _ = _check_projection(num_published, a0, seq, a_prev, count)
    # idempotent: projecting a projected sequence from the same start changes nothing
    again, _ = _project_on(num_published, jnp.asarray(out), jnp.asarray(a_prev), jnp.asarray(count))
    np.testing.assert_allclose(np.asarray(again), out, rtol=0, atol=1e-12)
    # disabled (no-pedal-constraints): only clipping to +-a_max
    off, _ = _project_off(num_published, jnp.asarray(seq), jnp.asarray(a_prev), jnp.asarray(count))
    np.testing.assert_array_equal(np.asarray(off), np.clip(seq, -8.0, 8.0))


@settings(deadline=None, max_examples=60)
@given(seq=_seq, a_prev=floats(-8.0, 8.0))
def test_pedal_projection_documented_neutral(seq, a_prev):
    num = NUM_DOC
    if abs(a_prev + 0.1) <= _TOL:
        a_prev = -0.1
    _check_projection(num, -0.1, seq, a_prev, 0)


def test_pedal_projection_source_data_examples(num_published):
    def proj(seq, a_prev, count=0):
        return np.asarray(_project_on(num_published, jnp.asarray(np.r_[seq, np.full(H_PED - len(seq), seq[-1])]),
                                      jnp.asarray(a_prev), jnp.asarray(count))[0])[: len(seq)]

    # cruise (a = 0 counts as gas) -> brake: one step at -0.2, then the brake (Fig 3a: 0, -0.2, -3.145)
    np.testing.assert_allclose(proj([-3.145, -3.145], 0.0), [-0.2, -3.145])
    # hard brake -> gas: release capped at +3 per step, hold at a0, leave a0 upward <= +3
    np.testing.assert_allclose(proj([2.0, 2.0, 2.0, 2.0], -6.0), [-3.0, -0.2, 2.0, 2.0])
    # gas increase capped at +1 per step (Fig 3b: 0 -> +1.0 -> ...)
    np.testing.assert_allclose(proj([3.0, 3.0, 3.0], 0.0), [1.0, 2.0, 3.0])
    # already at a0 with the hold served: may brake at once; with count 0 it must hold first
    np.testing.assert_allclose(proj([-5.0, -5.0], -0.2, count=1), [-5.0, -5.0])
    np.testing.assert_allclose(proj([-5.0, -5.0], -0.2, count=0), [-0.2, -5.0])
    # brake application is not capped, brake release is (+3 per step)
    np.testing.assert_allclose(proj([-7.7, -0.5], -0.5), [-7.7, -4.7])
    # gas release is not capped
    np.testing.assert_allclose(proj([0.5], 3.0), [0.5])


# ==============================================================================================
# Tournament (docs/model.md §3.2)
# ==============================================================================================

P_TOUR = 2000
LANE = (LaneNorm(centre_y=0.0, normal_half_width=(3.65 - D_WIDTH) / 2, marginal_width=0.2 * D_WIDTH),)


@pytest.fixture(scope="module")
def transitions():
    p_lane = make_normative_probability(LANE)
    p_none = make_normative_probability(())
    return {
        (1, "lane"): jax.jit(make_transition(p_lane, 1, 20, DT)),
        (1, "none"): jax.jit(make_transition(p_none, 1, 20, DT)),
        (32, "lane"): jax.jit(make_transition(p_lane, 32, 20, DT)),
    }


def _ov(y=0.0, theta=0.0, v=15.0, a=0.0, w=0.0, n=P_TOUR):
    return jnp.tile(jnp.asarray([30.0, y, theta, 0.0, v, a, w]), (n, 1))


def test_tournament_single_candidate_is_plain_kinematic_sampling(transitions, num_published):
    key = jax.random.key(7)
    for ov in (_ov(y=0.0), _ov(y=2.0, theta=0.05), _ov(y=0.9, theta=0.02, a=-1.0, w=0.1)):
        lane = np.asarray(transitions[(1, "lane")](num_published, ov, key, 1.0))
        none = np.asarray(transitions[(1, "none")](num_published, ov, key, 1.0))
        np.testing.assert_array_equal(lane, none)  # the norm has no effect with M_n = 1
        # the result is one bicycle step with the returned (effective) controls
        vp = num_published.vehicle
        again, a_eff = bicycle_step(ov[:, :5], jnp.asarray(lane[:, 5:7]), DT, vp.lf, vp.lr, vp.a_max, vp.w_max, vp.delta_max, vp.v_max)
        np.testing.assert_allclose(lane[:, :5], np.asarray(again), atol=1e-10)
        np.testing.assert_allclose(lane[:, 5], np.asarray(a_eff), atol=1e-10)


@pytest.mark.parametrize("scale", [1.0, 0.2])
def test_tournament_single_candidate_increments_are_gaussian_random_walk(transitions, num_published, scale):
    ov = _ov(a=0.5, w=-0.05)
    out = np.asarray(transitions[(1, "lane")](num_published, ov, jax.random.key(3), scale))
    da, dw = out[:, 5] - 0.5, out[:, 6] + 0.05
    for inc, sigma in ((da, 3.0 * scale), (dw, 0.4575 * scale)):
        assert stats.kstest(inc / sigma, "norm").pvalue > 1e-3
        assert abs(inc.mean()) < 4 * sigma / math.sqrt(P_TOUR)


def test_tournament_lane_norm_keeps_particles_in_lane(transitions, num_published):
    key = jax.random.key(11)
    frac, mean_abs = {}, {}
    for nn in (1, 32):
        ov = _ov()
        for k in range(5):
            ov = transitions[(nn, "lane")](num_published, ov, jax.random.fold_in(key, k), 1.0)
        y = np.asarray(ov[:, 1])
        frac[nn], mean_abs[nn] = np.mean(np.abs(y) < 0.965), np.mean(np.abs(y))
    # fixed seed, 2000 particles: the effect is many standard errors wide
    assert frac[32] > frac[1] + 0.1
    assert mean_abs[32] < mean_abs[1]


def test_tournament_bias_disappears_when_current_state_violates(transitions, num_published):
    key = jax.random.key(5)
    sigma_w = 0.4575
    se = sigma_w / math.sqrt(P_TOUR)
    # compliant (w_now = 1), drifting out of the lane: candidates steering back win
    biased = np.asarray(transitions[(32, "lane")](num_published, _ov(y=0.8, theta=0.02), key, 1.0))
    assert biased[:, 6].mean() < -10 * se
    # gross violation (w_now = 1e-5 <= every w_fut): the draw is uniform over the candidates
    free = np.asarray(transitions[(32, "lane")](num_published, _ov(y=2.0, theta=0.02), key, 1.0))
    dw, da = free[:, 6], free[:, 5]
    assert abs(dw.mean()) < 4 * se
    assert dw.std() == pytest.approx(sigma_w, rel=0.05)
    assert stats.kstest(dw / sigma_w, "norm").pvalue > 1e-3
    assert abs(da.mean()) < 4 * 3.0 / math.sqrt(P_TOUR)
    assert da.std() == pytest.approx(3.0, rel=0.05)  # (clipping at +-8 removes < 1 %)


# ==============================================================================================
# Belief (docs/model.md §2)
# ==============================================================================================

N_BEL = 16


def test_initial_particles_exact_in_ego_dims(num_published, f2r, tools):
    _, _, obs = tools.first_observation(f2r)
    n = 4000
    parts = np.asarray(jax.jit(initial_particles, static_argnums=3)(num_published, jnp.asarray(obs), jax.random.key(0), n))
    assert parts.shape == (n, 12)
    np.testing.assert_array_equal(parts[:, L.EGO], np.broadcast_to(obs[L.EGO], (n, 5)))
    sd = np.asarray(state_sds(num_published))[L.OV]
    np.testing.assert_allclose(parts[:, L.OV].std(axis=0), sd, rtol=0.06)
    np.testing.assert_allclose(parts[:, L.OV].mean(axis=0), obs[L.OV], atol=float(4 * sd.max() / math.sqrt(n)))


@pytest.fixture(scope="module")
def belief_run(f2r):
    """Six belief updates with a constant-speed lead and the true (noise-free) observation."""
    sc = f2r.model_copy(update={"other_script": ConstantScript()})
    params = resolve("published", overrides={"prediction": {"n_norm": 4, "norm_horizon": 4}, "belief": {"n_particles": N_BEL}},
                     scenario_overrides=sc.driver_overrides)
    num = numeric(params)
    tr = make_transition(make_normative_probability(sc.other_norms), 4, 4, DT)
    update = jax.jit(make_update(tr, DT, N_BEL, True, "scott"))
    world = World(sc, params.vehicle)
    s = world.reset()
    key = jax.random.key(1)
    parts = initial_particles(num, jnp.asarray(np.concatenate([s.ego, s.other])), key, N_BEL)
    out = []
    for k in range(6):
        s = world.step(s, np.zeros(2))
        truth = np.concatenate([s.ego, s.other])
        parts, _ = update(num, parts, jnp.asarray(truth), jnp.zeros(2), jax.random.fold_in(key, k))
        out.append((truth, np.asarray(parts)))
    return out


def test_belief_tracks_the_lead_position(belief_run):
    for truth, parts in belief_run[2:]:
        assert np.all(np.isfinite(parts))
        assert abs(parts[:, L.OV_X].mean() - truth[L.OV_X]) < 0.05
        assert abs(parts[:, L.OV_Y].mean() - truth[L.OV_Y]) < 0.01
        assert abs(parts[:, L.EGO_X].mean() - truth[L.EGO_X]) < 0.01


def test_belief_ego_dimensions_stay_degenerate(belief_run):
    for truth, parts in belief_run:
        assert np.all(parts[:, L.EGO].std(axis=0) < 1e-6)


# ==============================================================================================
# CEM (docs/model.md §5.2-5.4) on a toy cost
# ==============================================================================================

H_CEM = 5
TARGET = np.stack([np.array([1.5, -2.0, 0.5, 3.0, -4.0]), np.array([0.05, -0.1, 0.0, 0.08, -0.03])], axis=-1)
SCALE = jnp.asarray([1.0, 0.05])


def _toy_eval(raw):
    """Quadratic toy cost around TARGET; no projection (pedals disabled)."""
    g = jnp.sum(((raw - TARGET) / SCALE) ** 2, axis=(1, 2))
    return g, jnp.zeros((raw.shape[0], 8)), raw


def _cem(iterations, n_policies=200, n_elite=20):
    return jax.jit(make_cem(n_policies, n_elite, iterations), static_argnums=(2,))


def _sd0(steps):
    return jnp.broadcast_to(jnp.asarray([5.0, 0.1]), (steps, 2))


def test_cem_finds_quadratic_optimum(num_published):
    pol, g, comp = _cem(30)(num_published, jax.random.key(0), _toy_eval, jnp.zeros((H_CEM, 2)), _sd0(H_CEM))
    pol = np.asarray(pol)
    np.testing.assert_allclose(pol[:, 0], TARGET[:, 0], atol=0.01)
    np.testing.assert_allclose(pol[:, 1], TARGET[:, 1], atol=0.001)
    assert float(g) == pytest.approx(float(_toy_eval(jnp.asarray(pol)[None])[0][0]))
    assert float(g) < 1e-3
    assert comp.shape == (8,)


def test_cem_draws_each_iteration_from_its_own_key(num_published):
    """The CEM draws every iteration's normals before the loop; the result equals a plain
    loop that draws them inside each iteration from the same keys."""
    iterations, m, n_elite = 6, 200, 20
    key = jax.random.key(4)
    pol, g, _ = _cem(iterations)(num_published, key, _toy_eval, jnp.zeros((H_CEM, 2)), _sd0(H_CEM))
    mean, sd, best_g, best = jnp.zeros((H_CEM, 2)), _sd0(H_CEM), np.inf, None
    for k in jax.random.split(key, iterations):
        raw = mean + sd * jax.random.normal(k, (m, H_CEM, 2))
        raw = jnp.stack([jnp.clip(raw[..., 0], -8.0, 8.0), jnp.clip(raw[..., 1], -1.22, 1.22)], -1)
        cost = _toy_eval(raw)[0]
        elite = raw[jnp.argsort(cost)[:n_elite]]
        mean, sd = elite.mean(0), elite.std(0)
        i = int(jnp.argmin(cost))
        if float(cost[i]) < best_g:
            best_g, best = float(cost[i]), np.asarray(raw[i])
    np.testing.assert_allclose(np.asarray(pol), best, rtol=1e-12, atol=1e-12)
    assert float(g) == pytest.approx(best_g, rel=1e-12)


def test_cem_single_step_respects_action_limits(num_published):
    # one decision (T = 1, as the extension's last action); optimum outside the box: CEM
    # returns the clipped corner (|a| <= 8, |omega| <= 1.22)
    far = jnp.asarray([[20.0, -3.0]])

    def evaluate(raw):
        return jnp.sum((raw - far) ** 2, axis=(1, 2)), jnp.zeros((raw.shape[0], 8)), raw

    pol, _, _ = _cem(15)(num_published, jax.random.key(4), evaluate, jnp.zeros((1, 2)), jnp.asarray([[5.0, 1.0]]))
    np.testing.assert_allclose(np.asarray(pol), [[8.0, -1.22]], atol=1e-9)


def test_cem_returns_and_refits_on_projected_decisions(num_published):
    """The evaluator's projected decisions (not the raw samples) are what CEM keeps."""
    target = jnp.asarray(TARGET)

    def evaluate(raw):
        a, _ = project(num_published, True, 1, raw[..., 0], jnp.asarray(0.0), jnp.asarray(0))
        dec = jnp.stack([a, raw[..., 1]], axis=-1)
        g = jnp.sum(((dec - target) / SCALE) ** 2, axis=(1, 2))
        return g, jnp.zeros((raw.shape[0], 8)), dec

    pol, g, _ = _cem(15)(num_published, jax.random.key(2), evaluate, jnp.zeros((H_CEM, 2)), _sd0(H_CEM))
    a = pol[:, 0]
    again, _ = project(num_published, True, 1, a, jnp.asarray(0.0), jnp.asarray(0))
    np.testing.assert_allclose(np.asarray(again), np.asarray(a), atol=1e-12)  # feasible
    # TARGET brakes on step 1 after gas on step 0: the projected plan passes a0 = -0.2
    assert np.any(np.asarray(a) == -0.2)
    assert float(g) == pytest.approx(float(evaluate(pol[None])[0][0]))


# ==============================================================================================
# Evidence accumulation (docs/model.md §6) and the driver
# ==============================================================================================


def test_accumulator_functions():
    comps = np.array([-1.0, -2.0, -3.0, -4.0, 0.0, 0.0, -10.0, 1e6])  # epistemic (last) excluded
    assert accumulator.surprise(comps) == pytest.approx(20.0)
    assert accumulator.accumulate(0.25, 20.0, -1.0) == pytest.approx(2.25)
    assert accumulator.accumulate(0.0, 20.0, -5.95) == pytest.approx(20.0 * 10**-5.95)
    assert not accumulator.must_replan(0.999999, 1.0, True)
    assert accumulator.must_replan(1.0, 1.0, True)  # E >= 1
    assert accumulator.must_replan(0.0, 1.0, False)  # ablation: every step


def _driver_with_rate(tiny_driver, tools, log10_rate, f2r, variant="full"):
    """A tiny driver differing from ``tiny_driver`` in float parameters (and the host-side
    accumulator switch): it reuses the compiled step functions wherever the static key allows."""
    from aidm.agent.driver import Driver

    return Driver(tools.tiny_params(log10_rate=log10_rate, variant=variant), f2r.road, f2r.other_norms, f2r.dt)


def test_driver_replans_at_threshold_and_resets_evidence(tiny_driver, tools, f2r):
    drv = _driver_with_rate(tiny_driver, tools, 5.0, f2r)  # lambda = 1e5: any surprise re-plans
    _, _, obs = tools.first_observation(f2r)
    st0 = tools.strong_state(drv.init(obs, jax.random.key(0)))
    action, st1, info = drv.step(st0, obs, jax.random.key(1))
    assert info.surprise == pytest.approx(-float(np.sum(info.components_reference[:7])), rel=1e-12)
    assert info.surprise > 0
    assert info.evidence == pytest.approx(1e5 * info.surprise, rel=1e-12)
    assert info.evidence >= 1.0 and info.replanned
    assert float(st1.evidence) == 0.0
    np.testing.assert_array_equal(action, info.policy[0])
    np.testing.assert_array_equal(np.asarray(st1.policy), info.policy)


def test_driver_accumulates_without_replanning(tiny_driver, tools, f2r):
    rate = -20.0
    drv = _driver_with_rate(tiny_driver, tools, rate, f2r)
    world, s, obs = tools.first_observation(f2r)
    st = tools.strong_state(drv.init(obs, jax.random.key(0)))
    expected = 0.0
    for k in range(3):
        action, st, info = drv.step(st, obs, jax.random.key(10 + k))
        expected += 10.0**rate * info.surprise
        assert not info.replanned
        assert info.evidence == pytest.approx(expected, rel=1e-12)
        assert float(st.evidence) == pytest.approx(expected, rel=1e-12)
        np.testing.assert_array_equal(info.components_executed, info.components_reference)
        # EA_init = False: the zero-control reference plan is followed until a re-plan
        np.testing.assert_array_equal(action, [0.0, 0.0])
        s = world.step(s, action)
        obs = np.concatenate([s.ego, s.other])


def test_no_evidence_accumulation_variant_replans_every_step(tiny_driver, tools, f2r):
    from aidm.agent.driver import _compiled

    drv = _driver_with_rate(tiny_driver, tools, -20.0, f2r, variant="no-evidence-accumulation")
    # the accumulator runs on the host: the variant shares the full model's compiled functions
    full = tools.tiny_params(log10_rate=-20.0)
    assert _compiled(drv.params, f2r.road, f2r.other_norms, f2r.dt) is _compiled(full, f2r.road, f2r.other_norms, f2r.dt)
    world, s, obs = tools.first_observation(f2r)
    st = tools.strong_state(drv.init(obs, jax.random.key(0)))
    for k in range(3):
        action, st, info = drv.step(st, obs, jax.random.key(20 + k))
        assert info.replanned and info.evidence < 1.0
        assert float(st.evidence) == 0.0
        s = world.step(s, action)
        obs = np.concatenate([s.ego, s.other])


def test_driver_sees_only_observations(tiny_driver, tools, f2r):
    from aidm.agent.driver import Driver
    from aidm.world.world import WorldState

    # the step takes observations only: the other vehicles' and, with an occluder (issue 25), the
    # hidden road user's observed state (None / NaN while it is not in sight)
    assert list(inspect.signature(Driver.step).parameters) == ["self", "state", "observation", "key", "hidden_observation"]
    assert inspect.signature(Driver.step).parameters["hidden_observation"].default is None
    assert list(inspect.signature(Driver.init).parameters) == ["self", "observation", "key"]

    # the driver holds no reference to the world, its states or the OV script
    from aidm.world.scripts import BrakingScript, ConstantScript

    forbidden = (World, WorldState, BrakingScript, ConstantScript)
    seen = set()

    def walk(obj, depth=0):
        if id(obj) in seen or depth > 6:
            return
        seen.add(id(obj))
        assert not isinstance(obj, forbidden), obj
        if isinstance(obj, dict):
            for v in obj.values():
                walk(v, depth + 1)
        elif isinstance(obj, (list, tuple, set)):
            for v in obj:
                walk(v, depth + 1)
        elif hasattr(obj, "__dict__") and not callable(obj):
            for v in vars(obj).values():
                walk(v, depth + 1)

    walk(vars(tiny_driver))

    # no agent module imports the world's state, scripts or scenarios
    agent_dir = pathlib.Path(aidm.__file__).parent / "agent"
    for path in agent_dir.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            mods = []
            if isinstance(node, ast.ImportFrom) and node.module:
                mods = [node.module]
            elif isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            for m in mods:
                assert m not in ("aidm.world.world", "aidm.world.scripts", "aidm.world.scenario"), (path.name, m)


def test_driver_output_independent_of_hidden_script_memory(tiny_driver, tools, f2r):
    world, s, obs = tools.first_observation(f2r)
    for _ in range(3):
        s = world.step(s, np.zeros(2))  # t = 0.6 s, just before the lead brakes
    hidden = s.__class__(t=s.t, ego=s.ego.copy(), other=s.other.copy(), commanded=-5.0)
    o1 = World.observe(s, np.random.default_rng(0), np.zeros(12))
    o2 = World.observe(hidden, np.random.default_rng(0), np.zeros(12))
    np.testing.assert_array_equal(o1, o2)
    # the memory matters to the world ...
    assert world.step(s, np.zeros(2)).other[5] != world.step(hidden, np.zeros(2)).other[5]
    # ... but not to the driver, which only gets the observation
    st0 = tools.strong_state(tiny_driver.init(o1, jax.random.key(0)))
    a1, st1, i1 = tiny_driver.step(st0, o1, jax.random.key(3))
    a2, st2, i2 = tiny_driver.step(st0, o2, jax.random.key(3))
    np.testing.assert_array_equal(a1, a2)
    for x, y in zip(jax.tree_util.tree_leaves(st1), jax.tree_util.tree_leaves(st2)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert i1.surprise == i2.surprise


def test_driver_state_types_stable_across_steps(tiny_driver, tools, f2r):
    _, _, obs = tools.first_observation(f2r)
    raw = tiny_driver.init(obs, jax.random.key(0))
    _, stepped, _ = tiny_driver.step(tools.strong_state(raw), obs, jax.random.key(1))

    def avals(state):
        # fields that only a driver with a hidden road user fills (issue 25) stay None here
        return [(n, None) if x is None else (n, jnp.shape(x), jnp.result_type(x), jax.typeof(x).weak_type)
                for n, x in zip(state._fields, state)]

    assert avals(raw) == avals(stepped)


# ==============================================================================================
# Epistemic value (docs/model.md §4.12)
# ==============================================================================================


def _epi_case(seed, h=3, n=8, spread=1.0):
    rng = np.random.default_rng(seed)
    ov_sd = np.abs(rng.normal(size=7)) * 0.1 + 0.01
    ego_sd = np.abs(rng.normal(size=5)) * 0.1 + 1e-3
    ego = rng.normal(size=(h, 1, 5)) * 10
    ov_states = rng.normal(size=(h, n, 7)) * spread
    ov_obs = ov_states + rng.normal(size=(h, n, 7)) * ov_sd
    ego_noise = rng.normal(size=(h, n, 5)) * ego_sd
    return ego, ov_states, ov_obs, ov_sd, ego_noise, ego_sd


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([1e-3, 0.1, 1.0, 10.0]))
def test_epistemic_reduction_equals_full_estimator(seed, spread):
    ego, ov_states, ov_obs, ov_sd, ego_noise, ego_sd = _epi_case(seed, spread=spread)
    h, n = ov_states.shape[:2]
    states = np.concatenate([np.broadcast_to(ego, (h, n, 5)), ov_states], axis=-1)
    obs = np.concatenate([ego + ego_noise, ov_obs], axis=-1)  # one observation per particle
    full = np.asarray(estimator_full(jnp.asarray(states), jnp.asarray(obs), jnp.asarray(np.r_[ego_sd, ov_sd])))
    reduced = np.asarray(epistemic_per_step(jnp.asarray(ov_states), jnp.asarray(ov_obs), jnp.asarray(ov_sd),
                                            jnp.asarray(ego_noise), jnp.asarray(ego_sd)))
    np.testing.assert_allclose(reduced, full, rtol=1e-9, atol=1e-9)


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([1e-6, 1.0, 100.0]))
def test_epistemic_estimator_bounded_by_log_n(seed, spread):
    _, ov_states, ov_obs, ov_sd, _, _ = _epi_case(seed, h=4, n=8, spread=spread)
    n = ov_states.shape[1]
    est = np.asarray(estimator_full(jnp.asarray(ov_states), jnp.asarray(ov_obs), jnp.asarray(ov_sd)))
    # exact bound: sum_k p(o_j|s_k) >= p(o_j|s_j), so est <= ln N + mean_j[-ln p(o_j|s_j)] - H
    z = (ov_obs - ov_states) / ov_sd
    excess = 0.5 * (z**2 - 1).sum(-1).mean(-1)
    assert np.all(est <= math.log(n) + excess + 1e-9)
    assert np.all(est <= math.log(n) + 0.5 * 7 * 4)  # loose absolute tolerance on the sample term
    if spread >= 100.0:  # well separated particles: the estimator reaches ln N
        np.testing.assert_allclose(est, math.log(n) + excess, atol=1e-6)
    if spread <= 1e-6:  # indistinguishable particles (spread << noise sd): no information
        np.testing.assert_allclose(est, excess, atol=1e-3)


def test_epistemic_independent_of_ego_shift():
    # the reduced estimator never sees the ego states: shifting the shared ego changes nothing
    ego, ov_states, ov_obs, ov_sd, ego_noise, ego_sd = _epi_case(3)
    h, n = ov_states.shape[:2]
    vals = []
    for shift in (0.0, 25.0):
        e = ego + shift
        states = np.concatenate([np.broadcast_to(e, (h, n, 5)), ov_states], axis=-1)
        obs = np.concatenate([e + ego_noise, ov_obs], axis=-1)
        vals.append(np.asarray(estimator_full(jnp.asarray(states), jnp.asarray(obs), jnp.asarray(np.r_[ego_sd, ov_sd]))))
    np.testing.assert_allclose(vals[0], vals[1], rtol=1e-9, atol=1e-9)


def test_planning_sds_clamp_ego_lateral(num_published):
    sd = np.asarray(planning_sds(num_published))
    assert sd[L.EGO_Y] == sd[L.EGO_TH] == sd[L.EGO_DE] == 1e-6
    np.testing.assert_allclose(sd[L.OV], np.asarray(state_sds(num_published))[L.OV])


def test_profile_step_times_every_stage_with_the_drivers_own_parts(f2r):
    """aidm bench --profile: every stage is timed (positive, finite) on the driver's model parts."""
    from aidm.agent.profiling import profile_step
    from conftest import tiny_params

    out = profile_step(tiny_params(), f2r, repeats=1)
    stages = {"belief_update", "prediction_tournament", "epistemic", "preferences_full_M_policies", "preferences_prefix",
              "preferences_last_step_M", "cem_extend_estimate", "cem_replan_estimate",
              "driver_prepare_update_predict_extend", "driver_replan"}
    assert set(out) == stages
    assert all(np.isfinite(v) and v > 0 for v in out.values())
