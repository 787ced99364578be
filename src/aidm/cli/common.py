"""Input handling shared by every command of ``aidm``: errors, ``--config`` / ``--set``,
number formatting and tables. Every other module of ``aidm.cli`` imports this one; it imports
none of them.

Every input is validated before anything runs; bad input prints one line
``error: <field>: <problem>`` on stderr and exits with code 2 (``EXIT_BAD_INPUT``), writing
nothing: a command catches ``InputError`` / ``ConfigError`` and raises ``fail(err)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import typer
from rich.console import Console

from aidm.agent.presets import VARIANTS, ConfigError
from aidm.config import ConfigInput, InputError

__all__ = [
    "ABLATION_HELP", "EXIT_BAD_INPUT", "PARTICLES_HELP", "SEED_HELP", "SET_HELP", "SPEC_SET_HELP", "STEPS_HELP",
    "ConfigError", "ConfigInput", "InputError", "cell", "check_sweep_inputs", "config_input", "fail", "fmt", "ms",
    "one_line", "print_error", "wide_console",
]

EXIT_BAD_INPUT = 2

SET_HELP = ("override one driver parameter, section.field=value (repeatable; applied after --config), "
            "e.g. --set prediction.norm_projection=held-steering-angle; names as in aidm config show")
SPEC_SET_HELP = ("override one driver parameter in every run, section.field=value (repeatable; over the spec's own "
                 "overrides); the spec is then named <name>+<hash>, and so is its default results folder")
ABLATION_HELP = f"driver ablation variant: {', '.join(VARIANTS)} or one defined in --config (default: full)"
SEED_HELP = "repetition number; the run's seed is derived from (scenario, condition, ablation variant, repetition)"
STEPS_HELP = "number of 0.2 s steps to simulate (default: the scenario's duration)"
PARTICLES_HELP = "also store the predicted OV particles and planned ego trajectory per step in the Parquet file (aidm animate reads them)"


# ----------------------------------------------------------------------------- errors


def print_error(field: str, problem: str) -> None:
    """``error: <field>: <problem>`` as one line on stderr."""
    line = f"error: {field}: {problem}" if field else f"error: {problem}"
    typer.echo(" ".join(line.split()), err=True)


def fail(err: Exception) -> typer.Exit:
    """Print ``err`` as the one error line; returns the exit (code 2) for the caller to raise."""
    if isinstance(err, InputError):
        print_error(err.field, err.problem)
    else:  # ConfigError messages already read "field: problem"
        print_error("", str(err))
    return typer.Exit(EXIT_BAD_INPUT)


def one_line(message: str) -> str:
    """A (loader's) multi-line message as one line: ``head: problem; problem``."""
    lines = [line.strip() for line in str(message).splitlines() if line.strip()]
    if len(lines) > 1 and lines[0].endswith(":"):
        return lines[0] + " " + "; ".join(lines[1:])
    return "; ".join(lines)


# ----------------------------------------------------------------------------- inputs


def config_input(config: Path | None, sets: list[str] | None) -> ConfigInput | None:
    """The ``--config`` file and ``--set`` items of a command, or None when neither is given."""
    if config is None and not sets:
        return None
    return ConfigInput(config, tuple(sets or ()))


def check_sweep_inputs(jobs: int | None, executor: str, scheduler: str | None, limit: int | None) -> None:
    """The options of the commands that run a sweep (``run``, ``reproduce``, ``validate``, ``fit``, ``gsa``)."""
    if executor not in ("local", "dask"):
        raise InputError("executor", f"unknown executor {executor!r}; choose local or dask")
    if jobs is not None and jobs < 0:
        raise InputError("jobs", f"must be >= 0, got {jobs}")
    if jobs == 0 and (executor == "dask" or scheduler):
        raise InputError("jobs", "0 (compute in this process) works only with the local executor")
    if limit is not None and limit < 0:
        raise InputError("limit", f"must be >= 0, got {limit}")


# ----------------------------------------------------------------------------- output


def fmt(value: Any, unit: str = "", digits: int = 2) -> str:
    """A measurement for a table: None as "—", floats to ``digits`` with the unit, lists of times."""
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.{digits}f}{(' ' + unit) if unit else ''}"
    if isinstance(value, list):
        return ", ".join(f"{v:.1f}" for v in value) + f" {unit}" if value else "none"
    return str(value)


def ms(stats: Mapping[str, Any], warm: bool = False) -> str:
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


def cell(value: Any) -> str:
    """A query result's value for a table."""
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def wide_console() -> Console:
    """A console for tables: the terminal's width, or unlimited when printing to a file/pipe
    (so that piped tables are not cut at 80 columns)."""
    console = Console()
    return console if console.is_terminal else Console(width=100_000)


def store_write_failed(error: Exception) -> typer.Exit:
    """Print the one-line error of a run that could not be stored (disk full, quota, read-only:
    ``aidm.experiments.store.StoreWriteError``) and return the exit (code 1) to raise."""
    print_error("results", f"{error}; every run stored before is kept: free space and run the same command again to resume")
    return typer.Exit(1)
