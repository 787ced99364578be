"""The model fingerprint: a hash of the code that decides a run's outcome.

A stored run is only as trustworthy as its key. The run key (``aidm.experiments.expand``)
hashes the resolved configuration, the scenario, the seed and the package version; the model
fingerprint adds the *code*: change the driver or the world without bumping the version and
every run key changes, so no command reuses a run that other model code computed.

What is hashed (``MODEL_SOURCES``, relative to the package folder):

- ``world/``: the generative process (dynamics, road, collision tests, scenarios and their
  builders, the other vehicle's scripts and norms);
- ``agent/``: the driver (perception, belief, prediction, preferences, planner, accumulator,
  presets), except ``agent/profiling.py`` (the ``aidm bench --profile`` stage timer);
- ``sim/``: the closed loop and the trace, except ``sim/benchmark.py`` (``aidm bench``);
- ``api.py`` (``HumanDriver``, on which ``aidm.sim.run`` is built), ``fastmath.py``,
  ``_model.py`` (parameter validation) and ``seeding.py``;
- the versions of the numerical libraries that compute a run (``NUMERIC_LIBRARIES``: jax,
  jaxlib, numpy): a different XLA or NumPy may round differently.

Not hashed: the command line, the experiment layer, the analysis and statistics, the report,
figures, animations, integrations and the docs. The scenario kinds' simulation parts are their
builders, which live in ``world/scenarios_lib.py`` (hashed); the kinds' modules under
``scenario_kinds/`` declare columns and measure, and the scenario a builder returns enters
the run key as data anyway. ``tests/test_fingerprint.py`` checks that every module of the
package is classified (a new module must be put on one side or the other).

How: each file is parsed and its syntax tree serialised canonically, without docstrings,
comments or formatting (so fixing a typo in a docstring keeps the stored runs), in a form that
names only node types and non-empty fields (so a newer Python whose parser adds empty fields
gives the same text for the same code). The SHA-256 of the files' paths and canonical texts
and of the library versions is the fingerprint; ``model_fingerprint()`` returns its first
``LENGTH`` hex digits, computed once per process (about 0.1 s).
"""

from __future__ import annotations

import ast
import functools
import hashlib
from importlib import metadata
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent

MODEL_SOURCES: tuple[str, ...] = ("world/", "agent/", "sim/", "api.py", "fastmath.py", "_model.py", "seeding.py")
"""Files and folders (relative to the package) whose code decides a run's outcome."""

EXCLUDED_SOURCES: tuple[str, ...] = ("agent/profiling.py", "sim/benchmark.py")
"""Files inside ``MODEL_SOURCES`` that only measure time, not what a run does."""

NUMERIC_LIBRARIES: tuple[str, ...] = ("jax", "jaxlib", "numpy")
"""Distributions whose installed versions enter the fingerprint."""

LENGTH = 16
"""Hex digits of the fingerprint kept (64 bits: collisions are not a practical concern)."""


def model_files(root: str | Path = PACKAGE_ROOT) -> list[Path]:
    """The Python files hashed, relative to ``root``, sorted."""
    root = Path(root)
    out: set[Path] = set()
    for entry in MODEL_SOURCES:
        p = root / entry
        if entry.endswith("/"):
            out.update(q.relative_to(root) for q in p.rglob("*.py"))
        elif p.is_file():
            out.add(p.relative_to(root))
    return sorted(f for f in out if f.as_posix() not in EXCLUDED_SOURCES)


def _is_docstring(node: ast.AST) -> bool:
    return isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)


def _canonical(node: object) -> str:
    """A version-stable text of a syntax tree: node type, then its non-empty fields by name;
    docstrings (a leading string expression of a module, class or function body) dropped."""
    if isinstance(node, ast.AST):
        parts = []
        for name, value in ast.iter_fields(node):
            if name == "body" and isinstance(value, list) and value and _is_docstring(value[0]) and isinstance(
                    node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                value = value[1:]
            if value is None or value == [] or name in ("type_comment", "kind"):
                continue
            parts.append(f"{name}={_canonical(value)}")
        return f"{type(node).__name__}({','.join(parts)})"
    if isinstance(node, list):
        return "[" + ",".join(_canonical(v) for v in node) + "]"
    return repr(node)


def source_digest(text: str) -> str:
    """SHA-256 (hex) of the canonical syntax tree of one Python source text."""
    return hashlib.sha256(_canonical(ast.parse(text)).encode()).hexdigest()


def library_versions() -> dict[str, str]:
    """Installed version of each ``NUMERIC_LIBRARIES`` distribution ("absent" if not installed)."""
    out = {}
    for name in NUMERIC_LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def compute_fingerprint(root: str | Path = PACKAGE_ROOT, libraries: dict[str, str] | None = None) -> str:
    """The fingerprint of the package at ``root`` (``LENGTH`` hex digits); no caching."""
    root = Path(root)
    h = hashlib.sha256()
    for rel in model_files(root):
        h.update(rel.as_posix().encode() + b"\0")
        h.update(source_digest((root / rel).read_text(encoding="utf-8")).encode() + b"\0")
    libs = library_versions() if libraries is None else libraries
    for name in sorted(libs):
        h.update(f"{name}=={libs[name]}\0".encode())
    return h.hexdigest()[:LENGTH]


@functools.lru_cache(maxsize=1)
def model_fingerprint() -> str:
    """The fingerprint of this installed package's model code (computed once per process)."""
    return compute_fingerprint()
