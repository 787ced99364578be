"""The closed loop: ``run(scenario, params, seed) -> Trace``, and ``ClosedLoop``, the same
loop one step at a time.

There is one driver loop: the world (``aidm.world.world.World``) moves both vehicles, and a
``aidm.HumanDriver`` (``aidm.api``) drives the ego from the true states through its own
perception. Per step k (t_k = k dt): the driver acts on the states at t_k, the step is
recorded, the world advances the ego with the driver's action and the other vehicle with its
script (or with a control given to ``ClosedLoop.step``, as ``aidm.gym`` does).

Random numbers: one JAX key and one NumPy generator per run, both derived from ``seed``
(``HumanDriver.reset``); step k uses ``fold_in(key, k)``, so a run is reproducible alone.
"""

from __future__ import annotations

import numpy as np

from aidm.agent.params import DriverParams
from aidm.api import HumanDriver, RoadDescription, VehicleState
from aidm.fingerprint import model_fingerprint
from aidm.sim.trace import Trace
from aidm.world.scenario import Scenario
from aidm.world.world import World, WorldState

_FIELDS = ("t", "ego", "other", "action", "surprise", "evidence", "replanned", "cref", "cexe", "bm", "bs", "coll", "dep", "pred", "plan", "particles")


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
        self.driver.reset(self.road, VehicleState.from_array(start.ego), VehicleState.from_array(start.other), seed=seed)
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
        action = self.driver.act(VehicleState.from_array(state.ego), VehicleState.from_array(state.other))
        ex = self.driver.explain()
        info = ex.info
        self.timing["replan" if info.replanned else "extend"].append(ex.wall_s)
        rec["t"].append(state.t)
        rec["ego"].append(state.ego)
        rec["other"].append(state.other)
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

    def trace(self, particles: bool = True) -> Trace:
        """The steps so far; ``particles=False`` leaves out the per-step predicted particles,
        planned trajectories and belief particles (empty arrays; cheaper for measurements)."""
        sc, rec = self.scenario, self._rec
        meta = {"scenario": sc.name, "condition": sc.condition, "seed": self.seed, "dt": sc.dt, "onset_time": sc.onset_time,
                "model_fingerprint": model_fingerprint()}
        a = np.asarray
        return Trace(
            t=a(rec["t"]), ego=a(rec["ego"]), other=a(rec["other"]), action=a(rec["action"]),
            surprise=a(rec["surprise"]), evidence=a(rec["evidence"]), replanned=a(rec["replanned"]),
            components_reference=a(rec["cref"]), components_executed=a(rec["cexe"]),
            belief_mean=a(rec["bm"]), belief_sd=a(rec["bs"]), collided=a(rec["coll"]), departed=a(rec["dep"]),
            predicted_ov_xy=a(rec["pred"]) if particles else np.zeros((self.k, 0, 0, 2)),
            planned_ego=a(rec["plan"]) if particles else np.zeros((self.k, 0, 5)),
            belief_particles=a(rec["particles"]) if particles else None, meta=meta,
            timing={k: list(v) for k, v in self.timing.items()},
        )


def run(scenario: Scenario, params: DriverParams, seed: int = 0, *, driver=None) -> Trace:
    """Simulate ``scenario`` with a driver of ``params`` (``aidm.agent.presets.resolve``) and
    ``seed``. ``driver``: an already built ``aidm.agent.driver.Driver`` for these parameters,
    road and norms (optional; the compiled code is cached per configuration anyway)."""
    loop = ClosedLoop(scenario, HumanDriver.from_params(params, seed=seed, dt=scenario.dt, driver=driver))
    loop.reset()
    while not loop.done:
        loop.step()
    return loop.trace()
