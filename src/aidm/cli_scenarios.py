"""The scenario commands of the ``aidm`` command line: helpers behind ``aidm.cli``.

``aidm simulate lateral-incursion | intersection | benign | FILE.toml`` and ``aidm animate``
are declared in ``aidm.cli`` (their options); the work is done here:

- ``ScenarioFileGroup``: the ``simulate`` group, which sends a first argument that is not one
  of its commands but names a scenario file (ends in ``.toml``, or is an existing file) to
  the hidden ``file`` command, so that ``aidm simulate my.toml`` works;
- ``setup_scenario``: validates every input of a scenario run before anything runs and builds
  the scenario (registry builder of ``aidm.world.scenarios_lib`` or a TOML file through
  ``aidm.world.loader``) and the driver configuration. For these commands ``--variant`` is the
  *scenario* variant (lateral incursion steep / medium / shallow, intersection rs / rns) and
  ``--ablation`` the driver variant (``full``, ``no-norms``, ..., or one defined in
  ``--config``); ``aidm simulate front-to-rear --variant`` keeps naming the driver variant;
- ``simulate_and_write``: one run, then the same three files as ``simulate front-to-rear``
  (Parquet trace, PNG figure, JSON record with the ``aidm.analysis.summaries.summarise``
  row, the scenario module's measurements, the resolved configuration, version and seed),
  staged in a temporary folder and renamed into place, and a summary table;
- ``animate_target``: ``aidm animate``: a trace Parquet file written with ``--particles``,
  or the scenario options (simulate, then animate), into an MP4 (imageio-ffmpeg) or a GIF.

Bad input raises ``aidm.cli.InputError`` (``field``, ``problem``), which the commands print as
the one line ``error: <field>: <problem>`` with exit code 2, before anything is written.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from typer.core import TyperGroup

if TYPE_CHECKING:
    from aidm.cli import ConfigInput

SCENARIO_COMMANDS = ("lateral-incursion", "intersection", "benign", "file")
"""The scenario commands of ``simulate`` besides ``front-to-rear`` (``file``: hidden)."""
SCENARIO_VARIANTS = {"lateral-incursion": ("steep", "medium", "shallow"), "intersection": ("rs", "rns")}
DEFAULT_SCENARIO_VARIANT = {"lateral-incursion": "medium", "intersection": "rs"}
DEFAULT_INTERSECTION_SPEED = 15.5
FILE_COMMAND = "file"
VIDEO_SUFFIXES = (".mp4", ".gif")


# ----------------------------------------------------------------------------- the simulate group


def looks_like_scenario_file(arg: str) -> bool:
    """True for an argument that names a scenario file: ends in ``.toml`` or is a file."""
    return arg.lower().endswith(".toml") or Path(arg).is_file()


class ScenarioFileGroup(TyperGroup):
    """``simulate`` group: ``aidm simulate PATH.toml [options]`` runs the hidden ``file``
    command with PATH as its argument; command names resolve as usual."""

    def resolve_command(self, ctx, args):
        if args and args[0] not in self.commands and looks_like_scenario_file(args[0]):
            cmd = self.get_command(ctx, FILE_COMMAND)
            if cmd is not None:
                return FILE_COMMAND, cmd, list(args)
        return super().resolve_command(ctx, args)


# ----------------------------------------------------------------------------- setup


@dataclass
class ScenarioSetup:
    """A validated scenario run: what ``simulate_and_write`` and ``animate_target`` need."""

    scenario: Any  # aidm.world.scenario.Scenario
    preset: str
    variant: str  # the driver (ablation) variant
    params: Any  # aidm.agent.params.DriverParams
    cfg: dict[str, Any]
    source: dict[str, Any] = field(default_factory=dict)  # how the scenario was built


def _err(field_: str, problem: str) -> Exception:
    from aidm.cli import InputError

    return InputError(field_, problem)


def check_steps(steps: int | None) -> None:
    from aidm.world.scenario import MAX_STEPS

    if steps is not None and (isinstance(steps, bool) or int(steps) != steps or steps < 1):
        raise _err("steps", f"must be an integer >= 1, got {steps}")
    if steps is not None and steps > MAX_STEPS:
        raise _err("steps", f"at most {MAX_STEPS} ({MAX_STEPS * 0.2:.0f} s of driving, 50x the paper's 12-s runs; "
                            f"a run that long takes hours), got {steps}")


def check_out_folder(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise _err("out", f"{out} exists and is not a folder")


def _one_line(message: str) -> str:
    """A (loader's) multi-line message as one line: ``head: problem; problem``."""
    lines = [line.strip() for line in str(message).splitlines() if line.strip()]
    if len(lines) > 1 and lines[0].endswith(":"):
        return lines[0] + " " + "; ".join(lines[1:])
    return "; ".join(lines)


def build_scenario(command: str, *, variant: str | None = None, speed: float | None = None, path: str | Path | None = None):
    """(scenario, source) of a scenario command; raises ``InputError`` naming the option."""
    from aidm.world import scenarios_lib as S

    if command in SCENARIO_VARIANTS:
        variant = variant if variant is not None else DEFAULT_SCENARIO_VARIANT[command]
        choices = SCENARIO_VARIANTS[command]
        if variant not in choices:
            raise _err("variant", f"unknown {command} variant {variant!r}; choose {', '.join(choices[:-1])} or {choices[-1]} "
                       "(the driver variant is --ablation)")
    if command == "lateral-incursion":
        return S.lateral_incursion(variant), {"builder": command, "kwargs": {"variant": variant}}
    if command == "intersection":
        speed = DEFAULT_INTERSECTION_SPEED if speed is None else speed
        if not (math.isfinite(speed) and speed > 0):
            raise _err("speed", f"must be a finite number > 0 m/s, got {speed}")
        return S.intersection(variant, float(speed)), {"builder": command, "kwargs": {"variant": variant, "speed": float(speed)}}
    if command == "benign":
        return S.benign(), {"builder": command, "kwargs": {}}
    if command == FILE_COMMAND:
        from aidm.world.loader import load_scenario, scenario_path

        if path is None:
            raise _err("scenario", "no scenario file given")
        try:
            file = scenario_path(path)
            return load_scenario(file), {"file": str(file)}
        except ValueError as e:
            raise _err("scenario", _one_line(str(e))) from None
    raise _err("scenario", f"unknown scenario {command!r}; choose one of front-to-rear, {', '.join(SCENARIO_COMMANDS[:-1])} or a .toml file")


def setup_scenario(command: str, *, variant: str | None = None, speed: float | None = None, path: str | Path | None = None,
                   steps: int | None = None, preset: str | None = None, ablation: str | None = None,
                   config: ConfigInput | Path | None = None, out: Path | None = None) -> ScenarioSetup:
    """Validate every input of a scenario run before anything runs (see module doc).

    ``steps`` (default: the scenario's own duration) shortens or lengthens the run. Raises
    ``InputError`` or ``ConfigError`` (one line naming the field)."""
    from aidm.agent.presets import ConfigError
    from aidm.cli import load_config, resolve_config

    cfg = load_config(config)
    check_steps(steps)
    if out is not None:
        check_out_folder(out)
    scenario, source = build_scenario(command, variant=variant, speed=speed, path=path)
    if steps is not None and steps != scenario.n_steps:
        scenario = scenario.model_copy(update={"n_steps": int(steps)})
    try:
        preset, ablation, params = resolve_config(preset, ablation, cfg, scenario)
    except ConfigError as e:  # the driver variant is --ablation in these commands
        if str(e).startswith("variant:"):
            raise _err("ablation", str(e)[len("variant:"):].strip()) from None
        raise
    ego_speed = scenario.ego.v
    if ego_speed > params.vehicle.v_max:
        field_ = "speed" if command == "intersection" else "scenario"
        raise _err(field_, f"ego speed {ego_speed:g} m/s exceeds vehicle.v_max = {params.vehicle.v_max:g} m/s")
    return ScenarioSetup(scenario, preset, ablation, params, cfg, source)


# ----------------------------------------------------------------------------- one run


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-.") or "scenario"


def run_stem(setup: ScenarioSetup, repetition: int) -> str:
    """``<scenario>[_v<speed>][_g<gap>]_<ablation>_r<repetition>``."""
    sc = setup.scenario
    cond = "".join(f"_{tag}{sc.condition[k]:g}" for k, tag in (("speed", "v"), ("gap", "g")) if k in sc.condition)
    return f"{_slug(sc.name)}{cond}_{_slug(setup.variant)}_r{repetition}"


def run_name(setup: ScenarioSetup, repetition: int, key: str) -> str:
    """File stem of a run's outputs: ``run_stem`` and the first 10 hex digits of its run key."""
    return f"{run_stem(setup, repetition)}_{key[:10]}"


def scenario_record(setup: ScenarioSetup) -> dict[str, Any]:
    sc = setup.scenario
    return {
        "name": sc.name, "condition": dict(sc.condition), "n_steps": sc.n_steps, "dt": sc.dt, "onset_time": sc.onset_time,
        "source": dict(setup.source), "definition": sc.model_dump(mode="json"),
    }


def details(trace, scenario) -> dict[str, Any]:
    """The scenario module's own measurements (lateral incursion / benign, intersection), or
    {} for other scenarios, plus the re-plan times and the first re-plan at or after onset."""
    from aidm.analysis import intersection, lateral_incursion
    from aidm.analysis.front_to_rear import replan_times
    from aidm.analysis.summaries import scenario_kind

    kind = scenario_kind(scenario)
    if kind in ("lateral-incursion", "benign"):
        out = dict(lateral_incursion.summary(trace))
    elif kind == "intersection":
        out = dict(intersection.summary(trace, onset=scenario.onset_time))
    else:
        out = {"onset_time": scenario.onset_time}
    times = replan_times(trace)
    onset = out.get("onset_time")
    out["replan_times"] = times
    out["first_replan_after_onset"] = next((t - onset for t in times if onset is not None and t >= onset - 1e-9), None)
    return out


def simulate(setup: ScenarioSetup, repetition: int, message: str | None = None):
    """(trace, run seed, wall time [s]) of one run; the trace's meta also holds the road and the
    evidence threshold, which ``aidm animate`` reads back from the Parquet file."""
    from rich.console import Console

    from aidm.seeding import run_seed
    from aidm.sim import run

    sc = setup.scenario
    seed_value = run_seed(sc.name, sc.condition, setup.variant, repetition)
    t0 = time.perf_counter()
    with Console(stderr=True).status(message or f"simulating {sc.name} ({sc.n_steps} steps; the first run compiles)"):
        trace = run(sc, setup.params, seed_value)
    wall = time.perf_counter() - t0
    trace.meta["road"] = sc.road.model_dump(mode="json")
    trace.meta["evidence_threshold"] = setup.params.accumulator.threshold
    trace.meta["log10_rate"] = setup.params.accumulator.log10_rate
    return trace, seed_value, wall


def _title(setup: ScenarioSetup, repetition: int, seed_value: int) -> str:
    sc = setup.scenario
    cond = ", ".join(f"{k} {v:g}" for k, v in sc.condition.items())
    return " · ".join(p for p in (sc.name, cond, f"{setup.preset}/{setup.variant}", f"repetition {repetition} (seed {seed_value})") if p)


def simulate_and_write(setup: ScenarioSetup, repetition: int, out: Path, particles: bool) -> dict[str, Any]:
    """Run, write <out>/<name>.parquet, .png, .json atomically, print the summary table;
    returns the JSON record."""
    import aidm
    from aidm.analysis.front_to_rear import step_timing
    from aidm.analysis.summaries import summarise
    from aidm.cli import config_record, json_safe, run_key
    from aidm.viz.figures import plot_run

    sc = setup.scenario
    trace, seed_value, wall = simulate(setup, repetition)
    config_rec = config_record(setup.preset, setup.variant, setup.params, setup.cfg["variants"])
    scenario_rec = scenario_record(setup)
    key = run_key({"config": config_rec, "scenario": scenario_rec, "seed": seed_value, "aidm_version": aidm.__version__})
    name = run_name(setup, repetition, key)
    row = summarise(trace, sc)
    extra = details(trace, sc)
    timing = step_timing(trace)
    record = {
        "aidm_version": aidm.__version__,
        "run_key": key,
        "scenario": scenario_rec,
        "repetition": repetition,
        "seed": seed_value,
        "config": config_rec,
        "summary": row,
        "details": extra,
        "timing": timing,
        "wall_time_s": wall,
        "files": {"trace": f"{name}.parquet", "figure": f"{name}.png"},
    }
    title = _title(setup, repetition, seed_value)
    write_outputs(out, name, {
        ".parquet": lambda p: trace.to_parquet(p, particles=particles),
        ".png": lambda p: plot_run(trace, p, road=sc.road, log10_rate=setup.params.accumulator.log10_rate,
                                   evidence_threshold=setup.params.accumulator.threshold, title=title),
        ".json": lambda p: p.write_text(json.dumps(json_safe(record), indent=2)),
    })
    print_summary(setup, repetition, seed_value, row, extra, timing, wall)
    from rich.console import Console

    for suffix in (".parquet", ".png", ".json"):
        Console().print(f"wrote {out / (name + suffix)}")
    return record


def write_outputs(out: Path, name: str, writers: Mapping[str, Any]) -> None:
    """Write ``out/<name><suffix>`` for each (suffix, writer(path)) into a staging folder
    inside ``out``, then rename each into place (nothing is left behind on failure)."""
    from aidm.cli import _default_file_mode

    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out, prefix=".tmp-"))
    try:
        for suffix, writer in writers.items():
            writer(staging / f"{name}{suffix}")
        mode = _default_file_mode()
        for suffix in writers:
            os.chmod(staging / f"{name}{suffix}", mode)
            os.replace(staging / f"{name}{suffix}", out / f"{name}{suffix}")
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _yes_no(flag: Any, when: Any) -> str:
    if not flag:
        return "no"
    return f"yes, at {when:.2f} s" if isinstance(when, (int, float)) else "yes"


