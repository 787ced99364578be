"""Cost of the SUMO integration (issue 26): wall time per simulated second with 3 aidm
vehicles in the dense-motorway scenario (libsumo), split into

- ``driver_s``: the drivers' own steps (``Explanation.wall_s``: perception and planning);
- ``driver_api_s``: ``HumanDriver.act`` around them (input checks, noise, the Explanation);
- ``integration_s``: everything ``aidm.integrations.sumo`` does besides (context subscription
  results, frame conversions, slot choice, the vehicle model, setSpeed / moveToXY, records);
- ``sumo_step_s``: SUMO's own ``simulationStep`` (its 40-odd vehicles; not the integration's).

The first ``--warmup`` simulated seconds (the first driver step compiles) are left out.
Overhead = integration_s / driver_s (issue 26 asks <= 10 %). Writes ``benchmarks/sumo_overhead.json``.

    python benchmarks/bench_sumo.py [--seconds 5] [--warmup 2] [--tiny]
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

TINY = {"belief": {"n_particles": 8}, "planner": {"n_policies": 10, "iterations_extend": 2, "iterations_replan": 3},
        "prediction": {"horizon": 8, "n_norm": 4, "norm_horizon": 4}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds measured")
    ap.add_argument("--warmup", type=float, default=2.0, help="simulated seconds run first, not measured")
    ap.add_argument("--tiny", action="store_true", help="the tests' tiny driver (a quick check of the script)")
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("sumo_overhead.json"))
    args = ap.parse_args()

    from aidm.integrations.sumo import AIDMSumo
    from aidm.integrations.sumo_scenarios import setup

    work = Path(tempfile.mkdtemp(prefix="aidm-bench-sumo-"))
    s = setup("dense-motorway", work)
    sim = AIDMSumo(["-c", str(s.sumocfg)], aidm_type=s.aidm_type, step_length=s.step_length, norms=s.norms,
                   driver={"overrides": TINY} if args.tiny else {}, seed_of=s.seed_of, random_braking=s.random_braking, label="bench")
    with sim:
        sim.run(steps=int(round(args.warmup / s.step_length)))
        before = dict(sim.wall)
        t0 = time.perf_counter()
        sim.run(steps=int(round(args.seconds / s.step_length)))
        total = time.perf_counter() - t0
        after = dict(sim.wall)
        n_aidm = len(sim.vehicles)
    per = {k: (after[k] - before[k]) / args.seconds for k in ("sumo_step_s", "driver_s", "driver_api_s", "integration_s")}
    result = {
        "scenario": "dense-motorway", "aidm_vehicles": n_aidm, "simulated_s": args.seconds, "tiny": args.tiny,
        "per_simulated_second": {**per, "total_s": total / args.seconds},
        "overhead_integration_over_driver": per["integration_s"] / per["driver_s"],
        "overhead_integration_and_api_over_driver": (per["integration_s"] + per["driver_api_s"]) / per["driver_s"],
        "machine": platform.platform(), "load_average_1min": __import__("os").getloadavg()[0],
    }
    print(json.dumps(result, indent=2))
    if not args.tiny:
        args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
