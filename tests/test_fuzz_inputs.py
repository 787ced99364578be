"""Fuzzed inputs (issue 23, item 3): every command either runs or refuses with one line.

Hypothesis generates scenario TOML files, configuration files, spec files and ``--set`` values
by mutating the shipped ones (a leaf replaced by a value of the wrong type, NaN, ±inf, a huge
or negative number, unicode text, a date, an empty table or an array; an unknown key added; a
key deleted; a table emptied), and command lines with fuzzed numbers. For each, the command runs
in a fresh working folder and must either

- run (exit 0; a simulation is replaced by a stub that raises ``Ran`` at once, so "runs"
  means: every input was accepted and the simulation was about to start), or
- exit with code 2 and exactly one line on stderr, ``error: <field>: <problem>``,

never a traceback (any other exception or exit code fails), and must write nothing: the
working folder is empty afterwards in either case (stub runs and dry runs write nothing
either).

Commands: ``aidm config show --config F`` (configuration files), ``aidm run SPEC --dry-run``
(spec files, ``--set`` on specs), ``aidm simulate FILE.toml`` (scenario files),
``aidm simulate front-to-rear --speed --gap --set`` (numbers and ``--set`` values).

Examples per command: ``FUZZ_EXAMPLES`` in the default suite, ``FUZZ_EXAMPLES_LONG`` in the
``slow`` run (``pytest -m slow tests/test_fuzz_inputs.py``); docs/experiments.md records how
many were tried.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from hypothesis import HealthCheck, event, given, settings
from hypothesis.errors import InvalidArgument
from hypothesis import strategies as st
from typer.testing import CliRunner

import aidm.sim
from aidm.cli import app

FUZZ_EXAMPLES = 60
FUZZ_EXAMPLES_LONG = 1000
runner = CliRunner()
TOML_INT = (-(2**63), 2**63 - 1)


class Ran(Exception):
    """Raised by the stub simulation: the command accepted its input and was about to run."""


def _stub_run(*_args, **_kwargs):
    raise Ran()


def shipped_scenarios() -> dict[str, dict]:
    folder = resources.files("aidm").joinpath("scenarios")
    return {p.name: tomllib.loads(p.read_text()) for p in folder.iterdir() if p.name.endswith(".toml")}


def shipped_specs() -> dict[str, dict]:
    folder = resources.files("aidm.experiments").joinpath("specs")
    return {p.name: tomllib.loads(p.read_text()) for p in folder.iterdir() if p.name.endswith(".toml")}


def base_config() -> dict:
    res = runner.invoke(app, ["config", "show", "--format", "toml"])
    assert res.exit_code == 0, res.output
    return tomllib.loads(res.stdout)


SCENARIOS = shipped_scenarios()
SPECS = shipped_specs()
CONFIG = base_config()
SET_PATHS = sorted(f"{section}.{name}" for section, body in CONFIG.get("driver", {}).items() if isinstance(body, dict)
                   for name in body)

# ----------------------------------------------------------------------------- strategies

texts = st.text(max_size=12) | st.sampled_from(["", "é", "日本", "\u202e", "inf", "nan", "-1", "true", "a b", "\\"])
numbers = (st.integers(*TOML_INT) | st.floats(allow_nan=True, allow_infinity=True)
           | st.sampled_from([0, -1, 1e308, -1e308, 1e-320, 2**63 - 1, -(2**63), math.inf, -math.inf, math.nan]))
scalars = numbers | texts | st.booleans() | st.datetimes(timezones=st.none())
fuzz_values = st.recursive(scalars | st.builds(dict) | st.builds(list),  # fresh objects (st.just would share one)
                           lambda inner: st.lists(inner, max_size=3) | st.dictionaries(texts, inner, max_size=3),
                           max_leaves=6)


def _paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path into ``doc`` (dict keys and list indices), tables and leaves."""
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append(prefix + (k,))
            out.extend(_paths(v, prefix + (k,)))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.append(prefix + (i,))
            out.extend(_paths(v, prefix + (i,)))
    return out


def _parent(doc: Any, path: tuple) -> Any:
    for p in path[:-1]:
        doc = doc[p]
    return doc


@st.composite
def mutated(draw, base: dict) -> dict:
    """``base`` with 1-3 mutations (module doc)."""
    import copy

    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        op = draw(st.sampled_from(["replace", "replace", "add", "delete", "empty"]))
        if not paths:
            op = "add"
        if op == "add":
            tables = [()] + [p for p in paths if isinstance(_parent(doc, p + ("x",)), dict)]
            where = draw(st.sampled_from(tables))
            target = _parent(doc, where + ("x",))
            target[draw(texts | st.sampled_from(["unknown_key", "n_steps", "dt", "speed"]))] = draw(fuzz_values)
            continue
        path = draw(st.sampled_from(paths))
        parent = _parent(doc, path)
        if op == "replace":
            parent[path[-1]] = draw(fuzz_values)
        elif op == "delete":
            del parent[path[-1]]
        else:
            parent[path[-1]] = {} if isinstance(parent[path[-1]], dict) else []
    return doc


def _toml(doc: dict) -> str | None:
    """TOML text of ``doc``, or None where TOML cannot hold it (e.g. a list mixing tables)."""
    try:
        return tomli_w.dumps(doc)
    except (TypeError, ValueError):
        return None


# ----------------------------------------------------------------------------- checking


@contextlib.contextmanager
def fresh_folder():
    old = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="aidm-fuzz-") as d:
        os.chdir(d)
        try:
            yield Path(d)
        finally:
            os.chdir(old)


