"""``aidm fit`` and ``aidm gsa``: calibration and global sensitivity (docs/fitting.md,
docs/sensitivity.md); the work is done in ``aidm.experiments.fit`` and ``aidm.experiments.gsa``.

- ``aidm fit SPEC``: calibrate parameters (optuna, state in ``<results>/study.sqlite3``,
  resumable), then the training and held-out validation metrics of the best set beside the
  published preset's; writes ``best.toml`` (a ``--config`` file), ``history.csv``,
  ``search.png``, ``fit.json``, ``fit.md``.
- ``aidm gsa SPEC``: run a spec with a ``[global_sensitivity]`` design (an ordinary resumable
  sweep), then the Morris or Sobol indices per parameter and metric; writes
  ``global_sensitivity.json`` / ``.csv`` / ``.png`` beside the runs (the HTML report of the
  folder shows them).

Bad input prints one line ``error: <where>: <field>: <problem>`` and exits with code 2 before
anything runs.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Optional

import typer

from aidm.cli.common import InputError, check_sweep_inputs, fail, print_error, store_write_failed, wide_console
from aidm.cli.sweep import run_spec
from aidm.config import dotted_overrides

FIT_HELP = "a fit spec TOML file or a shipped fit (docs/fitting.md)"


def fit_command(
    spec: str = typer.Argument(..., help=FIT_HELP),
    jobs: Optional[int] = typer.Option(None, help="worker processes per evaluation sweep (default: the CPUs available; 0 = in this process)"),
    executor: str = typer.Option("local", help="local (processes on this machine) or dask"),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address, e.g. tcp://host:8786 (implies --executor dask)"),
    results: Optional[Path] = typer.Option(None, help="results folder: the study, the runs and the outputs (default: results/<fit name>)"),
    dry_run: bool = typer.Option(False, "--dry-run", help="check the spec, print the plan and stop"),
) -> None:
    """Calibrate driver parameters to human data (resumable; docs/fitting.md).

    An optuna search with common random numbers, then the training and held-out validation
    metrics of the best set beside the published preset's. Writes best.toml (usable with
    --config), history.csv, search.png, fit.json and fit.md to the results folder."""
    from rich.console import Console
    from rich.table import Table

    from aidm.experiments.fit import FitError, final_table, load_fit, run_fit

    try:
        check_sweep_inputs(jobs, executor, scheduler, None)
        fit, name, base = load_fit(spec)
        results = results if results is not None else Path("results") / name
        if results.exists() and not results.is_dir():
            raise InputError("results", f"{results} exists and is not a folder")
        plan = _fit_plan(fit, name, base)
    except InputError as e:
        raise fail(e)
    except FitError as e:
        raise fail(InputError("", str(e)))
    console = Console()
    if dry_run:
        table = Table(title=f"aidm fit {name}: {fit.evaluations} evaluations ({fit.sampler}), batch {fit.batch} → {results}")
        table.add_column("what")
        table.add_column("value", overflow="fold")
        for k, v in plan.items():
            table.add_row(k, str(v))
        wide_console().print(table)
        return
    from aidm.experiments.store import StoreLocked, StoreWriteError

    t0 = time.perf_counter()
    try:
        out = run_fit(fit, name, base, results, jobs=jobs, executor=executor, scheduler=scheduler, progress=False)
    except FitError as e:
        raise fail(InputError("", str(e)))
    except StoreLocked as e:
        raise fail(InputError("results", str(e)))
    except StoreWriteError as e:
        raise store_write_failed(e)
    except KeyboardInterrupt:
        print_error("interrupted", f"every finished evaluation is stored in {results}; run the same command again to resume")
        raise typer.Exit(130)
    table = Table(title=f"aidm fit {name}: best of {out.completed} evaluations = trial {out.best['trial']} "
                        f"(loss {out.best['loss']:.4g}); {out.evaluated} evaluated now, {out.completed - out.evaluated} before "
                        f"({time.perf_counter() - t0:.0f} s)")
    for col in ("set", "metric", "published", "best", "SNR best vs published"):
        table.add_column(col, overflow="fold")
    for row in final_table(out.final):
        table.add_row(*row)
    wide_console().print(table)
    from aidm.experiments.ranges import preset_value

    for k, v in out.best["values"].items():
        console.print(f"  {k} = {v:.6g}   (published {preset_value(k, fit.preset):.6g})")
    console.print("wrote " + ", ".join(str(p) for p in out.files.values()))


def _fit_plan(fit, name: str, base: Path) -> dict[str, Any]:
    """What a fit will run (validates the training and validation blocks by expanding them)."""
    from aidm.experiments.fit import DriverObjective, FitError
    from aidm.experiments.spec import SpecError

    plan: dict[str, Any] = {
        "parameters": "; ".join(f"{p.param} in [{p.low:g}, {p.high:g}]{' (log)' if p.log else ''}" for p in fit.parameters),
        "loss": " + ".join(f"{t.weight:g} x {t.metric}" for t in fit.loss),
        "objective": fit.objective,
    }
    if fit.objective == "driver":
        from aidm.experiments.expand import expand

        obj = DriverObjective(fit, name, base, Path("."))
        try:
            probe = [("trial-0000", {p.param: p.value(0.5) for p in fit.parameters})]
            train = expand(obj.sweep_spec(fit.training, probe, fit.repetitions, False, "training"))
            plan["runs per evaluation (training)"] = len(train)
            plan["runs of the search"] = len(train) * fit.evaluations
            plan["published on training"] = len(train)
            if fit.validation:
                reps = fit.validation_repetitions or fit.repetitions
                val = expand(obj.sweep_spec(fit.validation, probe, reps, False, "validation"))
                plan["validation runs (best + published)"] = 2 * len(val)
        except SpecError as e:
            raise FitError(str(e)) from None
    return plan


def gsa_command(
    spec: str = typer.Argument(..., help="a spec with a [global_sensitivity] table (shipped: sensitivity-morris) or its TOML file"),
    jobs: Optional[int] = typer.Option(None, help="worker processes (default: the CPUs available; 0 = in this process)"),
    executor: str = typer.Option("local", help="local (processes on this machine) or dask"),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address (implies --executor dask)"),
    results: Optional[Path] = typer.Option(None, help="results folder (default: results/<spec name>)"),
    limit: Optional[int] = typer.Option(None, help="compute at most this many of the missing runs"),
    no_run: bool = typer.Option(False, "--no-run", help="analyse the runs already stored (e.g. computed by aidm run on a cluster)"),
    dry_run: bool = typer.Option(False, "--dry-run", help="print what the design expands to and stop"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help="section.field=value for every run (as for aidm run)"),
) -> None:
    """Global sensitivity analysis: a Morris or Sobol design and its indices (docs/sensitivity.md).

    Runs the spec's design as a resumable sweep, then computes the indices per parameter and
    metric with confidence intervals: global_sensitivity.json, .csv and .png in the results
    folder (aidm report shows them)."""
    from rich.console import Console
    from rich.table import Table

    from aidm.experiments import SpecError, load_spec
    from aidm.experiments.gsa import analyse, table_rows, write_outputs

    try:
        check_sweep_inputs(jobs, executor, scheduler, limit)
        overrides = dotted_overrides(set_)
        loaded = load_spec(spec, overrides)
        if loaded.spec.global_sensitivity is None:
            raise InputError("spec", f"{loaded.source} has no [global_sensitivity] table (run it with aidm run or aidm reproduce)")
    except InputError as e:
        raise fail(e)
    except SpecError as e:
        raise fail(InputError("", str(e)))
    t0 = time.perf_counter()
    if no_run:
        results = results if results is not None else Path("results") / loaded.name
        if not results.is_dir():
            raise fail(InputError("results", f"{results}: no such folder"))
    else:
        loaded, results, _ = run_spec(spec, jobs, executor, scheduler, results, limit, False, dry_run, set_)
        if dry_run:
            return
    result = analyse(loaded, results)
    paths = write_outputs(result, results)
    morris = result["method"] == "morris"
    table = Table(title=f"aidm gsa {loaded.name}: {result['method']}, {result['points']} points, {result['runs']} runs "
                        f"({result['runs_missing']} not stored) ({time.perf_counter() - t0:.0f} s)")
    cols = (("metric", "parameter", "μ*", "μ* 95 %", "σ", "σ 95 %", "μ") if morris else ("metric", "parameter", "S1", "±", "ST", "±"))
    for c in cols:
        table.add_column(c, overflow="fold")
    for r in table_rows(result):
        if morris:
            table.add_row(r["metric"], r["label"], f"{r['mu_star']:.3g}", f"[{r['mu_star_low']:.3g}, {r['mu_star_high']:.3g}]",
                          f"{r['sigma']:.3g}", f"[{r['sigma_low']:.3g}, {r['sigma_high']:.3g}]", f"{r['mu']:+.3g}")
        else:
            table.add_row(r["metric"], r["label"], f"{r['S1']:.3g}", f"{r['S1_conf']:.2g}", f"{r['ST']:.3g}", f"{r['ST_conf']:.2g}")
    wide_console().print(table)
    for metric, per in result["results"].items():
        if per.get("reason"):
            print_error(metric, f"not computable: {per['reason']}")
    Console().print("wrote " + ", ".join(str(p) for p in paths.values()))
