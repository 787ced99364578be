"""``aidm run SPEC`` and ``aidm reproduce --profile P``: an experiment spec over local processes
or Dask (resumable), and a shipped profile followed by its report. The sweep itself is
``aidm.experiments.sweep.run_sweep``; ``run_spec`` is shared with ``aidm gsa``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table

from aidm.cli.common import SPEC_SET_HELP, InputError, check_sweep_inputs, fail, print_error, wide_console
from aidm.cli.results import build_report
from aidm.config import dotted_overrides

PROFILES = ("quick", "paper-full", "paper", "sensitivity-quick", "sensitivity")


KEEP_STALE_HELP = ("reuse stored runs that other model code computed (another model fingerprint) instead of "
                   "recomputing them; the report marks them stale")


def run_spec(spec: str, jobs: int | None, executor: str, scheduler: str | None, results: Path | None,
             limit: int | None, retry_errors: bool, dry_run: bool, sets: list[str] | None = None,
             keep_stale: bool = False):
    """Shared by ``run``, ``reproduce`` and ``gsa``: validate, expand, run, print the summary
    table. Returns (loaded spec, results folder, sweep report or None for a dry run)."""
    from aidm.experiments import SpecError, expand, load_spec
    from aidm.experiments.store import StoreLocked
    from aidm.experiments.sweep import run_sweep, summary_table

    try:
        check_sweep_inputs(jobs, executor, scheduler, limit)
        overrides = dotted_overrides(sets)
        loaded = load_spec(spec, overrides)
        runs = expand(loaded)
    except (InputError, SpecError) as e:
        raise fail(e if isinstance(e, InputError) else InputError("", str(e)))
    results = results if results is not None else Path("results") / loaded.name
    if results.exists() and not results.is_dir():
        raise fail(InputError("results", f"{results} exists and is not a folder"))
    console = Console()
    if dry_run:
        from aidm.experiments.expand import count_by

        table = Table(title=f"{loaded.name}: {len(runs)} runs, {len({r.group for r in runs})} static configurations")
        for col in ("block", "variant", "param sets", "runs"):
            table.add_column(col)
        psets = count_by(runs, "block", "variant", "param_set")
        for (block, variant), n in count_by(runs, "block", "variant").items():
            k = sum(1 for (b, v, _p) in psets if (b, v) == (block, variant))
            table.add_row(block, variant, str(k), str(n))
        console.print(table)
        return loaded, results, None
    try:
        report = run_sweep(loaded, results, jobs=jobs, executor=executor, scheduler=scheduler, limit=limit,
                           retry_errors=retry_errors, progress=True, keep_stale=keep_stale)
    except StoreLocked as e:
        raise fail(InputError("results", str(e)))
    except KeyboardInterrupt:
        print_error("interrupted", f"every finished run is stored in {results}; run the same command again to resume")
        raise typer.Exit(130)
    wide_console().print(summary_table(report))
    if report.errors:
        print_error("runs", f"{report.errors} of {report.computed} runs failed (status 'error'); see: aidm query "
                    f"\"SELECT variant, param_set, error FROM summaries WHERE status = 'error'\" --results {results}")
    return loaded, results, report


def run_command(
    spec: str = typer.Argument(..., help="a shipped spec (paper, quick, sensitivity) or a spec TOML file (docs/experiments.md)"),
    jobs: Optional[int] = typer.Option(None, help="worker processes (default: the CPUs available; 0 = in this process)"),
    executor: str = typer.Option("local", help="local (processes on this machine) or dask"),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address, e.g. tcp://host:8786 (implies --executor dask)"),
    results: Optional[Path] = typer.Option(None, help="results folder (default: results/<spec name>)"),
    limit: Optional[int] = typer.Option(None, help="compute at most this many of the missing runs"),
    retry_errors: bool = typer.Option(False, "--retry-errors", help="also recompute runs stored with status 'error'"),
    dry_run: bool = typer.Option(False, "--dry-run", help="print what the spec expands to and stop"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SPEC_SET_HELP),
    keep_stale: bool = typer.Option(False, "--keep-stale", help=KEEP_STALE_HELP),
) -> None:
    """Run an experiment spec: every run not yet in the results folder (resumable)."""
    run_spec(spec, jobs, executor, scheduler, results, limit, retry_errors, dry_run, set_, keep_stale)


def reproduce_command(
    profile: str = typer.Option("quick", help="quick (326 runs, a laptop), paper-full (the full model at the paper's repetitions, 1 472 runs), paper (10 432 runs), sensitivity-quick or sensitivity (the one-at-a-time analysis, Figs. 7-8; docs/sensitivity.md)"),
    jobs: Optional[int] = typer.Option(None, help="worker processes (default: the CPUs available)"),
    executor: str = typer.Option("local", help="local or dask"),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address (implies --executor dask)"),
    results: Optional[Path] = typer.Option(None, help="results folder (default: results/<profile>)"),
    out: Optional[Path] = typer.Option(None, help="HTML report (default: <results>/report.html)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SPEC_SET_HELP),
    keep_stale: bool = typer.Option(False, "--keep-stale", help=KEEP_STALE_HELP),
) -> None:
    """Run the profile's experiment spec (resumable), then write the report."""
    if profile not in PROFILES:
        raise fail(InputError("profile", f"unknown profile {profile!r}; choose {', '.join(PROFILES)}"))
    if out is not None and out.is_dir():
        raise fail(InputError("out", f"{out} is a folder; give a file name"))
    t0 = time.perf_counter()
    _, results_dir, _ = run_spec(profile, jobs, executor, scheduler, results, None, False, False, set_, keep_stale)
    out = out if out is not None else results_dir / "report.html"
    build_report(results_dir, out)
    Console().print(f"wrote {out}  (reproduce {profile}: {time.perf_counter() - t0:.0f} s)")