def print_summary(setup: ScenarioSetup, repetition: int, seed_value: int, row: Mapping[str, Any], extra: Mapping[str, Any],
                  timing: Mapping[str, Any], wall: float) -> None:
    from rich.console import Console
    from rich.table import Table

    from aidm.cli import _fmt, _ms

    sc = setup.scenario
    cond = ", ".join(f"{k} = {v:g}" for k, v in sc.condition.items())
    table = Table(title=f"{sc.name}{'  ' + cond if cond else ''}, {setup.preset}/{setup.variant}, repetition {repetition}")
    table.add_column("measure")
    table.add_column("value")
    rows = [
        ("outcome", _fmt(row.get("outcome"))),
        ("conflict onset (RTs measured from it)", _fmt(extra.get("onset_time"), "s", 2)),
        ("brake response time (a < -1 m/s²)", _fmt(row.get("brake_rt"), "s", 2)),
        ("steer response time (|δ| > 0.0077 rad)", _fmt(row.get("steer_rt"), "s", 2)),
        ("re-plan times", _fmt(list(extra.get("replan_times") or []), "s")),
        ("first re-plan after onset", _fmt(extra.get("first_replan_after_onset"), "s", 1)),
        ("collision", _yes_no(row.get("collided"), extra.get("collision_time"))),
        ("road departure", _yes_no(row.get("departed"), extra.get("departure_time"))),
    ]
    if extra.get("min_speed") is not None:
        rows.append(("min ego speed", _fmt(extra["min_speed"], "m/s")))
    if extra.get("min_y") is not None and extra.get("max_y") is not None:
        # the benign control's lane-keeping check reads this (ego lane centre at y = 0)
        rows.append(("ego lateral position, min … max", f"{extra['min_y']:.2f} … {extra['max_y']:.2f} m"))
    rows += [
        ("wall time / step, extension", _ms(timing["extend"])),
        ("wall time / step, re-plan", _ms(timing["replan"])),
        ("total wall time (incl. compile)", _fmt(wall, "s", 1)),
        ("seed", f"{seed_value} (repetition {repetition})"),
    ]
    for r in rows:
        table.add_row(*r)
    Console().print(table)


