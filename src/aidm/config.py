"""Driver configuration as users give it: configuration files, ``--set`` overrides, and their
resolution against the presets and a scenario.

A configuration file (TOML; ``.json`` with the same structure also works, and so does the
JSON record ``aidm simulate`` writes)::

    preset = "published"          # optional; an explicit preset wins
    variant = "full"              # optional; an explicit variant wins
    [driver.belief]               # overrides of any parameter section of DriverParams
    n_particles = 8
    [variants.fast.planner]       # user-defined variants: named overrides, like the built-ins
    n_policies = 10

- ``parse_set`` / ``apply_sets``: ``section.field=value`` items (the ``aidm --set`` option);
  the value is a TOML value, and anything TOML cannot read is a string;
- ``load_config``: a file's structure checked, the ``--set`` items merged into its ``driver``
  table (values are checked by ``resolve_config``);
- ``resolve_config``: (preset, variant, validated ``DriverParams``);
- ``config_record``: the resolved configuration in the structure ``load_config`` reads;
- ``setup_front_to_rear``: every input of a front-to-rear run validated before anything runs
  (what ``aidm simulate front-to-rear``, ``aidm bench`` and ``benchmarks/bench_step.py`` use).

Bad input raises ``InputError`` (``field``, ``problem``; the ``aidm`` command prints it as
``error: <field>: <problem>`` and exits with code 2) or ``aidm.agent.presets.ConfigError``.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from aidm.agent.params import DriverParams
from aidm.agent.presets import VARIANTS, ConfigError, resolve
from aidm.world.scenario import MAX_STEPS, Scenario
from aidm.world.scenarios_lib import front_to_rear

__all__ = [
    "BARE_KEY", "CONFIG_KEYS", "DEFAULT_PRESET", "DEFAULT_VARIANT", "ConfigError", "ConfigInput", "InputError",
    "apply_sets", "check_steps", "config_record", "dotted_overrides", "front_to_rear_scenario", "load_config", "parse_set",
    "resolve_config", "setup_front_to_rear",
]

CONFIG_KEYS = ("preset", "variant", "driver", "variants")
DEFAULT_PRESET = "published"
DEFAULT_VARIANT = "full"
BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
"""TOML bare keys; also the allowed variant names."""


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
    if len(keys) < 2 or not all(BARE_KEY.match(k) for k in keys):
        raise InputError("set", f"{path_text!r}: expected a dotted parameter path section.field (see aidm config show), {example}")
    if not text:
        raise InputError(f"set {path_text}", "no value after '='")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    return keys, value


def apply_sets(driver: dict[str, Any], sets: tuple[str, ...]) -> dict[str, Any]:
    """A copy of the file's ``driver`` table with the ``--set`` items merged in.

    >>> apply_sets({}, ("planner.n_policies=10", "planner.pedals.enabled=false"))
    {'planner': {'n_policies': 10, 'pedals': {'enabled': False}}}
    """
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


def dotted_overrides(sets: tuple[str, ...] | list[str] | None) -> dict[str, Any]:
    """``--set`` items as the dotted overrides an experiment spec takes
    (``{"planner.n_policies": 10}``)."""
    return {".".join(keys): value for keys, value in map(parse_set, sets or ())}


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
        if not BARE_KEY.match(name):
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


def config_record(preset: str, variant: str, params: DriverParams, custom_variants: Mapping[str, Any]) -> dict[str, Any]:
    """The configuration in the structure ``load_config`` reads (``driver`` = every parameter)."""
    rec: dict[str, Any] = {"preset": preset, "variant": variant, "driver": params.model_dump()}
    if custom_variants:
        rec["variants"] = dict(custom_variants)
    return rec


# ----------------------------------------------------------------------------- run inputs


def check_steps(steps: int | None) -> None:
    """A run length in steps: None (the scenario's own) or an integer in 1..``MAX_STEPS``."""
    if steps is not None and (isinstance(steps, bool) or int(steps) != steps or steps < 1):
        raise InputError("steps", f"must be an integer >= 1, got {steps}")
    if steps is not None and steps > MAX_STEPS:
        raise InputError("steps", f"at most {MAX_STEPS} ({MAX_STEPS * 0.2:.0f} s of driving, 50x the paper's 12-s runs; "
                                  f"a run that long takes hours), got {steps}")


def front_to_rear_scenario(speed: float, gap: float, steps: int) -> Scenario:
    """The front-to-rear scenario with its inputs checked (``InputError`` naming the field)."""
    for field, value, unit in (("speed", speed, "m/s"), ("gap", gap, "s")):
        if not (math.isfinite(value) and value > 0):
            raise InputError(field, f"must be a finite number > 0 {unit}, got {value}")
    check_steps(steps)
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
    scenario = front_to_rear_scenario(speed, gap, int(steps))
    preset, variant, params = resolve_config(preset, variant, cfg, scenario)
    if speed > params.vehicle.v_max:
        raise InputError("speed", f"must be <= vehicle.v_max = {params.vehicle.v_max:g} m/s, got {speed}")
    return scenario, preset, variant, params, cfg
