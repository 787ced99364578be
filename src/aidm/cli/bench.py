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
from aidm.config import setup_front_to_rear
from aidm.io import json_safe, write_text_atomic


def bench_command(
    speed: float = typer.Option(15.0, help="initial speed, m/s"),
    gap: float = typer.Option(1.5, help="bumper-to-bumper time gap, s"),
    steps: int = typer.Option(30, min=1, help="steps per run"),
    seed: int = typer.Option(0, min=0, help="repetition number"),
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
        _, preset, variant, params, _ = setup_front_to_rear(speed, gap, steps, preset, variant, config_input(config, set_))
        if out.is_dir():
            raise InputError("out", f"{out} is a folder; give a file name")
    except (InputError, ConfigError) as e:
        raise fail(e)
    with Console(stderr=True).status(f"benchmark: warm-up run and measured run, {steps} steps each"):
        result = run_benchmark(speed, gap, steps, seed, preset, variant, params)
    write_text_atomic(out, json.dumps(json_safe(result), indent=2) + "\n")
    table = Table(title=f"aidm bench ({result['machine']['backend']}, {result['machine']['cpu_count']} CPUs)")
    table.add_column("measure")
    table.add_column("value")
    table.add_row("compile (warm-up minus measured run)", fmt(result["compile_s"], "s", 1))
    table.add_row("extension step", ms(result["extend"], warm=True))
    table.add_row("re-plan step", ms(result["replan"], warm=True))
    table.add_row("measured run", f"{result['run_wall_s']:.1f} s for {steps} steps")
    if profile:
        from aidm.agent.profiling import profile_step
        from aidm.world.scenario import front_to_rear

        with Console(stderr=True).status("profiling the stages of one step"):
            stages = profile_step(params, front_to_rear(speed, gap))
        result["profile_s"] = stages
        write_text_atomic(out, json.dumps(json_safe(result), indent=2) + "\n")
        for name, value in stages.items():
            table.add_row(f"stage: {name}", f"{value * 1e3:.1f} ms")
    Console().print(table)
    Console().print(f"wrote {out}")
