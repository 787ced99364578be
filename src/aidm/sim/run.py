"""The closed loop: ``run(scenario, params, seed) -> Trace`` (or ``run(scenario, params,
repetition=r, variant=v)``), and ``ClosedLoop``, the same loop one step at a time.

There is one driver loop: the world (``aidm.world.world.World``) moves both vehicles, and a
``aidm.HumanDriver`` (``aidm.api``) drives the ego from the true states through its own
perception. Per step k (t_k = k dt): the driver acts on the states at t_k, the step is
recorded, the world advances the ego with the driver's action and the other vehicle with its
script (or with a control given to ``ClosedLoop.step``, as ``aidm.gym`` does).

Random numbers: one JAX key and one NumPy generator per run, both derived from ``seed``
(``HumanDriver.reset``); step k uses ``fold_in(key, k)``, so a run is reproducible alone.

Two names, two meanings, as on the command line: ``seed`` is the raw seed; ``repetition`` is
the repetition number of ``aidm simulate --seed/--repetition`` and of a sweep, from which the
raw seed is derived with the run's identity (``aidm.seeding.run_seed(scenario.name,
scenario.condition, variant, repetition)``). ``run(sc, params, repetition=0, variant="full")``
is the run ``aidm simulate`` makes with ``--seed 0`` (it prints that raw seed).
"""

from __future__ import annotations

import numpy as np

from aidm.agent.params import DriverParams
from aidm.api import HumanDriver, RoadDescription, VehicleState
from aidm.seeding import run_seed
from aidm.sim.trace import Trace
from aidm.world.scenario import Scenario
from aidm.world.world import World, WorldState

_FIELDS = ("t", "ego", "other", "others", "action", "surprise", "evidence", "replanned", "cref", "cexe", "bm", "bs", "coll", "dep", "pred", "plan", "particles")


