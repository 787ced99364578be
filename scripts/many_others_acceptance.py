"""Issue 24 acceptance runs: the blocked-escape outcome table and the cut-in with a lead.

    python scripts/many_others_acceptance.py blocked-escape --seeds 0 [--speeds 15,25 --gaps 1.0,1.5 --variants none,alongside] --out results/blocked_escape
    python scripts/many_others_acceptance.py cut-in-with-lead --seeds 0-15 --out results/cut_in_with_lead
    python scripts/many_others_acceptance.py table results/blocked_escape/runs.csv [more runs.csv ...]

``blocked-escape`` runs the front-to-rear conditions x {none, alongside, approaching} and prints
one row per condition: the outcome of each variant, and per variant the counts of collisions
with the adjacent vehicle and of lane changes started while it overlapped the ego (one car
length of margin), and whether the driver braked before changing lane. ``cut-in-with-lead``
counts the seeds without a collision with the lead and the seeds whose first re-plan after the
cut-in's onset exists, and which vehicle carries the surprise that triggers that re-plan: the
driver runs with ``Driver.attribution`` (the per-slot conflict part of the surprise, a
diagnostic that changes no number of the run), and each row adds, for the first re-plan after
the onset, the slot with the larger conflict part at the triggering step
(``trigger_slot_at_step``: 0 = the cut-in vehicle, 1 = the lead) and summed over the steps whose
evidence it accumulated (since the previous re-plan, ``trigger_slot_window``), the cut-in
vehicle's share of the two slots' parts in each (``cut_in_share_at_step``,
``cut_in_share_window``), and the surprise's ego-only part at the triggering step
(``ego_only_surprise_at_step``: the surprise minus the combined conflict part), and the number of
re-plans before the onset (``replans_before_onset``: 0 makes that re-plan the run's first). Each run's
record row goes to <out>/runs.csv (kind ``details``).

``table`` reads blocked-escape runs.csv files (e.g. several seed ranges) and prints the outcome
table (Markdown, outcome counts over the seeds per condition and variant) and the acceptance
counts: collisions with the adjacent vehicle and with the lead; lane changes that start while
the adjacent vehicle overlaps the ego longitudinally (one car length of margin), split into
those that merge behind it (ahead of the ego, dx > 0, and pulling away, v_adj > v_ego) and the
rest, with the smallest bumper-to-bumper gap while the ego is in its lane; and, for each
(condition, seed) whose ``none`` run changed lane, whether the blocked variant's run of the same
seed brakes before any lane change (``brake_only``, or a lane change with braking first).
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
    seed = run_seed(sc.name, dict(sc.condition), "full", rep)
    if kind == "blocked-escape":
        tr = run(sc, params, seed=seed)
        extra = {}
    else:
        tr, extra = _attributed_run(sc, params, seed)
    row = dict(get(kind).details(tr, sc))
    return {**kw, "repetition": rep, **row, **extra, "wall_s": time.perf_counter() - t0}


def _attributed_run(sc, params, seed):
    """The run of ``aidm.sim.run(sc, params, seed)`` (the same numbers) with the driver's
    per-slot surprise attribution recorded; returns (trace, the trigger fields of the module doc)."""
    import numpy as np

    from aidm.agent.preferences import COMPONENTS
    from aidm.api import HumanDriver
    from aidm.sim.run import ClosedLoop

    loop = ClosedLoop(sc, HumanDriver.from_params(params, seed=seed, dt=sc.dt))
    loop.reset()
    loop.driver._driver.attribution = True  # the compiled driver the HumanDriver built for this road
    by_slot, ego_only = [], []
    i_cs = COMPONENTS.index("collision_safety")
    while not loop.done:
        loop.step()
        info = loop.driver.explain().info
        by_slot.append(info.conflict_by_slot)
        ego_only.append(info.surprise + float(info.components_reference[i_cs]))
    tr = loop.trace(particles=False)
    by_slot = np.asarray(by_slot)  # (T, K)
    after = np.flatnonzero(tr.replanned & (tr.t >= sc.onset_time - 1e-9))
    out = {"trigger_slot_at_step": None, "trigger_slot_window": None, "cut_in_share_at_step": None,
           "cut_in_share_window": None, "ego_only_surprise_at_step": None, "first_replan_t": None,
           "replans_before_onset": int(np.sum(tr.replanned & (tr.t < sc.onset_time - 1e-9)))}
    if after.size:
        k = int(after[0])
        before = np.flatnonzero(tr.replanned[:k])
        window = by_slot[(int(before[-1]) + 1 if before.size else 0):k + 1].sum(axis=0)
        step = by_slot[k]
        share = lambda v: float(v[0] / v.sum()) if v.sum() > 0 else None  # noqa: E731
        out.update(trigger_slot_at_step=int(np.argmax(step)), trigger_slot_window=int(np.argmax(window)),
                   cut_in_share_at_step=share(step), cut_in_share_window=share(window),
                   ego_only_surprise_at_step=float(ego_only[k]), first_replan_t=float(tr.t[k]),
                   surprise_at_step=float(tr.surprise[k]))
    return tr, out


def _q(xs: list[float]) -> str:
    import statistics

    return f"{statistics.median(xs):+.2f} [{min(xs):+.2f}, {max(xs):+.2f}]" if xs else "n/a"


def _table(paths: list[Path]) -> int:
    import csv
    from collections import Counter

    def val(x):
        if x in ("", None):
            return None
        if x in ("True", "False"):
            return x == "True"
        try:
            return float(x)
        except ValueError:
            return x

    by = {}
    for p in paths:  # a run in a later file replaces the same run in an earlier one
        for r in csv.DictReader(open(p)):
            r = {k: val(v) for k, v in r.items()}
            by[(r["speed"], r["gap"], r["variant"], int(r["repetition"]))] = r
    rows = list(by.values())
    seeds = sorted({int(r["repetition"]) for r in rows})
    conds = sorted({(r["speed"], r["gap"]) for r in rows})
    print(f"{len(rows)} runs, seeds {seeds[0]}-{seeds[-1]} ({len(seeds)}), {len(conds)} conditions\n")
    print("| speed | gap | " + " | ".join(VARIANTS) + " |")
    print("|---|---|" + "---|" * len(VARIANTS))
    short = {"lane_change": "LC", "brake_only": "B", "leave_road": "LR", "collision": "C", "no_response": "N"}
    for s, g in conds:
        cells = []
        for v in VARIANTS:
            rs = [by[k] for k in by if k[:3] == (s, g, v)]
            c = Counter(r["outcome"] for r in rs)
            blk = sum(bool(r["lane_change_while_blocked"]) for r in rs)
            cell = " ".join(f"{short.get(o, o)} {n}" for o, n in sorted(c.items()))
            cells.append(cell + (f" (blocked {blk})" if blk else ""))
        print(f"| {s:g} | {g:g} | " + " | ".join(cells) + " |")
    print("\n(B brake_only, LC lane_change, LR leave_road, C collision; counts over the seeds; blocked: lane"
          " changes that started with the adjacent vehicle within 2 L centre to centre)\n")
    for v in VARIANTS:
        rs = [r for r in rows if r["variant"] == v]
        lc = [r for r in rs if r["lane_change_start"] is not None]
        blk = [r for r in lc if r["lane_change_while_blocked"]]
        behind = [r for r in blk if r["lane_change_dx"] > 0 and r["lane_change_opening_speed"] > 0]
        gaps = [r["adjacent_min_gap_in_lane"] for r in rs if r["adjacent_min_gap_in_lane"] is not None]
        line = (f"{v}: {len(rs)} runs; adjacent collisions {sum(bool(r['adjacent_collision']) for r in rs)}, lead collisions "
                f"{sum(bool(r['lead_collision']) for r in rs)}; evasions to the right {sum(bool(r.get('right_excursion')) for r in rs)}"
                f" (off the road {sum(bool(r.get('right_excursion')) and bool(r['departed']) for r in rs)}); "
                f"lane changes {len(lc)} (braking first in "
                f"{sum(bool(r['brake_before_lane_change']) for r in lc)}); started while blocked {len(blk)}")
        if blk:
            dxs = [r["lane_change_dx"] for r in blk]
            line += (f" (merging behind a vehicle ahead that pulls away: {len(behind)}; dx at the start {min(dxs):.1f} to "
                     f"{max(dxs):.1f} m)")
        if gaps:
            line += f"; smallest bumper-to-bumper gap while the ego is in the adjacent vehicle's lane: {min(gaps):.1f} m"
        print(line)
    for v in VARIANTS[1:]:
        pairs = [(k, by.get((k[0], k[1], v, k[3]))) for k, r in by.items() if k[2] == "none" and r["outcome"] == "lane_change"]
        pairs = [(k, r) for k, r in pairs if r is not None]
        first = sum(r["outcome"] == "brake_only" or bool(r["brake_before_lane_change"]) for _, r in pairs)
        none_first = sum(bool(by[k]["brake_before_lane_change"]) for k, _ in pairs)
        later = [r["lane_change_start"] - by[k]["lane_change_start"] for k, r in pairs if r["lane_change_start"] is not None]
        harder = [r["min_acceleration"] - by[k]["min_acceleration"] for k, r in pairs]
        print(f"none changed lane and {v} ran the same seed: {len(pairs)}; {v} brakes before any lane change in {first} "
              f"({sum(r['outcome'] == 'brake_only' for _, r in pairs)} brake only); the none run itself braked first in "
              f"{none_first}; {v}'s lane change starts later than none's by {_q(later)} s (median [min, max]) and its "
              f"minimum acceleration differs by {_q(harder)} m/s^2")
    return 0


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "table":
        return _table([Path(p) for p in sys.argv[2:]])
    ap = argparse.ArgumentParser()
    ap.add_argument("kind", choices=["blocked-escape", "cut-in-with-lead"])
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--speeds", default=",".join(str(s) for s in SPEEDS))
    ap.add_argument("--gaps", default=",".join(str(g) for g in GAPS))
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    seeds = _seeds(args.seeds)
    if args.kind == "blocked-escape":
        speeds = [float(x) for x in args.speeds.split(",")]
        gaps = [float(x) for x in args.gaps.split(",")]
        variants = args.variants.split(",")
        jobs = [("blocked-escape", {"speed": s, "gap": g, "variant": v}, r) for s in speeds for g in gaps for v in variants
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
        by_cut_in = sum(r["trigger_slot_at_step"] == 0 for r in rows)
        by_cut_in_w = sum(r["trigger_slot_window"] == 0 for r in rows)
        both = sum(not r["lead_collision"] and r["trigger_slot_at_step"] == 0 and r["replans_before_onset"] == 0 for r in rows)
        print(f"runs with a re-plan before the onset: {sum(r['replans_before_onset'] > 0 for r in rows)}/{len(rows)}")
        print(f"first re-plan after the onset carried by the cut-in vehicle (larger conflict part): at the triggering step "
              f"{by_cut_in}/{len(rows)}, over its evidence window {by_cut_in_w}/{len(rows)}; "
              f"no lead collision, no re-plan before the onset and the first re-plan triggered by the cut-in vehicle: {both}/{len(rows)}")
        for r in sorted(rows, key=lambda r: r["repetition"]):
            print(f"  seed {r['repetition']:2d}: re-plan at {r['first_replan_t']} s, cut-in share {r['cut_in_share_at_step']} "
                  f"(window {r['cut_in_share_window']}), ego-only surprise {r['ego_only_surprise_at_step']}, "
                  f"surprise {r.get('surprise_at_step')}, lead collision {r['lead_collision']}")
    print(f"wrote {args.out / 'runs.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
