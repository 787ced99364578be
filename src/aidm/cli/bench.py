"""``aidm bench``: compile time and wall time per driver step, as JSON and a table. The
measurement is ``aidm.sim.benchmark.run_benchmark``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table

from aidm.cli.common import SET_HELP, ConfigError, InputError, config_input, fail, fmt, ms
from aidm.cli.scenarios import FRONT_TO_REAR, setup_scenario
from aidm.config import setup_front_to_rear
from aidm.io import json_safe, write_text_atomic


def bench_command(
    scenario: str = typer.Option("front-to-rear", help="scenario to time: front-to-rear (default), lateral-incursion, intersection, benign or another registered kind"),
    scenario_variant: Optional[str] = typer.Option(None, help="that scenario's variant (e.g. medium, rs; default: the kind's default)"),
    speed: Optional[float] = typer.Option(None, help="initial speed, m/s (front-to-rear: 15; the intersection's ego: 15.5; refused where the scenario has none)"),
    gap: Optional[float] = typer.Option(None, help="bumper-to-bumper time gap, s (front-to-rear only: 1.5)"),
    steps: int = typer.Option(30, min=1, help="steps per run"),
    seed: int = typer.Option(0, "--seed", "--repetition", min=0, help="repetition number (--seed and --repetition are one option)"),
    variant: Optional[str] = typer.Option(None, help="ablation variant (default: full)"),
    preset: Optional[str] = typer.Option(None, help="parameter preset (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML configuration file (as for simulate)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SET_HELP),
    out: Path = typer.Option(Path("benchmarks/results.json"), help="JSON file to write"),
    compile_cache: bool = typer.Option(False, help="use the persistent compilation cache (compile_s then measures a load from disk)"),
    profile: bool = typer.Option(False, "--profile", help="also time each stage of a step (belief update, prediction, preferences, CEM, epistemic)"),
) -> None:
    """Compile time and median wall time per driver step (extension and re-plan separately)."""
    from aidm.sim.benchmark import disable_persistent_cache, run_benchmark

    if not compile_cache:
        disable_persistent_cache()
    try:
        if scenario == FRONT_TO_REAR:
            sc, preset, variant, params, _ = setup_front_to_rear(15.0 if speed is None else speed, 1.5 if gap is None else gap,
                                                                 steps, preset, variant, config_input(config, set_))
        else:
            if gap is not None:
                raise InputError("gap", f"only front-to-rear has a time gap, not {scenario}")
            setup = setup_scenario(scenario, variant=scenario_variant, speed=speed, steps=steps, preset=preset, ablation=variant,
                                   config=config_input(config, set_))
            if speed is not None and "speed" not in setup.source.get("kwargs", {}):
                raise InputError("speed", f"{scenario} has no initial-speed option")
            sc, preset, variant, params = setup.scenario, setup.preset, setup.variant, setup.params
        if out.is_dir():
            raise InputError("out", f"{out} is a folder; give a file name")
    except (InputError, ConfigError) as e:
        raise fail(e)
    with Console(stderr=True).status(f"benchmark ({sc.name}): warm-up run and measured run, {steps} steps each"):
        result = run_benchmark(seed=seed, preset=preset, variant=variant, params=params, scenario=sc)
    write_text_atomic(out, json.dumps(json_safe(result), indent=2) + "\n")
    table = Table(title=f"aidm bench {sc.name} ({result['machine']['backend']}, {result['machine']['cpu_count']} CPUs)")
    table.add_column("measure")
    table.add_column("value")
    table.add_row("compile (warm-up minus measured run)", fmt(result["compile_s"], "s", 1))
    table.add_row("extension step", ms(result["extend"], warm=True))
    table.add_row("re-plan step", ms(result["replan"], warm=True))
    table.add_row("measured run", f"{result['run_wall_s']:.1f} s for {steps} steps")
    if profile:
        from aidm.agent.profiling import profile_step

        with Console(stderr=True).status("profiling the stages of one step"):
            stages = profile_step(params, sc)
        result["profile_s"] = stages
        write_text_atomic(out, json.dumps(json_safe(result), indent=2) + "\n")
        for name, value in stages.items():
            table.add_row(f"stage: {name}", f"{value * 1e3:.1f} ms")
    Console().print(table)
    Console().print(f"wrote {out}")
