"""Compare the runs a results folder recomputed after a model-code change with the stale runs
the change set aside (``<results>/stale/<fingerprint>/``): same scenario, condition, model
variant, repetition, seed and resolved configuration, every measured summary column compared
for exact equality (NaN equals NaN). A check that a change which should not alter behaviour
did not (e.g. ``aidm validate --seeds 8`` run again on a folder of the earlier code's runs).

    python scripts/compare_stale_runs.py results/validate

Prints each run that differs (its condition and the differing columns) and a one-line count;
exits 1 if any run differs.
"""

from __future__ import annotations

import argparse
import glob
import math
import sys
from pathlib import Path

import pyarrow.parquet as pq

IGNORED = {"run_id", "run_key", "wall_s", "version", "model_fingerprint", "spec", "config_json"}
"""Columns that name or time the run, not what it measured."""


def _rows(pattern: str) -> dict[tuple, dict]:
    out: dict[tuple, dict] = {}
    for f in glob.glob(pattern):
        r = pq.read_table(f).to_pylist()[0]
        key = (r["scenario"], r.get("scenario_variant"), r.get("speed"), r.get("gap"), r["variant"], r["repetition"],
               r["seed"], r["config_json"])
        out.setdefault(key, r)
    return out


def _equal(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path)
    args = ap.parse_args(argv)
    new = _rows(str(args.results / "summaries" / "*.parquet"))
    old = _rows(str(args.results / "stale" / "*" / "summaries" / "*.parquet"))
    same = diff = missing = 0
    for key, r in new.items():
        o = old.get(key)
        if o is None:
            missing += 1
            continue
        bad = [k for k in r if k not in IGNORED and not _equal(r[k], o.get(k))]
        if bad:
            diff += 1
            print("differs:", key[:7], ", ".join(bad))
        else:
            same += 1
    print(f"{len(new)} runs: {same} identical to their stale run in every measured column, {diff} differ, "
          f"{missing} without a stale run of the same configuration")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
