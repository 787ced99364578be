"""Load a scenario from a TOML file (docs/scenarios.md, "Writing a scenario").

``load_scenario(path_or_name)`` reads a TOML file whose top-level keys are the fields of
``aidm.world.scenario.Scenario`` (``name``, ``dt``, ``n_steps``, ``onset_time``, tables
``road``, ``ego``, ``other``, ``other_script``, an array of tables ``other_norms``, ...). A
bare name (``"lateral_incursion_medium"``, ``"intersection-rns"``) loads one of the files
shipped in ``aidm/scenarios/``. Relative ``file`` paths of replay scripts are taken relative
to the TOML file.

Errors: malformed TOML and every validation problem are raised as one ``ValueError`` whose
message has one line per problem, naming the field path (``other_norms[1].centre_y: ...``).
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from aidm.world.scenario import Scenario

_UNION_FIELDS = {"other_script", "trigger", "line"}
_UNION_LISTS = {"other_norms", "paved", "regions", "normal", "marginal", "protected"}
_TAGS = {
    "braking", "constant", "steering_profile", "incursion", "turn", "replay",  # scripts
    "time", "ttc", "tta",  # triggers
    "lane", "speed", "paved", "stop_line", "regions",  # norms
    "rect", "band", "polygon", "arc_band", "fillet",  # regions
}


def shipped_scenarios() -> list[str]:
    """Names of the scenario files shipped with the package."""
    return sorted(p.name[: -len(".toml")] for p in resources.files("aidm").joinpath("scenarios").iterdir() if p.name.endswith(".toml"))


def scenario_path(path_or_name: str | Path) -> Path:
    """The file for a path or a shipped scenario name."""
    p = Path(path_or_name)
    if p.is_file():
        return p
    name = p.name[: -len(".toml")] if p.name.endswith(".toml") else p.name
    if p.parent == Path(".") and name:
        cand = resources.files("aidm").joinpath("scenarios", name.replace("-", "_") + ".toml")
        if cand.is_file():
            return Path(str(cand))
    raise ValueError(f"no scenario file {str(path_or_name)!r} (not a file; shipped scenarios: {', '.join(shipped_scenarios())})")


def _loc(loc: tuple) -> str:
    out = ""
    prev: Any = None
    prev2: Any = None
    for part in loc:
        is_tag = isinstance(part, str) and part in _TAGS and (
            prev in _UNION_FIELDS or (isinstance(prev, int) and prev2 in _UNION_LISTS)
        )
        if not is_tag:
            if isinstance(part, int):
                out += f"[{part}]"
            else:
                out += ("." if out else "") + str(part)
        prev2, prev = prev, part
    return out


def format_validation_error(err: ValidationError) -> str:
    """One line per problem: ``field.path: message``."""
    lines = []
    for e in err.errors():
        msg = e["msg"]
        for prefix in ("Value error, ", "Assertion failed, "):
            if msg.startswith(prefix):
                msg = msg[len(prefix):]
        where = _loc(tuple(e.get("loc", ())))
        if e.get("type") == "missing":
            msg = "missing (required field)"
        lines.append(f"{where}: {msg}" if where else msg)
    return "\n".join(lines)


def _resolve_files(data: dict, base: Path) -> dict:
    script = data.get("other_script")
    if isinstance(script, dict) and script.get("kind") == "replay" and isinstance(script.get("file"), str):
        f = Path(script["file"])
        if not f.is_absolute() and (base / f).exists():
            data = {**data, "other_script": {**script, "file": str(base / f)}}
    return data


def parse_scenario(data: dict, *, source: str = "scenario", base: Path | None = None) -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML)."""
    if base is not None:
        data = _resolve_files(data, base)
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        raise ValueError(f"{source} is not a valid scenario:\n{format_validation_error(e)}") from None


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (or a shipped scenario by name)."""
    path = scenario_path(path_or_name)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: malformed TOML: {e}") from None
    except OSError as e:
        raise ValueError(f"{path}: cannot be read: {e.strerror or e}") from None
    return parse_scenario(data, source=str(path), base=path.parent)
