"""The issue-26 acceptance figures from the JSON records of ``aidm sumo`` / ``aidm simulate``
runs (docs/sumo.md, "Acceptance measurements"), as Markdown tables.

    python scripts/sumo_acceptance.py --sim DIR --sumo DIR --dense DIR

``--sim``: records of ``aidm simulate front-to-rear --speed V --gap G --seed 0``; ``--sumo``:
records of ``aidm sumo front-to-rear --speed V --gap G --seed 0``; ``--dense``: records of
``aidm sumo dense-motorway --seed S``.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path


def _fmt(x) -> str:
    return "–" if x is None else (f"{x:.2f}" if isinstance(x, float) else str(x))


def _events(entries: list[dict], step: float) -> list[dict]:
    """One entry per aidm vehicle and collision: consecutive per-step reports of the same pair
    (records written before ``AIDMSumo`` merged them) become one, with the first one's cause."""
    out: list[dict] = []
    last: dict[tuple, dict] = {}
    for e in sorted(entries, key=lambda e: e["time"]):
        key = (e["vehicle"], e["other"])
        prev = last.get(key)
        if prev is not None and e["time"] - prev.get("until", prev["time"]) <= step + 1e-6:
            prev["until"] = e.get("until", e["time"])
            continue
        e = {**e, "until": e.get("until", e["time"])}
        out.append(e)
        last[key] = e
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", type=Path)
    ap.add_argument("--sumo", type=Path)
    ap.add_argument("--dense", type=Path)
    args = ap.parse_args()
    if args.sim and args.sumo:
        sim = {}
        for p in sorted(args.sim.glob("front-to-rear_*.json")):
            r = json.loads(p.read_text())
            c = r["scenario"]["condition"]
            sim[(float(c["speed"]), float(c["gap"]))] = r["summary"]
        print("| condition | brake onset, aidm simulate [s] | brake onset, SUMO [s] | difference [s] | outcome, aidm simulate | outcome, SUMO | min accel simulate / SUMO [m/s²] |")
        print("|---|---|---|---|---|---|---|")
        for p in sorted(args.sumo.glob("sumo_front-to-rear_*.json")):
            r = json.loads(p.read_text())
            c = r["condition"]
            a, b = sim.get((float(c["speed"]), float(c["gap"]))), r["summary"]["ego"]
            if a is None:
                continue
            d = None if a["brake_onset"] is None or b["brake_onset"] is None else round(b["brake_onset"] - a["brake_onset"], 6)
            print(f"| {c['speed']:g} m/s, {c['gap']:g} s | {_fmt(a['brake_onset'])} | {_fmt(b['brake_onset'])} | {_fmt(d)} | "
                  f"{a['outcome']} | {b['outcome']} | {a['min_acceleration']:.2f} / {b['min_acceleration']:.2f} |")
    if args.dense:
        print()
        print("| seed | SUMO vehicles | aidm vehicles | driver calls | aidm teleports | collisions with aidm vehicles (by cause) | random braking events | hand-backs | wall [s] |")
        print("|---|---|---|---|---|---|---|---|---|")
        total = Counter()
        for p in sorted(args.dense.glob("sumo_dense-motorway_*.json")):
            r = json.loads(p.read_text())
            events = _events(r["collisions"], r["step_length"])
            causes = Counter(c["cause"] for c in events)
            # a collision between two aidm vehicles is listed once per vehicle: count pairs once
            pairs = {(c["time"], *sorted((c["vehicle"], c["other"]))) for c in events}
            total.update(causes)
            calls = sum(m["driver_calls"] for m in r["summary"].values())
            print(f"| {r['repetition']} | {r['sumo_vehicles']} | {len(r['aidm_vehicles'])} | {calls} | {len(r['aidm_teleports'])} | "
                  f"{len(pairs)} ({', '.join(f'{k}: {v}' for k, v in sorted(causes.items())) or 'none'}) | "
                  f"{len(r['random_braking_events'])} | {len(r['handbacks'])} | {r['wall']['total_s']:.0f} |")
        print(f"\nall seeds, collisions by cause (one per aidm vehicle involved): {dict(total) or 'none'}")


if __name__ == "__main__":
    main()
