"""The shape of the command line (issue 15, items 2 and 3).

- The modules of the ``aidm.cli`` package import one another without a cycle (read from their
  source with ``ast``: every import statement, also those inside functions, and relative ones);
  ``aidm.cli.common``, the shared input handling, imports none of the others.
- No import cycle anywhere in ``aidm`` (the same scan over every module of the package: a lazy
  import inside a function closes a circle as much as a module-level one does).
- Nothing under ``scripts/``, ``benchmarks/`` or ``tools/`` imports ``aidm.cli``: developer
  tools use the library's public modules (``aidm.config``, ``aidm.io``, ``aidm.sim.benchmark``),
  so they run from an installed package and do not depend on the command line's internals.
- ``import aidm`` does not load the command line.

The checks are functions of source text, so each is also run on synthetic input that must fail.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CLI_DIR = ROOT / "src" / "aidm" / "cli"
PACKAGE = "aidm.cli"
TOOL_DIRS = ("scripts", "benchmarks", "tools")


# ----------------------------------------------------------------------------- helpers


def module_name(path: Path, package_dir: Path = CLI_DIR, package: str = PACKAGE) -> str:
    rel = path.relative_to(package_dir).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join([package, *parts])


def import_targets(source: str, current: str, is_package: bool = False) -> list[tuple[str, tuple[str, ...] | None]]:
    """Every import of ``source`` as (module, None) for ``import module`` and (module, names)
    for ``from module import names``, relative imports resolved against ``current`` (a
    package's ``__init__`` when ``is_package``); also ``importlib.import_module("...")`` and
    ``__import__("...")`` with a literal name. Imports inside functions count."""
    base = current.split(".") if is_package else current.split(".")[:-1]
    targets: list[tuple[str, tuple[str, ...] | None]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            targets.extend((alias.name, None) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                head = base[: len(base) - (node.level - 1)]
                module = ".".join(head + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            targets.append((module, tuple(alias.name for alias in node.names)))
        elif isinstance(node, ast.Call):
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            if called in ("import_module", "__import__") and node.args and isinstance(node.args[0], ast.Constant) \
                    and isinstance(node.args[0].value, str):
                targets.append((node.args[0].value, None))
    return targets


def import_graph(sources: dict[str, tuple[str, bool]], package: str = PACKAGE) -> dict[str, set[str]]:
    """module -> the modules of the package it imports, for {module: (source, is_package)}.

    ``from aidm.cli import common`` is an edge to ``aidm.cli.common`` (not to the package's
    ``__init__``, which Python runs before any of its modules, as it does for every import of
    a submodule); ``from aidm.cli import app`` (no such module) is an edge to ``aidm.cli``."""
    modules = set(sources)
    graph: dict[str, set[str]] = {}
    for name, (source, is_package) in sources.items():
        deps: set[str] = set()
        for module, names in import_targets(source, name, is_package):
            if names is None:
                deps.add(module)
            else:
                deps.update(f"{module}.{n}" if f"{module}.{n}" in modules else module for n in names)
        graph[name] = {m for m in deps if m in modules and m != name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as [a, b, ..., a], or None."""
    state: dict[str, int] = {}  # 1 = on the stack, 2 = done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def imports_cli(source: str, current: str = "tool") -> bool:
    """Whether ``source`` imports ``aidm.cli`` or one of its modules, in any spelling."""
    for module, names in import_targets(source, current):
        for full in [module] + [f"{module}.{n}" for n in names or ()]:
            if full == PACKAGE or full.startswith(PACKAGE + "."):
                return True
    return False


def cli_sources() -> dict[str, tuple[str, bool]]:
    return {module_name(p): (p.read_text(), p.name == "__init__.py") for p in sorted(CLI_DIR.rglob("*.py"))}


# ----------------------------------------------------------------------------- the package


def test_cli_is_a_package_of_command_modules():
    sources = cli_sources()
    assert {"aidm.cli", "aidm.cli.main", "aidm.cli.common"} <= set(sources)
    assert not (ROOT / "src" / "aidm" / "cli.py").exists(), "aidm/cli.py would be shadowed by the aidm/cli/ package"
    for old in ("cli_scenarios.py", "cli_fit.py"):
        assert not (ROOT / "src" / "aidm" / old).exists()


def test_no_import_cycle_among_the_modules_of_aidm_cli():
    graph = import_graph(cli_sources())
    assert graph["aidm.cli.main"], "the graph found no imports at all: the scan is broken"
    assert find_cycle(graph) is None, f"import cycle in aidm.cli: {' -> '.join(find_cycle(graph))}"


def package_sources() -> dict[str, tuple[str, bool]]:
    pkg_dir = CLI_DIR.parent
    return {module_name(p, pkg_dir, "aidm"): (p.read_text(), p.name == "__init__.py") for p in sorted(pkg_dir.rglob("*.py"))}


def test_no_import_cycle_anywhere_in_the_package():
    graph = import_graph(package_sources(), package="aidm")
    assert len(graph) > 80 and graph["aidm.experiments.sweep"] and graph["aidm.agent.driver"], "the scan is broken"
    # the three circles that were lazy imports for old paths (issue 23, item 4) are gone
    assert "aidm.scenario_kinds" not in graph["aidm.analysis.statistics"]
    assert "aidm.experiments.gsa" not in graph["aidm.experiments.spec"]
    assert "aidm.world.scenarios_lib" not in graph["aidm.world.scenario"]
    cycle = find_cycle(graph)
    assert cycle is None, f"import cycle in aidm: {' -> '.join(cycle)}"


def test_the_shared_input_module_imports_no_other_cli_module():
    graph = import_graph(cli_sources())
    assert graph["aidm.cli.common"] == set()
    users = {m for m, deps in graph.items() if "aidm.cli.common" in deps}
    assert {"aidm.cli.simulate", "aidm.cli.sweep", "aidm.cli.main"} <= users


def test_cycle_check_fails_on_a_synthetic_cycle():
    pkg = {
        "aidm.cli": ("from aidm.cli.main import app\n", True),
        "aidm.cli.main": ("from aidm.cli import a\n", False),
        "aidm.cli.a": ("def f():\n    from . import b\n", False),  # a lazy, relative import counts too
        "aidm.cli.b": ("import aidm.cli.common\nfrom aidm.cli.a import f\n", False),
        "aidm.cli.common": ("import typer\n", False),
    }
    graph = import_graph(pkg)
    assert graph["aidm.cli.main"] == {"aidm.cli.a"}
    assert graph["aidm.cli.a"] == {"aidm.cli.b"}
    assert graph["aidm.cli.b"] == {"aidm.cli.a", "aidm.cli.common"}
    assert find_cycle(graph) == ["aidm.cli.a", "aidm.cli.b", "aidm.cli.a"]
    pkg["aidm.cli.b"] = ("import aidm.cli.common\n", False)
    assert find_cycle(import_graph(pkg)) is None
    assert find_cycle({"x": {"y"}, "y": {"z"}, "z": {"x"}}) == ["x", "y", "z", "x"]
    assert find_cycle({"x": {"y", "z"}, "y": {"z"}, "z": set()}) is None


# ----------------------------------------------------------------------------- the tools


def tool_files() -> list[Path]:
    return sorted(p for d in TOOL_DIRS if (ROOT / d).is_dir() for p in (ROOT / d).rglob("*.py"))


def test_no_script_benchmark_or_tool_imports_the_cli():
    files = tool_files()
    assert any(p.parts[-2] == "scripts" for p in files) and any(p.parts[-2] == "benchmarks" for p in files)
    offenders = [str(p.relative_to(ROOT)) for p in files if imports_cli(p.read_text())]
    assert offenders == [], f"these import aidm.cli; use the library modules (aidm.config, aidm.io, aidm.sim.benchmark): {offenders}"


@pytest.mark.parametrize("source", [
    "import aidm.cli",
    "import aidm.cli.common as c",
    "from aidm.cli import app",
    "from aidm.cli.common import fail",
    "from aidm import cli",
    "from aidm import io, cli",
    "def main():\n    from aidm.cli.sweep import run_spec\n",
    "import importlib\nimportlib.import_module('aidm.cli.main')",
])
def test_the_tool_check_catches_every_spelling(source):
    assert imports_cli(textwrap.dedent(source))


@pytest.mark.parametrize("source", [
    "import aidm",
    "from aidm.config import apply_sets",
    "from aidm import config, io",
    "import aidm.client",  # a name that only starts like it
    "from aidm.sim.benchmark import run_benchmark",
    "cmd = ['python', '-m', 'aidm.cli', 'run']",  # running the command is not importing it
])
def test_the_tool_check_passes_other_imports(source):
    assert not imports_cli(source)


def test_import_aidm_does_not_load_the_cli():
    code = "import sys, aidm; print(sorted(m for m in sys.modules if m == 'aidm.cli' or m.startswith('aidm.cli.')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
