"""Front-to-rear acceptance grid: 28 conditions x S seeds, run in W local processes.

Writes results/acceptance/front_to_rear_runs.csv (one row per run) and
front_to_rear_conditions.csv (per condition, beside the deposit targets of
spec/targets/front_to_rear_baseline.csv, shipped here as aidm/data/targets/...).

    python scripts/front_to_rear_grid.py --seeds 4 --workers 2 [--variant full]
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

from _common import parse_sets, run_pool, write_csv


def _one(job):
    speed, gap, seed, variant, preset, overrides = job
    import numpy as np

    from aidm.agent.presets import resolve
    from aidm.analysis.front_to_rear import summary
    from aidm.sim import run
    from aidm.world.scenario import front_to_rear

    sc = front_to_rear(speed, gap)
    params = resolve(preset, variant, overrides=overrides, scenario_overrides=sc.driver_overrides)
    t0 = time.perf_counter()
    tr = run(sc, params, seed=seed)
    row = {"speed": speed, "gap": gap, "seed": seed, "variant": variant, "wall_s": time.perf_counter() - t0}
    s = summary(tr)
    for k, v in s.items():
        if isinstance(v, (list, tuple)):
            v = " ".join(f"{x:.1f}" for x in v)
        row[k] = v
    # Like-for-like with the deposit's "E at onset" (spec/experiments.md §10.2): there it equals
    # 4.0 x lambda x the pre-onset surprise per step in all 28 conditions, also where detection is
    # immediate and our onset-step increment is twice the others; so it is E after the last step
    # before the lead onset (t = 0.6 s), not after the onset step.
    onset = int(np.argmax(tr.t >= s["lead_onset_time"] - 1e-9)) if s["lead_onset_time"] is not None else 4
    row["evidence_at_onset"] = float(tr.evidence[onset - 1])
    row["surprise_pre_onset"] = float(np.mean(tr.surprise[:onset]))
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--variant", default="full")
    ap.add_argument("--preset", default="published")
    ap.add_argument("--out", default="results/acceptance")
    ap.add_argument("--set", action="append", default=[], help="dotted override, e.g. planner.elite_statistics=raw")
    args = ap.parse_args()
    speeds, gaps = (10, 15, 20, 25), (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
    overrides = parse_sets(args.set)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"front_to_rear_runs_{args.variant}.csv"
    # Resumable: rows already in the CSV (written after every finished run) are kept and skipped.
    done = list(csv.DictReader(open(path))) if path.exists() else []
    have = {(float(r["speed"]), float(r["gap"]), int(r["seed"])) for r in done}
    jobs = [(v, g, s, args.variant, args.preset, overrides) for g in gaps for v in speeds for s in range(args.seeds)
            if (float(v), float(g), s) not in have]
    print(f"{len(have)} runs already in {path}; {len(jobs)} to run")
    t0 = time.time()

    def checkpoint(rows):
        write_csv(sorted(done + rows, key=lambda r: (float(r["gap"]), -float(r["speed"]), int(r["seed"]))), path)

    run_pool(_one, jobs, args.workers, lambda r: (
        f"{r['speed']} m/s {r['gap']} s seed {r['seed']}: {r.get('outcome')} brake {r.get('brake_onset')} "
        f"delay {r.get('perception_delay')}/{r.get('detection_prediction')} replan {r.get('first_replan_after_onset')}"),
        on_row=checkpoint)
    print(f"wrote {path}; total wall {time.time() - t0:.0f} s (this invocation, {len(jobs)} runs)")


if __name__ == "__main__":
    main()
