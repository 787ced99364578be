"""Cost of the driver step with K = 1, 2, 3, 4 other vehicles, in one run (issue 24).

K = 1 is the front-to-rear run of ``aidm bench`` (the one-vehicle driver: the single-other
scenario form). K > 1 adds K - 1 vehicles at constant speed in the adjacent lane
(``Scenario.others``), so every slot is active and the driver weighs them all. They carry the
lead's kind of norm (a lane norm only), so each slot's tournament does the lead's work and the
figure is the cost of a slot, not of a richer norm set. Each K is
timed by ``aidm.sim.benchmark.run_benchmark`` (a warm-up run that compiles, then the same run
measured); ``per_step_ratio_to_k1`` is the median extension-step time over K = 1's, and
``added_per_vehicle_over_k1`` = (ratio - 1) / (K - 1), which the issue bounds by 1.0 (cost
linear in K: the belief and the tournament are per vehicle, the planner's roll-out shared).

    python benchmarks/bench_others.py [--ks 1,2,3,4] [--steps 30] [--out benchmarks/others.json]

The K = 1 figure against the parent commit is ``aidm bench --steps 30`` alternated between
the trees (docs/performance.md).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from aidm.io import json_safe, write_text_atomic
from aidm.sim.benchmark import disable_persistent_cache, run_benchmark
from aidm.world.geometry import LANE_WIDTH, VEHICLE_LENGTH, VEHICLE_WIDTH
from aidm.world.norms import LaneNorm, SpeedNorm
from aidm.world.scenario import OtherVehicle, Scenario, VehicleInit
from aidm.world.scenarios_lib import front_to_rear
from aidm.world.scripts import ConstantScript


def scenario_with(k: int, speed: float, gap: float, steps: int) -> Scenario:
    """Front-to-rear with K - 1 extra vehicles in the adjacent lane, 3 car lengths apart."""
    base = front_to_rear(speed, gap, n_steps=steps)
    if k == 1:
        return base
    w, d = LANE_WIDTH, VEHICLE_WIDTH
    lead = OtherVehicle(start=base.other, script=base.other_script, norms=base.other_norms)
    adjacent = tuple(
        OtherVehicle(start=VehicleInit(x=-VEHICLE_LENGTH + 3 * VEHICLE_LENGTH * i, y=w, v=speed), script=ConstantScript(),
                     norms=(LaneNorm(centre_y=w, normal_half_width=(w - d) / 2, marginal_width=0.2 * d),))
        for i in range(k - 1))
    data = base.model_dump(exclude={"other", "other_script", "other_norms", "others"})
    return Scenario(**{**data, "road": base.road, "others": (lead,) + adjacent})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ks", default="1,2,3,4", help="comma-separated K values")
    ap.add_argument("--speed", type=float, default=15.0)
    ap.add_argument("--gap", type=float, default=1.5)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "others.json")
    ap.add_argument("--compile-cache", action="store_true", help="keep the persistent compilation cache on")
    args = ap.parse_args(argv)
    if not args.compile_cache:
        disable_persistent_cache()
    ks = [int(x) for x in args.ks.split(",")]
    rows = []
    for k in ks:
        rec = run_benchmark(scenario=scenario_with(k, args.speed, args.gap, args.steps))
        rows.append({"K": k, "extend_median_s": rec["extend"]["median_s"], "replan_median_s": rec["replan"]["median_s"],
                     "wall_per_step_s": rec["wall_per_step_s"], "compile_s": rec["compile_s"],
                     "load_average_1min": rec["machine"]["load_average_1min"], "source": rec["source"]})
        print(json.dumps(json_safe(rows[-1])), flush=True)
    base = next((r for r in rows if r["K"] == 1), None)
    if base is not None and base["extend_median_s"]:
        for r in rows:
            ratio = r["extend_median_s"] / base["extend_median_s"]
            r["per_step_ratio_to_k1"] = ratio
            r["added_per_vehicle_over_k1"] = (ratio - 1) / (r["K"] - 1) if r["K"] > 1 else None
    write_text_atomic(args.out, json.dumps(json_safe({"runs": rows}), indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
