"""A sweep: expand a spec, skip the runs already in the store, compute the rest, store each.

``run_sweep(spec, results, jobs=..., executor=...)`` is what ``aidm run`` calls. Progress is
a ``rich`` bar (runs done, failures, estimated time left) on stderr; ``summary_table``
renders the end-of-sweep table. Interrupting (Ctrl-C, a killed process or machine) loses at
most the runs in flight: every finished run is already stored, and rerunning the same
command computes only what is missing.

Runs that other model code computed (``aidm.experiments.store``: stale runs) are never reused
silently: the sweep says so in one line (``notice``, default stderr) and sets them aside
into ``<results>/stale/<fingerprint>/`` before computing, so the folder's live runs are all
of this code; with ``keep_stale`` it keeps them in place and counts a stale run of the same
run id as done (readers mark such runs).
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from aidm.experiments.expand import Run, expand
from aidm.experiments.spec import LoadedSpec, load_spec
from aidm.experiments.store import Store, stale_notice

EXECUTORS = ("local", "dask")


@dataclass
class SweepReport:
    """What a sweep did. ``rows`` are the summary rows of the runs it computed."""

    spec: str
    results: Path
    planned: int
    skipped: int
    pending: int
    computed: int = 0
    ok: int = 0
    errors: int = 0
    wall_s: float = 0.0
    rows: list[dict[str, Any]] = field(default_factory=list)
    planned_by: dict[tuple[str, str], int] = field(default_factory=dict)
    skipped_by: dict[tuple[str, str], int] = field(default_factory=dict)
    computed_by: dict[tuple[str, str], list[tuple[str, float | None]]] = field(default_factory=dict)
    worker_peak_rss_mib: dict[int, float] = field(default_factory=dict)
    """Peak resident memory [MiB] of each worker process (by pid) that computed a run."""
    stale_set_aside: int = 0
    """Stale runs moved to ``<results>/stale/`` before the sweep (recomputed if the spec has them)."""
    stale_kept: int = 0
    """Runs of this spec counted as done although other model code computed them (``keep_stale``)."""


def _print_notice(text: str) -> None:
    print(f"note: {text}", file=sys.stderr, flush=True)


def default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on every platform
        return max(1, os.cpu_count() or 1)


def _by(runs: Iterable[Run]) -> dict[tuple[str, str], int]:
    out: dict[tuple[str, str], int] = {}
    for r in runs:
        out[(r.block, r.variant)] = out.get((r.block, r.variant), 0) + 1
    return out


def run_sweep(
    spec: LoadedSpec | str | Path,
    results: str | Path,
    *,
    jobs: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    limit: int | None = None,
    retry_errors: bool = False,
    progress: bool = True,
    console: Any = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    keep_stale: bool = False,
    notice: Callable[[str], None] | None = _print_notice,
) -> SweepReport:
    """Run every run of ``spec`` that ``results`` does not hold yet.

    Args:
      spec: a loaded spec, a shipped spec name or a spec file.
      results: the results folder (created if needed; ``aidm.experiments.store``).
      jobs: worker processes (default: the CPUs this process may use); 0 computes in this
        process (local executor only).
      executor: ``local`` (processes on this machine) or ``dask``.
      scheduler: a Dask scheduler address (implies ``executor="dask"``).
      limit: compute at most this many of the missing runs (in sweep order).
      retry_errors: also recompute runs stored with status ``error``.
      progress: show the progress bar (on ``console``, default stderr).
      keep_stale: keep runs that other model code computed and count them as done (module doc).
      notice: called with the one-line message about stale runs (None: silent).
    """
    loaded = spec if isinstance(spec, LoadedSpec) else load_spec(spec)
    if scheduler:
        executor = "dask"
    if executor not in EXECUTORS:
        raise ValueError(f"executor: unknown executor {executor!r}; choose one of {', '.join(EXECUTORS)}")
    jobs = default_jobs() if jobs is None else int(jobs)
    if jobs < 0 or (jobs == 0 and executor != "local"):
        raise ValueError(f"jobs: must be >= 1 (or 0 = in this process, local executor), got {jobs}")
    runs = expand(loaded)
    store = Store(results)
    t0 = time.perf_counter()
    with store:
        stale = store.stale()
        set_aside = 0
        if stale and not keep_stale:
            where = store.set_aside(stale)
            set_aside = len(stale)
            if notice is not None:
                notice(stale_notice(results, stale, f"moved to {where}/ and recomputed where this spec has them "
                                                    "(--keep-stale keeps them)"))
            stale = store.stale()
        stored = store.resolve(runs, keep_stale=keep_stale, stale=stale)
        if retry_errors:
            errors = store.error_keys(set(stored.values()))
            stored = {k: v for k, v in stored.items() if v not in errors}
        kept = sum(1 for k, v in stored.items() if k != v)
        if stale and keep_stale and notice is not None:
            notice(stale_notice(results, stale, f"kept (--keep-stale): {kept} of them stand for runs of this spec "
                                                "and are not recomputed; reports mark them stale"))
        todo = [r for r in runs if r.run_key not in stored]
        skipped = [r for r in runs if r.run_key in stored]
        if limit is not None:
            todo = todo[: max(0, int(limit))]
        report = SweepReport(spec=loaded.name, results=Path(results), planned=len(runs), skipped=len(skipped),
                             pending=len(todo), planned_by=_by(runs), skipped_by=_by(skipped),
                             stale_set_aside=set_aside, stale_kept=kept)
        bar = _Progress(len(todo), loaded.name, progress, console)

        def on_result(run: Run, row: dict[str, Any], trace: Any, worker: Any = None) -> None:
            store.write(row, trace if row.get("status") == "ok" else None, particles=run.particles)
            report.computed += 1
            report.ok += row.get("status") == "ok"
            report.errors += row.get("status") != "ok"
            report.rows.append(row)
            report.computed_by.setdefault((run.block, run.variant), []).append((row.get("status"), row.get("wall_s")))
            if worker is not None and worker[1] is not None:
                pid, rss = worker
                report.worker_peak_rss_mib[pid] = max(rss, report.worker_peak_rss_mib.get(pid, 0.0))
            if on_row is not None:
                on_row(row)
            bar.advance(row.get("status") != "ok")

        with bar:
            if executor == "dask":
                from aidm.experiments.executors import run_dask

                run_dask(todo, jobs, on_result, scheduler=scheduler)
            elif jobs == 0:
                from aidm.experiments.executors import run_inprocess

                run_inprocess(todo, on_result)
            else:
                from aidm.experiments.executors import run_local

                run_local(todo, jobs, on_result)
    report.wall_s = time.perf_counter() - t0
    return report


class _Progress:
    """A rich progress bar (or nothing, when disabled)."""

    def __init__(self, total: int, name: str, enabled: bool, console: Any):
        self.enabled = enabled and total > 0
        self.failed = 0
        if not self.enabled:
            return
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self.progress = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("runs · [red]{task.fields[failed]} failed[/red] ·"),
            TimeElapsedColumn(),
            TextColumn("elapsed ·"),
            TimeRemainingColumn(),
            TextColumn("left"),
            console=console or Console(stderr=True),
            speed_estimate_period=600.0,
        )
        self.task = self.progress.add_task(name, total=total, failed=0)

    def __enter__(self) -> "_Progress":
        if self.enabled:
            self.progress.start()
        return self

    def __exit__(self, *exc) -> None:
        if self.enabled:
            self.progress.stop()

    def advance(self, failed: bool) -> None:
        self.failed += bool(failed)
        if self.enabled:
            self.progress.update(self.task, advance=1, failed=self.failed)


def summary_table(report: SweepReport):
    """A rich table: per block and variant, runs planned, already stored, computed now, ok,
    errors, median wall time; and the totals."""
    import statistics

    from rich.table import Table

    title = f"aidm run {report.spec} → {report.results}  ({report.wall_s:.0f} s)"
    if report.worker_peak_rss_mib:
        title += f"; peak worker memory {max(report.worker_peak_rss_mib.values()):.0f} MiB ({len(report.worker_peak_rss_mib)} workers)"
    table = Table(title=title)
    for col, justify in (("block", "left"), ("variant", "left"), ("runs", "right"), ("stored before", "right"),
                         ("computed", "right"), ("ok", "right"), ("errors", "right"), ("median s/run", "right")):
        table.add_column(col, justify=justify, overflow="fold")
    for (block, variant), n in report.planned_by.items():
        rows = report.computed_by.get((block, variant), [])
        walls = [w for _, w in rows if w is not None]
        ok = sum(status == "ok" for status, _ in rows)
        table.add_row(block, variant, str(n), str(report.skipped_by.get((block, variant), 0)), str(len(rows)), str(ok),
                      str(len(rows) - ok), f"{statistics.median(walls):.1f} s" if walls else "—")
    table.add_row("total", "", str(report.planned), str(report.skipped), str(report.computed), str(report.ok),
                  str(report.errors), "", style="bold")
    return table
