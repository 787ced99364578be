"""AIDMVehicles in highway-env traffic: collisions with K = 1 against K = 3 perceived vehicles
(issue 24, item 5).

Each episode: ``gymnasium.make(ENV)`` (default ``highway-fast-v0``: 3 lanes, 20 IDM vehicles,
5 Hz) with ``duration`` = ``--seconds``, ``env.reset(seed=s)`` for s = ``--first-seed`` ..
``--first-seed + --episodes - 1``, then ``replace_vehicles(env, 3, cls)`` (the three vehicles
nearest the controlled one become AIDMVehicles of class ``cls`` = ``AIDMVehicle`` with
``N_PERCEIVED`` = K; their driver seeds come from the road's generator, so K = 1 and K = 3
drive the same seeds from the same start). The controlled vehicle is replaced by an
``IDMVehicle`` too (``CONTROLLED_AS_IDM``): driven by highway-env's IDLE action it tracks its
target speed blind to the vehicle ahead (``ControlledVehicle.speed_control``; in a first run
with it an AIDMVehicle was hit from behind in each of the first three episodes, by a vehicle
that run did not record), so all the traffic but the AIDMVehicles is highway-env's IDM +
MOBIL. The road is then stepped as highway-env's
``_simulate`` steps it (``road.act(); road.step(1 / simulation_frequency)``) for the whole
``--seconds``, also after crashes (highway-env stops crashed vehicles).

Every simulation step is recorded (the road's ``step`` is wrapped: the states before it, the
vehicles that crashed in it). A vehicle's first crash is one collision with the vehicle it
touches (the crashed vehicle whose body overlaps it, else the nearest crashed one). A
collision involving an AIDMVehicle is classified from the two bodies just before the step
(axis-aligned boxes along x, highway-env's frame):

- the *contact axis* is the one whose gap closed last: each positive gap (longitudinal
  |dx| - (L1 + L2)/2, lateral |dy| - (W1 + W2)/2) divided by its closing speed; a gap already
  closed counts as 0 s, one not closing as infinite;
- longitudinal contact: ``rear_end_aidm_behind`` (the AIDMVehicle, the rear one, hit the
  vehicle ahead) or ``rear_end_aidm_ahead`` (it was hit from behind);
- lateral contact: ``side_swipe_aidm_lane_change`` when the AIDMVehicle's own lateral speed
  toward the other is the larger of the two (its lateral motion started the contact), else
  ``side_swipe_other_lane_change``;
- ``other``: no closing on either axis (e.g. a vehicle pushed by highway-env's impact).

With two AIDMVehicles the collision is counted once, from the one whose motion caused it
(the rear one, or the one moving laterally). ``lane_change`` on each event says whether the
AIDMVehicle was changing lane (|lateral speed| > ``LANE_CHANGE_VY``, or its centre more than
``LANE_CHANGE_OFFSET`` from every lane centre); ``perceived`` whether the other vehicle was in
one of its driver's slots at its last driver call.

    nice -n 10 python benchmarks/bench_highway_traffic.py [--episodes 20] [--seconds 40] [--ks 1,3]
        [--env highway-fast-v0] [--first-seed 0] [--out benchmarks/highway_traffic.json]

Writes the JSON (per K: the counts by cause, per episode the events) to ``--out``; the table in
docs/driver_api.md ("Collisions in traffic") is printed from it by
``python benchmarks/bench_highway_traffic.py --table benchmarks/highway_traffic.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

LANE_CHANGE_VY = 0.3
"""m/s: an AIDMVehicle moving laterally faster than this is changing lane."""
LANE_CHANGE_OFFSET = 0.5
"""m: an AIDMVehicle whose centre is further than this from every lane centre is changing lane."""
N_AIDM = 3
"""AIDMVehicles per episode (issue 24: three)."""
CONTROLLED_AS_IDM = True
"""Replace the environment's controlled vehicle by an IDMVehicle (module doc)."""
CAUSES = ("side_swipe_aidm_lane_change", "side_swipe_other_lane_change", "rear_end_aidm_behind", "rear_end_aidm_ahead", "other")


