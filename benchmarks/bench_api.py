"""Speed of the public driver API and of the highway-env integration (issue 16).

In one process, on one machine:

1. ``aidm bench``'s measurement (``aidm.sim.benchmark.run_benchmark``: a warm-up run that compiles,
   then the same front-to-rear run measured): the median wall time of the driver's step,
   extension and re-plan steps apart, and the compile time;
2. the same run through ``aidm.HumanDriver.act`` (the public call: input checks, the
   perceived observation, the driver's step, the explanation), each call timed from outside,
   medians split the same way;
3. ``highway-v0`` (default traffic, 40 policy steps of 1 s) with three AIDMVehicles (the
   three other vehicles nearest the controlled one, ``replace_vehicles``): a warm-up episode
   (compiles the driver for highway-v0's road; its time is reported as compile), then a
   measured episode with another seed, its wall time against the 40 s simulated; and the
   same episode without AIDMVehicles, and with the driver steps on the main thread
   (``AIDMVehicle.PARALLEL = False``), for reference. The controlled vehicle keeps its
   distance (SLOWER when the vehicle ahead in its lane is within 2 s, else IDLE) so the
   episode runs its 40 steps.

    python benchmarks/bench_api.py [--steps 30] [--no-highway] [--out benchmarks/api_results.json]

The persistent compilation cache is switched off unless ``--compile-cache`` is given.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings
from pathlib import Path


def _stats(xs: list[float]) -> dict:
    return {"count": len(xs), "median_s": statistics.median(xs) if xs else None, "min_s": min(xs) if xs else None,
            "mean_s": statistics.fmean(xs) if xs else None}


def act_loop(steps: int, seed: int) -> dict[str, dict[str, list[float]]]:
    """The front-to-rear run of run_benchmark through HumanDriver.act (already compiled):
    per call, the wall time of ``act`` seen from outside and of the driver's step inside it
    (``Explanation.wall_s``), extension and re-plan steps apart."""
    import numpy as np

    from aidm import HumanDriver, RoadDescription, VehicleState
    from aidm.world.scenarios_lib import front_to_rear
    from aidm.world.world import World

    sc = front_to_rear(15.0, 1.5, n_steps=steps)
    driver = HumanDriver(seed=seed)
    world = World(sc, driver.params.vehicle)
    state = world.reset()
    driver.reset(RoadDescription.from_scenario(sc), VehicleState.from_array(state.ego), VehicleState.from_array(state.other))
    out: dict[str, dict[str, list[float]]] = {"act": {"extend": [], "replan": []}, "inside": {"extend": [], "replan": []}}
    for _ in range(steps):
        ego, other = VehicleState.from_array(state.ego), VehicleState.from_array(state.other)
        t0 = time.perf_counter()
        action = driver.act(ego, other)
        dt = time.perf_counter() - t0
        ex = driver.explain()
        kind = "replan" if ex.replanned else "extend"
        out["act"][kind].append(dt)
        out["inside"][kind].append(ex.wall_s)
        state = world.step(state, np.asarray(action))
    return out


def _keep_distance(env) -> int:
    """SLOWER (4) when the vehicle ahead in the controlled vehicle's lane is within 2 s, else IDLE (1)."""
    base = env.unwrapped
    ego = base.vehicle
    front, _ = base.road.neighbour_vehicles(ego)
    if front is not None and (front.position[0] - ego.position[0]) < 2.0 * max(ego.speed, 1.0) + 5.0:
        return 4
    return 1


