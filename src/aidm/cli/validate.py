"""``aidm validate``: the fidelity comparisons (an ordinary resumable sweep of the paper spec's
runs, then ``aidm.experiments.validate.evaluate``) as a verdict table or JSON."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from aidm.cli.common import SPEC_SET_HELP, InputError, check_sweep_inputs, fail, print_error, wide_console
from aidm.config import dotted_overrides
from aidm.io import json_safe


def validate_command(
    seeds: int = typer.Option(32, help="repetitions per condition (front-to-rear, intersection; lateral incursion 2x; benign max(4, seeds/4)); 1..1024"),
    only: Optional[list[str]] = typer.Option(None, "--only", help="section(s) to run and judge: evidence, front-to-rear, lateral-incursion, intersection, benign, statistics (repeatable; default all)"),
    jobs: Optional[int] = typer.Option(None, help="worker processes (default: the CPUs available; 0 = in this process)"),
    executor: str = typer.Option("local", help="local (processes on this machine) or dask"),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address (implies --executor dask)"),
    results: Path = typer.Option(Path("results/validate"), help="results folder; its runs are the paper spec's, so a paper results folder serves too"),
    json_out: bool = typer.Option(False, "--json", help="print the verdicts as JSON instead of a table"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SPEC_SET_HELP),
    keep_stale: bool = typer.Option(False, "--keep-stale", help="reuse stored runs that other model code computed (another model fingerprint) instead of recomputing them"),
) -> None:
    """Run the fidelity comparisons (resumable) and print a verdict table: per item ours, the
    reference (the deposit or the human data), the tolerance and met / MISSED / info.
    Exit code 0 when every judged item is met, 1 when one is missed, 2 on bad input."""
    from aidm.experiments.store import StoreLocked
    from aidm.experiments.sweep import run_sweep
    from aidm.experiments.validate import ValidationError, evaluate, summary_counts, validation_spec
    from aidm.fingerprint import model_fingerprint

    try:
        check_sweep_inputs(jobs, executor, scheduler, None)
        overrides = dotted_overrides(set_)
        loaded = validation_spec(seeds, only, overrides=overrides or None)
        if results.exists() and not results.is_dir():
            raise InputError("results", f"{results} exists and is not a folder")
    except ValidationError as e:
        field, _, problem = str(e).partition(": ")
        raise fail(InputError(field, problem))
    except Exception as e:  # SpecError from a bad --set
        if isinstance(e, InputError):
            raise fail(e)
        raise fail(InputError("set", str(e)))
    try:
        report = run_sweep(loaded, results, jobs=jobs, executor=executor, scheduler=scheduler, progress=not json_out,
                           keep_stale=keep_stale)
    except StoreLocked as e:
        raise fail(InputError("results", str(e)))
    except KeyboardInterrupt:
        print_error("interrupted", f"every finished run is stored in {results}; run the same command again to resume")
        raise typer.Exit(130)
    verdicts = evaluate(results, loaded, only, keep_stale=keep_stale)
    counts = summary_counts(verdicts)
    if json_out:
        typer.echo(json.dumps({"seeds": seeds, "results": str(results), "counts": counts, "computed": report.computed,
                               "stale_kept": report.stale_kept, "model_fingerprint": model_fingerprint(),
                               "verdicts": [json_safe(v.as_dict()) for v in verdicts]}, indent=2, default=str))
    else:
        table = Table(title=f"aidm validate: {counts['met']} met, {counts['missed']} missed, {counts['info']} information "
                            f"({seeds} seeds; {report.computed} runs computed now, {report.skipped} reused from {results}"
                            + (f", {report.stale_kept} of them stale" if report.stale_kept else "") + ")")
        for col in ("section", "item", "ours", "reference", "tolerance", "verdict"):
            table.add_column(col, overflow="fold")
        for v in verdicts:
            style = {"met": "green", "MISSED": "bold red"}.get(v.verdict, "dim")
            table.add_row(v.section, v.item, v.ours, v.reference, v.tolerance, f"[{style}]{v.verdict}[/]")
        wide_console().print(table)
    if counts["missed"]:
        raise typer.Exit(1)
