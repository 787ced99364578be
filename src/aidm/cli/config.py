"""``aidm config show``: the resolved configuration, in the structure ``--config`` reads."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

import aidm
from aidm.cli.common import SET_HELP, ConfigError, InputError, config_input, fail
from aidm.config import config_record, front_to_rear_scenario, load_config, resolve_config
from aidm.io import json_safe, to_toml

SCENARIOS = ("front-to-rear", "none")
"""The scenarios whose driver overrides ``config show --scenario`` applies."""

config_app = typer.Typer(help="Inspect configurations.", no_args_is_help=True)


def _scenario(name: str, speed: float, gap: float, steps: int):
    if name == "none":
        return None
    if name != "front-to-rear":
        raise InputError("scenario", f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    return front_to_rear_scenario(speed, gap, steps)


@config_app.command("show")
def config_show(
    preset: Optional[str] = typer.Option(None, help="parameter preset (default: published)"),
    variant: Optional[str] = typer.Option(None, help="variant (default: full)"),
    config: Optional[Path] = typer.Option(None, help="configuration file to resolve"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SET_HELP),
    scenario: str = typer.Option("front-to-rear", help="apply this scenario's driver overrides (published preset only): front-to-rear or none"),
    format: str = typer.Option("toml", "--format", help="toml or json"),
) -> None:
    """Print the resolved configuration in the structure --config reads (every parameter)."""
    try:
        if format not in ("toml", "json"):
            raise InputError("format", f"unknown format {format!r}; choose toml or json")
        cfg = load_config(config_input(config, set_))
        sc = _scenario(scenario, 15.0, 1.5, 1)
        preset, variant, params = resolve_config(preset, variant, cfg, sc)
    except (InputError, ConfigError) as e:
        raise fail(e)
    rec = config_record(preset, variant, params, cfg["variants"])
    if format == "json":
        typer.echo(json.dumps(json_safe(rec), indent=2))
    else:
        header = f"# aidm {aidm.__version__}: resolved configuration (scenario overrides: {scenario})\n"
        typer.echo(header + to_toml(rec), nl=False)
