"""Front-to-rear acceptance grid: 28 conditions x S seeds, run in W local processes.

Writes results/acceptance/front_to_rear_runs.csv (one row per run) and
front_to_rear_conditions.csv (per condition, beside the deposit targets of
spec/targets/front_to_rear_baseline.csv, shipped here as aidm/data/targets/...).

    python scripts/front_to_rear_grid.py --seeds 4 --workers 2 [--variant full]
"""

from __future__ import annotations

import argparse
import csv
import multiprocessing as mp
import os
import time
from pathlib import Path


def _init_worker():
    # One thread per worker so W workers do not fight over the cores.
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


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
    row["evidence_at_onset"] = float(tr.evidence[4])
    row["surprise_pre_onset"] = float(np.mean(tr.surprise[:4]))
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
    overrides: dict = {}
    for item in args.set:
        path, value = item.split("=", 1)
        try:
            value = float(value) if "." in value or "e" in value.lower() else int(value)
        except ValueError:
            pass
        node = overrides
        *head, last = path.split(".")
        for h in head:
            node = node.setdefault(h, {})
        node[last] = value
    jobs = [(v, g, s, args.variant, args.preset, overrides) for g in gaps for v in speeds for s in range(args.seeds)]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    rows = []
    with mp.get_context("spawn").Pool(args.workers, initializer=_init_worker) as pool:
        for i, row in enumerate(pool.imap_unordered(_one, jobs)):
            rows.append(row)
            print(f"[{i + 1}/{len(jobs)}] {row['speed']} m/s {row['gap']} s seed {row['seed']}: {row.get('outcome')} brake {row.get('brake_onset')} delay {row.get('perception_delay')}/{row.get('detection_prediction')} replan {row.get('first_replan_after_onset')} ({row['wall_s']:.1f} s) elapsed {time.time() - t0:.0f} s", flush=True)
    keys = sorted({k for r in rows for k in r})
    path = out / f"front_to_rear_runs_{args.variant}.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(sorted(rows, key=lambda r: (r["gap"], -r["speed"], r["seed"])))
    print(f"wrote {path}; total wall {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