def check(args: list[str], inputs: dict[str, str], cli: Any = app) -> str:
    """Run ``aidm args`` in a fresh folder (``inputs``: file name -> text, written to a folder
    beside it; an argument ``@name`` is replaced by that file's path) and check the contract.
    Returns 'ran' or 'refused'."""
    with tempfile.TemporaryDirectory(prefix="aidm-fuzz-in-") as src, fresh_folder() as cwd:
        for name, text in inputs.items():
            (Path(src) / name).write_text(text, encoding="utf-8")
        argv = [str(Path(src) / a[1:]) if a.startswith("@") and a[1:] in inputs else a for a in args]
        saved = aidm.sim.run
        aidm.sim.run = _stub_run
        try:
            res = runner.invoke(cli, argv)
        finally:
            aidm.sim.run = saved
        written = sorted(str(p.relative_to(cwd)) for p in cwd.rglob("*"))
        assert written == [], f"{argv}: wrote {written}"
        if isinstance(res.exception, Ran) or (res.exit_code == 0 and res.exception is None):
            _event("ran")
            return "ran"
        detail = f"{argv}\nexit {res.exit_code}, exception {res.exception!r}\nstderr: {res.stderr[-1500:]}\ninputs: {inputs}"
        assert res.exit_code == 2, detail
        assert res.exception is None or isinstance(res.exception, SystemExit), detail
        lines = [l for l in res.stderr.splitlines() if l.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), detail
        assert "Traceback" not in res.output, detail
        _event(f"refused: {lines[0].split(':')[1].strip()[:40]}")
        return "refused"


def _event(text: str) -> None:
    """Count an outcome in Hypothesis's statistics (only inside a Hypothesis test)."""
    try:
        event(text)
    except InvalidArgument:
        pass


FUZZ_SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def fuzz_config_files(data):
    doc = data.draw(mutated({"preset": "published", "variant": "full", **CONFIG}))
    text = _toml(doc)
    if text is not None:
        check(["config", "show", "--config", "@cfg.toml"], {"cfg.toml": text})


def fuzz_spec_files(data):
    name = data.draw(st.sampled_from(sorted(SPECS)))
    doc = data.draw(mutated(SPECS[name]))
    text = _toml(doc)
    sets = data.draw(st.lists(st.tuples(st.sampled_from(SET_PATHS) | texts, fuzz_values), max_size=2))
    args = ["run", "@spec.toml", "--dry-run"]
    for path, value in sets:
        v = _toml({"v": value})
        args += ["--set", f"{path}={v.partition('=')[2].strip() if v else value}"]
    if text is not None:
        check(args, {"spec.toml": text})


def fuzz_scenario_files(data):
    name = data.draw(st.sampled_from(sorted(SCENARIOS)))
    doc = data.draw(mutated(SCENARIOS[name]))
    text = _toml(doc)
    if text is not None:
        check(["simulate", "@scenario.toml"], {"scenario.toml": text})


def fuzz_command_lines(data):
    speed = data.draw(numbers.map(str) | texts)
    gap = data.draw(numbers.map(str) | texts)
    sets = data.draw(st.lists(st.tuples(st.sampled_from(SET_PATHS) | texts, numbers.map(str) | texts), max_size=2))
    args = ["simulate", "front-to-rear", "--speed", speed, "--gap", gap]
    for path, value in sets:
        args += ["--set", f"{path}={value}"]
    check(args, {})


FUZZERS = {"config-files": fuzz_config_files, "spec-files": fuzz_spec_files, "scenario-files": fuzz_scenario_files,
           "command-lines": fuzz_command_lines}


@pytest.mark.parametrize("what", sorted(FUZZERS))
@settings(max_examples=FUZZ_EXAMPLES, **FUZZ_SETTINGS)
@given(data=st.data())
def test_fuzzed_inputs_run_or_refuse_with_one_line(what, data):
    FUZZERS[what](data)


@pytest.mark.slow
@pytest.mark.parametrize("what", sorted(FUZZERS))
@settings(max_examples=FUZZ_EXAMPLES_LONG, **FUZZ_SETTINGS)
@given(data=st.data())
def test_fuzzed_inputs_long(what, data):
    FUZZERS[what](data)


def test_the_checker_catches_a_traceback_a_written_file_and_two_lines():
    """The contract check fails on what it must catch (so the fuzz tests can fail)."""
    import sys

    import typer

    fake = typer.Typer()

    @fake.command()
    def boom() -> None:
        raise RuntimeError("a traceback")

    @fake.command()
    def writes() -> None:
        Path("stray.txt").write_text("x")

    @fake.command()
    def two_lines() -> None:
        print("error: a: one", file=sys.stderr)
        print("error: b: two", file=sys.stderr)
        raise typer.Exit(2)

    @fake.command()
    def one_line() -> None:
        print("error: a: the problem", file=sys.stderr)
        raise typer.Exit(2)

    for name, message in (("boom", "exit 1"), ("writes", "wrote"), ("two-lines", "exit 2")):
        with pytest.raises(AssertionError, match=message):
            check([name], {}, cli=fake)
    assert check(["one-line"], {}, cli=fake) == "refused"


FOUND = [
    # scenario files the fuzzing found to raise a traceback (fixed; kept as regression cases)
    ("scenario.toml", SCENARIOS["cut_in.toml"] | {"other_norms": 1}),
]


@pytest.mark.parametrize("name,doc", FOUND, ids=[f"{n}-{i}" for i, (n, _d) in enumerate(FOUND)])
def test_inputs_fuzzing_found(name, doc):
    assert check(["simulate", "@scenario.toml"], {name: tomli_w.dumps(doc)}) == "refused"
