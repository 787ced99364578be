"""Helpers shared by the acceptance scripts in this folder."""

from __future__ import annotations

import os
from typing import Any


def parse_sets(items: list[str]) -> dict[str, Any]:
    """Nested overrides from ``--set section.field=value`` items, read as ``aidm --set`` reads
    them (``aidm.config.parse_set``: TOML values, a bare word is a string).

    >>> parse_sets(["planner.n_policies=10", "planner.elite_statistics=raw", "planner.pedals.enabled=false"])
    {'planner': {'n_policies': 10, 'elite_statistics': 'raw', 'pedals': {'enabled': False}}}
    """
    from aidm.config import InputError, apply_sets

    try:
        return apply_sets({}, tuple(items))
    except InputError as e:
        raise SystemExit(f"error: {e.field}: {e.problem}") from None


def init_worker() -> None:
    """Pin a worker process to one thread so W workers do not fight over the cores."""
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    os.environ["PJRT_NPROC"] = "1"


def run_pool(fn, jobs: list, workers: int, describe, on_row=None) -> list[dict]:
    """Run ``fn`` over ``jobs`` in ``workers`` spawned processes, printing ``describe(row)``
    with progress and calling ``on_row(rows so far)`` after each (e.g. to checkpoint);
    returns the rows in completion order."""
    import multiprocessing as mp
    import time

    t0 = time.time()
    rows = []
    with mp.get_context("spawn").Pool(workers, initializer=init_worker) as pool:
        for i, row in enumerate(pool.imap_unordered(fn, jobs)):
            rows.append(row)
            print(f"[{i + 1}/{len(jobs)}] {describe(row)} ({row['wall_s']:.1f} s) elapsed {time.time() - t0:.0f} s", flush=True)
            if on_row is not None:
                on_row(rows)
    return rows


def write_csv(rows: list[dict], path) -> None:
    """One row per run; the header is the union of the rows' keys."""
    import csv

    keys = sorted({k for r in rows for k in r})
    tmp = f"{path}.tmp"
    with open(tmp, "w", newline="") as f:  # atomic: a killed script never leaves half a CSV
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)
