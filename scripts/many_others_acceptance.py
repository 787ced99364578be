"""Issue 24 acceptance runs: the blocked-escape outcome table and the cut-in with a lead.

    python scripts/many_others_acceptance.py blocked-escape --seeds 0 [--speeds 15,25 --gaps 1.0,1.5] --out results/blocked_escape
    python scripts/many_others_acceptance.py cut-in-with-lead --seeds 0-15 --out results/cut_in_with_lead

``blocked-escape`` runs the front-to-rear conditions x {none, alongside, approaching} and prints
one row per condition: the outcome of each variant, and per variant the counts of collisions
with the adjacent vehicle and of lane changes started while it overlapped the ego (one car
length of margin), and whether the driver braked before changing lane. ``cut-in-with-lead``
counts the seeds without a collision with the lead and the seeds whose first re-plan after the
cut-in's onset exists. Each run's record row goes to <out>/runs.csv (kind ``details``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from _common import run_pool, write_csv

SPEEDS = (10.0, 15.0, 20.0, 25.0)
GAPS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
VARIANTS = ("none", "alongside", "approaching")


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def _one(job):
    kind, kw, rep = job
    from aidm.agent.presets import resolve
    from aidm.scenario_kinds import get
    from aidm.seeding import run_seed
    from aidm.sim import run
    from aidm.world.loader import load_scenario
    from aidm.world.scenarios_lib import build

    sc = build("blocked-escape", **kw) if kind == "blocked-escape" else load_scenario("cut_in_with_lead")
    params = resolve("published", "full", scenario_overrides=sc.driver_overrides)
    t0 = time.perf_counter()
    tr = run(sc, params, seed=run_seed(sc.name, dict(sc.condition), "full", rep))
    row = dict(get(kind).details(tr, sc))
    return {**kw, "repetition": rep, **row, "wall_s": time.perf_counter() - t0}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("kind", choices=["blocked-escape", "cut-in-with-lead"])
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--speeds", default=",".join(str(s) for s in SPEEDS))
    ap.add_argument("--gaps", default=",".join(str(g) for g in GAPS))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    seeds = _seeds(args.seeds)
    if args.kind == "blocked-escape":
        speeds = [float(x) for x in args.speeds.split(",")]
        gaps = [float(x) for x in args.gaps.split(",")]
        jobs = [("blocked-escape", {"speed": s, "gap": g, "variant": v}, r) for s in speeds for g in gaps for v in VARIANTS
                for r in seeds]
    else:
        jobs = [("cut-in-with-lead", {}, r) for r in seeds]
    rows = run_pool(_one, jobs, args.workers, lambda r: f"{r} ", on_row=lambda rs: write_csv(rs, args.out / "runs.csv"))
    write_csv(rows, args.out / "runs.csv")
    if args.kind == "blocked-escape":
        print(f"{'speed':>5} {'gap':>4} | " + " | ".join(f"{v:>28}" for v in VARIANTS))
        for s in speeds:
            for g in gaps:
                cells = []
                for v in VARIANTS:
                    rs = [r for r in rows if r["speed"] == s and r["gap"] == g and r["variant"] == v]
                    outs = ",".join(sorted({r["outcome"] for r in rs}))
                    adj = sum(bool(r["adjacent_collision"]) for r in rs)
                    blocked = sum(bool(r["lane_change_while_blocked"]) for r in rs)
                    cells.append(f"{outs:>16} adj{adj} blk{blocked}")
                print(f"{s:5.0f} {g:4.1f} | " + " | ".join(f"{c:>28}" for c in cells))
    else:
        ok = sum(not r["lead_collision"] for r in rows)
        react = sum(r["first_replan_after_onset"] is not None for r in rows)
        print(f"no collision with the lead: {ok}/{len(rows)}; a re-plan after the cut-in onset: {react}/{len(rows)}; "
              f"collisions with the cut-in vehicle: {sum(bool(r['cut_in_collision']) for r in rows)}")
    print(f"wrote {args.out / 'runs.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
