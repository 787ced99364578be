"""``aidm simulate``: one run of a scenario (front-to-rear, lateral-incursion, intersection,
benign, or a scenario TOML file), written as a Parquet trace, a PNG figure and a JSON record.

The ``simulate`` group is a ``ScenarioFileGroup``: a first argument that is not one of its
commands but names a scenario file (ends in ``.toml``, or is an existing file) goes to the
hidden ``file`` command, so that ``aidm simulate my.toml`` works. The work of the scenario
commands is in ``aidm.cli.scenarios``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table
from typer.core import TyperGroup

import aidm
from aidm.agent.presets import VARIANTS
from aidm.cli import scenarios
from aidm.cli.common import (
    ABLATION_HELP, PARTICLES_HELP, SEED_HELP, SET_HELP, STEPS_HELP, ConfigError, ConfigInput, InputError, config_input,
    fail, fmt, ms,
)
from aidm.config import config_record, setup_front_to_rear
from aidm.fingerprint import model_fingerprint
from aidm.io import default_file_mode, json_safe
from aidm.seeding import run_seed


class ScenarioFileGroup(TyperGroup):
    """``simulate`` group: ``aidm simulate PATH.toml [options]`` runs the hidden ``file``
    command with PATH as its argument; command names resolve as usual."""

    def resolve_command(self, ctx, args):
        if args and args[0] not in self.commands and scenarios.looks_like_scenario_file(args[0]):
            cmd = self.get_command(ctx, scenarios.FILE_COMMAND)
            if cmd is not None:
                return scenarios.FILE_COMMAND, cmd, list(args)
        return super().resolve_command(ctx, args)


simulate_app = typer.Typer(
    cls=ScenarioFileGroup,
    help="Simulate one run of a scenario: front-to-rear, lateral-incursion, intersection, benign, or a scenario TOML file (aidm simulate my.toml).",
    no_args_is_help=True,
)


@simulate_app.command("front-to-rear")
def simulate_front_to_rear(
    speed: float = typer.Option(15.0, help="initial speed v0 of both vehicles, m/s (> 0)"),
    gap: float = typer.Option(1.5, help="bumper-to-bumper time gap, s (> 0)"),
    seed: int = typer.Option(0, min=0, help="repetition number; the run's seed is derived from (scenario, condition, variant, repetition)"),
    variant: Optional[str] = typer.Option(None, help=f"ablation variant: {', '.join(VARIANTS)} or one defined in --config (default: full)"),
    preset: Optional[str] = typer.Option(None, help="parameter preset: published or documented (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML file with driver.<section> overrides and variants.<name> tables (see aidm config show)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SET_HELP),
    out: Path = typer.Option(Path("results/simulate"), help="output folder"),
    steps: int = typer.Option(60, min=1, help="number of 0.2 s steps to simulate (60 = the paper's 12 s)"),
    particles: bool = typer.Option(False, "--particles", help="also store the predicted OV particles and planned ego trajectory per step in the Parquet file"),
) -> None:
    """Lead vehicle braking at -6 m/s² (docs/scenarios.md); writes <out>/<name>.parquet, .png, .json."""
    from aidm.analysis.front_to_rear import step_timing, summary
    from aidm.sim import run
    from aidm.viz.figures import plot_run

    try:
        scenario, preset, variant, params, cfg = setup_front_to_rear(speed, gap, steps, preset, variant, config_input(config, set_))
        if out.exists() and not out.is_dir():
            raise InputError("out", f"{out} exists and is not a folder")
    except (InputError, ConfigError) as e:
        raise fail(e)

    run_seed_value = run_seed(scenario.name, scenario.condition, variant, seed)
    console = Console()
    t0 = time.perf_counter()
    with Console(stderr=True).status(f"simulating {scenario.name} v0={speed:g} m/s gap={gap:g} s ({steps} steps; the first run compiles)"):
        trace = run(scenario, params, run_seed_value)
    wall = time.perf_counter() - t0

    config_rec = config_record(preset, variant, params, cfg["variants"])
    scenario_rec = {"name": scenario.name, "condition": dict(scenario.condition), "n_steps": scenario.n_steps, "dt": scenario.dt, "onset_time": scenario.onset_time}
    key = scenarios.run_key({"config": config_rec, "scenario": scenario_rec, "seed": run_seed_value, "aidm_version": aidm.__version__,
                   "model_fingerprint": model_fingerprint()})
    name = f"{scenario.name}_v{speed:g}_g{gap:g}_{variant}_r{seed}_{key[:10]}"
    measures = summary(trace)
    timing = step_timing(trace)
    record = {
        "aidm_version": aidm.__version__,
        "model_fingerprint": model_fingerprint(),
        "run_key": key,
        "scenario": scenario_rec,
        "repetition": seed,
        "seed": run_seed_value,
        "config": config_rec,
        "summary": measures,
        "timing": timing,
        "wall_time_s": wall,
        "files": {"trace": f"{name}.parquet", "figure": f"{name}.png"},
    }

    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out, prefix=".tmp-"))
    try:
        trace.to_parquet(staging / f"{name}.parquet", particles=particles)
        title = f"{scenario.name} · v0 {speed:g} m/s, gap {gap:g} s · {preset}/{variant} · repetition {seed} (seed {run_seed_value})"
        plot_run(trace, staging / f"{name}.png", road=scenario.road, log10_rate=params.accumulator.log10_rate,
                 evidence_threshold=params.accumulator.threshold, title=title)
        (staging / f"{name}.json").write_text(json.dumps(json_safe(record), indent=2))
        mode = default_file_mode()  # Trace.to_parquet's temporary file is created 0600
        for suffix in (".parquet", ".png", ".json"):
            os.chmod(staging / f"{name}{suffix}", mode)
            os.replace(staging / f"{name}{suffix}", out / f"{name}{suffix}")
    finally:
        shutil.rmtree(staging, ignore_errors=True)

    table = Table(title=f"{scenario.name}  v0 = {speed:g} m/s, gap = {gap:g} s, {preset}/{variant}, repetition {seed}")
    table.add_column("measure")
    table.add_column("value")
    rows = [
        ("outcome", fmt(measures["outcome"])),
        ("lead onset", fmt(measures["lead_onset_time"], "s", 1)),
        ("perception delay (belief a_OV < -0.5)", fmt(measures["perception_delay"], "s", 1)),
        ("looming-threshold prediction of it", fmt(measures["detection_prediction"], "s", 1)),
        ("re-plan times", fmt(measures["replan_times"], "s")),
        ("first re-plan after onset", fmt(measures["first_replan_after_onset"], "s", 1)),
        ("brake onset after lead onset (a <= -1)", fmt(measures["brake_onset"], "s", 1)),
        ("min acceleration after onset", fmt(measures["min_acceleration"], "m/s²")),
        ("wall time / step, extension", ms(timing["extend"])),
        ("wall time / step, re-plan", ms(timing["replan"])),
        ("total wall time (incl. compile)", fmt(wall, "s", 1)),
        ("seed", f"{run_seed_value} (repetition {seed})"),
    ]
    for row in rows:
        table.add_row(*row)
    console.print(table)
    for suffix in (".parquet", ".png", ".json"):
        console.print(f"wrote {out / (name + suffix)}")


def _simulate_scenario(command: str, *, variant: str | None = None, speed: float | None = None, path: str | None = None,
                       seed: int, ablation: str | None, preset: str | None, config: ConfigInput | None, out: Path, steps: int | None,
                       particles: bool) -> None:
    try:
        setup = scenarios.setup_scenario(command, variant=variant, speed=speed, path=path, steps=steps, preset=preset,
                                         ablation=ablation, config=config, out=out)
    except (InputError, ConfigError) as e:
        raise fail(e)
    scenarios.simulate_and_write(setup, seed, out, particles)


@simulate_app.command("lateral-incursion")
def simulate_lateral_incursion(
    variant: str = typer.Option("medium", help="scenario variant: steep, medium or shallow (docs/scenarios.md)"),
    seed: int = typer.Option(0, min=0, help=SEED_HELP),
    ablation: Optional[str] = typer.Option(None, help=ABLATION_HELP),
    preset: Optional[str] = typer.Option(None, help="parameter preset: published or documented (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML file with driver.<section> overrides and variants.<name> tables (see aidm config show)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SET_HELP),
    out: Path = typer.Option(Path("results/simulate"), help="output folder"),
    steps: Optional[int] = typer.Option(None, help=STEPS_HELP + " (60)"),
    particles: bool = typer.Option(False, "--particles", help=PARTICLES_HELP),
) -> None:
    """Opposite-direction lateral incursion at 17.88 m/s; writes <out>/<name>.parquet, .png, .json."""
    _simulate_scenario("lateral-incursion", variant=variant, seed=seed, ablation=ablation, preset=preset, config=config_input(config, set_),
                       out=out, steps=steps, particles=particles)


@simulate_app.command("intersection")
def simulate_intersection(
    variant: str = typer.Option("rs", help="scenario variant: rs (waits at its stop line, then turns) or rns (turns without stopping)"),
    speed: float = typer.Option(15.5, help="ego initial speed, m/s (> 0; the paper: 14.66, 15.50, 16.33)"),
    seed: int = typer.Option(0, min=0, help=SEED_HELP),
    ablation: Optional[str] = typer.Option(None, help=ABLATION_HELP),
    preset: Optional[str] = typer.Option(None, help="parameter preset: published or documented (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML configuration file (as for front-to-rear)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SET_HELP),
    out: Path = typer.Option(Path("results/simulate"), help="output folder"),
    steps: Optional[int] = typer.Option(None, help=STEPS_HELP + " (50)"),
    particles: bool = typer.Option(False, "--particles", help=PARTICLES_HELP),
) -> None:
    """Intersection, right turn into the ego's path; writes <out>/<name>.parquet, .png, .json."""
    _simulate_scenario("intersection", variant=variant, speed=speed, seed=seed, ablation=ablation, preset=preset,
                       config=config_input(config, set_), out=out, steps=steps, particles=particles)


