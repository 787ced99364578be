"""CI guard: fail if the driver's step got more than 2x slower than the recorded figure.

Runs the full published model on front-to-rear 15 m/s / 1.5 s for ``--steps`` steps after a
warm-up (compile) run and takes the median wall time of its extension steps; the re-plan
median comes from the same run with the ``no-evidence-accumulation`` variant (a re-plan at
every step, so ``--steps`` samples instead of one or two);
and compares them with ``benchmarks/reference.json`` (recorded on the CI machine class:
2 cores). Exit 1 when either median exceeds ``factor`` x the reference.

Machines of one class are not equally fast from day to day (the same commit measured an
extension step of 61 ms on 2026-12-13 and 117 ms on 2026-12-15 on this project's 2-core
machine). So the check also times a fixed calibration workload (a compiled JAX scan of
bicycle-like updates, the same kind of work as the driver's tournament) and compares the
step times *relative to it*: the guard fails on code that got slower, not on a slower day.
Both the raw and the calibrated ratios are printed.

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


def calibration_s(repeats: int = 31) -> float:
    """Median wall time [s] of a fixed compiled workload: 20 steps of a bicycle-like update of
    2 400 states (trig, multiply-add), repeated; independent of aidm's code."""
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)

    @jax.jit
    def work(x):
        def step(s, _):
            px, py, th, v = s
            px = px + v * jnp.cos(th) * 0.2
            py = py + v * jnp.sin(th) * 0.2
            th = th + v * jnp.tan(0.01 + 1e-3 * jnp.sin(px)) * 0.07
            v = jnp.clip(v + 0.1 * jnp.cos(py), 0.0, 40.0)
            return (px, py, th, v), None

        out, _ = jax.lax.scan(step, x, None, length=20)
        return sum(o.sum() for o in out)

    x = tuple(jnp.linspace(0.0, 1.0, 75 * 32) + k for k in range(4))
    reps = [jnp.stack(x) * (1 + 1e-3 * r) for r in range(8)]

    def batch():
        return sum(work(tuple(r[i] for i in range(4))) for r in reps).block_until_ready()

    batch()  # compile
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        batch()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def measure(steps: int) -> dict:
    from aidm.agent.presets import resolve
    from aidm.sim import run
    from aidm.world.scenarios_lib import front_to_rear

    sc = front_to_rear(15.0, 1.5, n_steps=steps)
    params = resolve(scenario_overrides=sc.driver_overrides)
    t0 = time.perf_counter()
    run(sc, params, seed=0)  # compiles
    compile_s = time.perf_counter() - t0
    tr = run(sc, params, seed=1)
    # Re-plan steps from the variant that re-plans at every step: the full model re-plans once
    # or twice in a short run, and one sample on a noisy machine is no median. The re-plan
    # computation is the same (only the trigger differs).
    replan_params = resolve(variant="no-evidence-accumulation", scenario_overrides=sc.driver_overrides)
    run(sc, replan_params, seed=0)  # compiles
    tr_replan = run(sc, replan_params, seed=1)
    return {
        "extend_median_s": float(np.median(tr.timing["extend"])),
        "replan_median_s": float(np.median(tr_replan.timing["replan"])),
        "n_extend": len(tr.timing["extend"]),
        "n_replan": len(tr_replan.timing["replan"]),
        "first_run_s": compile_s,
        "steps": steps,
        "calibration_s": calibration_s(),
        "machine": platform.platform(),
    }


def compare(m: dict, ref: dict, factor: float) -> list[str]:
    """Failure messages (empty: pass) for measurement ``m`` against reference ``ref``.

    A step fails when both its raw ratio to the reference and its ratio divided by the machine
    factor (calibration now / calibration recorded; 1 when either lacks a calibration) exceed
    ``factor``.
    """
    failures = []
    # Machine speed today relative to the day the reference was recorded (1 without a record).
    speed = m["calibration_s"] / ref["calibration_s"] if ref.get("calibration_s") and m.get("calibration_s") else 1.0
    print(f"calibration: {m.get('calibration_s', float('nan')) * 1e3:.2f} ms now, "
          f"{ref.get('calibration_s', float('nan')) * 1e3:.2f} ms recorded (machine factor {speed:.2f})")
    for key in ("extend_median_s", "replan_median_s"):
        if not (ref.get(key) and m.get(key)):
            continue
        raw = m[key] / ref[key]
        calibrated = raw / speed
        print(f"{key}: {m[key]:.3f} s, {raw:.2f} x recorded raw, {calibrated:.2f} x calibrated")
        # Fail only when the step is over the limit both ways: the calibration workload itself
        # varies (38.8 and 53.7 ms in two consecutive runs on 2026-12-15 while the step times
        # stayed within 15 %), so a fast calibration alone must not fail unchanged code, and a
        # slow day alone must not either.
        if min(raw, calibrated) > factor:
            failures.append(f"{key}: {m[key]:.3f} s is {calibrated:.2f} x the recorded "
                            f"{ref[key]:.3f} s after calibration (limit {factor})")
    return failures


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
    failures = compare(m, ref, args.factor)
    for f in failures:
        print("SLOWER:", f, file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
