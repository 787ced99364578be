"""Cost of the driver step with K = 1, 2, 3, 4 other vehicles, in one run, with K = 1 alternated
against earlier trees of the package (issue 24).

K = 1 is the front-to-rear run of ``aidm bench`` (the one-vehicle driver: the single-other
scenario form). K > 1 adds K - 1 vehicles at constant speed in the adjacent lane
(``Scenario.others``), so every slot is active and the driver weighs them all. They carry the
lead's kind of norm (a lane norm only), so each slot's tournament does the lead's work and the
figure is the cost of a slot, not of a richer norm set.

Each tree (this one, and each ``--baseline NAME=SRC``: the ``src`` folder of an earlier tree,
e.g. ``git archive e21e27b src | tar -x -C /tmp/e21e27b``) runs in a worker process of its own
that compiles each K once (a warm-up run) and then times one run per request. The requests are
alternated in rounds (the order reversed every other round, so a drift of the machine's load
falls on every entry alike): per round, K = 1 in every tree and K = 2.. in this one. An entry's
figure is the median extension-step time of its run (``Trace.timing``, the driver's ``step``
call; re-plan steps are reported separately), and the ratios are taken within a round
(``ratio_to_k1``: this tree's K over its own K = 1; ``ratio_to_<NAME>``: this tree's K = 1 over
the baseline's), then their median over the rounds is reported; ``added_per_vehicle_over_k1`` =
(ratio_to_k1 - 1) / (K - 1), which the issue bounds by 1.0 (cost linear in K: the belief and
the tournament are per vehicle, the planner's roll-out shared), and the issue bounds this
tree's K = 1 over the tree before the K-slot driver by 1.05.

    python benchmarks/bench_others.py [--ks 1,2,3,4] [--steps 30] [--rounds 8]
        [--baseline e21e27b=/tmp/e21e27b/src ...] [--out benchmarks/others.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path


def scenario_with(k: int, speed: float, gap: float, steps: int):
    """Front-to-rear with K - 1 extra vehicles in the adjacent lane, 3 car lengths apart."""
    from aidm.world.scenarios_lib import front_to_rear

    base = front_to_rear(speed, gap, n_steps=steps)
    if k == 1:
        return base
    # imported here: a baseline tree from before the list form runs K = 1 only
    from aidm.world.geometry import LANE_WIDTH, VEHICLE_LENGTH, VEHICLE_WIDTH
    from aidm.world.norms import LaneNorm
    from aidm.world.scenario import OtherVehicle, Scenario, VehicleInit
    from aidm.world.scripts import ConstantScript

    w, d = LANE_WIDTH, VEHICLE_WIDTH
    lead = OtherVehicle(start=base.other, script=base.other_script, norms=base.other_norms)
    adjacent = tuple(
        OtherVehicle(start=VehicleInit(x=-VEHICLE_LENGTH + 3 * VEHICLE_LENGTH * i, y=w, v=speed), script=ConstantScript(),
                     norms=(LaneNorm(centre_y=w, normal_half_width=(w - d) / 2, marginal_width=0.2 * d),))
        for i in range(k - 1))
    data = base.model_dump(exclude={"other", "other_script", "other_norms", "others"})
    return Scenario(**{**data, "road": base.road, "others": (lead,) + adjacent})


def serve() -> int:
    """Worker: one JSON request per input line ``{"K", "speed", "gap", "steps"}``, one JSON
    answer per output line ``{"extend": [s, ...], "replan": [...], "compile_s"}`` (the warm-up's
    extra wall time on a K's first request, else null)."""
    import time

    from aidm.agent.presets import resolve
    from aidm.seeding import run_seed
    from aidm.sim import run
    from aidm.sim.benchmark import DEFAULT_PRESET, DEFAULT_VARIANT, disable_persistent_cache

    disable_persistent_cache()
    warm: set = set()
    for line in sys.stdin:
        req = json.loads(line)
        sc = scenario_with(req["K"], req["speed"], req["gap"], req["steps"])
        params = resolve(DEFAULT_PRESET, DEFAULT_VARIANT, None, sc.driver_overrides)
        seed = run_seed(sc.name, sc.condition, DEFAULT_VARIANT, 0)
        compile_s = None
        key = (req["K"], req["speed"], req["gap"], req["steps"])
        if key not in warm:
            t0 = time.perf_counter()
            run(sc, params, seed)
            compile_s = time.perf_counter() - t0
            warm.add(key)
        t0 = time.perf_counter()
        tr = run(sc, params, seed)
        wall = time.perf_counter() - t0
        if compile_s is not None:
            compile_s -= wall
        print(json.dumps({"extend": tr.timing.get("extend", []), "replan": tr.timing.get("replan", []),
                          "compile_s": compile_s, "wall_s": wall, "load": os.getloadavg()[0]}), flush=True)
    return 0


class Worker:
    def __init__(self, name: str, src: Path):
        env = {**os.environ, "PYTHONPATH": str(src)}
        self.name = name
        self.proc = subprocess.Popen([sys.executable, __file__, "--serve"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     env=env, text=True)

    def ask(self, **req) -> dict:
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"worker {self.name} ended (see its stderr above)")
        return json.loads(line)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def _git_commit(path: Path) -> str | None:
    try:
        return subprocess.run(["git", "-C", str(path), "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--ks", default="1,2,3,4", help="comma-separated K values of this tree (1 is always run)")
    ap.add_argument("--speed", type=float, default=15.0)
    ap.add_argument("--gap", type=float, default=1.5)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--baseline", action="append", default=[], metavar="NAME=SRC",
                    help="an earlier tree's src folder, timed at K = 1 (repeatable)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "others.json")
    args = ap.parse_args(argv)
    if args.serve:
        return serve()
    ks = sorted({1, *(int(x) for x in args.ks.split(","))})
    here = Path(__file__).resolve().parents[1] / "src"
    baselines = []
    for item in args.baseline:
        name, sep, src = item.partition("=")
        if not sep or not name or not Path(src, "aidm").is_dir():
            raise SystemExit(f"error: --baseline: expected NAME=SRC with SRC/aidm a package folder, got {item!r}")
        baselines.append((name, Path(src).resolve()))
    workers = {"this": Worker("this", here), **{n: Worker(n, s) for n, s in baselines}}
    entries = [(n, 1) for n, _ in baselines] + [("this", k) for k in ks]
    req = {"speed": args.speed, "gap": args.gap, "steps": args.steps}
    rounds = []
    try:
        for n, k in entries:  # warm-up: compile every entry once
            rec = workers[n].ask(K=k, **req)
            print(f"warm {n} K={k}: compile {rec['compile_s']:.1f} s", flush=True)
        for r in range(args.rounds):
            order = entries if r % 2 == 0 else entries[::-1]
            got = {}
            for n, k in order:
                rec = workers[n].ask(K=k, **req)
                got[f"{n}:K{k}"] = {"extend_median_s": statistics.median(rec["extend"]),
                                    "replan_median_s": statistics.median(rec["replan"]) if rec["replan"] else None,
                                    "n_extend": len(rec["extend"]), "load_1min": rec["load"]}
            rounds.append(got)
            print(f"round {r}: " + ", ".join(f"{e} {v['extend_median_s'] * 1e3:.1f} ms" for e, v in got.items()), flush=True)
    finally:
        for w in workers.values():
            w.close()
    med = lambda xs: statistics.median(xs)  # noqa: E731
    out = {"speed": args.speed, "gap": args.gap, "steps": args.steps, "rounds": args.rounds,
           "this_commit": _git_commit(here), "baselines": {n: str(s) for n, s in baselines}, "K": []}
    for k in ks:
        e = f"this:K{k}"
        row = {"K": k, "extend_median_s": med([g[e]["extend_median_s"] for g in rounds]),
               "replan_median_s": med([g[e]["replan_median_s"] for g in rounds if g[e]["replan_median_s"] is not None] or [float("nan")]),
               "ratio_to_k1": med([g[e]["extend_median_s"] / g["this:K1"]["extend_median_s"] for g in rounds])}
        row["added_per_vehicle_over_k1"] = (row["ratio_to_k1"] - 1) / (k - 1) if k > 1 else None
        if k == 1:
            for n, _ in baselines:
                row[f"ratio_to_{n}"] = med([g[e]["extend_median_s"] / g[f"{n}:K1"]["extend_median_s"] for g in rounds])
                row[f"{n}_extend_median_s"] = med([g[f"{n}:K1"]["extend_median_s"] for g in rounds])
        out["K"].append(row)
        print(json.dumps(row), flush=True)
    out["per_round"] = rounds
    out["load_1min_range"] = [min(v["load_1min"] for g in rounds for v in g.values()),
                              max(v["load_1min"] for g in rounds for v in g.values())]
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
