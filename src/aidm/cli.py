"""The ``aidm`` command line: a thin typed layer over the Python API.

Commands:
  aidm simulate front-to-rear   one run: summary table, trace (Parquet), figure (PNG), record (JSON)
  aidm simulate lateral-incursion | intersection | benign | FILE.toml
                                the other scenarios, same outputs (aidm.cli_scenarios)
  aidm animate TRACE.parquet | SCENARIO ...   a video of a run (MP4, or GIF)
  aidm bench                    compile time and wall time per driver step (JSON)
  aidm config show              the resolved configuration, as a file ``--config`` accepts
  aidm run SPEC                 an experiment spec over local processes or Dask (resumable)
  aidm query "SQL"              DuckDB over a results folder (views summaries, runs)
  aidm report                   the HTML report of a results folder (aidm.viz.report)
  aidm reproduce --profile P    run the quick, paper or sensitivity spec, then the report
  aidm gsa SPEC                 a global sensitivity design (Morris/Sobol) and its indices (aidm.cli_fit)
  aidm fit SPEC                 calibrate parameters to the human data (aidm.cli_fit)

Configuration files (TOML; ``.json`` with the same structure also works, and so does the JSON
record a run writes)::

    preset = "published"          # optional; --preset wins
    variant = "full"              # optional; --variant wins
    [driver.belief]               # overrides of any parameter section of DriverParams
    n_particles = 8
    [variants.fast.planner]       # user-defined variants: named overrides, like the built-ins
    n_policies = 10

Every input is validated before anything runs; bad input prints one line
``error: <field>: <problem>`` on stderr and exits with code 2, writing nothing. Outputs are
written only at the end, each atomically.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import re
import shutil
import sys
import tempfile
import time
import tomllib
import uuid
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np
import typer
from rich.console import Console
from rich.table import Table
from typer.core import TyperGroup
from typer.exceptions import TyperException

import aidm
from aidm import cli_scenarios
from aidm._model import json_safe
from aidm.agent.params import DriverParams
from aidm.agent.presets import VARIANTS, ConfigError, resolve
from aidm.seeding import run_seed
from aidm.world.scenario import Scenario, front_to_rear

CONFIG_KEYS = ("preset", "variant", "driver", "variants")
DEFAULT_PRESET = "published"
DEFAULT_VARIANT = "full"
SCENARIOS = ("front-to-rear", "none")
EXIT_BAD_INPUT = 2
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")  # TOML bare keys; also the allowed variant names


class InputError(Exception):
    """Bad user input: ``field`` names what is wrong, ``problem`` says why."""

    def __init__(self, field: str, problem: str):
        super().__init__(f"{field}: {problem}")
        self.field, self.problem = field, problem


@dataclass(frozen=True)
class ConfigInput:
    """Where a command's driver configuration comes from: the ``--config`` file (or None) and
    the ``--set section.field=value`` items, applied after the file in the order given."""

    path: Path | None = None
    sets: tuple[str, ...] = ()


def parse_set(item: str) -> tuple[tuple[str, ...], Any]:
    """One ``--set`` item -> (parameter path, value).

    The path is dotted into the driver parameters (``prediction.norm_projection``; a leading
    ``driver.`` as in ``aidm config show`` is accepted). The value is read as a TOML value
    (``75`` int, ``0.002`` float, ``true`` bool, ``inf``, ``"text"``); anything TOML cannot
    read is taken as a string, so ``held-steering-angle`` needs no quotes. Types and ranges
    are then checked by the parameter models like any file value.

    >>> parse_set("prediction.norm_projection=held-steering-angle")
    (('prediction', 'norm_projection'), 'held-steering-angle')
    >>> parse_set("driver.planner.pedals.enabled=false")
    (('planner', 'pedals', 'enabled'), False)
    """
    example = "e.g. --set prediction.norm_projection=held-steering-angle"
    if "=" not in item:
        raise InputError("set", f"{item!r}: expected section.field=value, {example}")
    path_text, text = (part.strip() for part in item.split("=", 1))
    keys = tuple(path_text.split("."))
    if keys[0] == "driver":
        keys = keys[1:]
    if len(keys) < 2 or not all(_BARE_KEY.match(k) for k in keys):
        raise InputError("set", f"{path_text!r}: expected a dotted parameter path section.field (see aidm config show), {example}")
    if not text:
        raise InputError(f"set {path_text}", "no value after '='")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    return keys, value


def apply_sets(driver: dict[str, Any], sets: tuple[str, ...]) -> dict[str, Any]:
    """A copy of the file's ``driver`` table with the ``--set`` items merged in."""
    merged = json.loads(json.dumps(driver))  # a deep copy of plain TOML data
    for item in sets:
        keys, value = parse_set(item)
        table = merged
        for depth, key in enumerate(keys[:-1]):
            table = table.setdefault(key, {})
            if not isinstance(table, dict):
                raise InputError(f"set {'.'.join(keys)}", f"{'.'.join(keys[:depth + 1])} is a value, not a section")
        table[keys[-1]] = value
    return merged


