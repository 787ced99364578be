"""One scenario run for ``aidm simulate`` and ``aidm animate``: validated setup, the run, and
its outputs.

- ``setup_scenario``: validates every input of a scenario run before anything runs and builds
  the scenario (the builder of a registered scenario kind, ``aidm.scenario_kinds``, or a TOML
  file through ``aidm.world.loader``) and the driver configuration. For these commands
  ``--variant`` is the *scenario* variant, validated against the kind's declared variants
  (lateral incursion steep / medium / shallow, intersection rs / rns; default: the kind's
  ``default_variant``), ``--speed`` the builder's ``speed`` argument where it has one (the
  intersection's ego speed, default the builder's), and ``--ablation`` the driver variant
  (``full``, ``no-norms``, ..., or one defined in ``--config``); ``aidm simulate front-to-rear``
  has its own setup (``aidm.config.setup_front_to_rear``) and keeps ``--variant`` for the
  driver variant;
- ``simulate_and_write``: one run, then the same three files as ``simulate front-to-rear``
  (Parquet trace, PNG figure, JSON record with the ``aidm.analysis.summaries.summarise``
  row, the kind's own measurements (``ScenarioKind.details``), the resolved configuration,
  version and seed),
  staged in a temporary folder and renamed into place, and a summary table.

Bad input raises ``InputError`` (``field``, ``problem``), which the commands print as the one
line ``error: <field>: <problem>`` with exit code 2, before anything is written.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

from aidm.cli.common import ConfigInput, InputError, fmt, ms, one_line
from aidm.config import check_steps, config_record, load_config, resolve_config
from aidm.fingerprint import model_fingerprint
from aidm.io import default_file_mode, json_safe

SCENARIO_COMMANDS = ("lateral-incursion", "intersection", "benign", "file")
"""The scenario commands of ``simulate`` besides ``front-to-rear`` (``file``: hidden)."""
FILE_COMMAND = "file"
FRONT_TO_REAR = "front-to-rear"
"""The kind with a command of its own (``--speed``, ``--gap``; ``--variant`` is the driver variant)."""


class _FromRegistry(Mapping):
    """A read-only mapping built from the scenario-kind registry when it is used (the registry
    is imported on first use, so ``aidm --help`` does not load the measurements)."""

    def __init__(self, build: Callable[[Any], dict[str, Any]]):
        self._build = build

    def _table(self) -> dict[str, Any]:
        from aidm import scenario_kinds

        return self._build(scenario_kinds)

    def __getitem__(self, key: str) -> Any:
        return self._table()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._table())

    def __len__(self) -> int:
        return len(self._table())

    def __repr__(self) -> str:
        return repr(self._table())


SCENARIO_VARIANTS: Mapping[str, tuple[str, ...]] = _FromRegistry(lambda K: K.scenario_variants())
"""Kind -> its scenario variants (``aidm.scenario_kinds``: lateral-incursion steep / medium /
shallow, intersection rs / rns)."""
DEFAULT_SCENARIO_VARIANT: Mapping[str, str] = _FromRegistry(
    lambda K: {k.name: k.default_variant for k in K.kinds() if k.variants and k.default_variant is not None})
"""Kind -> the variant a command uses without ``--variant`` (lateral-incursion medium, intersection rs)."""


def looks_like_scenario_file(arg: str) -> bool:
    """True for an argument that names a scenario file: ends in ``.toml`` or is a file."""
    return arg.lower().endswith(".toml") or Path(arg).is_file()


def run_key(record: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of the canonical JSON of the resolved configuration, scenario, seed and
    package version."""
    return hashlib.sha256(json.dumps(json_safe(record), sort_keys=True, separators=(",", ":")).encode()).hexdigest()


# ----------------------------------------------------------------------------- setup


@dataclass
class ScenarioSetup:
    """A validated scenario run: what ``simulate_and_write`` and ``aidm animate`` need."""

    scenario: Any  # aidm.world.scenario.Scenario
    preset: str
    variant: str  # the driver (ablation) variant
    params: Any  # aidm.agent.params.DriverParams
    cfg: dict[str, Any]
    source: dict[str, Any] = field(default_factory=dict)  # how the scenario was built


