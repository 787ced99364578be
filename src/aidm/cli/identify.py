"""``aidm identify SPEC``: score candidate readings of the open model choices with the
pre-registered loss of docs/identification.md (issue 28); the work is done in
``aidm.experiments.identify``.

Runs every candidate's runs as a resumable sweep into one results folder (the same seeds for
every candidate), then prints the table (loss, its bootstrap SD, the difference to ``base``
and the SD of that paired difference, per-run-type figures) and writes
``identification.csv`` and ``identification.json`` there. Bad input prints one line
``error: <field>: <problem>`` and exits with code 2 before anything runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from aidm.cli.common import InputError, check_sweep_inputs, fail, print_error, wide_console


def _f(x, nd: int = 3) -> str:
    return "—" if x is None else f"{x:.{nd}f}"


def _validation_table(ispec, res, reference: str):
    """The validation stage's table: L_val, its SDs, and the per-target figures."""
    from rich.table import Table

    table = Table(title=f"aidm identify {ispec.name} (validation, {ispec.seeds} seeds; lateral incursion {2 * ispec.seeds}, "
                        f"benign {max(4, ispec.seeds // 4)}; {ispec.bootstrap} bootstrap replicates)")
    for col in ("candidate", "L_val", "SD", f"− {reference}", "paired SD", "re-plan equal", "TVD ≤ 0.25",
                "lateral full s/m/sh", "lateral x10 s/m/sh", "RS / RNS collision", "RS / RNS brake RT", "benign out",
                "I_Δ / I_a / W_lat / D_JS_int / W_int"):
        table.add_column(col, overflow="fold")
    for r in res:
        v, c = r.figures["validation"], r.figures["counts"]
        lat = lambda m: "/".join(_f(v[f"lateral.{m}.{i}"], 2) for i in ("steep", "medium", "shallow"))  # noqa: E731
        table.add_row(
            r.name, _f(r.loss["L_val"]), _f(r.sd["L_val"]), _f(r.diff.get("L_val")), _f(r.diff_sd.get("L_val")),
            f"{c['replan_equal']}/{c['conditions']}", f"{c['tvd_within']}/{c['conditions']}", lat("full"), lat("policies-x10"),
            f"{_f(v['intersection.rs.collision'], 2)} / {_f(v['intersection.rns.collision'], 2)}",
            f"{_f(v['intersection.rs.brake_rt'], 2)} / {_f(v['intersection.rns.brake_rt'], 2)}", _f(v["benign.left_band"], 2),
            " / ".join(_f(v[f"fig6.{k}"], 3) for k in ("I_rt", "I_decel", "W_lateral", "JSD_intersection", "W_intersection")))
    return table


def identify_command(
    spec: str = typer.Argument(..., help="an identification spec TOML file or a shipped one (stage1, train, validation)"),
    seeds: Optional[int] = typer.Option(None, help="repetitions per condition (default: the spec's); the same for every candidate"),
    only: Optional[list[str]] = typer.Option(None, "--only", help="score only these candidates (repeatable; base is always scored)"),
    jobs: Optional[int] = typer.Option(None, help="worker processes (default: the CPUs available; 0 = in this process)"),
    executor: str = typer.Option("local", help="local (processes on this machine) or dask"),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address (implies --executor dask)"),
    results: Optional[Path] = typer.Option(None, help="results folder (default: results/identify-<spec name>)"),
    no_run: bool = typer.Option(False, "--no-run", help="score the runs already stored, run nothing"),
    reference: str = typer.Option("base", help="the candidate the differences and paired SDs are taken against (default base; e.g. the greedy selection's current set)"),
    figure: Optional[list[str]] = typer.Option(None, "--figure", help="also draw the 25 m/s / 1.0 s lateral paths of these candidates beside the deposit's (<results>/lateral_25_1.png; repeatable)"),
) -> None:
    """Score candidate readings with the pre-registered identification loss (resumable)."""
    from aidm.experiments.identify import IdentifyError, identify, load_identify, write_outputs

    try:
        check_sweep_inputs(jobs, executor, scheduler, None)
        ispec = load_identify(spec)
        if seeds is not None:
            from aidm.experiments.identify import MAX_SEEDS, parse_identify

            if not 1 <= seeds <= MAX_SEEDS:
                raise InputError("seeds", f"must be in 1..{MAX_SEEDS}, got {seeds}")
            ispec = parse_identify({**ispec.model_dump(), "seeds": seeds}, where=spec)
        results = results if results is not None else Path("results") / f"identify-{ispec.name}"
        if results.exists() and not results.is_dir():
            raise InputError("results", f"{results} exists and is not a folder")
        names = [c.name for c in ispec.candidates]
        bad = [o for o in (only or []) + (figure or []) + ([reference] if reference != "base" else []) if o not in names]
        if bad:
            raise InputError("only", f"unknown candidate(s) {', '.join(bad)}; the spec has {', '.join(names)}")
    except InputError as e:
        raise fail(e)
    except IdentifyError as e:
        raise fail(InputError("", str(e)))
    from rich.table import Table

    from aidm.experiments.store import StoreLocked

    console = wide_console()
    try:
        res = identify(ispec, results, jobs=jobs, executor=executor, scheduler=scheduler, progress=True, only=only,
                       run=not no_run, on_candidate=lambda n: console.print(f"[bold]candidate {n}[/]"), reference=reference)
    except StoreLocked as e:
        raise fail(InputError("results", str(e)))
    except KeyboardInterrupt:
        print_error("interrupted", f"every finished run is stored in {results}; run the same command again to resume")
        raise typer.Exit(130)
    if ispec.stage == "validation":
        console.print(_validation_table(ispec, res, reference))
        paths = write_outputs(ispec, res, results)
        console.print("wrote " + ", ".join(str(p) for p in paths.values()))
        return
    key = "L_train" if ispec.stage == "train" else "S1"
    table = Table(title=f"aidm identify {ispec.name} ({ispec.stage}, {ispec.seeds} seeds, {ispec.bootstrap} bootstrap replicates)")
    for col in ("candidate", "n", key, "SD", f"− {reference}", "paired SD", "e22 pre/det/post", "e22 re-plan", "e4 pre/det/post",
                "e4 re-plan", "re-plans r0 (e22 | e4)"):
        table.add_column(col, overflow="fold")
    for r in res:
        e22, e4 = r.figures["e22"], r.figures["e4"]
        table.add_row(
            r.name, str(min(r.n.values()) if r.n else 0), _f(r.loss[key]), _f(r.sd[key]), _f(r.diff.get(key)), _f(r.diff_sd.get(key)),
            "/".join(_f(e22[q], 4) for q in ("pre", "to_replan", "after_replan")), _f(e22["replan_after_onset"], 1),
            "/".join(_f(e4[q], 4) for q in ("pre", "to_replan", "after_replan")), _f(e4["replan_after_onset"], 1),
            " ".join(f"{t:g}" for t in (e22["replan_times_rep0"] or [])) + " | " + " ".join(f"{t:g}" for t in (e4["replan_times_rep0"] or [])))
    console.print(table)
    paths = write_outputs(ispec, res, results)
    if figure:
        from aidm.experiments.identify import lateral_path_figure

        paths["figure"] = lateral_path_figure(ispec, results, figure, results / "lateral_25_1.png")
    console.print("wrote " + ", ".join(str(p) for p in paths.values()))