class ClosedLoop:
    """One scenario stepped by hand: world + ``HumanDriver``, recording the trace.

    ``reset(seed)`` puts both vehicles at the scenario's start and resets the driver;
    ``step(other_control=None)`` lets the driver act on the current states, records the step
    and advances the world (the other vehicle by its script, or by ``other_control`` (2,) =
    (a [m/s^2], omega [rad/s])); ``trace()`` is the ``Trace`` of the steps so far.
    """

    def __init__(self, scenario: Scenario, driver: HumanDriver):
        self.scenario = scenario
        self.driver = driver
        self.road = RoadDescription.from_scenario(scenario)
        self.world: World | None = None
        self.state: WorldState | None = None
        self.seed: int | None = None
        self._rec: dict[str, list] = {}
        self.timing: dict[str, list[float]] = {}

    @property
    def k(self) -> int:
        """Number of steps taken since ``reset``."""
        return len(self._rec.get("t", ()))

    @property
    def done(self) -> bool:
        """True once the scenario's ``n_steps`` steps are taken."""
        return self.k >= self.scenario.n_steps

    def reset(self, seed: int | None = None) -> WorldState:
        start = World(self.scenario).reset()
        if self.scenario.hidden is None:
            self.driver.reset(self.road, VehicleState.from_array(start.ego), self._others(start), seed=seed)
        else:
            self.driver.reset(self.road, VehicleState.from_array(start.ego), self._others(start), seed=seed, hidden=self._hidden(start))
        self.seed = self.driver.seed if seed is None else seed
        self.world = World(self.scenario, self.driver.params.vehicle)
        self.state = start
        self._rec = {k: [] for k in _FIELDS}
        self.timing = {"extend": [], "replan": []}
        return start

    def step(self, other_control=None) -> WorldState:
        if self.state is None:
            raise RuntimeError("ClosedLoop.step() before reset()")
        state, world, rec = self.state, self.world, self._rec
        if self.scenario.hidden is None:
            action = self.driver.act(VehicleState.from_array(state.ego), self._others(state))
        else:
            action = self.driver.act(VehicleState.from_array(state.ego), self._others(state), hidden=self._hidden(state))
        ex = self.driver.explain()
        info = ex.info
        self.timing["replan" if info.replanned else "extend"].append(ex.wall_s)
        rec["t"].append(state.t)
        rec["ego"].append(state.ego)
        rec["other"].append(state.other)
        rec["others"].append(state.all_others)
        rec["action"].append(np.array([action.accel, action.steer_rate]))
        rec["surprise"].append(info.surprise)
        rec["evidence"].append(info.evidence)
        rec["replanned"].append(info.replanned)
        rec["cref"].append(info.components_reference)
        rec["cexe"].append(info.components_executed)
        rec["bm"].append(info.belief_mean)
        rec["bs"].append(info.belief_sd)
        rec["coll"].append(world.collided(state))
        rec["dep"].append(world.departed(state))
        rec["pred"].append(info.predicted_ov_xy)
        rec["plan"].append(info.planned_ego)
        rec["particles"].append(info.particles)
        self.state = world.step(state, rec["action"][-1], other_control)
        return self.state

    def _others(self, state: WorldState):
        """What the driver is handed of the other vehicles: one state (the single form: the
        one-vehicle driver) or the list of every other vehicle (``Scenario.others``)."""
        if state.others is None:
            return VehicleState.from_array(state.other)
        hidden = self.scenario.hidden
        skip = None if hidden is None else hidden.index  # the hidden road user is no slot (aidm.agent.hidden)
        return [VehicleState.from_array(o) for k, o in enumerate(state.others) if k != skip]

    def _hidden(self, state: WorldState):
        """The true state of the road user that may be hidden (``Scenario.hidden``), None if nobody is there."""
        index = self.scenario.hidden.index
        return None if index is None else VehicleState.from_array(state.others[index])

    def trace(self, particles: bool = True) -> Trace:
        """The steps so far; ``particles=False`` leaves out the per-step predicted particles,
        planned trajectories and belief particles (empty arrays; cheaper for measurements)."""
        sc, rec = self.scenario, self._rec
        meta = {"scenario": sc.name, "condition": sc.condition, "seed": self.seed, "dt": sc.dt, "onset_time": sc.onset_time}
        a = np.asarray
        return Trace(
            t=a(rec["t"]), ego=a(rec["ego"]), other=a(rec["other"]), action=a(rec["action"]),
            surprise=a(rec["surprise"]), evidence=a(rec["evidence"]), replanned=a(rec["replanned"]),
            components_reference=a(rec["cref"]), components_executed=a(rec["cexe"]),
            belief_mean=a(rec["bm"]), belief_sd=a(rec["bs"]), collided=a(rec["coll"]), departed=a(rec["dep"]),
            predicted_ov_xy=a(rec["pred"]) if particles else np.zeros((self.k, 0, 0, 2)),
            planned_ego=a(rec["plan"]) if particles else np.zeros((self.k, 0, 5)),
            belief_particles=a(rec["particles"]) if particles else None, meta=meta,
            others=a(rec["others"]) if self.scenario.others is not None else None,
            timing={k: list(v) for k, v in self.timing.items()},
        )


def run(scenario: Scenario, params: DriverParams, seed: int | None = None, *, repetition: int | None = None,
        variant: str = "full", driver=None) -> Trace:
    """Simulate ``scenario`` with a driver of ``params`` (``aidm.agent.presets.resolve``).

    Args:
      seed: the raw seed (default 0).
      repetition: instead of ``seed``, the repetition number of the command line and of the
        sweeps: the seed is then ``aidm.seeding.run_seed(scenario.name, scenario.condition,
        variant, repetition)``, so ``run(sc, params, repetition=r, variant=v)`` is the run of
        ``aidm simulate ... --variant v --seed r`` (module doc). Giving both is an error.
      variant: the driver variant's name that ``params`` were resolved with (part of the run
        identity; used with ``repetition`` only).
      driver: an already built ``aidm.agent.driver.Driver`` for these parameters, road and
        norms (optional; the compiled code is cached per configuration anyway).
    """
    if repetition is not None:
        if seed is not None:
            raise ValueError("give seed (the raw seed) or repetition (the command line's --seed), not both")
        seed = run_seed(scenario.name, scenario.condition, variant, repetition)
    elif seed is None:
        seed = 0
    loop = ClosedLoop(scenario, HumanDriver.from_params(params, seed=seed, dt=scenario.dt, driver=driver))
    loop.reset()
    while not loop.done:
        loop.step()
    return loop.trace()
