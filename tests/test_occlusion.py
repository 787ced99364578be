"""Issue 25: occluders, the line of sight, the state-dependent epistemic estimator, the hidden
road user's belief with presence, the occluded-crossing scenario and its input checks."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aidm.agent import hidden as hid
from aidm.agent.epistemic import estimator_full, estimator_scaled, estimator_varying
from aidm.world.occluded_crossing import bus, occluded_crossing
from aidm.world.scenario import Scenario
from aidm.world.visibility import HiddenPrior, Occluder, occluder_array, visible

BOX = np.array([[10.0, 20.0, -4.0, -2.0]])
SD = jnp.array([0.005, 3e-5, 0.01, 0.01, 0.005, 0.01, 0.01])  # the planning sds' order of magnitude


# --- line of sight -----------------------------------------------------------------------

@pytest.mark.parametrize("xp", [np, jnp])
def test_line_of_sight_against_a_rectangle(xp):
    ex, ey = xp.asarray(0.0), xp.asarray(0.0)
    # behind the box, ray through it
    assert not bool(visible(ex, ey, xp.asarray(25.0), xp.asarray(-3.5), BOX, xp))
    # above the box: the ray passes its lane-side edge
    assert bool(visible(ex, ey, xp.asarray(25.0), xp.asarray(-1.0), BOX, xp))
    # short of the box
    assert bool(visible(ex, ey, xp.asarray(9.0), xp.asarray(-3.0), BOX, xp))
    # a vertical ray (dx = 0) inside the box's x range is blocked, outside it is not
    assert not bool(visible(xp.asarray(15.0), xp.asarray(0.0), xp.asarray(15.0), xp.asarray(-5.0), BOX, xp))
    assert bool(visible(xp.asarray(25.0), xp.asarray(0.0), xp.asarray(25.0), xp.asarray(-5.0), BOX, xp))
    # no occluder: everything in sight
    assert bool(visible(ex, ey, xp.asarray(25.0), xp.asarray(-3.5), np.zeros((0, 4)), xp))


def test_line_of_sight_is_elementwise_and_numpy_equals_jax():
    rng = np.random.default_rng(0)
    ex, ey = rng.uniform(-10, 40, 200), rng.uniform(-6, 4, 200)
    tx, ty = rng.uniform(-10, 40, 200), rng.uniform(-6, 4, 200)
    a = visible(ex, ey, tx, ty, BOX)
    b = np.asarray(visible(jnp.asarray(ex), jnp.asarray(ey), jnp.asarray(tx), jnp.asarray(ty), BOX, jnp))
    assert a.shape == (200,) and np.array_equal(a, b)
    assert 0 < a.sum() < 200


# --- the estimator -----------------------------------------------------------------------

def _draws(h=4, n=16, seed=0):
    k1, k2 = jax.random.split(jax.random.key(seed))
    states = jax.random.normal(k1, (h, n, 7)) * 2.0
    z = jax.random.normal(k2, (h, n, 7))
    return states, z


def test_varying_noise_estimator_equals_todays_under_constant_noise():
    states, z = _draws()
    obs = states + z * SD
    today = estimator_full(states, obs, SD)
    varying = estimator_varying(states, obs, jnp.broadcast_to(SD, states.shape))
    np.testing.assert_allclose(np.asarray(varying), np.asarray(today), rtol=0, atol=1e-12)
    scaled = estimator_scaled(states, obs, SD, jnp.ones(states.shape[:2]))
    np.testing.assert_allclose(np.asarray(scaled), np.asarray(today), rtol=0, atol=1e-5)


def test_scaled_form_equals_the_direct_varying_form():
    states, z = _draws(seed=1)
    factor = jnp.where(jax.random.uniform(jax.random.key(3), states.shape[:2]) < 0.5, 1.0, 1e8)
    obs = states + z * SD * factor[..., None]
    direct = estimator_varying(states, obs, SD * factor[..., None])
    np.testing.assert_allclose(np.asarray(estimator_scaled(states, obs, SD, factor)), np.asarray(direct), rtol=1e-6, atol=1e-5)


def test_hidden_particles_carry_no_information():
    states, z = _draws(seed=2)
    factor = jnp.full(states.shape[:2], 1e8)
    g = estimator_scaled(states, states + z * SD * factor[..., None], SD, factor)
    # what remains is the estimator's noise-draw term, the same whatever the states are
    same = estimator_scaled(0.0 * states, 0.0 * states + z * SD * factor[..., None], SD, factor)
    np.testing.assert_allclose(np.asarray(g), np.asarray(same), atol=1e-3)
    seen = estimator_scaled(states, states + z * SD, SD, jnp.ones(states.shape[:2]))
    assert np.all(np.asarray(seen) > 2.0)


# --- the policy-dependent epistemic value (acceptance 1) -----------------------------------

def _model(occluders, presence_prior=0.5, step_out_rate=0.0):
    sc = occluded_crossing("absent")
    prior = sc.hidden.prior.model_copy(update={"presence_prior": presence_prior, "step_out_rate": step_out_rate})
    return hid.HiddenModel(occluders=tuple(occluders), prior=prior)


def _rollout(x0, v, y, steps=30, dt=0.2):
    x = x0 + v * dt * np.arange(1, steps + 1)
    ego = np.zeros((steps, 5))
    ego[:, 0], ego[:, 1], ego[:, 4] = x, y, v
    return jnp.asarray(ego)


def _inputs(model, n=30):
    parts, pres = hid.initial(model, jnp.array([0.0, 0, 0, 0, 10]), jax.random.key(0), n)
    pred = hid.predict(model, parts[:, 5:], jax.random.key(1), 30, 0.2)
    z = jax.random.normal(jax.random.key(2), pred.shape)
    return pred, pres, z


def test_epistemic_value_depends_on_when_the_line_of_sight_opens():
    model = _model((bus(),))
    pred, pres, z = _inputs(model)
    fast = _rollout(40.0, 10.0, 0.0)  # reaches the bus's front end (92 m) at step 26
    slow = _rollout(40.0, 7.0, 0.0)   # never within the horizon
    offset = _rollout(40.0, 10.0, 1.5)  # as fast, 1.5 m to the left: sight opens sooner
    g = np.asarray(hid.epistemic(model, pred, pres, z, SD, jnp.stack([fast, slow, offset])))
    assert g[0] > g[1] + 1.0  # nats
    assert g[2] > g[0] + 0.5
    assert abs(g[1]) < 0.5  # the pavement stays hidden for the slow policy


def test_epistemic_value_under_full_visibility_is_todays_estimator():
    far = Occluder(name="elsewhere", x_min=500.0, x_max=510.0, y_min=-4.6, y_max=-2.1)
    model = _model((far,), presence_prior=0.999)  # every particle present and in sight
    pred, pres, z = _inputs(model)
    assert float(pres.min()) == 1.0
    pols = jnp.stack([_rollout(40.0, 10.0, 0.0), _rollout(40.0, 5.0, 1.0)])
    g = np.asarray(hid.epistemic(model, pred, pres, z, SD, pols))
    ne = model.prior.epistemic_particles
    today = float(estimator_full(pred[:, :ne], pred[:, :ne] + z[:, :ne] * SD, SD).sum())
    np.testing.assert_allclose(g, [today, today], rtol=1e-6)


# --- the hidden road user's belief -----------------------------------------------------------

def _update(model, parts, pres, obs7, ego, key):
    from aidm.agent.belief import initial_particles
    from aidm.agent.bundle import numeric
    from aidm.agent.presets import resolve

    num = numeric(resolve())
    obs = jnp.concatenate([jnp.asarray(ego), jnp.asarray(obs7)])
    ego_next = jnp.broadcast_to(jnp.asarray(ego), (parts.shape[0], 5))
    return hid.update(model, parts, pres, obs, ego_next, key, 0.2, lambda o, k: initial_particles(num, o, k, parts.shape[0]))


def test_presence_resolves_once_the_region_is_in_sight():
    model = _model((bus(),))
    parts, pres = hid.initial(model, jnp.zeros(5), jax.random.key(0), 75)
    assert abs(float(pres.mean()) - 0.5) < 0.02
    nothing = np.full(7, np.nan)
    far = np.array([0.0, 0.0, 0.0, 0.0, 10.0])  # 80 m behind the bus: the pavement is hidden
    p1, s1 = _update(model, parts, pres, nothing, far, jax.random.key(1))
    assert abs(float(s1.mean()) - 0.5) < 0.15  # nothing learnt
    near = np.array([95.0, 0.0, 0.0, 0.0, 10.0])  # past the bus's front end: all in sight
    p2, s2 = _update(model, p1, s1, nothing, near, jax.random.key(2))
    assert float(s2.max()) == 0.0  # nobody seen there: nobody there
    seen = np.array([93.0, -3.2, math.pi / 2, 0.0, 0.0, 0.0, 0.0])
    p3, s3 = _update(model, parts, pres, seen, near, jax.random.key(3))
    assert float(s3.min()) == 1.0
    assert np.allclose(np.asarray(p3[:, 5:7]).mean(axis=0), seen[:2], atol=0.05)


def test_waiting_pedestrians_step_out_at_the_hazard_rate():
    model = _model((bus(),), step_out_rate=0.5)
    parts, _ = hid.initial(model, jnp.zeros(5), jax.random.key(0), 4000)
    pred = hid.predict(model, parts[:, 5:], jax.random.key(1), 10, 0.2)  # 2 s
    walking = float((pred[-1, :, 4] > 0).mean())
    assert abs(walking - (1 - math.exp(-0.5 * 2.0))) < 0.03
    moving = pred[-1, pred[-1, :, 4] > 0]
    assert float(moving[:, 4].min()) >= model.prior.min_walking_speed - 1e-12
    assert np.allclose(np.asarray(moving[:, 2]), model.prior.heading)  # no lane norms: straight across


# --- the scenario and its input checks ---------------------------------------------------

def test_occluded_crossing_variants():
    present, absent = occluded_crossing("present"), occluded_crossing("absent")
    assert present.hidden.index == 1 and len(present.others) == 2
    assert absent.hidden.index is None and len(absent.others) == 1
    with pytest.raises(ValueError, match="variant"):
        occluded_crossing("maybe")


def _with(**changes):
    data = occluded_crossing("absent").model_dump()
    data.update(changes)
    return data


@pytest.mark.parametrize("occluder, message", [
    ({"name": "bus", "x_min": 90.0, "x_max": 80.0, "y_min": -4.6, "y_max": -2.1}, "length"),
    ({"name": "bus", "x_min": 80.0, "x_max": 92.0, "y_min": -2.1, "y_max": -4.6}, "width"),
    ({"name": "bus", "x_min": -3.0, "x_max": 5.0, "y_min": -1.0, "y_max": 1.0}, "overlaps the ego's start"),
    ({"name": "bus", "x_min": 80.0, "x_max": 92.0, "y_min": -9.0, "y_max": -6.0}, "outside the road's extent"),
])
def test_bad_occluders_are_refused_with_one_line(occluder, message):
    from aidm.world.loader import parse_scenario

    with pytest.raises(ValueError, match=message) as err:
        parse_scenario(_with(occluders=[occluder]))
    # the loader's header line, then one line that names the field and the problem
    lines = str(err.value).splitlines()
    assert len(lines) == 2 and "occluders" in lines[1], lines


def test_hidden_user_needs_an_occluder_and_a_valid_index():
    with pytest.raises(ValueError, match="needs at least one occluder"):
        Scenario.model_validate(_with(occluders=[]))
    data = _with()
    data["hidden"] = {**data["hidden"], "index": 3}
    with pytest.raises(ValueError, match="hidden.index"):
        Scenario.model_validate(data)


def test_occluder_array_shapes():
    assert occluder_array(()).shape == (0, 4)
    assert occluder_array((bus(),)).shape == (1, 4)
    assert HiddenPrior(region=bus()).presence_prior == 0.5


# --- the kind's measurements on a synthetic trace ------------------------------------------

def _trace(variant, v_ego, stop_at=None):
    from types import SimpleNamespace

    sc = occluded_crossing(variant)
    t = np.arange(60) * 0.2
    x = v_ego * t if stop_at is None else np.minimum(v_ego * t, stop_at)
    v = np.where(np.diff(np.append(x, x[-1] + v_ego * 0.2)) > 1e-9, v_ego, 0.0)
    ego = np.zeros((60, 5))
    ego[:, 0], ego[:, 4] = x, v
    others = [np.tile([86.0, -3.35, 0, 0, 0, 0, 0], (60, 1))]
    if variant == "present":
        ped = np.tile([93.0, -3.2, math.pi / 2, 0, 0, 0, 0], (60, 1))
        walking = t >= 6.4
        ped[walking, 1] = -3.2 + 1.4 * (t[walking] - 6.4)
        others.append(ped)
    others = np.stack(others, axis=1)
    comps = np.zeros((60, 8))
    tr = SimpleNamespace(t=t, ego=ego, other=others[:, 0], others=others, action=np.zeros((60, 2)),
                         replanned=np.zeros(60, bool), components_executed=comps, components_reference=comps,
                         collided=np.zeros(60, bool), departed=np.zeros(60, bool), meta={"onset_time": 6.4})
    return tr, sc


def test_occluded_crossing_measurements():
    from aidm.scenario_kinds import occluded_crossing as OC

    tr, sc = _trace("present", 10.0)
    d = OC.details(tr, sc)
    assert d["pedestrian_outcome"] == "collision" and d["min_pedestrian_distance"] == 0.0
    assert d["min_speed_before"] == 10.0 and d["lateral_offset_at_occluder"] == 0.0
    vis = OC.visibility_times(tr, sc)
    k = int(np.flatnonzero(vis)[0])
    assert d["first_visible_time"] == pytest.approx(tr.t[k]) and 80.0 < tr.ego[k, 0] < 96.0  # only near the bus's front end
    assert d["n_replans"] == 0 and d["epistemic_share"] is None
    tr, sc = _trace("present", 10.0, stop_at=70.0)
    d = OC.details(tr, sc)
    assert d["pedestrian_outcome"] == "stopped" and d["first_visible_time"] is None and d["min_speed_before"] == 0.0
    tr, sc = _trace("absent", 10.0)
    assert OC.details(tr, sc)["pedestrian_outcome"] is None


def test_epistemic_share_of_a_replan():
    from types import SimpleNamespace

    from aidm.scenario_kinds.occluded_crossing import epistemic_gains

    ref = np.zeros((3, 8))
    exe = np.zeros((3, 8))
    exe[1, 0], exe[1, 7] = 8.0, 2.0  # the chosen plan: 8 nats more pragmatic value, 2 more epistemic
    share, d_ep, d_prag, n = epistemic_gains(SimpleNamespace(replanned=np.array([False, True, False]),
                                                             components_executed=exe, components_reference=ref))
    assert (share, d_ep, d_prag, n) == (pytest.approx(0.2), 2.0, 8.0, 1)
