"""Wall time of one driver step (extension and re-plan separately) and the compile time.

The same measurement as ``aidm bench``: a warm-up run that compiles, then the same run
measured (``aidm.sim.benchmark.run_benchmark``). Writes ``benchmarks/results.json`` next to this file
unless ``--out`` says otherwise. The persistent compilation cache is switched off unless
``--compile-cache`` is given, so ``compile_s`` measures compilation.

    python benchmarks/bench_step.py [--speed 15 --gap 1.5 --steps 30 --config FILE.toml]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from aidm.config import ConfigError, InputError, setup_front_to_rear
from aidm.io import json_safe, write_text_atomic
from aidm.sim.benchmark import disable_persistent_cache, run_benchmark


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=15.0, help="initial speed [m/s]")
    ap.add_argument("--gap", type=float, default=1.5, help="bumper-to-bumper time gap [s]")
    ap.add_argument("--steps", type=int, default=30, help="steps per run")
    ap.add_argument("--seed", type=int, default=0, help="repetition number")
    ap.add_argument("--preset", default=None)
    ap.add_argument("--variant", default=None)
    ap.add_argument("--config", type=Path, default=None, help="TOML configuration (as for aidm simulate)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results.json")
    ap.add_argument("--compile-cache", action="store_true", help="keep the persistent compilation cache on")
    args = ap.parse_args(argv)
    if not args.compile_cache:
        disable_persistent_cache()
    try:
        _, preset, variant, params, _ = setup_front_to_rear(
            args.speed, args.gap, args.steps, args.preset, args.variant, args.config
        )
    except (InputError, ConfigError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    result = run_benchmark(args.speed, args.gap, args.steps, args.seed, preset, variant, params)
    write_text_atomic(args.out, json.dumps(json_safe(result), indent=2) + "\n")
    print(json.dumps({k: result[k] for k in ("compile_s", "extend", "replan", "run_wall_s")}, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
