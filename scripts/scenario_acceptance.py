"""Issue 3 acceptance sweeps: lateral incursion (3 variants, full and policies-x10 on medium),
intersection (RS/RNS x 3 speeds), benign (full and no-norms), in W local processes.

    python scripts/scenario_acceptance.py --block lateral --seeds 16 --workers 2 [--set planner.elite_statistics=raw]
    python scripts/scenario_acceptance.py --block lateral --ablation no-norms --seeds 32

Writes results/acceptance_scenarios/<block>.csv, one row per run (<block>-<ablation>.csv when
--ablation names a driver variant other than the block's own: full for lateral and
intersection; the benign and lateral-x10 blocks fix their variants and refuse --ablation).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from _common import parse_sets, run_pool, write_csv


def _one(job):
    name, kwargs, variant, seed, overrides = job
    import numpy as np

    from aidm.agent.presets import resolve
    from aidm.analysis import intersection as ia
    from aidm.analysis import lateral_incursion as la
    from aidm.seeding import run_seed
    from aidm.sim import run
    from aidm.world.scenarios_lib import build

    sc = build(name, **kwargs)
    params = resolve("published", variant, overrides=overrides, scenario_overrides=sc.driver_overrides)
    t0 = time.perf_counter()
    tr = run(sc, params, seed=run_seed(sc.name, {**kwargs}, variant, seed))
    row = {"scenario": name, **{f"kw_{k}": v for k, v in kwargs.items()}, "variant": variant, "repetition": seed,
           "wall_s": time.perf_counter() - t0}
    if name == "intersection":
        s = ia.summary(tr)
    elif name in ("lateral-incursion",):
        s = la.summary(tr)
    else:
        s = {"max_abs_speed_change": float(np.max(np.abs(tr.ego[:, 4] - tr.ego[0, 4]))),
             "max_abs_y": float(np.max(np.abs(tr.ego[:, 1]))), "min_accel": float(np.min(tr.action[:, 0])),
             "max_abs_delta": float(np.max(np.abs(tr.ego[:, 3]))), "collided": bool(np.any(tr.collided)),
             "departed": bool(np.any(tr.departed))}
    for k, v in s.items():
        row[k] = " ".join(f"{x:.2f}" for x in v) if isinstance(v, (list, tuple)) else v
    row["replan_times"] = " ".join(f"{x:.1f}" for x in tr.t[tr.replanned])
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--block", choices=["lateral", "lateral-x10", "intersection", "benign"], required=True)
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/acceptance_scenarios")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--ablation", default="full", help="driver variant for the lateral and intersection blocks")
    args = ap.parse_args()
    if args.ablation != "full" and args.block not in ("lateral", "intersection"):
        ap.error("--ablation applies to the lateral and intersection blocks only")
    overrides = parse_sets(args.set)
    s = range(args.seeds)
    if args.block == "lateral":
        jobs = [("lateral-incursion", {"variant": v}, args.ablation, r, overrides) for v in ("steep", "medium", "shallow") for r in s]
    elif args.block == "lateral-x10":
        jobs = [("lateral-incursion", {"variant": "medium"}, "policies-x10", r, overrides) for r in s]
    elif args.block == "intersection":
        jobs = [("intersection", {"variant": v, "speed": sp}, args.ablation, r, overrides) for v in ("rs", "rns") for sp in (14.66, 15.5, 16.33) for r in s]
    else:
        jobs = [("benign", {}, var, r, overrides) for var in ("full", "no-norms") for r in s]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    rows = run_pool(_one, jobs, args.workers, lambda r: (
        f"{r['scenario']} {r.get('kw_variant', '')} {r.get('kw_speed', '')} {r['variant']} r{r['repetition']}: "
        f"{r.get('outcome', '')} brake {r.get('brake_rt')} steer {r.get('steer_rt')}"))
    path = out / (f"{args.block}.csv" if args.ablation == "full" else f"{args.block}-{args.ablation}.csv")
    write_csv(rows, path)
    print(f"wrote {path}; total wall {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
