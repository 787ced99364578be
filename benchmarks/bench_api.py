"""Speed of the public driver API and of the highway-env integration (issue 16).

In one process, on one machine:

1. ``aidm bench``'s measurement (``aidm.cli.run_benchmark``: a warm-up run that compiles,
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


def act_loop(steps: int, seed: int) -> dict:
    """The front-to-rear run of run_benchmark through HumanDriver.act (already compiled)."""
    import numpy as np

    from aidm import HumanDriver, RoadDescription, VehicleState
    from aidm.world.scenario import front_to_rear
    from aidm.world.world import World

    sc = front_to_rear(15.0, 1.5, n_steps=steps)
    driver = HumanDriver(seed=seed)
    world = World(sc, driver.params.vehicle)
    state = world.reset()
    driver.reset(RoadDescription.from_scenario(sc), VehicleState.from_array(state.ego), VehicleState.from_array(state.other))
    times: dict[str, list[float]] = {"extend": [], "replan": []}
    inner: dict[str, list[float]] = {"extend": [], "replan": []}
    for _ in range(steps):
        ego, other = VehicleState.from_array(state.ego), VehicleState.from_array(state.other)
        t0 = time.perf_counter()
        action = driver.act(ego, other)
        dt = time.perf_counter() - t0
        ex = driver.explain()
        kind = "replan" if ex.replanned else "extend"
        times[kind].append(dt)
        inner[kind].append(ex.wall_s)
        state = world.step(state, np.asarray(action))
    return {"act": {k: _stats(v) for k, v in times.items()}, "driver_step_inside_act": {k: _stats(v) for k, v in inner.items()}}


def _keep_distance(env) -> int:
    """SLOWER (4) when the vehicle ahead in the controlled vehicle's lane is within 2 s, else IDLE (1)."""
    base = env.unwrapped
    ego = base.vehicle
    front, _ = base.road.neighbour_vehicles(ego)
    if front is not None and (front.position[0] - ego.position[0]) < 2.0 * max(ego.speed, 1.0) + 5.0:
        return 4
    return 1


def highway_episode(n_aidm: int, seed: int, steps: int = 40, parallel: bool = True) -> dict:
    import gymnasium

    from aidm.integrations.highway_env import AIDMVehicle, replace_vehicles

    cls = AIDMVehicle if parallel else AIDMVehicle.configure("SerialAIDMVehicle")
    cls.PARALLEL = parallel

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gymnasium.make("highway-v0")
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
    return {"parallel_driver_steps": parallel, "policy_steps": done_steps, "simulated_s": simulated, "wall_s": wall, "real_time_factor": simulated / wall,
            "controlled_vehicle_crashed": crashed, "aidm_vehicles": n_aidm, "driver_calls": calls,
            "simulation_frequency": cfg["simulation_frequency"], "vehicles": len(env.unwrapped.road.vehicles),
            "driver_step_median_s": statistics.median(walls) if walls else None,
            "driver_time_s": sum(walls)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=30, help="steps of the front-to-rear runs")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-highway", action="store_true", help="skip the highway-env episodes")
    ap.add_argument("--compile-cache", action="store_true", help="keep the persistent compilation cache on")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "api_results.json")
    args = ap.parse_args(argv)

    from aidm.cli import disable_persistent_cache, json_safe, run_benchmark, write_text_atomic

    if not args.compile_cache:
        disable_persistent_cache()
    out: dict = {}
    bench = run_benchmark(steps=args.steps, seed=args.seed)
    out["bench"] = {k: bench[k] for k in ("aidm_version", "source", "timestamp", "machine", "compile_s", "extend", "replan", "sizes")}
    print(f"aidm bench: compile {bench['compile_s']:.1f} s; driver step median extend {1e3 * bench['extend']['median_s']:.1f} ms, "
          f"replan {1e3 * (bench['replan']['median_s'] or float('nan')):.1f} ms", flush=True)
    loop = act_loop(args.steps, bench["seed"])
    out["act"] = loop
    a = loop["act"]
    print(f"HumanDriver.act: median extend {1e3 * a['extend']['median_s']:.1f} ms ({a['extend']['count']}), "
          f"replan {1e3 * (a['replan']['median_s'] or float('nan')):.1f} ms ({a['replan']['count']})", flush=True)
    if not args.no_highway:
        t0 = time.perf_counter()
        warm = highway_episode(3, seed=1, steps=3)
        out["highway_warmup"] = {**warm, "wall_s_including_compile": time.perf_counter() - t0}
        print(f"highway-v0 warm-up (compile): {out['highway_warmup']['wall_s_including_compile']:.1f} s", flush=True)
        for name, n, parallel in (("highway_plain", 0, True), ("highway_3_aidm", 3, True), ("highway_3_aidm_serial", 3, False)):
            out[name] = highway_episode(n, seed=args.seed, parallel=parallel)
            r = out[name]
            print(f"{name}: {r['policy_steps']} policy steps = {r['simulated_s']:.0f} s simulated in {r['wall_s']:.1f} s "
                  f"(x{r['real_time_factor']:.2f} real time), {r['driver_calls']} driver calls", flush=True)
    write_text_atomic(args.out, json.dumps(json_safe(out), indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
