"""Issue 5 equivalence check: the optimised step against the plain formulas it replaced.

Runs the 28 front-to-rear conditions and the three lateral-incursion variants (one seed each)
twice, once with the optimised hot path and once with ``AIDM_REFERENCE_PATHS=1`` (see
``aidm.fastmath``), then compares the traces: the largest relative difference of the true
states of both vehicles, whether the re-plan steps are identical, and whether the outcome
(collision, road departure) is identical.

    python scripts/equivalence.py --workers 2 --out results/equivalence [--seed 0]
    python scripts/equivalence.py --baseline-tree /tmp/old --out results/equivalence_vs_old

With ``--baseline-tree PATH`` the baseline ("reference" below) is the code of another source
tree (e.g. a git worktree of the commit before an optimisation) instead of the plain formulas.

Writes <out>/{optimised,reference}/<case>.npz, <out>/equivalence.csv; exits 1 when any case
differs by more than --rtol (1e-9) or in re-plan steps or outcome.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from _common import run_pool, write_csv

SPEEDS = (10.0, 15.0, 20.0, 25.0)
GAPS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
LATERAL = ("steep", "medium", "shallow")


def cases():
    return [("front-to-rear", {"speed": s, "gap": g}) for s in SPEEDS for g in GAPS] + \
        [("lateral-incursion", {"variant": v}) for v in LATERAL]


def case_name(name, kw):
    return name + "_" + "_".join(f"{k}{v}" for k, v in kw.items())


def _one(job):
    name, kw, seed, out = job
    import numpy as np

    from aidm.agent.presets import resolve
    from aidm.fastmath import REFERENCE_PATHS
    from aidm.seeding import run_seed
    from aidm.sim import run
    from aidm.world.scenarios_lib import front_to_rear
    from aidm.world.scenarios_lib import build

    sc = front_to_rear(kw["speed"], kw["gap"]) if name == "front-to-rear" else build(name, **kw)
    params = resolve("published", "full", scenario_overrides=sc.driver_overrides)
    t0 = time.perf_counter()
    tr = run(sc, params, seed=run_seed(sc.name, dict(kw), "full", seed))
    wall = time.perf_counter() - t0
    path = Path(out) / f"{case_name(name, kw)}.npz"
    np.savez(path, ego=tr.ego, other=tr.other, replanned=tr.replanned, collided=tr.collided, departed=tr.departed,
             action=tr.action)
    return {"case": case_name(name, kw), "reference": REFERENCE_PATHS, "wall_s": wall}


def compare(out: Path, rtol: float) -> int:
    import numpy as np

    rows, bad = [], 0
    for name, kw in cases():
        c = case_name(name, kw)
        a, b = np.load(out / "optimised" / f"{c}.npz"), np.load(out / "reference" / f"{c}.npz")
        states_a = np.concatenate([a["ego"], a["other"]], axis=1)
        states_b = np.concatenate([b["ego"], b["other"]], axis=1)
        scale = np.maximum(np.abs(states_b), 1.0)  # relative, with an absolute floor of 1 unit near zero
        rel = float(np.max(np.abs(states_a - states_b) / scale))
        same_replan = bool(np.array_equal(a["replanned"], b["replanned"]))
        same_outcome = bool(a["collided"].any() == b["collided"].any() and a["departed"].any() == b["departed"].any())
        per_step = (np.abs(states_a - states_b) / scale).max(axis=1)
        diverged = np.flatnonzero(per_step > rtol)
        first_div = int(diverged[0]) if diverged.size else None  # first step whose state differs by > rtol
        brake = [np.flatnonzero(x["action"][:, 0] < -1.0) for x in (a, b)]  # first commanded a < -1 m/s^2
        same_brake = bool(np.array_equal(brake[0][:1], brake[1][:1]))
        ok = rel <= rtol and same_replan and same_outcome
        bad += not ok
        rows.append({"case": c, "max_rel_state_diff": rel, "first_step_beyond_rtol": first_div,
                     "replan_steps_identical": same_replan, "outcome_identical": same_outcome,
                     "brake_step_identical": same_brake, "ok": ok})
        print(f"{c:40s} max rel {rel:.2e}  first step > rtol {first_div}  re-plans same {same_replan}  "
              f"outcome same {same_outcome}  brake step same {same_brake}")
    write_csv(rows, out / "equivalence.csv")
    late = [r["first_step_beyond_rtol"] for r in rows if r["first_step_beyond_rtol"] is not None]
    print(f"{len(rows) - bad}/{len(rows)} cases equivalent within {rtol:g} over the whole trace"
          + (f"; the others first differ at steps {min(late)}-{max(late)}" if late else "")
          + f"; wrote {out / 'equivalence.csv'}")
    return 1 if bad else 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/equivalence")
    ap.add_argument("--rtol", type=float, default=1e-9)
    ap.add_argument("--only", choices=["optimised", "reference"], help=argparse.SUPPRESS)
    ap.add_argument("--compare-only", action="store_true")
    ap.add_argument("--baseline-tree", type=Path, default=None,
                    help="source tree whose code is the baseline, instead of AIDM_REFERENCE_PATHS=1")
    args = ap.parse_args()
    out = Path(args.out)
    if args.only:  # child: the switch is read at import, so each path runs in its own process tree
        sub = out / args.only
        sub.mkdir(parents=True, exist_ok=True)
        jobs = [(n, kw, args.seed, str(sub)) for n, kw in cases()]
        rows = run_pool(_one, jobs, args.workers, lambda r: f"{r['case']} reference={r['reference']}")
        write_csv(rows, sub / "timings.csv")
        return 0
    if not args.compare_only:
        for which in ("optimised", "reference"):
            env = {**os.environ, "AIDM_REFERENCE_PATHS": "1" if which == "reference" and args.baseline_tree is None else ""}
            if which == "reference" and args.baseline_tree is not None:
                tree = args.baseline_tree.resolve()
                env["PYTHONPATH"] = os.pathsep.join([str(tree / "src")] + [x for x in [env.get("PYTHONPATH")] if x])
            cmd = [sys.executable, __file__, "--only", which, "--workers", str(args.workers), "--seed", str(args.seed),
                   "--out", str(out)]
            subprocess.run(cmd, env=env, check=True)
    return compare(out, args.rtol)


if __name__ == "__main__":
    sys.exit(main())