def _snapshot(v: Any) -> dict[str, float]:
    return {"x": float(v.position[0]), "y": float(v.position[1]), "heading": float(v.heading), "speed": float(v.speed),
            "length": float(v.LENGTH), "width": float(v.WIDTH)}


def _velocity(s: dict[str, float]) -> tuple[float, float]:
    return s["speed"] * math.cos(s["heading"]), s["speed"] * math.sin(s["heading"])


def contact_axis(a: dict[str, float], b: dict[str, float]) -> str | None:
    """``"longitudinal"``, ``"lateral"`` or None (neither gap closing): the axis whose gap
    between the boxes of ``a`` and ``b`` (states just before the contact) closed last."""
    dx, dy = b["x"] - a["x"], b["y"] - a["y"]
    (vax, vay), (vbx, vby) = _velocity(a), _velocity(b)
    times = {}
    for axis, d, gap, closing in (("longitudinal", dx, abs(dx) - (a["length"] + b["length"]) / 2, -(vbx - vax) * np.sign(dx)),
                                  ("lateral", dy, abs(dy) - (a["width"] + b["width"]) / 2, -(vby - vay) * np.sign(dy))):
        times[axis] = 0.0 if gap <= 0 else (gap / closing if closing > 1e-9 else math.inf)
    if all(t == math.inf for t in times.values()):
        return None
    return max(times, key=lambda k: times[k])


def classify(aidm: dict[str, float], other: dict[str, float]) -> str:
    """The cause (``CAUSES``) of a collision of an AIDMVehicle (state ``aidm`` just before the
    contact) with ``other`` (module doc)."""
    axis = contact_axis(aidm, other)
    if axis is None:
        return "other"
    if axis == "longitudinal":
        return "rear_end_aidm_behind" if other["x"] > aidm["x"] else "rear_end_aidm_ahead"
    s = np.sign(other["y"] - aidm["y"])
    own = s * _velocity(aidm)[1]  # the AIDMVehicle's lateral speed toward the other
    theirs = -s * _velocity(other)[1]
    return "side_swipe_aidm_lane_change" if own >= theirs else "side_swipe_other_lane_change"


def _changing_lane(s: dict[str, float], lane_ys: list[float]) -> bool:
    return abs(_velocity(s)[1]) > LANE_CHANGE_VY or min(abs(s["y"] - c) for c in lane_ys) > LANE_CHANGE_OFFSET


