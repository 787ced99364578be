"""The public driver API (``aidm.HumanDriver`` and its types, ``aidm.api``).

The equivalence tests compare two paths through the same code (never numbers of today's
model): a hand-written loop of ``HumanDriver.act`` against ``aidm.sim.run`` and against the
``aidm simulate front-to-rear`` command. They use the tiny driver of tests/conftest.py (same
shapes, so a session shares one compilation with the mechanism tests).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

import aidm
from aidm import Action, HumanDriver, InputError, RoadDescription, VehicleState
from aidm.agent.presets import resolve
from aidm.sim import run
from aidm.sim.trace import read_parquet
from aidm.world.scenarios_lib import front_to_rear
from aidm.world.world import World

TINY = {
    "belief": {"n_particles": 8},
    "planner": {"n_policies": 10, "iterations_extend": 2, "iterations_replan": 3},
    "prediction": {"horizon": 8, "n_norm": 4, "norm_horizon": 4},
}
TINY_TOML = """
[driver.belief]
n_particles = 8

[driver.planner]
n_policies = 10
iterations_extend = 2
iterations_replan = 3

[driver.prediction]
n_norm = 4
horizon = 8
norm_horizon = 4
"""


def _one_line(err: BaseException) -> str:
    msg = str(err)
    assert "\n" not in msg, msg
    return msg


def hand_loop(driver: HumanDriver, scenario, steps: int | None = None):
    """A closed loop written against the public API only: the world moves both vehicles,
    the driver acts on their true states. Returns per-step arrays."""
    world = World(scenario, driver.params.vehicle)
    state = world.reset()
    driver.reset(RoadDescription.from_scenario(scenario), VehicleState.from_array(state.ego), VehicleState.from_array(state.other))
    rows = {"ego": [], "other": [], "action": [], "evidence": [], "replanned": [], "belief_mean": [], "surprise": []}
    for _ in range(steps or scenario.n_steps):
        action = driver.act(VehicleState.from_array(state.ego), VehicleState.from_array(state.other))
        ex = driver.explain()
        rows["ego"].append(state.ego)
        rows["other"].append(state.other)
        rows["action"].append(list(action))
        rows["evidence"].append(ex.evidence)
        rows["replanned"].append(ex.replanned)
        rows["belief_mean"].append(ex.belief_mean)
        rows["surprise"].append(ex.surprise)
        state = world.step(state, np.asarray(action))
    return {k: np.asarray(v) for k, v in rows.items()}


# --------------------------------------------------------------------------- types


def test_top_level_exports():
    for name in ("HumanDriver", "VehicleState", "Action", "RoadDescription", "Explanation", "InputError"):
        assert hasattr(aidm, name) and name in dir(aidm)
    assert issubclass(InputError, ValueError)


@pytest.mark.parametrize("kwargs, field", [
    ({"x": float("nan")}, "VehicleState.x"),
    ({"y": "3"}, "VehicleState.y"),
    ({"speed": True}, "VehicleState.speed"),
    ({"speed": -1.0}, "VehicleState.speed"),
    ({"speed": 120.0}, "VehicleState.speed"),  # km/h given for m/s
    ({"heading": 90.0}, "VehicleState.heading"),  # degrees given for radians
    ({"steering_angle": 2.0}, "VehicleState.steering_angle"),
    ({"accel": float("inf")}, "VehicleState.accel"),
    ({"steer_rate": 45.0}, "VehicleState.steer_rate"),
    ({"x": None}, "VehicleState.x"),
])
def test_vehicle_state_refuses_bad_fields_naming_them(kwargs, field):
    base = {"x": 0.0, "y": 0.0, "heading": 0.0, "speed": 10.0}
    with pytest.raises(InputError) as e:
        VehicleState(**{**base, **kwargs})
    assert e.value.field == field
    assert _one_line(e.value).startswith(field + ":")


def test_vehicle_state_layouts_round_trip():
    s = VehicleState(x=1, y=np.float64(2.5), heading=0.1, speed=np.array(12.0), steering_angle=-0.01, accel=-2.0, steer_rate=0.05)
    assert isinstance(s.x, float) and s.speed == 12.0
    np.testing.assert_array_equal(s.ego_array(), [1, 2.5, 0.1, -0.01, 12.0])
    np.testing.assert_array_equal(s.other_array(), [1, 2.5, 0.1, -0.01, 12.0, -2.0, 0.05])
    assert VehicleState.from_array(s.other_array()) == s
    assert VehicleState.from_array(s.ego_array()) == VehicleState(1, 2.5, 0.1, 12.0, -0.01)
    with pytest.raises(InputError, match="shape"):
        VehicleState.from_array([1, 2, 3])
    with pytest.raises(Exception):
        s.x = 3.0  # frozen
    a = Action(-1.0, 0.1)
    acc, rate = a
    assert (acc, rate) == (a.accel, a.steer_rate)


def test_road_description_straight_equals_the_front_to_rear_road():
    sc = front_to_rear(15.0, 1.5)
    rd = RoadDescription.straight(lanes=2, lane_width=3.65, other_lane=0)
    assert rd.road == sc.road
    assert rd.other_norms == sc.other_norms
    from_sc = RoadDescription.from_scenario(sc)
    assert from_sc.road == sc.road and from_sc.driver_overrides == sc.driver_overrides
    two_way = RoadDescription.straight(lanes=2, directions="two-way", shoulder=1.0, other_lane=1, other_speed=17.88)
    assert [lane.direction for lane in two_way.road.lanes] == [1, -1]
    assert two_way.road.edge_right_y == pytest.approx(-2.825)
    assert [n.kind for n in two_way.other_norms] == ["lane", "speed"]
    anyl = RoadDescription.straight(lanes=3, lane_width=4.0, other_lane="any", vehicle_width=2.0)
    (norm,) = anyl.other_norms
    assert norm.kind == "regions" and len(norm.normal) == 3


@pytest.mark.parametrize("kwargs, field", [
    ({"lanes": 0}, "lanes"),
    ({"lane_width": float("nan")}, "lane_width"),
    ({"lane_width": -3.0}, "lane_width"),
    ({"directions": (1,)}, "directions"),
    ({"other_lane": 5}, "other_lane"),
    ({"other_speed": 0.0}, "other_speed"),
    ({"vehicle_width": 4.0}, "vehicle_width"),
])
def test_road_description_refuses_bad_input(kwargs, field):
    with pytest.raises(InputError) as e:
        RoadDescription.straight(**kwargs)
    assert e.value.field == field
    _one_line(e.value)


def test_road_description_validation_errors_are_one_line():
    with pytest.raises(InputError) as e:
        RoadDescription(other_norms=({"kind": "regions", "normal": ("nowhere",)},))
    assert "nowhere" in _one_line(e.value)


# --------------------------------------------------------------------------- configuration


@pytest.mark.parametrize("kwargs, field", [
    ({"preset": "nope"}, "preset"),
    ({"variant": "nope"}, "variant"),
    ({"overrides": {"belief": {"n_particles": "75"}}}, "belief.n_particles"),
    ({"overrides": {"belief.n_particle": 75}}, "belief.n_particle"),
    ({"overrides": {"nosuch": {"x": 1}}}, "nosuch"),
    ({"seed": -1}, "seed"),
    ({"seed": 1.5}, "seed"),
    ({"config": 12}, "config"),
    ({"config": {"bogus": 1}}, "config.bogus"),
    ({"config": "/no/such/file.toml"}, "config"),
])
def test_driver_configuration_errors_are_one_line_naming_the_field(kwargs, field):
    with pytest.raises(InputError) as e:
        HumanDriver(**kwargs)
    assert _one_line(e.value).startswith(field), str(e.value)


def test_driver_configuration_sources_agree(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(TINY_TOML + '\n[variants.mine.planner]\nepistemic_weight = 0.5\n')
    by_file = HumanDriver(config=path, variant="mine")
    by_dict = HumanDriver(overrides={**TINY, "planner": {**TINY["planner"], "epistemic_weight": 0.5}})
    dotted = HumanDriver(overrides={"belief.n_particles": 8, "planner.n_policies": 10, "planner.iterations_extend": 2,
                                    "planner.iterations_replan": 3, "prediction.horizon": 8, "prediction.n_norm": 4,
                                    "prediction.norm_horizon": 4, "driver.planner.epistemic_weight": 0.5})
    assert by_file.params == by_dict.params == dotted.params
    sc = front_to_rear(15.0, 1.5)
    params = resolve("published", "full", TINY, sc.driver_overrides)
    assert HumanDriver.from_params(params).params == params


# --------------------------------------------------------------------------- running


@pytest.fixture(scope="module")
def tiny_f2r():
    return front_to_rear(15.0, 1.5, n_steps=12)


@pytest.mark.timeout(900)
def test_hand_loop_equals_sim_run(tiny_f2r):
    params = resolve("published", "full", TINY, tiny_f2r.driver_overrides)
    ref = run(tiny_f2r, params, seed=7)
    got = hand_loop(HumanDriver(overrides=TINY, seed=7), tiny_f2r)
    np.testing.assert_array_equal(got["ego"], ref.ego)
    np.testing.assert_array_equal(got["other"], ref.other)
    np.testing.assert_array_equal(got["action"], ref.action)
    np.testing.assert_array_equal(got["evidence"], ref.evidence)
    np.testing.assert_array_equal(got["replanned"], ref.replanned)
    np.testing.assert_array_equal(got["belief_mean"], ref.belief_mean)
    # another seed is another run
    other = hand_loop(HumanDriver(overrides=TINY, seed=8), tiny_f2r, steps=3)
    assert not np.array_equal(other["belief_mean"], ref.belief_mean[:3])


@pytest.mark.timeout(900)
def test_hand_loop_equals_aidm_simulate_front_to_rear(tmp_path):
    from aidm.cli import app

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    out = tmp_path / "out"
    argv = ["simulate", "front-to-rear", "--speed", "15", "--gap", "1.5", "--seed", "2", "--steps", "10", "--config", str(cfg), "--out", str(out)]
    result = CliRunner().invoke(app, argv)
    assert result.exit_code == 0, result.output
    (record,) = out.glob("*.json")
    rec = json.loads(record.read_text())
    cols, _ = read_parquet(out / rec["files"]["trace"])
    got = hand_loop(HumanDriver(config=cfg, seed=rec["seed"]), front_to_rear(15.0, 1.5, n_steps=10))
    names = ("x", "y", "theta", "delta", "v")
    for i, n in enumerate(names):
        np.testing.assert_allclose(got["ego"][:, i], cols[f"ego_{n}"], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got["other"][:, i], cols[f"other_{n}"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got["action"][:, 0], cols["ego_a"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got["action"][:, 1], cols["ego_omega"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got["evidence"], cols["evidence"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got["belief_mean"][:, 10], cols["belief_mean_other_a"], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(got["replanned"], cols["replanned"])


@pytest.mark.timeout(900)
def test_explain_reset_act_and_attend(tiny_f2r):
    driver = HumanDriver(overrides=TINY, seed=1)
    road = RoadDescription.from_scenario(tiny_f2r)
    ego = VehicleState(x=0.0, y=0.0, heading=0.0, speed=15.0)
    lead = VehicleState(x=26.7, y=0.0, heading=0.0, speed=15.0)
    with pytest.raises(RuntimeError, match="before reset"):
        driver.act(ego, lead)
    with pytest.raises(InputError) as e:
        driver.reset(road, VehicleState(x=0.0, y=20.0, heading=0.0, speed=15.0), lead)
    assert e.value.field == "ego.y" and "off the road" in _one_line(e.value)
    with pytest.raises(InputError) as e:
        driver.reset(road, ego, VehicleState(x=26.7, y=-30.0, heading=0.0, speed=15.0))
    assert e.value.field == "other"
    with pytest.raises(InputError) as e:
        driver.reset("front-to-rear", ego, lead)
    assert e.value.field == "road"
    driver.reset(road, ego, lead)
    with pytest.raises(RuntimeError, match="before the first act"):
        driver.explain()
    for bad, field in (([0, 0, 0, 0, 15], "ego"), (VehicleState(x=0.0, y=0.0, heading=0.0, speed=61.0), "ego.speed")):
        with pytest.raises(InputError) as e:
            driver.act(bad, lead)
        assert e.value.field == field
        _one_line(e.value)
    with pytest.raises(InputError) as e:
        driver.act(ego, {"x": 1})
    assert e.value.field == "other"
    a = driver.act(ego, lead)
    assert isinstance(a, Action) and all(math.isfinite(v) for v in a)
    ex = driver.explain()
    h, n = TINY["prediction"]["horizon"], TINY["belief"]["n_particles"]
    assert ex.step == 0 and ex.t == 0.0 and ex.action == a
    assert ex.predicted_other_xy.shape == (h, n, 2) and ex.plan.shape == (h, 2) and ex.planned_ego.shape == (h, 5)
    assert ex.particles.shape == (n, 12) and ex.observation.shape == (12,)
    assert tuple(ex.plan[0]) == tuple(a)
    assert set(ex.components) == set(driver._driver.components) and ex.threshold == driver.params.accumulator.threshold
    assert ex.belief_other is not None and abs(ex.belief_other.x - 26.7) < 1.0
    assert driver.step_index == 1 and driver.t == pytest.approx(0.2)
    # a different vehicle 60 m ahead: after attend() the belief is rebuilt around it
    far = VehicleState(x=63.0, y=0.0, heading=0.0, speed=10.0)
    driver.attend(far)
    driver.act(VehicleState(x=3.0, y=0.0, heading=0.0, speed=15.0), far)
    assert abs(driver.explain().belief_other.x - 63.0) < 1.0
    assert driver.explain().step == 1
