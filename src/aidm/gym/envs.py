"""``AIDMEnv``: a Gymnasium environment in which the agent drives the other vehicle of an
``aidm`` scenario (with several other vehicles, ``Scenario.others``: the first of them; the
rest follow their scripts) and an ``aidm.HumanDriver`` drives the ego.

Loop: the closed loop of ``aidm.sim`` (``aidm.sim.ClosedLoop``) with the other vehicle's
script replaced by the agent. At step k (t_k = k dt, dt = 0.2 s) the agent sees the states at
t_k and chooses the other vehicle's control; ``step`` lets the driver perceive the same
states and choose its own action, then moves both vehicles over [t_k, t_k + dt] with the
world's kinematic bicycle (controls clipped to the vehicle's limits, no reversing).

- Observation (``Box``, float64, shape (5 + 7 K,), ``env.observation_names``): the true
  states of every vehicle, ego ``x, y, theta, delta, v`` then, for each of the scenario's K
  other vehicles in its order, ``x, y, theta, delta, v, a, omega`` [m, rad, m/s, m/s^2,
  rad/s]; a vehicle's ``a, omega`` are those applied over the last step. K = 1 (a scenario
  with one other vehicle): shape (12,), ``OBSERVATION_NAMES``; K > 1: ``observation_names(K)``
  (``other_*`` is the agent's vehicle, ``other1_*`` .. the scripted ones). Frame: the
  scenario's (x along the road, y positive to the left).
- Action (``Box``, float64, shape (2,)): the other vehicle's acceleration [m/s^2] and
  steering rate [rad/s], within +-``vehicle.a_max`` and +-``vehicle.w_max``; values outside
  are clipped by the dynamics; NaN, infinity or a wrong shape are refused (``InputError``).
- Reward: ``reward_fn(obs, action, info) -> float``; the default, ``default_reward``, is -1
  on the step on which the ego's body first overlaps another's and 0 otherwise.
- Termination: a collision of the ego with any other vehicle ends the episode
  (``terminate_on_collision=True``); the scenario's ``n_steps`` (or ``n_steps=``) truncates it.
- ``info``: ``t`` [s], ``step``, ``collision`` (the ego's body overlaps another's now),
  ``collision_with`` (the indices of the other vehicles it overlaps, in the observation's
  order), ``collided`` (at any step so far), ``departed`` (the ego's body crossed a road
  edge), ``distance`` and ``min_distance`` (between the ego's body and the nearest other
  one, now and over the episode) [m], ``distances`` (K: to each other vehicle) [m], ``ttc``
  (time until the ego's body overlaps another's at constant velocities, the least over the
  others, inf if never) [s], ``ego_action`` (the driver's
  (accel, steer_rate) over the last step), ``replanned``, ``evidence``, ``surprise`` (its last
  step), ``brake_rt`` and ``steer_rt`` (the driver's response times so far from the
  scenario's onset, None before a response; ``aidm.analysis.summaries.summarise`` on the
  episode's trace), and at the end of an episode ``outcome`` (the scenario's outcome class)
  and ``summary`` (the whole summary row).

``env.unwrapped.trace()`` is the episode's ``aidm.sim.Trace`` (figures: ``aidm.viz.plot_run``).
With ``ScriptedPolicy`` (the scenario's own script as the agent) an episode reproduces
``aidm.sim.run`` / ``aidm simulate`` of the same scenario and seed step for step.

Seeds: ``reset(seed=s)`` runs the driver with seed ``s`` (the integer ``aidm.sim.run`` takes);
``reset(options={"repetition": r})`` with the seed ``aidm simulate --seed r`` uses
(``aidm.seeding.run_seed``); without either, a seed is drawn from the environment's
generator.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

import gymnasium
import numpy as np
from gymnasium import spaces

from aidm._gym_registration import ENTRY_POINTS
from aidm.api import HumanDriver, InputError
from aidm.sim.run import ClosedLoop
from aidm.world.collision import box_distance, time_to_collision
from aidm.world.scenario import Scenario
from aidm.world.scripts import controls

OBSERVATION_NAMES = (
    "ego_x", "ego_y", "ego_theta", "ego_delta", "ego_v",
    "other_x", "other_y", "other_theta", "other_delta", "other_v", "other_a", "other_omega",
)
"""Names of the observation's 12 entries with one other vehicle (units: m, m, rad, rad, m/s;
then m/s^2, rad/s)."""

_OTHER_FIELDS = ("x", "y", "theta", "delta", "v", "a", "omega")


def observation_names(n_others: int) -> tuple[str, ...]:
    """Names of the observation's 5 + 7 ``n_others`` entries: ``OBSERVATION_NAMES`` for one
    other vehicle; with more, the first's ``other_*`` and the k-th's ``other{k}_*``."""
    if isinstance(n_others, bool) or not isinstance(n_others, int) or n_others < 1:
        raise InputError("n_others", f"must be an integer >= 1, got {n_others!r}")
    return OBSERVATION_NAMES + tuple(f"other{k}_{f}" for k in range(1, n_others) for f in _OTHER_FIELDS)

ENV_IDS = tuple(ENTRY_POINTS)

RewardFn = Callable[[np.ndarray, np.ndarray, dict], float]


def default_reward(obs: np.ndarray, action: np.ndarray, info: dict) -> float:
    """-1 on the step on which the two bodies first overlap, 0 otherwise."""
    return -1.0 if info["collision"] and info["first_collision"] else 0.0


def _as_scenario(scenario: Any, field: str = "scenario") -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, Path)):
        from aidm.world.loader import load_scenario

        try:
            return load_scenario(scenario)
        except ValueError as e:
            raise InputError(field, "; ".join(str(e).splitlines())) from None
    raise InputError(field, f"expected a Scenario, a scenario file or a shipped scenario name, got {type(scenario).__name__}")


class AIDMEnv(gymnasium.Env):
    """The agent drives the other vehicle of ``scenario``; an ``aidm.HumanDriver`` drives the
    ego (module doc).

    Args:
      scenario: an ``aidm.world.scenario.Scenario``, a TOML file or a shipped scenario name.
      preset, driver_variant, config, overrides: the driver (``aidm.HumanDriver``'s
        ``preset``, ``variant``, ``config``, ``overrides``); the published preset applies the
        scenario's ``driver_overrides``, as ``aidm simulate`` does.
      reward_fn: ``reward_fn(obs, action, info) -> float`` (default ``default_reward``).
      terminate_on_collision: end the episode when the bodies overlap (default True).
      n_steps: episode length in 0.2 s steps (default: the scenario's ``n_steps``).
      render_mode: only None (draw an episode with ``aidm.viz.plot_run(env.unwrapped.trace(), path)``).
    """

    metadata = {"render_modes": [], "render_fps": 5}

    def __init__(self, scenario: Any, *, preset: str = "published", driver_variant: str = "full", config: Any = None,
                 overrides: Any = None, reward_fn: RewardFn | None = None, terminate_on_collision: bool = True,
                 n_steps: int | None = None, render_mode: str | None = None):
        sc = _as_scenario(scenario)
        if n_steps is not None:
            if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
                raise InputError("n_steps", f"must be an integer >= 1, got {n_steps!r}")
            sc = sc.model_copy(update={"n_steps": n_steps})
        if render_mode is not None:
            raise InputError("render_mode", f"only None is supported (plot the episode with aidm.viz.plot_run), got {render_mode!r}")
        if reward_fn is not None and not callable(reward_fn):
            raise InputError("reward_fn", f"must be callable (obs, action, info) -> float, got {reward_fn!r}")
        if not isinstance(terminate_on_collision, bool):
            raise InputError("terminate_on_collision", f"must be True or False, got {terminate_on_collision!r}")
        self.scenario = sc
        self.driver_variant = driver_variant
        self.driver = HumanDriver(preset=preset, variant=driver_variant, config=config, overrides=overrides)
        self.render_mode = None
        self.reward_fn = reward_fn or default_reward
        self.terminate_on_collision = terminate_on_collision
        self._loop = ClosedLoop(sc, self.driver)
        vp = self.driver.params.vehicle
        self.vehicle = vp
        self.action_space = spaces.Box(low=np.array([-vp.a_max, -vp.w_max]), high=np.array([vp.a_max, vp.w_max]), dtype=np.float64)
        self.n_others = sc.n_others
        self.observation_names = observation_names(self.n_others)
        self.observation_space = spaces.Box(low=-np.inf, high=np.inf, shape=(len(self.observation_names),), dtype=np.float64)
        self._ended = True
        self._started = False

    # --- construction helpers for the registered ids ---------------------------------------

    @classmethod
    def front_to_rear(cls, speed: float = 15.0, gap: float = 1.5, **kwargs: Any) -> "AIDMEnv":
        from aidm.world.scenarios_lib import front_to_rear

        speed, gap = _finite("speed", speed, "m/s", positive=True), _finite("gap", gap, "s", positive=True)
        sc = front_to_rear(speed, gap)
        return cls(sc, **kwargs)

    @classmethod
    def lateral_incursion(cls, variant: str = "medium", **kwargs: Any) -> "AIDMEnv":
        from aidm.world.scenarios_lib import lateral_incursion

        try:
            sc = lateral_incursion(variant)
        except ValueError as e:
            raise InputError("variant", str(e)) from None
        return cls(sc, **kwargs)

    @classmethod
    def intersection(cls, variant: str = "rs", speed: float = 15.5, **kwargs: Any) -> "AIDMEnv":
        from aidm.world.scenarios_lib import intersection

        if variant not in ("rs", "rns"):
            raise InputError("variant", f"must be 'rs' or 'rns', got {variant!r}")
        sc = intersection(variant, _finite("speed", speed, "m/s", positive=True))
        return cls(sc, **kwargs)

    @classmethod
    def from_file(cls, scenario_path: Any = None, **kwargs: Any) -> "AIDMEnv":
        if scenario_path is None:
            raise InputError("scenario_path", "required: a scenario TOML file or a shipped scenario name")
        return cls(_as_scenario(scenario_path, "scenario_path"), **kwargs)

    # --- the Gymnasium interface ----------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"repetition"})
        if unknown:
            raise InputError(f"options.{unknown[0]}", "unknown option; allowed: repetition")
        if "repetition" in options:
            from aidm.seeding import run_seed

            try:
                driver_seed = run_seed(self.scenario.name, self.scenario.condition, self.driver_variant, options["repetition"])
            except ValueError as e:
                raise InputError("options.repetition", str(e)) from None
        elif seed is not None:
            driver_seed = seed
        else:
            driver_seed = int(self.np_random.integers(0, 2**63 - 1))
        state = self._loop.reset(driver_seed)
        self._ended, self._started = False, True
        self._collided = bool(self._loop.world.collided(state))
        self._min_distance = math.inf
        info = self._info(state, None)
        return self._obs(state), info

    def step(self, action: Any):
        if not self._started:
            raise RuntimeError("AIDMEnv.step() before reset()")
        if self._ended:
            raise RuntimeError("AIDMEnv.step() after the episode ended; call reset()")
        control = self._checked_action(action)
        state = self._loop.step(control)
        info = self._info(state, control)
        obs = self._obs(state)
        terminated = bool(self.terminate_on_collision and info["collision"])
        truncated = bool(self._loop.done and not terminated)
        if terminated or truncated:
            self._ended = True
            self._final(info)
        reward = float(self.reward_fn(obs, control, info))
        return obs, reward, terminated, truncated, info

    def trace(self, particles: bool = True):
        """The episode so far as an ``aidm.sim.Trace`` (steps 0 .. k-1, as ``aidm.sim.run``)."""
        tr = self._loop.trace(particles)
        tr.meta["road"] = self.scenario.road.model_dump(mode="json")
        tr.meta["evidence_threshold"] = self.driver.params.accumulator.threshold
        tr.meta["log10_rate"] = self.driver.params.accumulator.log10_rate
        return tr

    # --- internals ---------------------------------------------------------------------

    @staticmethod
    def _obs(state) -> np.ndarray:
        return np.concatenate([state.ego, state.all_others.ravel()]).astype(np.float64)

    def _checked_action(self, action: Any) -> np.ndarray:
        try:
            arr = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError("action", f"must be 2 numbers (accel m/s^2, steer_rate rad/s), got {action!r}") from None
        if arr.shape != (2,):
            raise InputError("action", f"must have shape (2,) = (accel m/s^2, steer_rate rad/s), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError("action", f"must be finite, got {arr.tolist()}")
        return arr

    def _info(self, state, control) -> dict[str, Any]:
        vp, world = self.vehicle, self._loop.world
        hit = world.collided_with(state)
        collision = bool(hit)
        first = collision and not self._collided
        self._collided = self._collided or collision
        distances = tuple(box_distance(state.ego, o, vp.length, vp.width) for o in state.all_others)
        distance = min(distances)
        self._min_distance = min(self._min_distance, distance)
        info: dict[str, Any] = {
            "t": float(state.t), "step": self._loop.k, "collision": collision, "collision_with": hit, "first_collision": first,
            "collided": self._collided, "departed": bool(world.departed(state)), "distance": distance, "distances": distances,
            "min_distance": self._min_distance,
            "ttc": min(time_to_collision(state.ego, o, vp.length, vp.width) for o in state.all_others),
            "ego_action": None, "replanned": None, "evidence": None, "surprise": None, "brake_rt": None, "steer_rt": None,
            "outcome": None,
        }
        if control is not None:
            ex = self.driver.explain()
            info.update(ego_action=tuple(ex.action), replanned=ex.replanned, evidence=ex.evidence, surprise=ex.surprise)
            info.update(zip(("brake_rt", "steer_rt"), self._response_times()))
        return info

    def _response_times(self) -> tuple[float | None, float | None]:
        """Brake and steer RTs so far [s], from the onset ``summarise`` uses for this scenario
        (its kind's ``onset``: front-to-rear the lead's braking onset, lateral incursion and
        benign the incursion trigger; others: the scenario's ``onset_time``); cheaper than
        ``summarise``."""
        from aidm import scenario_kinds
        from aidm.analysis import responses as R

        tr = self._loop.trace(particles=False)
        kind = scenario_kinds.kind_of(self.scenario)
        if kind.onset is not None:  # the kind's own onset (ScenarioKind.onset)
            onset = kind.onset(tr, self.scenario)
            if onset is None:
                return None, None
        else:
            onset = self.scenario.onset_time
        return R.brake_response_time(tr, onset), R.steer_response_time(tr, onset)

    def _summary(self) -> dict[str, Any]:
        from aidm.analysis.summaries import summarise

        return summarise(self._loop.trace(particles=False), self.scenario)

    def _final(self, info: dict[str, Any]) -> None:
        row = self._summary()
        if info["collided"] and not row["collided"]:
            # the collision happened at the final state, which the trace (states at t_0 ..
            # t_{k-1}, as aidm.sim.run records them) does not hold
            row["collided"] = True
            if row["outcome"] != "leave_road":
                row["outcome"] = "collision"
        info["summary"] = row
        info["outcome"] = row["outcome"]


def _finite(field: str, value: Any, unit: str, positive: bool = False) -> float:
    from aidm.api import _number

    v = _number(field, value, unit)
    if positive and not v > 0:
        raise InputError(field, f"must be > 0 {unit}, got {v:g}")
    return v


class ScriptedPolicy:
    """The scenario's own scripted controls of the other vehicle as the agent:
    ``policy(obs, info) -> action``. An episode of ``AIDMEnv`` driven by it reproduces
    ``aidm.sim.run`` (and ``aidm simulate``) for the same scenario and seed.

    It keeps the script's memory (``aidm.world.scripts.controls``) and starts afresh whenever
    ``info["step"] == 0`` (after ``reset``).
    """

    def __init__(self, env: Any):
        env = getattr(env, "unwrapped", env)
        self.scenario: Scenario = env.scenario
        self.vehicle = env.vehicle
        self.memory: Any = 0.0

    def __call__(self, obs: np.ndarray, info: dict) -> np.ndarray:
        if info["step"] == 0:
            self.memory = 0.0
        obs = np.asarray(obs, dtype=np.float64)
        a, w, self.memory = controls(self.scenario.other_vehicles[0].script, info["t"], self.scenario.dt, self.memory,
                                     other=obs[5:12], ego=obs[0:5], vehicle=self.vehicle)
        return np.array([a, w])


def front_to_rear_env(**kwargs: Any) -> AIDMEnv:
    return AIDMEnv.front_to_rear(**kwargs)


def lateral_incursion_env(**kwargs: Any) -> AIDMEnv:
    return AIDMEnv.lateral_incursion(**kwargs)


def intersection_env(**kwargs: Any) -> AIDMEnv:
    return AIDMEnv.intersection(**kwargs)


def scenario_env(**kwargs: Any) -> AIDMEnv:
    return AIDMEnv.from_file(**kwargs)


def register_envs() -> None:
    """Register ``ENV_IDS`` with Gymnasium (idempotent; ``import aidm`` already does it when
    Gymnasium is installed)."""
    from aidm._gym_registration import register

    register()