@simulate_app.command("benign")
def simulate_benign(
    seed: int = typer.Option(0, min=0, help=SEED_HELP),
    ablation: Optional[str] = typer.Option(None, help=ABLATION_HELP),
    preset: Optional[str] = typer.Option(None, help="parameter preset: published or documented (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML configuration file (as for front-to-rear)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SET_HELP),
    out: Path = typer.Option(Path("results/simulate"), help="output folder"),
    steps: Optional[int] = typer.Option(None, help=STEPS_HELP + " (60)"),
    particles: bool = typer.Option(False, "--particles", help=PARTICLES_HELP),
) -> None:
    """Benign control: the oncoming vehicle passes in its own lane; writes <out>/<name>.parquet, .png, .json."""
    _simulate_scenario("benign", seed=seed, ablation=ablation, preset=preset, config=config_input(config, set_), out=out, steps=steps,
                       particles=particles)


@simulate_app.command(scenarios.FILE_COMMAND, hidden=True)
def simulate_file(
    path: str = typer.Argument(..., help="scenario TOML file (docs/scenarios.md), or a shipped scenario name"),
    seed: int = typer.Option(0, min=0, help=SEED_HELP),
    ablation: Optional[str] = typer.Option(None, help=ABLATION_HELP),
    preset: Optional[str] = typer.Option(None, help="parameter preset: published or documented (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML configuration file (as for front-to-rear)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SET_HELP),
    out: Path = typer.Option(Path("results/simulate"), help="output folder"),
    steps: Optional[int] = typer.Option(None, help=STEPS_HELP),
    particles: bool = typer.Option(False, "--particles", help=PARTICLES_HELP),
) -> None:
    """A scenario TOML file: aidm simulate path/to/file.toml [options]; writes <out>/<name>.parquet, .png, .json."""
    _simulate_scenario(scenarios.FILE_COMMAND, path=path, seed=seed, ablation=ablation, preset=preset, config=config_input(config, set_),
                       out=out, steps=steps, particles=particles)
