"""Per-condition comparison of a front-to-rear grid run with the deposit targets (experiments §10.2).

    python scripts/compare_front_to_rear.py results/acceptance/front_to_rear_runs_full.csv

Prints a markdown table (our value | target) and the acceptance counts of issue 2.
"""

from __future__ import annotations

import csv
import sys
from importlib import resources

import numpy as np

OUTCOMES = ("leave_road", "collision", "lane_change", "brake_steer", "brake_only", "braking_pre")
TARGET_COLS = {"leave_road": "leave_road", "collision": "collision", "lane_change": "lane_change",
               "brake_steer": "brake_steer", "brake_only": "brake_only", "braking_pre": "braking_pre"}


def _num(x):
    try:
        return float(str(x).split()[0].replace("–", "-").split("-")[0] or "nan")
    except ValueError:
        return float("nan")


def load_targets():
    text = resources.files("aidm").joinpath("data/targets/front_to_rear_baseline.csv").read_text()
    rows = [r for r in csv.DictReader(line for line in text.splitlines() if not line.startswith("#"))]
    return {(float(r["speed_mps"]), float(r["gap_s"])): r for r in rows}


def main(path):
    runs = list(csv.DictReader(open(path)))
    targets = load_targets()
    conds = sorted({(float(r["speed"]), float(r["gap"])) for r in runs}, key=lambda c: (c[1], -c[0]))
    print("| v | gap | n | leave | coll | LC | B+S | BO | pre | delay (pred) | tgt delay | replan | tgt | brake onset | tgt | Δ |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    within, rising_ok, delay_match, total = 0, {}, 0, 0
    med_by = {}
    for c in conds:
        rs = [r for r in runs if (float(r["speed"]), float(r["gap"])) == c]
        t = targets[c]
        share = {o: np.mean([r["outcome"] == o for r in rs]) for o in OUTCOMES}
        cell = lambda o: f"{share[o]:.2f} ({float(t[TARGET_COLS[o]]):.2f})"  # noqa: E731
        delay = [_num(r["perception_delay"]) for r in rs]
        pred = [_num(r["detection_prediction"]) for r in rs]
        replan = [_num(r["first_replan_after_onset"]) for r in rs]
        brake = [_num(r["brake_onset"]) for r in rs]
        med_b = float(np.nanmedian(brake)) if np.any(np.isfinite(brake)) else float("nan")
        tb = _num(t["brake_onset_median_s"])
        ok = abs(med_b - tb) <= 0.2 + 1e-9
        within += ok
        total += 1
        delay_match += all(abs(a - b) < 1e-9 for a, b in zip(delay, pred))
        med_by[c] = med_b
        print(f"| {c[0]:g} | {c[1]:g} | {len(rs)} | " + " | ".join(cell(o) for o in OUTCOMES[:5]) + f" | {share['braking_pre']:.2f} | "
              f"{np.median(delay):.1f} ({np.median(pred):.1f}) | {t['perception_delay_s']} | {np.median(replan):.1f} | {t['replan_after_onset_s']} | "
              f"{med_b:.1f} | {tb:.1f} | {'ok' if ok else 'x'} |")
    speeds = sorted({c[0] for c in conds})
    for v in speeds:
        seq = [med_by[c] for c in conds if c[0] == v]
        rising_ok[v] = all(b >= a - 1e-9 for a, b in zip(seq, seq[1:]))
    print()
    print(f"brake onset within 0.2 s of target: {within}/{total} conditions")
    print(f"perception delay == threshold prediction in every run: {delay_match}/{total} conditions")
    print("median brake onset non-decreasing with gap: " + ", ".join(f"{v:g} m/s {'yes' if ok else 'no'}" for v, ok in rising_ok.items()))
    coll_gaps = sorted({float(r['gap']) for r in runs if r['outcome'] == 'collision'})
    print(f"gaps with collisions: {coll_gaps}")


if __name__ == "__main__":
    main(sys.argv[1])