class _OneLineErrors(TyperGroup):
    """Top-level group that reports command-line parse errors (wrong option types, unknown
    options) as one ``error: <field>: <problem>`` line with exit code 2 instead of a usage
    panel; help and the no-argument help page are shown as usual."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except typer.Abort:
            typer.echo("Aborted!", err=True)
            sys.exit(1)
        except TyperException as e:
            if type(e).__name__ == "NoArgsIsHelpError":
                e.show()
                sys.exit(getattr(e, "exit_code", EXIT_BAD_INPUT))
            param = getattr(e, "param", None)
            field = getattr(param, "name", None) or getattr(e, "option_name", None) or "usage"
            _print_error(str(field), getattr(e, "message", str(e)))
            sys.exit(getattr(e, "exit_code", EXIT_BAD_INPUT))
        sys.exit(rv if isinstance(rv, int) else 0)


app = typer.Typer(
    cls=_OneLineErrors,
    help="Active-inference driver model (Schumann et al., Nat. Commun. 2026): simulate, benchmark, configure, run experiments, query results, report.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
simulate_app = typer.Typer(
    cls=cli_scenarios.ScenarioFileGroup,
    help="Simulate one run of a scenario: front-to-rear, lateral-incursion, intersection, benign, or a scenario TOML file (aidm simulate my.toml).",
    no_args_is_help=True,
)
config_app = typer.Typer(help="Inspect configurations.", no_args_is_help=True)
app.add_typer(simulate_app, name="simulate")
app.add_typer(config_app, name="config")


# ----------------------------------------------------------------------------- helpers


def _print_error(field: str, problem: str) -> None:
    line = f"error: {field}: {problem}" if field else f"error: {problem}"
    typer.echo(" ".join(line.split()), err=True)


def _fail(err: Exception) -> typer.Exit:
    if isinstance(err, InputError):
        _print_error(err.field, err.problem)
    else:  # ConfigError messages already read "field: problem"
        _print_error("", str(err))
    return typer.Exit(EXIT_BAD_INPUT)


def load_config(source: ConfigInput | Path | None) -> dict[str, Any]:
    """Read and check the structure of a configuration file and merge the ``--set`` items into
    its ``driver`` table (values are checked by ``resolve``). Returns ``{"preset", "variant",
    "driver", "variants"}`` (missing -> None/{})."""
    if not isinstance(source, ConfigInput):
        source = ConfigInput(source)
    cfg = _load_config_file(source.path)
    if source.sets:
        cfg["driver"] = apply_sets(cfg["driver"], source.sets)
    return cfg


def _load_config_file(path: Path | None) -> dict[str, Any]:
    cfg: dict[str, Any] = {"preset": None, "variant": None, "driver": {}, "variants": {}}
    if path is None:
        return cfg
    path = Path(path)
    if not path.is_file():
        raise InputError("config", f"{path}: no such file")
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(path.read_text())
            if isinstance(data, dict) and "config" in data and "summary" in data:
                data = data["config"]  # the record of a previous run
        else:
            data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError("config", f"{path}: malformed TOML: {e}") from None
    except json.JSONDecodeError as e:
        raise InputError("config", f"{path}: malformed JSON: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("config", f"{path}: cannot read: {e}") from None
    if not isinstance(data, dict):
        raise InputError("config", f"{path}: top level must be a table")
    for key, value in data.items():
        if key not in CONFIG_KEYS:
            raise InputError(f"config.{key}", f"unknown key; allowed: {', '.join(CONFIG_KEYS)}")
        if key in ("preset", "variant"):
            if not isinstance(value, str):
                raise InputError(key, f"must be a string, got {value!r}")
        elif not isinstance(value, dict):
            raise InputError(key, f"must be a table, got {value!r}")
        cfg[key] = value
    for name, body in cfg["variants"].items():
        if not _BARE_KEY.match(name):
            raise InputError(f"variants.{name}", "a variant name may use only letters, digits, '-' and '_'")
        if name in VARIANTS:
            raise InputError(f"variants.{name}", "is a built-in variant; choose another name")
        if not isinstance(body, dict):
            raise InputError(f"variants.{name}", f"must be a table of parameter sections, got {body!r}")
    return cfg


def resolve_config(
    preset: str | None, variant: str | None, cfg: Mapping[str, Any], scenario: Scenario | None
) -> tuple[str, str, DriverParams]:
    """(preset, variant, validated params): options win over the file, the file over defaults.
    Every user-defined variant is validated, not only the selected one."""
    preset = preset or cfg.get("preset") or DEFAULT_PRESET
    variant = variant or cfg.get("variant") or DEFAULT_VARIANT
    scenario_overrides = scenario.driver_overrides if scenario is not None else None
    custom = cfg.get("variants") or {}
    for name in custom:
        try:
            resolve(preset, name, None, scenario_overrides, custom)
        except ConfigError as e:
            if str(e).startswith("preset:"):
                raise
            raise ConfigError(f"variants.{name}.{e}") from None
    params = resolve(preset, variant, cfg.get("driver") or {}, scenario_overrides, custom)
    return preset, variant, params


def _scenario(name: str, speed: float, gap: float, steps: int) -> Scenario | None:
    if name == "none":
        return None
    if name != "front-to-rear":
        raise InputError("scenario", f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    for field, value, unit in (("speed", speed, "m/s"), ("gap", gap, "s")):
        if not (math.isfinite(value) and value > 0):
            raise InputError(field, f"must be a finite number > 0 {unit}, got {value}")
    cli_scenarios.check_steps(steps)
    try:
        return front_to_rear(speed, gap, n_steps=steps)
    except ValueError as e:
        raise InputError("scenario", str(e)) from None


def setup_front_to_rear(
    speed: float, gap: float, steps: int, preset: str | None, variant: str | None, config: ConfigInput | Path | None
) -> tuple[Scenario, str, str, DriverParams, dict[str, Any]]:
    """Validate every input of a front-to-rear run before anything runs.

    Returns (scenario, preset, variant, params, config file contents); raises ``InputError``
    or ``ConfigError`` (one line naming the field)."""
    cfg = load_config(config)
    if isinstance(steps, bool) or int(steps) != steps or steps < 1:
        raise InputError("steps", f"must be an integer >= 1, got {steps}")
    scenario = _scenario("front-to-rear", speed, gap, int(steps))
    preset, variant, params = resolve_config(preset, variant, cfg, scenario)
    if speed > params.vehicle.v_max:
        raise InputError("speed", f"must be <= vehicle.v_max = {params.vehicle.v_max:g} m/s, got {speed}")
    return scenario, preset, variant, params, cfg


def config_record(preset: str, variant: str, params: DriverParams, custom_variants: Mapping[str, Any]) -> dict[str, Any]:
    """The configuration in the structure ``--config`` reads (``driver`` = every parameter)."""
    rec: dict[str, Any] = {"preset": preset, "variant": variant, "driver": params.model_dump()}
    if custom_variants:
        rec["variants"] = dict(custom_variants)
    return rec


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def to_toml(data: Mapping[str, Any]) -> str:
    """TOML text of nested dicts of scalars (scalars first, then one table per sub-dict)."""
    lines: list[str] = []

    def emit(table: Mapping[str, Any], prefix: tuple[str, ...]) -> None:
        scalars = {k: v for k, v in table.items() if not isinstance(v, Mapping)}
        subtables = {k: v for k, v in table.items() if isinstance(v, Mapping)}
        if prefix and (scalars or not subtables):
            lines.append("")
            lines.append("[" + ".".join(_toml_key(p) for p in prefix) + "]")
        lines.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in scalars.items())
        for k, v in subtables.items():
            emit(v, prefix + (k,))

    emit(data, ())
    return "\n".join(lines).lstrip("\n") + "\n"


def _default_file_mode() -> int:
    """rw for whoever the umask allows (what ``open`` would give a new file)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_text_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".tmp-{uuid.uuid4().hex}{path.suffix}"
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def run_key(record: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of the canonical JSON of the resolved configuration, scenario, seed and
    package version."""
    return hashlib.sha256(json.dumps(json_safe(record), sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _fmt(value: Any, unit: str = "", digits: int = 2) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.{digits}f}{(' ' + unit) if unit else ''}"
    if isinstance(value, list):
        return ", ".join(f"{v:.1f}" for v in value) + f" {unit}" if value else "none"
    return str(value)


def _ms(stats: Mapping[str, Any], warm: bool = False) -> str:
    """Steady-state median: of every call after a warm-up run (``warm``), else of the calls
    after the first, which may include compiling."""
    if not stats["count"]:
        return "— (no such steps)"
    if warm:
        return f"{1e3 * stats['median_s']:.1f} ms median, {stats['count']} steps"
    first = f"first {stats['first_s']:.2f} s"
    if stats.get("median_after_first_s") is None:
        return f"{stats['count']} step: {first} (may include compiling)"
    return f"{1e3 * stats['median_after_first_s']:.1f} ms median of later steps; {stats['count']} steps, {first}"


_SET_HELP = ("override one driver parameter, section.field=value (repeatable; applied after --config), "
             "e.g. --set prediction.norm_projection=held-steering-angle; names as in aidm config show")


_SPEC_SET_HELP = ("override one driver parameter in every run, section.field=value (repeatable; over the spec's own "
                  "overrides); the spec is then named <name>+<hash>, and so is its default results folder")


def _config_input(config: Path | None, sets: list[str] | None) -> ConfigInput | None:
    """The ``--config`` file and ``--set`` items of a command, or None when neither is given."""
    if config is None and not sets:
        return None
    return ConfigInput(config, tuple(sets or ()))


# ----------------------------------------------------------------------------- simulate


@simulate_app.command("front-to-rear")
def simulate_front_to_rear(
    speed: float = typer.Option(15.0, help="initial speed v0 of both vehicles, m/s (> 0)"),
    gap: float = typer.Option(1.5, help="bumper-to-bumper time gap, s (> 0)"),
    seed: int = typer.Option(0, min=0, help="repetition number; the run's seed is derived from (scenario, condition, variant, repetition)"),
    variant: Optional[str] = typer.Option(None, help=f"ablation variant: {', '.join(VARIANTS)} or one defined in --config (default: full)"),
    preset: Optional[str] = typer.Option(None, help="parameter preset: published or documented (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML file with driver.<section> overrides and variants.<name> tables (see aidm config show)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=_SET_HELP),
    out: Path = typer.Option(Path("results/simulate"), help="output folder"),
    steps: int = typer.Option(60, min=1, help="number of 0.2 s steps to simulate (60 = the paper's 12 s)"),
    particles: bool = typer.Option(False, "--particles", help="also store the predicted OV particles and planned ego trajectory per step in the Parquet file"),
) -> None:
    """Lead vehicle braking at -6 m/s² (docs/scenarios.md); writes <out>/<name>.parquet, .png, .json."""
    from aidm.analysis.front_to_rear import step_timing, summary
    from aidm.sim import run
    from aidm.viz.figures import plot_run

    try:
        scenario, preset, variant, params, cfg = setup_front_to_rear(speed, gap, steps, preset, variant, _config_input(config, set_))
        if out.exists() and not out.is_dir():
            raise InputError("out", f"{out} exists and is not a folder")
    except (InputError, ConfigError) as e:
        raise _fail(e)

    run_seed_value = run_seed(scenario.name, scenario.condition, variant, seed)
    console = Console()
    t0 = time.perf_counter()
    with Console(stderr=True).status(f"simulating {scenario.name} v0={speed:g} m/s gap={gap:g} s ({steps} steps; the first run compiles)"):
        trace = run(scenario, params, run_seed_value)
    wall = time.perf_counter() - t0

    config_rec = config_record(preset, variant, params, cfg["variants"])
    scenario_rec = {"name": scenario.name, "condition": dict(scenario.condition), "n_steps": scenario.n_steps, "dt": scenario.dt, "onset_time": scenario.onset_time}
    key = run_key({"config": config_rec, "scenario": scenario_rec, "seed": run_seed_value, "aidm_version": aidm.__version__})
    name = f"{scenario.name}_v{speed:g}_g{gap:g}_{variant}_r{seed}_{key[:10]}"
    measures = summary(trace)
    timing = step_timing(trace)
    record = {
        "aidm_version": aidm.__version__,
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
        mode = _default_file_mode()  # Trace.to_parquet's temporary file is created 0600
        for suffix in (".parquet", ".png", ".json"):
            os.chmod(staging / f"{name}{suffix}", mode)
            os.replace(staging / f"{name}{suffix}", out / f"{name}{suffix}")
    finally:
        shutil.rmtree(staging, ignore_errors=True)

    table = Table(title=f"{scenario.name}  v0 = {speed:g} m/s, gap = {gap:g} s, {preset}/{variant}, repetition {seed}")
    table.add_column("measure")
    table.add_column("value")
    rows = [
        ("outcome", _fmt(measures["outcome"])),
        ("lead onset", _fmt(measures["lead_onset_time"], "s", 1)),
        ("perception delay (belief a_OV < -0.5)", _fmt(measures["perception_delay"], "s", 1)),
        ("looming-threshold prediction of it", _fmt(measures["detection_prediction"], "s", 1)),
        ("re-plan times", _fmt(measures["replan_times"], "s")),
        ("first re-plan after onset", _fmt(measures["first_replan_after_onset"], "s", 1)),
        ("brake onset after lead onset (a <= -1)", _fmt(measures["brake_onset"], "s", 1)),
        ("min acceleration after onset", _fmt(measures["min_acceleration"], "m/s²")),
        ("wall time / step, extension", _ms(timing["extend"])),
        ("wall time / step, re-plan", _ms(timing["replan"])),
        ("total wall time (incl. compile)", _fmt(wall, "s", 1)),
        ("seed", f"{run_seed_value} (repetition {seed})"),
    ]
    for row in rows:
        table.add_row(*row)
    console.print(table)
    for suffix in (".parquet", ".png", ".json"):
        console.print(f"wrote {out / (name + suffix)}")


_ABLATION_HELP = f"driver ablation variant: {', '.join(VARIANTS)} or one defined in --config (default: full)"
_SEED_HELP = "repetition number; the run's seed is derived from (scenario, condition, ablation variant, repetition)"
_STEPS_HELP = "number of 0.2 s steps to simulate (default: the scenario's duration)"
_PARTICLES_HELP = "also store the predicted OV particles and planned ego trajectory per step in the Parquet file (aidm animate reads them)"


def _simulate_scenario(command: str, *, variant: str | None = None, speed: float | None = None, path: str | None = None,
                       seed: int, ablation: str | None, preset: str | None, config: ConfigInput | None, out: Path, steps: int | None,
                       particles: bool) -> None:
    try:
        setup = cli_scenarios.setup_scenario(command, variant=variant, speed=speed, path=path, steps=steps, preset=preset,
                                             ablation=ablation, config=config, out=out)
    except (InputError, ConfigError) as e:
        raise _fail(e)
    cli_scenarios.simulate_and_write(setup, seed, out, particles)


@simulate_app.command("lateral-incursion")
def simulate_lateral_incursion(
    variant: str = typer.Option("medium", help="scenario variant: steep, medium or shallow (docs/scenarios.md)"),
    seed: int = typer.Option(0, min=0, help=_SEED_HELP),
    ablation: Optional[str] = typer.Option(None, help=_ABLATION_HELP),
    preset: Optional[str] = typer.Option(None, help="parameter preset: published or documented (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML file with driver.<section> overrides and variants.<name> tables (see aidm config show)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=_SET_HELP),
    out: Path = typer.Option(Path("results/simulate"), help="output folder"),
    steps: Optional[int] = typer.Option(None, help=_STEPS_HELP + " (60)"),
    particles: bool = typer.Option(False, "--particles", help=_PARTICLES_HELP),
) -> None:
    """Opposite-direction lateral incursion at 17.88 m/s; writes <out>/<name>.parquet, .png, .json."""
    _simulate_scenario("lateral-incursion", variant=variant, seed=seed, ablation=ablation, preset=preset, config=_config_input(config, set_),
                       out=out, steps=steps, particles=particles)


@simulate_app.command("intersection")
def simulate_intersection(
    variant: str = typer.Option("rs", help="scenario variant: rs (waits at its stop line, then turns) or rns (turns without stopping)"),
    speed: float = typer.Option(15.5, help="ego initial speed, m/s (> 0; the paper: 14.66, 15.50, 16.33)"),
    seed: int = typer.Option(0, min=0, help=_SEED_HELP),
    ablation: Optional[str] = typer.Option(None, help=_ABLATION_HELP),
    preset: Optional[str] = typer.Option(None, help="parameter preset: published or documented (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML configuration file (as for front-to-rear)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=_SET_HELP),
    out: Path = typer.Option(Path("results/simulate"), help="output folder"),
    steps: Optional[int] = typer.Option(None, help=_STEPS_HELP + " (50)"),
    particles: bool = typer.Option(False, "--particles", help=_PARTICLES_HELP),
) -> None:
    """Intersection, right turn into the ego's path; writes <out>/<name>.parquet, .png, .json."""
    _simulate_scenario("intersection", variant=variant, speed=speed, seed=seed, ablation=ablation, preset=preset,
                       config=_config_input(config, set_), out=out, steps=steps, particles=particles)


@simulate_app.command("benign")
def simulate_benign(
    seed: int = typer.Option(0, min=0, help=_SEED_HELP),
    ablation: Optional[str] = typer.Option(None, help=_ABLATION_HELP),
    preset: Optional[str] = typer.Option(None, help="parameter preset: published or documented (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML configuration file (as for front-to-rear)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=_SET_HELP),
    out: Path = typer.Option(Path("results/simulate"), help="output folder"),
    steps: Optional[int] = typer.Option(None, help=_STEPS_HELP + " (60)"),
    particles: bool = typer.Option(False, "--particles", help=_PARTICLES_HELP),
) -> None:
    """Benign control: the oncoming vehicle passes in its own lane; writes <out>/<name>.parquet, .png, .json."""
    _simulate_scenario("benign", seed=seed, ablation=ablation, preset=preset, config=_config_input(config, set_), out=out, steps=steps,
                       particles=particles)


@simulate_app.command(cli_scenarios.FILE_COMMAND, hidden=True)
def simulate_file(
    path: str = typer.Argument(..., help="scenario TOML file (docs/scenarios.md), or a shipped scenario name"),
    seed: int = typer.Option(0, min=0, help=_SEED_HELP),
    ablation: Optional[str] = typer.Option(None, help=_ABLATION_HELP),
    preset: Optional[str] = typer.Option(None, help="parameter preset: published or documented (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML configuration file (as for front-to-rear)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=_SET_HELP),
    out: Path = typer.Option(Path("results/simulate"), help="output folder"),
    steps: Optional[int] = typer.Option(None, help=_STEPS_HELP),
    particles: bool = typer.Option(False, "--particles", help=_PARTICLES_HELP),
) -> None:
    """A scenario TOML file: aidm simulate path/to/file.toml [options]; writes <out>/<name>.parquet, .png, .json."""
    _simulate_scenario(cli_scenarios.FILE_COMMAND, path=path, seed=seed, ablation=ablation, preset=preset, config=_config_input(config, set_),
                       out=out, steps=steps, particles=particles)


# ----------------------------------------------------------------------------- animate


@app.command("animate")
def animate_command(
    target: str = typer.Argument(..., help="a trace .parquet written with --particles, or a scenario to simulate first: front-to-rear, lateral-incursion, intersection, benign, a scenario .toml file"),
    variant: Optional[str] = typer.Option(None, help="scenario variant (lateral-incursion: steep/medium/shallow, intersection: rs/rns); for front-to-rear the driver variant, as in simulate front-to-rear"),
    speed: Optional[float] = typer.Option(None, help="intersection: ego speed (15.5); front-to-rear: v0 (15), m/s"),
    gap: Optional[float] = typer.Option(None, help="front-to-rear: time gap (1.5), s"),
    seed: Optional[int] = typer.Option(None, help="repetition number (0)"),
    ablation: Optional[str] = typer.Option(None, help=_ABLATION_HELP),
    preset: Optional[str] = typer.Option(None, help="parameter preset (published)"),
    config: Optional[Path] = typer.Option(None, help="TOML configuration file (as for simulate)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=_SET_HELP),
    steps: Optional[int] = typer.Option(None, help=_STEPS_HELP),
    out: Optional[Path] = typer.Option(None, help="video file, .mp4 or .gif (default: beside the trace file, or results/animate/<run>.mp4)"),
    gif: bool = typer.Option(False, "--gif", help="write a GIF (Pillow) instead of an MP4"),
    fps: float = typer.Option(5.0, help="frames (= steps) per second; 5 plays a 0.2 s-step run in real time"),
    dpi: Optional[int] = typer.Option(None, help="pixels per inch of the 12.8 x 7.2 in frame (default: 100 MP4, 80 GIF)"),
) -> None:
    """A video of one run like the paper's supplementary movies: top-down view with the OV's predicted particles, the
    planned ego trajectory and the evidence bar, beside speed, acceleration and steering-angle panels. MP4 through
    imageio-ffmpeg; a GIF where ffmpeg is unavailable or with --gif."""
    cli_scenarios.animate_target(target, variant=variant, speed=speed, gap=gap, seed=seed, ablation=ablation, preset=preset,
                                 config=_config_input(config, set_), steps=steps, out=out, gif=gif, fps=fps, dpi=dpi)


# ----------------------------------------------------------------------------- bench


def run_benchmark(
    speed: float = 15.0,
    gap: float = 1.5,
    steps: int = 30,
    seed: int = 0,
    preset: str = DEFAULT_PRESET,
    variant: str = DEFAULT_VARIANT,
    params: DriverParams | None = None,
) -> dict[str, Any]:
    """Wall time of the driver step: a warm-up run (compiles), then the same run measured.

    ``compile_s`` is the warm-up's extra wall time over the measured run (JIT compilation and
    first-call overhead; a load from disk where the persistent compilation cache is on, see
    ``disable_persistent_cache``). Extension and re-plan steps are reported separately
    (median, mean, min, max [s] of the driver's ``step`` call, from ``Trace.timing``).
    """
    import jax

    from aidm.analysis.front_to_rear import step_timing
    from aidm.sim import run

    scenario = front_to_rear(speed, gap, n_steps=steps)
    if params is None:
        params = resolve(preset, variant, None, scenario.driver_overrides)
    seed_value = run_seed(scenario.name, scenario.condition, variant, seed)
    load_before = _load_average()
    t0 = time.perf_counter()
    warm = run(scenario, params, seed_value)
    warm_wall = time.perf_counter() - t0
    t0 = time.perf_counter()
    trace = run(scenario, params, seed_value)
    wall = time.perf_counter() - t0
    timing = step_timing(trace)
    for kind in ("extend", "replan"):
        xs = trace.timing.get(kind, [])
        timing[kind]["min_s"] = float(min(xs)) if xs else None
    pl, pred = params.planner, params.prediction
    cache_dir = jax.config.jax_compilation_cache_dir
    return {
        "aidm_version": aidm.__version__,
        "source": _source_state(),
        "timestamp": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpu_count": os.cpu_count(),
            "jax": jax.__version__,
            "backend": jax.default_backend(),
            "devices": [str(d) for d in jax.devices()],
            # 1-minute load average before and after: other work on the machine inflates times
            "load_average_1min": [load_before, _load_average()],
        },
        # With the persistent cache on, compile_s measures loading compiled code from disk.
        "persistent_compile_cache": bool(cache_dir) and bool(jax.config.jax_enable_compilation_cache),
        "scenario": {"name": scenario.name, "condition": dict(scenario.condition), "n_steps": steps},
        "preset": preset,
        "variant": variant,
        "seed": seed_value,
        "sizes": {
            "n_policies": pl.n_policies, "n_particles": params.belief.n_particles, "horizon": pred.horizon,
            "n_norm": pred.n_norm, "norm_horizon": pred.norm_horizon,
            "iterations_extend": pl.iterations_extend, "iterations_replan": pl.iterations_replan,
        },
        "compile_s": warm_wall - wall,
        "warmup_wall_s": warm_wall,
        "run_wall_s": wall,
        "wall_per_step_s": wall / steps,
        "replan_compiled_in_warmup": bool(np.any(warm.replanned)),
        "extend": timing["extend"],
        "replan": timing["replan"],
    }


def _source_state() -> dict[str, Any]:
    """Git commit of the package source and whether it has uncommitted changes (None outside
    a git checkout), so a benchmark figure can be traced to the code it measured."""
    import subprocess

    src = Path(aidm.__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=src, capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=src, capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "uncommitted_changes": None}
    return {"git_commit": commit, "uncommitted_changes": bool(dirty)}


def _load_average() -> float | None:
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):  # not on every platform
        return None


def disable_persistent_cache() -> None:
    """Switch JAX's persistent compilation cache off for this process, so that a benchmark
    measures compilation; effective only before the process compiles anything."""
    import jax

    jax.config.update("jax_enable_compilation_cache", False)


@app.command()
def bench(
    speed: float = typer.Option(15.0, help="initial speed, m/s"),
    gap: float = typer.Option(1.5, help="bumper-to-bumper time gap, s"),
    steps: int = typer.Option(30, min=1, help="steps per run"),
    seed: int = typer.Option(0, min=0, help="repetition number"),
    variant: Optional[str] = typer.Option(None, help="ablation variant (default: full)"),
    preset: Optional[str] = typer.Option(None, help="parameter preset (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML configuration file (as for simulate)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=_SET_HELP),
    out: Path = typer.Option(Path("benchmarks/results.json"), help="JSON file to write"),
    compile_cache: bool = typer.Option(False, help="use the persistent compilation cache (compile_s then measures a load from disk)"),
    profile: bool = typer.Option(False, "--profile", help="also time each stage of a step (belief update, prediction, preferences, CEM, epistemic)"),
) -> None:
    """Compile time and median wall time per driver step (extension and re-plan separately)."""
    if not compile_cache:
        disable_persistent_cache()
    try:
        _, preset, variant, params, _ = setup_front_to_rear(speed, gap, steps, preset, variant, _config_input(config, set_))
        if out.is_dir():
            raise InputError("out", f"{out} is a folder; give a file name")
    except (InputError, ConfigError) as e:
        raise _fail(e)
    with Console(stderr=True).status(f"benchmark: warm-up run and measured run, {steps} steps each"):
        result = run_benchmark(speed, gap, steps, seed, preset, variant, params)
    write_text_atomic(out, json.dumps(json_safe(result), indent=2) + "\n")
    table = Table(title=f"aidm bench ({result['machine']['backend']}, {result['machine']['cpu_count']} CPUs)")
    table.add_column("measure")
    table.add_column("value")
    table.add_row("compile (warm-up minus measured run)", _fmt(result["compile_s"], "s", 1))
    table.add_row("extension step", _ms(result["extend"], warm=True))
    table.add_row("re-plan step", _ms(result["replan"], warm=True))
    table.add_row("measured run", f"{result['run_wall_s']:.1f} s for {steps} steps")
    if profile:
        from aidm.agent.profiling import profile_step
        from aidm.world.scenario import front_to_rear as _f2r

        with Console(stderr=True).status("profiling the stages of one step"):
            stages = profile_step(params, _f2r(speed, gap))
        result["profile_s"] = stages
        write_text_atomic(out, json.dumps(json_safe(result), indent=2) + "\n")
        for name, value in stages.items():
            table.add_row(f"stage: {name}", f"{value * 1e3:.1f} ms")
    Console().print(table)
    Console().print(f"wrote {out}")


# ----------------------------------------------------------------------------- config


@config_app.command("show")
def config_show(
    preset: Optional[str] = typer.Option(None, help="parameter preset (default: published)"),
    variant: Optional[str] = typer.Option(None, help="variant (default: full)"),
    config: Optional[Path] = typer.Option(None, help="configuration file to resolve"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=_SET_HELP),
    scenario: str = typer.Option("front-to-rear", help="apply this scenario's driver overrides (published preset only): front-to-rear or none"),
    format: str = typer.Option("toml", "--format", help="toml or json"),
) -> None:
    """Print the resolved configuration in the structure --config reads (every parameter)."""
    try:
        if format not in ("toml", "json"):
            raise InputError("format", f"unknown format {format!r}; choose toml or json")
        cfg = load_config(_config_input(config, set_))
        sc = _scenario(scenario, 15.0, 1.5, 1)
        preset, variant, params = resolve_config(preset, variant, cfg, sc)
    except (InputError, ConfigError) as e:
        raise _fail(e)
    rec = config_record(preset, variant, params, cfg["variants"])
    if format == "json":
        typer.echo(json.dumps(json_safe(rec), indent=2))
    else:
        header = f"# aidm {aidm.__version__}: resolved configuration (scenario overrides: {scenario})\n"
        typer.echo(header + to_toml(rec), nl=False)


# ----------------------------------------------------------------------------- experiments

PROFILES = ("quick", "paper-full", "paper", "sensitivity-quick", "sensitivity")


def _sweep_inputs(jobs: int | None, executor: str, scheduler: str | None, limit: int | None) -> None:
    if executor not in ("local", "dask"):
        raise InputError("executor", f"unknown executor {executor!r}; choose local or dask")
    if jobs is not None and jobs < 0:
        raise InputError("jobs", f"must be >= 0, got {jobs}")
    if jobs == 0 and (executor == "dask" or scheduler):
        raise InputError("jobs", "0 (compute in this process) works only with the local executor")
    if limit is not None and limit < 0:
        raise InputError("limit", f"must be >= 0, got {limit}")


def _run_spec(spec: str, jobs: int | None, executor: str, scheduler: str | None, results: Path | None,
              limit: int | None, retry_errors: bool, dry_run: bool, sets: list[str] | None = None):
    """Shared by ``run`` and ``reproduce``: validate, expand, run, print the summary table."""
    from aidm.experiments import SpecError, expand, load_spec
    from aidm.experiments.store import StoreLocked
    from aidm.experiments.sweep import run_sweep, summary_table

    try:
        _sweep_inputs(jobs, executor, scheduler, limit)
        overrides = {".".join(keys): value for keys, value in map(parse_set, sets or ())}
        loaded = load_spec(spec, overrides)
        runs = expand(loaded)
    except (InputError, SpecError) as e:
        raise _fail(e if isinstance(e, InputError) else InputError("", str(e)))
    results = results if results is not None else Path("results") / loaded.name
    if results.exists() and not results.is_dir():
        raise _fail(InputError("results", f"{results} exists and is not a folder"))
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
                           retry_errors=retry_errors, progress=True)
    except StoreLocked as e:
        raise _fail(InputError("results", str(e)))
    except KeyboardInterrupt:
        _print_error("interrupted", f"every finished run is stored in {results}; run the same command again to resume")
        raise typer.Exit(130)
    _wide_console().print(summary_table(report))
    if report.errors:
        _print_error("runs", f"{report.errors} of {report.computed} runs failed (status 'error'); see: aidm query "
                     f"\"SELECT variant, param_set, error FROM summaries WHERE status = 'error'\" --results {results}")
    return loaded, results, report


@app.command("run")
def run_command(
    spec: str = typer.Argument(..., help="a shipped spec (paper, quick, sensitivity) or a spec TOML file (docs/experiments.md)"),
    jobs: Optional[int] = typer.Option(None, help="worker processes (default: the CPUs available; 0 = in this process)"),
    executor: str = typer.Option("local", help="local (processes on this machine) or dask"),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address, e.g. tcp://host:8786 (implies --executor dask)"),
    results: Optional[Path] = typer.Option(None, help="results folder (default: results/<spec name>)"),
    limit: Optional[int] = typer.Option(None, help="compute at most this many of the missing runs"),
    retry_errors: bool = typer.Option(False, "--retry-errors", help="also recompute runs stored with status 'error'"),
    dry_run: bool = typer.Option(False, "--dry-run", help="print what the spec expands to and stop"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=_SPEC_SET_HELP),
) -> None:
    """Run an experiment spec: every run not yet in the results folder (resumable)."""
    _run_spec(spec, jobs, executor, scheduler, results, limit, retry_errors, dry_run, set_)


def _wide_console() -> Console:
    """A console for tables: the terminal's width, or unlimited when printing to a file/pipe
    (so that piped tables are not cut at 80 columns)."""
    console = Console()
    return console if console.is_terminal else Console(width=100_000)


def _cell(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


@app.command("query")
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
        raise _fail(e)
    try:
        columns, rows = query(results, sql)
    except Exception as e:  # DuckDB's parser, binder and catalog errors
        _print_error("sql", str(e).splitlines()[0] if str(e) else type(e).__name__)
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
        table.add_row(*(_cell(v) for v in r))
    _wide_console().print(table)


def _build_report(results: Path, out: Path) -> None:
    try:
        from aidm.viz.report import build_report
    except ImportError as e:
        _print_error("report", f"the report module is not available ({e})")
        raise typer.Exit(1)
    build_report(results, out)


@app.command("report")
def report_command(
    results: Path = typer.Option(Path("results/quick"), help="results folder of a sweep"),
    out: Path = typer.Option(Path("report.html"), help="HTML file to write"),
) -> None:
    """Write the self-contained HTML report of a results folder."""
    try:
        if not results.is_dir():
            raise InputError("results", f"{results}: no such folder")
        if out.is_dir():
            raise InputError("out", f"{out} is a folder; give a file name")
    except InputError as e:
        raise _fail(e)
    _build_report(results, out)
    Console().print(f"wrote {out}")


@app.command("validate")
def validate_command(
    seeds: int = typer.Option(32, help="repetitions per condition (front-to-rear, intersection; lateral incursion 2x; benign max(4, seeds/4)); 1..1024"),
    only: Optional[list[str]] = typer.Option(None, "--only", help="section(s) to run and judge: evidence, front-to-rear, lateral-incursion, intersection, benign, statistics (repeatable; default all)"),
    jobs: Optional[int] = typer.Option(None, help="worker processes (default: the CPUs available; 0 = in this process)"),
    executor: str = typer.Option("local", help="local (processes on this machine) or dask"),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address (implies --executor dask)"),
    results: Path = typer.Option(Path("results/validate"), help="results folder; its runs are the paper spec's, so a paper results folder serves too"),
    json_out: bool = typer.Option(False, "--json", help="print the verdicts as JSON instead of a table"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=_SPEC_SET_HELP),
) -> None:
    """Run the fidelity comparisons (resumable) and print a verdict table: per item ours, the
    reference (the deposit or the human data), the tolerance and met / MISSED / info.
    Exit code 0 when every judged item is met, 1 when one is missed, 2 on bad input."""
    from aidm.experiments.store import StoreLocked
    from aidm.experiments.sweep import run_sweep
    from aidm.experiments.validate import ValidationError, evaluate, summary_counts, validation_spec

    try:
        _sweep_inputs(jobs, executor, scheduler, None)
        overrides = {".".join(keys): value for keys, value in map(parse_set, set_ or ())}
        loaded = validation_spec(seeds, only, overrides=overrides or None)
        if results.exists() and not results.is_dir():
            raise InputError("results", f"{results} exists and is not a folder")
    except ValidationError as e:
        field, _, problem = str(e).partition(": ")
        raise _fail(InputError(field, problem))
    except Exception as e:  # SpecError from a bad --set
        if isinstance(e, InputError):
            raise _fail(e)
        raise _fail(InputError("set", str(e)))
    try:
        report = run_sweep(loaded, results, jobs=jobs, executor=executor, scheduler=scheduler, progress=not json_out)
    except StoreLocked as e:
        raise _fail(InputError("results", str(e)))
    except KeyboardInterrupt:
        _print_error("interrupted", f"every finished run is stored in {results}; run the same command again to resume")
        raise typer.Exit(130)
    verdicts = evaluate(results, loaded, only)
    counts = summary_counts(verdicts)
    if json_out:
        typer.echo(json.dumps({"seeds": seeds, "results": str(results), "counts": counts, "computed": report.computed,
                               "verdicts": [json_safe(v.as_dict()) for v in verdicts]}, indent=2, default=str))
    else:
        table = Table(title=f"aidm validate: {counts['met']} met, {counts['missed']} missed, {counts['info']} information "
                            f"({seeds} seeds; {report.computed} runs computed now, {report.skipped} reused from {results})")
        for col in ("section", "item", "ours", "reference", "tolerance", "verdict"):
            table.add_column(col, overflow="fold")
        for v in verdicts:
            style = {"met": "green", "MISSED": "bold red"}.get(v.verdict, "dim")
            table.add_row(v.section, v.item, v.ours, v.reference, v.tolerance, f"[{style}]{v.verdict}[/]")
        _wide_console().print(table)
    if counts["missed"]:
        raise typer.Exit(1)


@app.command("reproduce")
def reproduce_command(
    profile: str = typer.Option("quick", help="quick (326 runs, a laptop), paper-full (the full model at the paper's repetitions, 1 472 runs), paper (10 432 runs), sensitivity-quick or sensitivity (the one-at-a-time analysis, Figs. 7-8; docs/sensitivity.md)"),
    jobs: Optional[int] = typer.Option(None, help="worker processes (default: the CPUs available)"),
    executor: str = typer.Option("local", help="local or dask"),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address (implies --executor dask)"),
    results: Optional[Path] = typer.Option(None, help="results folder (default: results/<profile>)"),
    out: Optional[Path] = typer.Option(None, help="HTML report (default: <results>/report.html)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=_SPEC_SET_HELP),
) -> None:
    """Run the profile's experiment spec (resumable), then write the report."""
    if profile not in PROFILES:
        raise _fail(InputError("profile", f"unknown profile {profile!r}; choose {', '.join(PROFILES)}"))
    if out is not None and out.is_dir():
        raise _fail(InputError("out", f"{out} is a folder; give a file name"))
    t0 = time.perf_counter()
    _, results_dir, _ = _run_spec(profile, jobs, executor, scheduler, results, None, False, False, set_)
    out = out if out is not None else results_dir / "report.html"
    _build_report(results_dir, out)
    Console().print(f"wrote {out}  (reproduce {profile}: {time.perf_counter() - t0:.0f} s)")


from aidm import cli_fit as _cli_fit  # noqa: E402  (aidm fit, aidm gsa; docs/fitting.md, docs/sensitivity.md)

_cli_fit.register(app)

if __name__ == "__main__":  # pragma: no cover
    app()
