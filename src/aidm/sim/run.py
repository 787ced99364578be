"""One closed-loop run: ``run(scenario, params, seed) -> Trace``.

The world produces the true observation (driver's assumed state-layout noise x
``world_noise_factor``), the driver acts, the world advances. Random numbers: one JAX key and
one NumPy generator per run, both derived from ``seed``; step k uses ``fold_in(key, k)``, so a
run is reproducible alone.
"""

from __future__ import annotations

import time

import jax
import numpy as np

from aidm.agent.driver import Driver
from aidm.agent.params import DriverParams
from aidm.agent.perception import state_sds
from aidm.sim.trace import Trace
from aidm.world.scenario import Scenario
from aidm.world.world import World


def run(scenario: Scenario, params: DriverParams, seed: int = 0, *, driver: Driver | None = None) -> Trace:
    world = World(scenario, params.vehicle)
    driver = driver or Driver(params, scenario.road, scenario.other_norms, scenario.dt)
    seq = np.random.SeedSequence(seed)
    rng = np.random.default_rng(seq.spawn(1)[0])
    key = jax.random.key(int(seq.generate_state(1)[0]))
    noise_sd = np.asarray(state_sds(driver.num)) * params.perception.world_noise_factor

    state = world.reset()
    obs = world.observe(state, rng, noise_sd)
    dstate = driver.init(obs, jax.random.fold_in(key, 10_000_000))
    rec: dict[str, list] = {k: [] for k in ("t", "ego", "other", "action", "surprise", "evidence", "replanned", "cref", "cexe", "bm", "bs", "coll", "dep", "pred", "plan", "particles")}
    timing: dict[str, list[float]] = {"extend": [], "replan": []}
    for k in range(scenario.n_steps):
        if k > 0:
            obs = world.observe(state, rng, noise_sd)
        t0 = time.perf_counter()
        action, dstate, info = driver.step(dstate, obs, jax.random.fold_in(key, k))
        timing["replan" if info.replanned else "extend"].append(time.perf_counter() - t0)
        rec["t"].append(state.t)
        rec["ego"].append(state.ego)
        rec["other"].append(state.other)
        rec["action"].append(action)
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
        state = world.step(state, action)
    meta = {"scenario": scenario.name, "condition": scenario.condition, "seed": seed, "dt": scenario.dt, "onset_time": scenario.onset_time}
    a = np.asarray
    return Trace(
        t=a(rec["t"]), ego=a(rec["ego"]), other=a(rec["other"]), action=a(rec["action"]),
        surprise=a(rec["surprise"]), evidence=a(rec["evidence"]), replanned=a(rec["replanned"]),
        components_reference=a(rec["cref"]), components_executed=a(rec["cexe"]),
        belief_mean=a(rec["bm"]), belief_sd=a(rec["bs"]), collided=a(rec["coll"]), departed=a(rec["dep"]),
        predicted_ov_xy=a(rec["pred"]), planned_ego=a(rec["plan"]), belief_particles=a(rec["particles"]), meta=meta, timing=timing,
    )