def run_episode(env_id: str, seed: int, k: int, seconds: float, overrides: dict | None) -> dict[str, Any]:
    import gymnasium
    import highway_env  # noqa: F401
    from highway_env.utils import are_polygons_intersecting

    from aidm.integrations import highway_env as H

    name = f"TrafficK{k}" + ("Custom" if overrides else "")
    cls = getattr(H, name, None) or H.AIDMVehicle.configure(name, n_perceived=k, **({"overrides": overrides} if overrides else {}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gymnasium.make(env_id, config={"duration": seconds})
        env.reset(seed=seed)
    base = env.unwrapped
    road = base.road
    aidm = H.replace_vehicles(env, N_AIDM, cls)
    if CONTROLLED_AS_IDM:
        from highway_env.vehicle.behavior import IDMVehicle

        road.vehicles[road.vehicles.index(base.vehicle)] = IDMVehicle.create_from(base.vehicle)
    lane_ys = sorted({float(lane.start[1]) for lane in road.network.lanes_list()})
    names = {}
    for j, v in enumerate(road.vehicles):
        names[id(v)] = f"aidm{aidm.index(v)}" if v in aidm else f"{type(v).__name__}{j}"
    events: list[dict[str, Any]] = []
    other_collisions = 0
    lanes = {id(v): v.lane_index for v in aidm}
    lane_changes = {id(v): 0 for v in aidm}
    clock = [0.0]
    step = road.step

    def recorded_step(dt: float) -> None:
        nonlocal other_collisions
        before = {id(v): _snapshot(v) for v in road.vehicles}
        crashed = {id(v) for v in road.vehicles if v.crashed}
        step(dt)
        clock[0] += dt
        for v in aidm:  # a lane change: the lane its centre is closest to changed (highway-env's lane_index)
            if v.lane_index != lanes[id(v)]:
                lane_changes[id(v)] += 1
                lanes[id(v)] = v.lane_index
        new = [v for v in road.vehicles if v.crashed and id(v) not in crashed]
        seen: set[frozenset] = set()
        for v in new:
            partners = [u for u in road.vehicles if u is not v and u.crashed]
            if not partners:
                continue
            touching = [u for u in partners if are_polygons_intersecting(v.polygon(), u.polygon(), np.zeros(2), np.zeros(2))[0]]
            u = min(touching or partners, key=lambda u: float(np.linalg.norm(u.position - v.position)))
            pair = frozenset((id(u), id(v)))
            if pair in seen:
                continue
            seen.add(pair)
            a_in = [w for w in (v, u) if w in aidm]
            if not a_in:
                other_collisions += 1
                continue
            # with two AIDMVehicles, classify from the one that caused it (the rear one / the one moving laterally)
            causes = {id(w): classify(before[id(w)], before[id(u if w is v else v)]) for w in a_in}
            own = [w for w in a_in if causes[id(w)] in ("side_swipe_aidm_lane_change", "rear_end_aidm_behind")]
            a = (own or a_in)[0]
            b = u if a is v else v
            last = a.aidm_log[-1] if a.aidm_log else {}
            events.append({
                "t": round(clock[0], 6), "aidm": names[id(a)], "with": names.get(id(b), "?"), "cause": causes[id(a)],
                "lane_change": _changing_lane(before[id(a)], lane_ys), "perceived": id(b) in (last.get("targets") or ()),
                "aidm_state": before[id(a)], "other_state": before[id(b)],
                "aidm_recent": [{key: e[key] for key in ("t", "accel", "steer_rate", "replanned")} for e in a.aidm_log[-10:]],
            })

    road.step = recorded_step
    t0 = time.perf_counter()
    frequency = base.config["simulation_frequency"]
    for _ in range(int(round(seconds * frequency))):
        road.act()
        road.step(1 / frequency)
    wall = time.perf_counter() - t0
    calls = sum(len(v.aidm_log) for v in aidm)
    counts = {c: sum(e["cause"] == c for e in events) for c in CAUSES}
    return {"seed": seed, "K": k, "simulated_s": round(clock[0], 6), "wall_s": wall, "driver_calls": calls,
            "driver_step_median_s": float(np.median([e["wall_s"] for v in aidm for e in v.aidm_log])) if calls else None,
            "aidm_crashed": sum(v.crashed for v in aidm), "lane_changes": [lane_changes[id(v)] for v in aidm], "counts": counts, "collisions_without_aidm": other_collisions,
            "events": events}


LABELS = {
    "side_swipe_aidm_lane_change": "side-swipe, the AIDMVehicle's own lane change",
    "side_swipe_other_lane_change": "side-swipe, the other vehicle's lane change",
    "rear_end_aidm_behind": "rear-end, the AIDMVehicle hit the vehicle ahead",
    "rear_end_aidm_ahead": "rear-end, the AIDMVehicle was hit from behind",
    "other": "other (neither gap closing)",
}


def table(result: dict[str, Any]) -> str:
    """The markdown table of docs/driver_api.md from a result of this script."""
    ks = sorted(result["runs"], key=int)
    runs = [result["runs"][k] for k in ks]
    eps = [r["episodes"] for r in runs]
    head = "| collisions involving an AIDMVehicle | " + " | ".join(f"K = {k}" for k in ks) + " |"
    rows = [head, "|---|" + "---|" * len(ks)]
    for c in CAUSES:
        rows.append(f"| {LABELS[c]} | " + " | ".join(str(sum(e["counts"][c] for e in ep)) for ep in eps) + " |")
    rows.append("| **all** | " + " | ".join(f"**{sum(sum(e['counts'].values()) for e in ep)}**" for ep in eps) + " |")
    rows.append("| episodes with one | " + " | ".join(f"{sum(any(e['counts'].values()) for e in ep)} of {len(ep)}" for ep in eps) + " |")
    rows.append("| of them while the AIDMVehicle was changing lane | "
                + " | ".join(str(sum(ev["lane_change"] for e in ep for ev in e["events"])) for ep in eps) + " |")
    rows.append("| the other vehicle was in one of its slots | "
                + " | ".join(str(sum(ev["perceived"] for e in ep for ev in e["events"])) for ep in eps) + " |")
    rows.append("| lane changes of the AIDMVehicles (lane of the centre) | "
                + " | ".join(str(sum(sum(e.get("lane_changes", [])) for e in ep)) for ep in eps) + " |")
    rows.append("| collisions without an AIDMVehicle | " + " | ".join(str(sum(e["collisions_without_aidm"] for e in ep)) for ep in eps) + " |")
    rows.append("| AIDMVehicles crashed (of 3 per episode) | " + " | ".join(str(sum(e["aidm_crashed"] for e in ep)) for ep in eps) + " |")
    rows.append("| driver calls; median driver step | " + " | ".join(
        f"{sum(e['driver_calls'] for e in ep)}; {1e3 * float(np.median([e['driver_step_median_s'] for e in ep if e['driver_step_median_s']])):.0f} ms"
        for ep in eps) + " |")
    return "\n".join(rows)


def merge(specs: list[str], out: Path, common_seeds: bool = False) -> int:
    """One result from several (the same env, episodes, seconds and seeds; different K);
    ``FILE:K`` takes only K's run from FILE."""
    from aidm.io import write_text_atomic

    paths, only = [], []
    for spec in specs:
        path, _, k = spec.rpartition(":") if spec.rpartition(":")[2].isdigit() else (spec, "", "")
        paths.append(Path(path))
        only.append(k or None)
    parts = [json.loads(p.read_text()) for p in paths]
    same = ("env", "episodes", "seconds", "first_seed", "n_aidm", "overrides")
    for p, part in zip(paths, parts):
        for key in same:
            if part[key] != parts[0][key]:
                raise SystemExit(f"--merge: {p} has {key} = {part[key]!r}, {paths[0]} {parts[0][key]!r}")
    merged = {key: parts[0][key] for key in same}
    merged["parts"] = [{key: part.get(key) for key in ("command", "source", "started_utc", "finished_utc", "load_average_start")}
                       for part in parts]
    merged["runs"] = {}
    chosen = [(p, k, r) for p, part, k_only in zip(paths, parts, only) for k, r in part["runs"].items() if k_only in (None, k)]
    if common_seeds:
        seeds = set.intersection(*(set(e["seed"] for e in r["episodes"]) for _, _, r in chosen))
        chosen = [(p, k, {"episodes": [e for e in r["episodes"] if e["seed"] in seeds]}) for p, k, r in chosen]
        merged["partial"] = len(seeds) < merged["episodes"]
        merged["episodes_planned"], merged["episodes"] = merged["episodes"], len(seeds)
    for p, k, r in chosen:
        if len(r["episodes"]) != merged["episodes"]:
            raise SystemExit(f"--merge: {p} has {len(r['episodes'])} of {merged['episodes']} episodes for K = {k} (unfinished)")
        if k in merged["runs"]:
            raise SystemExit(f"--merge: K = {k} in more than one file")
        eps = r["episodes"]
        totals = {c: sum(e["counts"][c] for e in eps) for c in CAUSES}
        merged["runs"][k] = {"totals": totals, "collisions_with_aidm": sum(totals.values()),
                             "episodes_with_aidm_collision": sum(any(e["counts"].values()) for e in eps),
                             "collisions_without_aidm": sum(e["collisions_without_aidm"] for e in eps),
                             "driver_calls": sum(e["driver_calls"] for e in eps), "wall_s": sum(e["wall_s"] for e in eps),
                             "episodes": eps}
    write_text_atomic(out, json.dumps(merged, indent=1) + "\n")
    return 0


def _source() -> dict[str, Any]:
    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root, capture_output=True,
                                    text=True, check=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        commit, dirty = None, None
    return {"git_commit": commit, "uncommitted_changes": dirty}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=40.0)
    ap.add_argument("--ks", default="1,3", help="comma-separated K values (N_PERCEIVED)")
    ap.add_argument("--env", default="highway-fast-v0", help="highway-v0 or highway-fast-v0")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--overrides", default=None, help="driver overrides as JSON (a smaller driver for a smoke run); default: the published driver")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "highway_traffic.json")
    ap.add_argument("--common-seeds", action="store_true",
                    help="with --merge: keep the seeds every run finished (unfinished runs; marked partial)")
    ap.add_argument("--table", type=Path, default=None, help="print the docs table of a result JSON and exit")
    ap.add_argument("--merge", nargs="+", default=None,
                    help="merge the runs of result JSONs of the same episodes (run side by side; FILE:K takes only K) into --out and exit")
    args = ap.parse_args(argv)
    if args.table is not None:
        print(table(json.loads(args.table.read_text())))
        return 0
    if args.merge:
        return merge(args.merge, args.out, args.common_seeds)
    if args.env not in ("highway-v0", "highway-fast-v0"):
        ap.error(f"--env: highway-v0 or highway-fast-v0, got {args.env!r}")
    if args.episodes < 1 or args.seconds <= 0:
        ap.error("--episodes must be >= 1 and --seconds > 0")
    ks = [int(k) for k in args.ks.split(",")]
    overrides = json.loads(args.overrides) if args.overrides else None
    from aidm.io import json_safe, write_text_atomic

    result: dict[str, Any] = {
        "env": args.env, "episodes": args.episodes, "seconds": args.seconds, "first_seed": args.first_seed, "n_aidm": N_AIDM,
        "overrides": overrides, "command": " ".join(["python", "benchmarks/bench_highway_traffic.py"] + (argv if argv is not None else sys.argv[1:])),
        "source": _source(), "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "load_average_start": os.getloadavg()[0],
        "runs": {},
    }
    for k in ks:
        episodes = []
        for i in range(args.episodes):
            ep = run_episode(args.env, args.first_seed + i, k, args.seconds, overrides)
            episodes.append(ep)
            result["runs"][str(k)] = {"episodes": episodes}
            write_text_atomic(args.out, json.dumps(json_safe(result), indent=1) + "\n")  # partial results survive an interruption
            print(f"K={k} seed={ep['seed']}: {ep['counts']} without aidm {ep['collisions_without_aidm']} "
                  f"({ep['wall_s']:.0f} s, {ep['driver_calls']} driver calls)", flush=True)
        totals = {c: sum(ep["counts"][c] for ep in episodes) for c in CAUSES}
        result["runs"][str(k)] = {
            "totals": totals, "collisions_with_aidm": sum(totals.values()),
            "episodes_with_aidm_collision": sum(any(ep["counts"].values()) for ep in episodes),
            "collisions_without_aidm": sum(ep["collisions_without_aidm"] for ep in episodes),
            "driver_calls": sum(ep["driver_calls"] for ep in episodes), "wall_s": sum(ep["wall_s"] for ep in episodes),
            "episodes": episodes,
        }
        write_text_atomic(args.out, json.dumps(json_safe(result), indent=1) + "\n")  # partial results survive an interruption
    result["finished_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    write_text_atomic(args.out, json.dumps(json_safe(result), indent=1) + "\n")
    for k in ks:
        r = result["runs"][str(k)]
        print(f"K={k}: {r['totals']} ({r['collisions_with_aidm']} with an AIDMVehicle, {r['collisions_without_aidm']} without)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
