"""``aidm animate``: a video of one run, from a trace Parquet file (``aidm simulate``'s, with
or without ``--particles``, or a sweep's) or from the scenario options (simulate, then
animate), as an MP4 (imageio-ffmpeg) or a GIF. A trace animates with what it holds: vehicles
and evidence always, the plan and the predicted particles where stored (a note in the video
and on stderr says what is missing).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Optional

import typer

from aidm.cli import scenarios
from aidm.cli.common import (
    ABLATION_HELP, SET_HELP, STEPS_HELP, ConfigError, ConfigInput, InputError, config_input, fail, one_line,
)
from aidm.cli.scenarios import FILE_COMMAND, SCENARIO_VARIANTS, ScenarioSetup, looks_like_scenario_file
from aidm.config import setup_front_to_rear

VIDEO_SUFFIXES = (".mp4", ".gif")


def animate_command(
    target: str = typer.Argument(..., help="a trace .parquet (aidm simulate's; with --particles it also shows the predicted particles), or a scenario to simulate first: front-to-rear, lateral-incursion, intersection, benign, a scenario .toml file"),
    variant: Optional[str] = typer.Option(None, help="scenario variant (lateral-incursion: steep/medium/shallow, intersection: rs/rns); for front-to-rear the driver variant, as in simulate front-to-rear"),
    speed: Optional[float] = typer.Option(None, help="intersection: ego speed (15.5); front-to-rear: v0 (15), m/s"),
    gap: Optional[float] = typer.Option(None, help="front-to-rear: time gap (1.5), s"),
    seed: Optional[int] = typer.Option(None, "--seed", "--repetition", help="repetition number (0), as for simulate (--seed and --repetition are one option)"),
    ablation: Optional[str] = typer.Option(None, help=ABLATION_HELP),
    preset: Optional[str] = typer.Option(None, help="parameter preset (published)"),
    config: Optional[Path] = typer.Option(None, help="TOML configuration file (as for simulate)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SET_HELP),
    steps: Optional[int] = typer.Option(None, help=STEPS_HELP),
    out: Optional[Path] = typer.Option(None, help="video file, .mp4 or .gif (default: beside the trace file, or results/animate/<run>.mp4)"),
    gif: bool = typer.Option(False, "--gif", help="write a GIF (Pillow) instead of an MP4"),
    fps: float = typer.Option(5.0, help="frames (= steps) per second; 5 plays a 0.2 s-step run in real time"),
    dpi: Optional[int] = typer.Option(None, help="pixels per inch of the 12.8 x 7.2 in frame (default: 100 MP4, 80 GIF)"),
) -> None:
    """A video of one run like the paper's supplementary movies: top-down view with the OV's predicted particles, the
    planned ego trajectory and the evidence bar, beside speed, acceleration and steering-angle panels. MP4 through
    imageio-ffmpeg; a GIF where ffmpeg is unavailable or with --gif."""
    animate_target(target, variant=variant, speed=speed, gap=gap, seed=seed, ablation=ablation, preset=preset,
                   config=config_input(config, set_), steps=steps, out=out, gif=gif, fps=fps, dpi=dpi)


def resolve_video_path(out: Path | None, gif: bool, default_stem: Path) -> tuple[Path, str]:
    """(path, format) of the video; raises ``InputError`` for an unusable ``--out``."""
    if out is None:
        fmt = "gif" if gif else "mp4"
        return default_stem.with_name(default_stem.name + "." + fmt), fmt
    if out.is_dir():
        raise InputError("out", f"{out} is a folder; give a file name ending in .mp4 or .gif")
    suffix = out.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise InputError("out", f"must end in .mp4 or .gif, got {out.name!r}")
    if gif and suffix != ".gif":
        raise InputError("out", f"--gif writes a GIF; give a file name ending in .gif, got {out.name!r}")
    return out, suffix[1:]


def _fallback(path: Path, fmt: str) -> tuple[Path, str, str | None]:
    """MP4 without ffmpeg: the GIF beside it, and the warning to print."""
    from aidm.viz.animation import ffmpeg_exe

    if fmt == "mp4" and ffmpeg_exe() is None:
        gif = path.with_suffix(".gif")
        return gif, "gif", f"warning: no ffmpeg binary (imageio-ffmpeg); writing a GIF instead: {gif}"
    return path, fmt, None


def animate_target(target: str, *, variant: str | None, speed: float | None, gap: float | None, seed: int | None,
                   ablation: str | None, preset: str | None, config: ConfigInput | None, steps: int | None, out: Path | None,
                   gif: bool, fps: float, dpi: int | None) -> Path:
    """``aidm animate``: validate, (simulate,) render and write the video; returns its path."""
    from rich.console import Console

    try:
        if not (math.isfinite(fps) and fps > 0):
            raise InputError("fps", f"must be a finite number > 0, got {fps}")
        if dpi is not None and not 20 <= dpi <= 600:
            raise InputError("dpi", f"must be between 20 and 600, got {dpi}")
        if seed is not None and seed < 0:
            raise InputError("seed", f"must be >= 0, got {seed}")
        if target.lower().endswith(".parquet"):
            given = {"--variant": variant, "--speed": speed, "--gap": gap, "--seed": seed, "--ablation": ablation,
                     "--preset": preset, "--config": config and config.path,
                     "--set": config and (config.sets or None), "--steps": steps}
            for option, value in given.items():
                if value is not None:
                    raise InputError(option.lstrip("-"), "applies only when animate simulates the run; a trace file is animated as recorded")
            trace = _read_particle_trace(Path(target))
            path, fmt = resolve_video_path(out, gif, Path(target).with_suffix(""))
            setup = None
        else:
            setup, repetition = _animate_setup(target, variant, speed, gap, seed, ablation, preset, config, steps)
            path, fmt = resolve_video_path(out, gif, Path("results/animate") / scenarios.run_stem(setup, repetition))
            trace = None
    except (InputError, ConfigError) as e:
        raise fail(e)
    path, fmt, warning = _fallback(path, fmt)
    console = Console()
    if warning:
        typer.echo(warning, err=True)
    if trace is None:
        trace, seed_value, _ = scenarios.simulate(setup, repetition, f"simulating {setup.scenario.name} ({setup.scenario.n_steps} steps; the first run compiles)")
        title = scenarios.title(setup, repetition, seed_value)
        from aidm.analysis.summaries import summarise

        row = summarise(trace, setup.scenario)
        console.print(f"{setup.scenario.name}: outcome {row['outcome']}, brake RT {_rt(row['brake_rt'])}, steer RT {_rt(row['steer_rt'])}")
    else:
        title = None
    from aidm.viz.animation import animate_run

    t0 = time.perf_counter()
    with Console(stderr=True).status(f"rendering {len(trace.t)} frames"):
        n = animate_run(trace, path, format=fmt, fps=fps, dpi=dpi, title=title,
                        evidence_threshold=setup.params.accumulator.threshold if setup is not None else None)
    console.print(f"wrote {path}  ({n} frames at {fps:g} fps, {fmt.upper()}, {time.perf_counter() - t0:.1f} s)")
    return path


def _rt(value: float | None) -> str:
    return "—" if value is None else f"{value:.2f} s"


def _read_particle_trace(path: Path):
    from aidm.viz.animation import has_particles, load_trace, missing_note

    if not path.is_file():
        raise InputError("target", f"{path}: no such file")
    try:
        trace = load_trace(path)
    except ValueError as e:
        raise InputError("target", one_line(str(e))) from None
    if len(trace.t) == 0:
        raise InputError("target", f"{path} holds no steps")
    if not has_particles(trace):  # animated all the same: vehicles, plan, evidence; the video says what is missing
        typer.echo(f"note: {missing_note(trace)}; the video shows the vehicles, the evidence and what else it holds", err=True)
    return trace


def _is_shipped(name: str) -> bool:
    from aidm.world.loader import scenario_path

    try:
        scenario_path(name)
    except ValueError:
        return False
    return True


def _animate_setup(target: str, variant, speed, gap, seed, ablation, preset, config, steps) -> tuple[ScenarioSetup, int]:
    """The run ``aidm animate`` simulates: the front-to-rear command's conventions for
    ``front-to-rear`` (``--variant`` or ``--ablation`` is the driver variant), the scenario
    commands' for the others."""
    repetition = 0 if seed is None else int(seed)
    if target == "front-to-rear":
        if variant is not None and ablation is not None and variant != ablation:
            raise InputError("variant", "front-to-rear takes the driver variant as --variant or --ablation, not both")
        sc, preset_, variant_, params, cfg = setup_front_to_rear(15.0 if speed is None else speed, 1.5 if gap is None else gap,
                                                                  60 if steps is None else steps, preset, variant or ablation, config)
        return ScenarioSetup(sc, preset_, variant_, params, cfg, {"builder": "front-to-rear", "kwargs": dict(sc.condition)}), repetition
    if gap is not None:
        raise InputError("gap", "applies only to front-to-rear")
    if target in ("lateral-incursion", "intersection", "benign"):
        command = target
    elif target == FILE_COMMAND:
        raise InputError("target", "give the scenario file itself: aidm animate path/to/file.toml")
    elif looks_like_scenario_file(target) or _is_shipped(target):
        command = FILE_COMMAND  # a file, or a shipped scenario by name (aidm.world.loader)
    else:
        from aidm.world.loader import shipped_scenarios

        raise InputError("target", f"unknown scenario or file {target!r}; give a trace .parquet file (simulate --particles), "
                         f"front-to-rear, lateral-incursion, intersection, benign, a scenario .toml file or a shipped scenario "
                         f"({', '.join(shipped_scenarios())})")
    if speed is not None and command != "intersection":
        raise InputError("speed", f"applies only to intersection and front-to-rear, not {target}")
    if variant is not None and command not in SCENARIO_VARIANTS:
        raise InputError("variant", f"{target} has no scenario variants (the driver variant is --ablation)")
    setup = scenarios.setup_scenario(command, variant=variant, speed=speed, path=target if command == FILE_COMMAND else None,
                                     steps=steps, preset=preset, ablation=ablation, config=config)
    return setup, repetition