def highway_episode(n_aidm: int, seed: int, steps: int = 40, parallel: bool = True, env_id: str = "highway-v0") -> dict:
    import gymnasium

    from aidm.integrations.highway_env import AIDMVehicle, replace_vehicles

    cls = AIDMVehicle if parallel else AIDMVehicle.configure("SerialAIDMVehicle")
    cls.PARALLEL = parallel  # (on the configured subclass only)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gymnasium.make(env_id)
        env.reset(seed=seed)
    vehicles = replace_vehicles(env, n_aidm, cls) if n_aidm else []
    cfg = env.unwrapped.config
    t0 = time.perf_counter()
    done_steps = 0
    crashed = False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(_keep_distance(env))
            done_steps += 1
            if terminated or truncated:
                crashed = bool(terminated)
                break
    wall = time.perf_counter() - t0
    simulated = done_steps / cfg["policy_frequency"]
    calls = sum(len(v.aidm_log) for v in vehicles)
    walls = [e["wall_s"] for v in vehicles for e in v.aidm_log]
    import os

    return {"env": env_id, "parallel_driver_steps": parallel, "load_average_1min": os.getloadavg()[0], "policy_steps": done_steps, "simulated_s": simulated, "wall_s": wall, "real_time_factor": simulated / wall,
            "controlled_vehicle_crashed": crashed, "aidm_vehicles": n_aidm, "driver_calls": calls,
            "simulation_frequency": cfg["simulation_frequency"], "vehicles": len(env.unwrapped.road.vehicles),
            "driver_step_median_s": statistics.median(walls) if walls else None,
            "driver_time_s": sum(walls)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=30, help="steps of the front-to-rear runs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved bench / act rounds")
    ap.add_argument("--no-highway", action="store_true", help="skip the highway-env episodes")
    ap.add_argument("--fast", action="store_true", help="also highway-fast-v0 (5 Hz, 20 vehicles)")
    ap.add_argument("--compile-cache", action="store_true", help="keep the persistent compilation cache on")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "api_results.json")
    args = ap.parse_args(argv)

    from aidm.io import json_safe, write_text_atomic
    from aidm.sim.benchmark import disable_persistent_cache, run_benchmark

    if not args.compile_cache:
        disable_persistent_cache()
    from aidm.agent.presets import resolve
    from aidm.sim import run
    from aidm.world.scenarios_lib import front_to_rear

    out: dict = {}
    bench = run_benchmark(steps=args.steps, seed=args.seed)
    out["bench"] = {k: bench[k] for k in ("aidm_version", "source", "timestamp", "machine", "compile_s", "extend", "replan", "sizes", "seed")}
    print(f"aidm bench: compile {bench['compile_s']:.1f} s; driver step median extend {1e3 * bench['extend']['median_s']:.1f} ms, "
          f"replan {1e3 * (bench['replan']['median_s'] or float('nan')):.1f} ms", flush=True)
    # Interleaved rounds, because the machine's load drifts: aidm bench's measured run
    # (sim.run; its timing is the driver step), then the same run through HumanDriver.act.
    sc = front_to_rear(15.0, 1.5, n_steps=args.steps)
    params = resolve("published", "full", None, sc.driver_overrides)
    pooled = {w: {"extend": [], "replan": []} for w in ("bench_step", "act", "inside_act")}
    for _ in range(args.rounds):
        tr = run(sc, params, bench["seed"])
        loop = act_loop(args.steps, bench["seed"])
        for kind in ("extend", "replan"):
            pooled["bench_step"][kind] += tr.timing[kind]
            pooled["act"][kind] += loop["act"][kind]
            pooled["inside_act"][kind] += loop["inside"][kind]
    out["interleaved"] = {w: {kind: _stats(xs) for kind, xs in d.items()} for w, d in pooled.items()}
    overhead = [x - y for kind in ("extend", "replan") for x, y in zip(pooled["act"][kind], pooled["inside_act"][kind])]
    out["act_overhead_median_s"] = statistics.median(overhead)
    b, a = out["interleaved"]["bench_step"], out["interleaved"]["act"]
    ms = lambda st: f"{1e3 * st['median_s']:.1f} ms ({st['count']})" if st["count"] else "-"  # noqa: E731
    print(f"{args.rounds} interleaved rounds, medians: aidm bench driver step extend {ms(b['extend'])}, replan {ms(b['replan'])}; "
          f"HumanDriver.act extend {ms(a['extend'])}, replan {ms(a['replan'])}; act overhead over its driver step "
          f"{1e3 * out['act_overhead_median_s']:.2f} ms", flush=True)
    if not args.no_highway:
        t0 = time.perf_counter()
        warm = highway_episode(3, seed=1, steps=3)
        out["highway_warmup"] = {**warm, "wall_s_including_compile": time.perf_counter() - t0}
        print(f"highway-v0 warm-up (compile): {out['highway_warmup']['wall_s_including_compile']:.1f} s", flush=True)
        cases = [("highway_plain", "highway-v0", 0, True), ("highway_3_aidm", "highway-v0", 3, True),
                 ("highway_3_aidm_serial", "highway-v0", 3, False)]
        if args.fast:
            cases += [("highway_fast_plain", "highway-fast-v0", 0, True), ("highway_fast_3_aidm", "highway-fast-v0", 3, True)]
        for name, env_id, n, parallel in cases:
            out[name] = highway_episode(n, seed=args.seed, parallel=parallel, env_id=env_id)
            r = out[name]
            print(f"{name}: {r['policy_steps']} policy steps = {r['simulated_s']:.0f} s simulated in {r['wall_s']:.1f} s "
                  f"(x{r['real_time_factor']:.2f} real time), {r['driver_calls']} driver calls", flush=True)
    write_text_atomic(args.out, json.dumps(json_safe(out), indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