def check_out_folder(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputError("out", f"{out} exists and is not a folder")


def _choices(names: tuple[str, ...] | list[str]) -> str:
    names = list(names)
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"


def build_scenario(command: str, *, variant: str | None = None, speed: float | None = None, path: str | Path | None = None):
    """(scenario, source) of a scenario command: the builder of the registered kind ``command``
    (not front-to-rear, which has its own setup) with its variant's arguments and, where the
    builder takes one, ``speed``; or the scenario file of the ``file`` command. Raises
    ``InputError`` naming the option."""
    if command == FILE_COMMAND:
        from aidm.world.loader import load_scenario, scenario_path

        if path is None:
            raise InputError("scenario", "no scenario file given")
        try:
            file = scenario_path(path)
            return load_scenario(file), {"file": str(file)}
        except ValueError as e:
            raise InputError("scenario", one_line(str(e))) from None
    from aidm import scenario_kinds

    builders = scenario_kinds.builders()
    if command == FRONT_TO_REAR or command not in builders:
        raise InputError("scenario", f"unknown scenario {command!r}; choose one of {', '.join(builders)} or a .toml file")
    kind = scenario_kinds.get(command)
    kwargs: dict[str, Any] = {}
    if kind.variants:
        variant = variant if variant is not None else kind.default_variant
        if variant not in kind.variants:
            raise InputError("variant", f"unknown {command} variant {variant!r}; choose {_choices(tuple(kind.variants))} "
                             "(the driver variant is --ablation)")
        kwargs.update(kind.variants[variant])
    accepted = inspect.signature(kind.builder).parameters
    if "speed" in accepted:
        speed = accepted["speed"].default if speed is None else speed
        if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
            raise InputError("speed", f"must be a finite number > 0 m/s, got {speed}")
        kwargs["speed"] = float(speed)
    try:
        scenario = kind.builder(**kwargs)
    except (TypeError, ValueError) as e:
        raise InputError("scenario", one_line(str(e))) from None
    return scenario, {"builder": command, "kwargs": kwargs}


def setup_scenario(command: str, *, variant: str | None = None, speed: float | None = None, path: str | Path | None = None,
                   steps: int | None = None, preset: str | None = None, ablation: str | None = None,
                   config: ConfigInput | Path | None = None, out: Path | None = None) -> ScenarioSetup:
    """Validate every input of a scenario run before anything runs (see module doc).

    ``steps`` (default: the scenario's own duration) shortens or lengthens the run. Raises
    ``InputError`` or ``ConfigError`` (one line naming the field)."""
    from aidm.agent.presets import ConfigError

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
            raise InputError("ablation", str(e)[len("variant:"):].strip()) from None
        raise
    ego_speed = scenario.ego.v
    if ego_speed > params.vehicle.v_max:
        field_ = "speed" if "speed" in source.get("kwargs", {}) else "scenario"
        raise InputError(field_, f"ego speed {ego_speed:g} m/s exceeds vehicle.v_max = {params.vehicle.v_max:g} m/s")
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
    """The kind's own measurements (``ScenarioKind.details``: lateral incursion / benign,
    intersection), or the scenario's onset for other kinds, plus the re-plan times and the
    first re-plan at or after onset."""
    from aidm import scenario_kinds
    from aidm.analysis.front_to_rear import replan_times

    kind = scenario_kinds.kind_of(scenario)
    if kind.details is not None:
        out = dict(kind.details(trace, scenario))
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


def title(setup: ScenarioSetup, repetition: int, seed_value: int) -> str:
    """The figure's and the video's title of a run."""
    sc = setup.scenario
    cond = ", ".join(f"{k} {v:g}" for k, v in sc.condition.items())
    return " · ".join(p for p in (sc.name, cond, f"{setup.preset}/{setup.variant}", f"repetition {repetition} (seed {seed_value})") if p)


def simulate_and_write(setup: ScenarioSetup, repetition: int, out: Path, particles: bool) -> dict[str, Any]:
    """Run, write <out>/<name>.parquet, .png, .json atomically, print the summary table;
    returns the JSON record."""
    import aidm
    from aidm.analysis.front_to_rear import step_timing
    from aidm.analysis.summaries import summarise
    from aidm.viz.figures import plot_run

    sc = setup.scenario
    trace, seed_value, wall = simulate(setup, repetition)
    config_rec = config_record(setup.preset, setup.variant, setup.params, setup.cfg["variants"])
    scenario_rec = scenario_record(setup)
    key = run_key({"config": config_rec, "scenario": scenario_rec, "seed": seed_value, "aidm_version": aidm.__version__,
                   "model_fingerprint": model_fingerprint()})
    name = run_name(setup, repetition, key)
    row = summarise(trace, sc)
    extra = details(trace, sc)
    timing = step_timing(trace)
    record = {
        "aidm_version": aidm.__version__,
        "model_fingerprint": model_fingerprint(),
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
    run_title = title(setup, repetition, seed_value)
    write_outputs(out, name, {
        ".parquet": lambda p: trace.to_parquet(p, particles=particles),
        ".png": lambda p: plot_run(trace, p, road=sc.road, log10_rate=setup.params.accumulator.log10_rate,
                                   evidence_threshold=setup.params.accumulator.threshold, title=run_title),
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
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out, prefix=".tmp-"))
    try:
        for suffix, writer in writers.items():
            writer(staging / f"{name}{suffix}")
        mode = default_file_mode()  # Trace.to_parquet's temporary file is created 0600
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

    sc = setup.scenario
    cond = ", ".join(f"{k} = {v:g}" for k, v in sc.condition.items())
    table = Table(title=f"{sc.name}{'  ' + cond if cond else ''}, {setup.preset}/{setup.variant}, repetition {repetition}")
    table.add_column("measure")
    table.add_column("value")
    rows = [
        ("outcome", fmt(row.get("outcome"))),
        ("conflict onset (RTs measured from it)", fmt(extra.get("onset_time"), "s", 2)),
        ("brake response time (a < -1 m/s²)", fmt(row.get("brake_rt"), "s", 2)),
        ("steer response time (|δ| > 0.0077 rad)", fmt(row.get("steer_rt"), "s", 2)),
        ("re-plan times", fmt(list(extra.get("replan_times") or []), "s")),
        ("first re-plan after onset", fmt(extra.get("first_replan_after_onset"), "s", 1)),
        ("collision", _yes_no(row.get("collided"), extra.get("collision_time"))),
        ("road departure", _yes_no(row.get("departed"), extra.get("departure_time"))),
    ]
    if extra.get("min_speed") is not None:
        rows.append(("min ego speed", fmt(extra["min_speed"], "m/s")))
    if extra.get("min_y") is not None and extra.get("max_y") is not None:
        # the benign control's lane-keeping check reads this (ego lane centre at y = 0)
        rows.append(("ego lateral position, min … max", f"{extra['min_y']:.2f} … {extra['max_y']:.2f} m"))
    rows += [
        ("wall time / step, extension", ms(timing["extend"])),
        ("wall time / step, re-plan", ms(timing["replan"])),
        ("total wall time (incl. compile)", fmt(wall, "s", 1)),
        ("seed", f"{seed_value} (repetition {repetition})"),
    ]
    for r in rows:
        table.add_row(*r)
    Console().print(table)
