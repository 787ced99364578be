"""CI guard: fail if the driver's step got more than 2x slower than the recorded figure.

Runs the full published model on front-to-rear 15 m/s / 1.5 s for ``--steps`` steps after a
warm-up (compile) run, takes the median wall time of extension steps and of re-plan steps,
and compares them with ``benchmarks/reference.json`` (recorded on the CI machine class:
2 cores). Exit 1 when either median exceeds ``factor`` x the reference.

    python benchmarks/ci_check.py [--steps 12] [--factor 2.0] [--record]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).resolve().parent / "reference.json"


def measure(steps: int) -> dict:
    from aidm.agent.presets import resolve
    from aidm.sim import run
    from aidm.world.scenario import front_to_rear

    sc = front_to_rear(15.0, 1.5, n_steps=steps)
    params = resolve(scenario_overrides=sc.driver_overrides)
    t0 = time.perf_counter()
    run(sc, params, seed=0)  # compiles
    compile_s = time.perf_counter() - t0
    tr = run(sc, params, seed=1)
    return {
        "extend_median_s": float(np.median(tr.timing["extend"])),
        "replan_median_s": float(np.median(tr.timing["replan"])) if tr.timing["replan"] else None,
        "n_extend": len(tr.timing["extend"]),
        "n_replan": len(tr.timing["replan"]),
        "first_run_s": compile_s,
        "steps": steps,
        "machine": platform.platform(),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--factor", type=float, default=2.0)
    ap.add_argument("--record", action="store_true", help="write the measurement as the new reference")
    args = ap.parse_args(argv)
    m = measure(args.steps)
    print(json.dumps(m, indent=2))
    if args.record:
        REFERENCE.write_text(json.dumps(m, indent=2) + "\n")
        print(f"recorded {REFERENCE}")
        return 0
    ref = json.loads(REFERENCE.read_text())
    failures = []
    for key in ("extend_median_s", "replan_median_s"):
        if ref.get(key) and m.get(key) and m[key] > args.factor * ref[key]:
            failures.append(f"{key}: {m[key]:.3f} s > {args.factor} x recorded {ref[key]:.3f} s")
    for f in failures:
        print("SLOWER:", f, file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
