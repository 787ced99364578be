"""Gymnasium environments (``aidm.gym``): registration, the scripted-episode equivalence with
``aidm.sim.run`` / ``aidm simulate``, the info fields and bad input.

Uses the tiny driver (tests/conftest.py shapes) on roads other tests compile for too
(front-to-rear; the lateral-incursion road of tests/test_cli_scenarios.py), so a session
shares their compilations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import aidm  # noqa: E402
import aidm.gym  # noqa: E402
from conftest import TINY_OVERRIDES  # noqa: E402
from aidm import InputError  # noqa: E402
from aidm.agent.presets import resolve  # noqa: E402
from aidm.gym import ENV_IDS, AIDMEnv, ScriptedPolicy  # noqa: E402
from aidm.seeding import run_seed  # noqa: E402
from aidm.sim import run  # noqa: E402
from aidm.world.scenarios_lib import front_to_rear  # noqa: E402
from aidm.world.scenarios_lib import lateral_incursion  # noqa: E402

TINY = TINY_OVERRIDES
FIELDS = ("t", "ego", "other", "action", "surprise", "evidence", "replanned", "components_reference", "components_executed",
          "belief_mean", "belief_sd", "collided", "departed", "predicted_ov_xy", "planned_ego", "belief_particles")


def _one_line(err: BaseException) -> str:
    assert "\n" not in str(err), str(err)
    return str(err)


def scripted_episode(env, **reset):
    policy = ScriptedPolicy(env)
    obs, info = env.reset(**reset)
    infos = [info]
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        infos.append(info)
        done = terminated or truncated
    return env.unwrapped.trace(), infos


def assert_same_trace(got, ref):
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(got, f), getattr(ref, f), err_msg=f)
    assert got.meta["seed"] == ref.meta["seed"]


def test_import_aidm_alone_registers_the_ids():
    import subprocess
    import sys

    code = "import aidm, gymnasium\nenv = gymnasium.make('aidm/FrontToRear-v0')\nprint(type(env.unwrapped).__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.stdout.strip() == "AIDMEnv", out.stderr


def test_ids_registered_on_import():
    for env_id in ENV_IDS:
        assert env_id in gymnasium.registry
    assert set(ENV_IDS) == {"aidm/FrontToRear-v0", "aidm/LateralIncursion-v0", "aidm/Intersection-v0", "aidm/Scenario-v0"}


@pytest.mark.timeout(900)
def test_scripted_front_to_rear_episode_reproduces_simulate():
    env = gymnasium.make("aidm/FrontToRear-v0", speed=15.0, gap=1.5, overrides=TINY, n_steps=15, terminate_on_collision=False)
    assert env.observation_space.shape == (12,) and env.action_space.shape == (2,)
    got, infos = scripted_episode(env, options={"repetition": 1})
    sc = front_to_rear(15.0, 1.5, n_steps=15)
    seed = run_seed(sc.name, sc.condition, "full", 1)  # what `aidm simulate front-to-rear --seed 1` runs
    ref = run(sc, resolve("published", "full", TINY, sc.driver_overrides), seed)
    assert_same_trace(got, ref)
    # the observations are the states the trace records
    assert len(infos) == 16 and infos[-1]["step"] == 15 and infos[-1]["t"] == pytest.approx(3.0)
    # reset(seed=s) runs the driver with seed s itself
    got2, _ = scripted_episode(env, seed=seed)
    assert_same_trace(got2, ref)
    last = infos[-1]
    from aidm.analysis.summaries import summarise

    assert last["summary"] == summarise(ref, sc) and last["outcome"] == last["summary"]["outcome"]
    assert last["brake_rt"] == last["summary"]["brake_rt"]
    for info in infos[1:]:
        assert set(info) >= {"collision", "collided", "departed", "distance", "min_distance", "ttc", "ego_action", "replanned",
                             "evidence", "brake_rt", "steer_rt", "outcome"}
        assert info["min_distance"] <= info["distance"] + 1e-12 and info["ttc"] >= 0
    np.testing.assert_array_equal([i["ego_action"] for i in infos[1:]], ref.action)


@pytest.mark.timeout(900)
def test_scripted_lateral_incursion_episode_reproduces_sim_run():
    env = gymnasium.make("aidm/LateralIncursion-v0", variant="steep", overrides=TINY, n_steps=12)
    got, infos = scripted_episode(env, seed=11)
    sc = lateral_incursion("steep", n_steps=12)
    ref = run(sc, resolve("published", "full", TINY, sc.driver_overrides), 11)
    assert_same_trace(got, ref)
    assert infos[-1]["outcome"] in ("passed_left", "passed_right", "collision")


@pytest.mark.timeout(900)
def test_agent_controls_the_other_vehicle_reward_and_termination():
    calls = []

    def reward(obs, action, info):
        calls.append((obs.shape, tuple(action)))
        return 2.0

    env = AIDMEnv.front_to_rear(speed=15.0, gap=0.3, overrides=TINY, reward_fn=reward, n_steps=40)
    obs, info = env.reset(seed=0)
    assert info["step"] == 0 and info["ego_action"] is None
    start_other_v = obs[9]
    done, steps = False, 0
    while not done:  # brake the lead as hard as possible: the tiny driver runs into it
        obs, r, terminated, truncated, info = env.step(np.array([-8.0, 0.0]))
        steps += 1
        done = terminated or truncated
        assert r == 2.0
    assert obs[9] < start_other_v  # the agent's braking moved the other vehicle
    assert len(calls) == steps
    if terminated:
        assert info["collision"] and info["outcome"] == "collision" and info["summary"]["collided"]
    with pytest.raises(RuntimeError, match="ended"):
        env.step(np.zeros(2))
    # the default reward: -1 once, at the first overlap
    env2 = AIDMEnv.front_to_rear(speed=15.0, gap=0.3, overrides=TINY, terminate_on_collision=False, n_steps=40)
    obs, info = env2.reset(seed=0)
    rewards, collisions = [], []
    for _ in range(40):
        obs, r, terminated, truncated, info = env2.step([-8.0, 0.0])
        rewards.append(r)
        collisions.append(info["collision"])
    assert not terminated and truncated
    assert sum(rewards) == (-1.0 if any(collisions) else 0.0)
    if any(collisions):
        assert rewards[collisions.index(True)] == -1.0


@pytest.mark.parametrize("action", [np.array([np.nan, 0.0]), [0.0, np.inf], [1.0, 2.0, 3.0], [[1.0, 2.0]], "brake", None, [1.0]])
def test_bad_actions_are_refused_with_one_line(action, tiny_env):
    tiny_env.reset(seed=0)
    with pytest.raises(InputError) as e:
        tiny_env.step(action)
    assert e.value.field == "action"
    _one_line(e.value)


@pytest.fixture(scope="module")
def tiny_env():
    return AIDMEnv.front_to_rear(overrides=TINY, n_steps=5)


def test_step_before_reset_and_bad_options(tiny_env):
    env = AIDMEnv.front_to_rear(overrides=TINY, n_steps=5)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step([0.0, 0.0])
    with pytest.raises(InputError) as e:
        env.reset(options={"repetitions": 1})
    assert e.value.field == "options.repetitions"
    with pytest.raises(InputError):
        env.reset(options={"repetition": -1})


@pytest.mark.parametrize("env_id, kwargs, field", [
    ("aidm/Scenario-v0", {"scenario_path": "no_such_scenario"}, "scenario_path"),
    ("aidm/Scenario-v0", {}, "scenario_path"),
    ("aidm/FrontToRear-v0", {"speed": -3.0}, "speed"),
    ("aidm/FrontToRear-v0", {"gap": float("nan")}, "gap"),
    ("aidm/LateralIncursion-v0", {"variant": "sideways"}, "variant"),
    ("aidm/Intersection-v0", {"variant": "x"}, "variant"),
    ("aidm/FrontToRear-v0", {"overrides": {"belief": {"n_particles": -2}}}, "belief.n_particles"),
    ("aidm/FrontToRear-v0", {"driver_variant": "nope"}, "variant"),
    ("aidm/FrontToRear-v0", {"n_steps": 0}, "n_steps"),
    ("aidm/FrontToRear-v0", {"reward_fn": 3}, "reward_fn"),
])
def test_bad_environment_arguments_are_refused_with_one_line(env_id, kwargs, field):
    with pytest.raises(InputError) as e:
        gymnasium.make(env_id, **kwargs)
    assert e.value.field == field, str(e.value)
    _one_line(e.value)


def test_scenario_file_environment(tmp_path):
    from aidm.world.loader import scenario_path

    env = gymnasium.make("aidm/Scenario-v0", scenario_path=str(scenario_path("cut_in")), overrides=TINY)
    assert env.unwrapped.scenario.name == "cut-in"
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 3\n")
    with pytest.raises(InputError) as e:
        gymnasium.make("aidm/Scenario-v0", scenario_path=str(bad))
    assert "name" in _one_line(e.value)
    assert math.isfinite(env.unwrapped.vehicle.a_max)


def test_observation_names_and_bad_counts():
    from aidm.gym import OBSERVATION_NAMES, observation_names

    assert observation_names(1) == OBSERVATION_NAMES and len(OBSERVATION_NAMES) == 12
    names = observation_names(3)
    assert len(names) == 5 + 7 * 3 and names[:12] == OBSERVATION_NAMES
    assert names[12:19] == tuple(f"other1_{f}" for f in ("x", "y", "theta", "delta", "v", "a", "omega")) and names[-1] == "other2_omega"
    for bad in (0, 2.0, True):
        with pytest.raises(InputError) as e:
            observation_names(bad)
        assert e.value.field == "n_others"


@pytest.mark.timeout(900)
def test_several_others_all_in_the_observation():
    """A scenario with two other vehicles (cut-in with a lead): the observation holds the ego
    and both others (19 entries) at reset, the info each one's distance."""
    from aidm.world.loader import load_scenario

    env = gymnasium.make("aidm/Scenario-v0", scenario_path="cut_in_with_lead", overrides=TINY, n_steps=8)
    base = env.unwrapped
    assert base.n_others == 2 and env.observation_space.shape == (19,) and len(base.observation_names) == 19
    obs, info = env.reset(seed=3)
    sc = load_scenario("cut_in_with_lead").model_copy(update={"n_steps": 8})
    starts = [(o.start.x, o.start.y, o.start.v) for o in sc.other_vehicles]
    names = base.observation_names
    for k, (x, y, v) in enumerate(starts):
        prefix = "other_" if k == 0 else f"other{k}_"
        assert (obs[names.index(prefix + "x")], obs[names.index(prefix + "y")], obs[names.index(prefix + "v")]) == (x, y, v)
    assert len(info["distances"]) == 2 and info["distance"] == min(info["distances"]) and info["collision_with"] == []


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_several_others_scripted_episode_reproduces_sim_run():
    """The scripted episode of cut-in with a lead is aidm.sim.run's run, others included; the
    agent moves the first other vehicle only (3 min on 2 busy cores: two compilations)."""
    from aidm.world.loader import load_scenario

    env = gymnasium.make("aidm/Scenario-v0", scenario_path="cut_in_with_lead", overrides=TINY, n_steps=8)
    names = env.unwrapped.observation_names
    sc = load_scenario("cut_in_with_lead").model_copy(update={"n_steps": 8})
    got, infos = scripted_episode(env, seed=3)
    ref = run(sc, resolve("published", "full", TINY, sc.driver_overrides), 3)
    assert_same_trace(got, ref)
    np.testing.assert_array_equal(got.others, ref.others)
    last = infos[-1]
    assert last["distance"] == pytest.approx(min(last["distances"])) and math.isfinite(last["min_distance"])
    # the agent moves the first other vehicle only; the lead keeps its script (constant speed)
    obs, info = env.reset(seed=3)
    for _ in range(3):
        obs, *_ = env.step(np.array([-5.0, 0.0]))
    assert obs[names.index("other_v")] < 17.0 - 2.0 and obs[names.index("other1_v")] == pytest.approx(20.0)
