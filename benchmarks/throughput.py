"""Throughput of local workers: the same sweep with ``--jobs 1`` and ``--jobs 2``.

Runs ``benchmarks/throughput_32.toml`` (full model, front-to-rear, 60 steps; ``--spec
benchmarks/throughput_64.toml`` for the 64-run sweep of issue 17) once with two
workers and ``--limit 2`` to put the compiled step into the persistent compilation cache,
then the whole sweep with one worker and with two workers into fresh result folders, and
compares wall times, per-run summaries (must be identical) and worker peak memory.

    python benchmarks/throughput.py [--spec FILE.toml] [--work /tmp/aidm-throughput] [--out benchmarks/throughput.json]

Needs an otherwise idle machine: with the cores already busy, two workers only split the same
CPU share. Writes the JSON record (wall times, ratio, memory, load averages) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import time
from pathlib import Path

SPEC = Path(__file__).resolve().parent / "throughput_32.toml"


def sweep(spec: Path, results: Path, jobs: int, limit: int | None = None):
    from aidm.experiments import run_sweep

    t0 = time.perf_counter()
    report = run_sweep(str(spec), str(results), jobs=jobs, limit=limit, progress=False)
    return time.perf_counter() - t0, report


def summaries(results: Path):
    from aidm.experiments.query import connect

    con = connect(str(results))
    cols = "run_key, outcome, brake_rt, steer_rt, brake_rt_fit, min_acceleration, collided, departed"
    return con.execute(f"SELECT {cols} FROM summaries ORDER BY run_key").fetchall()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", type=Path, default=SPEC, help="sweep spec to run both ways (default: the 32-run spec)")
    ap.add_argument("--work", default="/tmp/aidm-throughput")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "throughput.json"))
    args = ap.parse_args(argv)
    work = Path(args.work)
    shutil.rmtree(work, ignore_errors=True)
    load0 = os.getloadavg()
    warm_s, _ = sweep(args.spec, work / "warm", 2, limit=2)
    j1_s, r1 = sweep(args.spec, work / "jobs1", 1)
    j2_s, r2 = sweep(args.spec, work / "jobs2", 2)
    rows = summaries(work / "jobs1")
    same = rows == summaries(work / "jobs2")
    record = {
        "timestamp": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": platform.platform(), "cpu_count": os.cpu_count(),
        "spec": args.spec.name, "runs": len(rows), "warmup_s": warm_s, "jobs1_s": j1_s, "jobs2_s": j2_s, "ratio_jobs2_over_jobs1": j2_s / j1_s,
        "identical_summaries": same,
        "worker_peak_rss_mib": {"jobs1": r1.worker_peak_rss_mib, "jobs2": r2.worker_peak_rss_mib},
        "ok": {"jobs1": r1.ok, "jobs2": r2.ok}, "errors": {"jobs1": r1.errors, "jobs2": r2.errors},
        "load_average_before": load0, "load_average_after": os.getloadavg(),
    }
    Path(args.out).write_text(json.dumps(record, indent=2, default=str) + "\n")
    print(json.dumps(record, indent=2, default=str))
    return 0 if same and r1.errors == r2.errors == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