# ----------------------------------------------------------------------------- animate


def resolve_video_path(out: Path | None, gif: bool, default_stem: Path) -> tuple[Path, str]:
    """(path, format) of the video; raises ``InputError`` for an unusable ``--out``."""
    if out is None:
        fmt = "gif" if gif else "mp4"
        return default_stem.with_name(default_stem.name + "." + fmt), fmt
    if out.is_dir():
        raise _err("out", f"{out} is a folder; give a file name ending in .mp4 or .gif")
    suffix = out.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise _err("out", f"must end in .mp4 or .gif, got {out.name!r}")
    if gif and suffix != ".gif":
        raise _err("out", f"--gif writes a GIF; give a file name ending in .gif, got {out.name!r}")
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
    import typer
    from rich.console import Console

    from aidm.agent.presets import ConfigError
    from aidm.cli import InputError, _fail

    try:
        if not (math.isfinite(fps) and fps > 0):
            raise _err("fps", f"must be a finite number > 0, got {fps}")
        if dpi is not None and not 20 <= dpi <= 600:
            raise _err("dpi", f"must be between 20 and 600, got {dpi}")
        if seed is not None and seed < 0:
            raise _err("seed", f"must be >= 0, got {seed}")
        if target.lower().endswith(".parquet"):
            given = {"--variant": variant, "--speed": speed, "--gap": gap, "--seed": seed, "--ablation": ablation,
                     "--preset": preset, "--config": config and config.path,
                     "--set": config and (config.sets or None), "--steps": steps}
            for option, value in given.items():
                if value is not None:
                    raise _err(option.lstrip("-"), "applies only when animate simulates the run; a trace file is animated as recorded")
            trace = _read_particle_trace(Path(target))
            path, fmt = resolve_video_path(out, gif, Path(target).with_suffix(""))
            setup = None
        else:
            setup, repetition = _animate_setup(target, variant, speed, gap, seed, ablation, preset, config, steps)
            path, fmt = resolve_video_path(out, gif, Path("results/animate") / run_stem(setup, repetition))
            trace = None
    except (InputError, ConfigError) as e:
        raise _fail(e)
    path, fmt, warning = _fallback(path, fmt)
    console = Console()
    if warning:
        typer.echo(warning, err=True)
    if trace is None:
        trace, seed_value, _ = simulate(setup, repetition, f"simulating {setup.scenario.name} ({setup.scenario.n_steps} steps; the first run compiles)")
        title = _title(setup, repetition, seed_value)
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
    from aidm.viz.animation import has_particles, load_trace

    if not path.is_file():
        raise _err("target", f"{path}: no such file")
    try:
        trace = load_trace(path)
    except ValueError as e:
        raise _err("target", _one_line(str(e))) from None
    if not has_particles(trace):
        raise _err("target", f"{path} holds no predicted particles; write it with aidm simulate ... --particles, "
                   "or give the scenario options (aidm animate lateral-incursion --variant medium ...)")
    if len(trace.t) == 0:
        raise _err("target", f"{path} holds no steps")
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
        from aidm.cli import setup_front_to_rear

        if variant is not None and ablation is not None and variant != ablation:
            raise _err("variant", "front-to-rear takes the driver variant as --variant or --ablation, not both")
        sc, preset_, variant_, params, cfg = setup_front_to_rear(15.0 if speed is None else speed, 1.5 if gap is None else gap,
                                                                  60 if steps is None else steps, preset, variant or ablation, config)
        return ScenarioSetup(sc, preset_, variant_, params, cfg, {"builder": "front-to-rear", "kwargs": dict(sc.condition)}), repetition
    if gap is not None:
        raise _err("gap", "applies only to front-to-rear")
    if target in ("lateral-incursion", "intersection", "benign"):
        command = target
    elif target == FILE_COMMAND:
        raise _err("target", "give the scenario file itself: aidm animate path/to/file.toml")
    elif looks_like_scenario_file(target) or _is_shipped(target):
        command = FILE_COMMAND  # a file, or a shipped scenario by name (aidm.world.loader)
    else:
        from aidm.world.loader import shipped_scenarios

        raise _err("target", f"unknown scenario or file {target!r}; give a trace .parquet file (simulate --particles), "
                   f"front-to-rear, lateral-incursion, intersection, benign, a scenario .toml file or a shipped scenario "
                   f"({', '.join(shipped_scenarios())})")
    if speed is not None and command != "intersection":
        raise _err("speed", f"applies only to intersection and front-to-rear, not {target}")
    if variant is not None and command not in SCENARIO_VARIANTS:
        raise _err("variant", f"{target} has no scenario variants (the driver variant is --ablation)")
    setup = setup_scenario(command, variant=variant, speed=speed, path=target if command == FILE_COMMAND else None,
                           steps=steps, preset=preset, ablation=ablation, config=config)
    return setup, repetition
