"""``aidm query "SQL"`` and ``aidm report``: a results folder read through DuckDB
(``aidm.experiments.query``) and its self-contained HTML report (``aidm.viz.report``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table

from aidm.cli.common import EXIT_BAD_INPUT, InputError, cell, fail, print_error, wide_console
from aidm.io import json_safe


def note_stale(results: Path, action: str) -> None:
    """Print the one-line note about runs of other model code in ``results`` (if any)."""
    import sys

    from aidm.experiments.store import Store, stale_notice

    stale = Store(results).stale()
    if stale:
        print(f"note: {stale_notice(results, stale, action)}", file=sys.stderr, flush=True)


def query_command(
    sql: str = typer.Argument(..., help="SQL over the views 'summaries' (one row per run) and 'runs' (one row per step, with run_key)"),
    results: Path = typer.Option(Path("results/quick"), help="results folder"),
    format: str = typer.Option("table", "--format", help="table, csv or json"),
    max_rows: int = typer.Option(200, help="show at most this many rows in a table (csv/json: all)"),
) -> None:
    """Query a results folder with DuckDB and print the result."""
    import csv
    import io

    from aidm.experiments.query import query

    try:
        if format not in ("table", "csv", "json"):
            raise InputError("format", f"unknown format {format!r}; choose table, csv or json")
        if not results.is_dir():
            raise InputError("results", f"{results}: no such folder")
    except InputError as e:
        raise fail(e)
    note_stale(results, "they are in the results; the model_fingerprint column tells them apart")
    try:
        columns, rows = query(results, sql)
    except Exception as e:  # DuckDB's parser, binder and catalog errors
        print_error("sql", str(e).splitlines()[0] if str(e) else type(e).__name__)
        raise typer.Exit(EXIT_BAD_INPUT)
    if format == "json":
        typer.echo(json.dumps([dict(zip(columns, map(json_safe, r))) for r in rows], indent=2, default=str))
        return
    if format == "csv":
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(columns)
        w.writerows(rows)
        typer.echo(buf.getvalue(), nl=False)
        return
    table = Table(title=f"{len(rows)} rows" + (f" (first {max_rows} shown)" if len(rows) > max_rows else ""))
    for c in columns:
        table.add_column(c, overflow="fold")
    for r in rows[:max_rows]:
        table.add_row(*(cell(v) for v in r))
    wide_console().print(table)


def build_report(results: Path, out: Path) -> None:
    """Write the HTML report of ``results`` to ``out`` (exit 1 where the report module cannot load)."""
    try:
        from aidm.viz.report import build_report as build
    except ImportError as e:
        print_error("report", f"the report module is not available ({e})")
        raise typer.Exit(1)
    build(results, out)


def report_command(
    results: Path = typer.Option(Path("results/quick"), help="results folder of a sweep"),
    out: Optional[Path] = typer.Option(None, help="HTML file to write (default: <results>/report.html, where aidm reproduce writes it)"),
) -> None:
    """Write the self-contained HTML report of a results folder."""
    try:
        if not results.is_dir():
            raise InputError("results", f"{results}: no such folder")
        if out is None:
            out = results / "report.html"
        if out.is_dir():
            raise InputError("out", f"{out} is a folder; give a file name")
    except InputError as e:
        raise fail(e)
    note_stale(results, "the report marks them stale")
    build_report(results, out)
    Console().print(f"wrote {out}")
