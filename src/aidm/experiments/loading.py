"""Reading experiment specs: a parsed table or a TOML file into a ``LoadedSpec``.

``parse_spec(data)`` validates a spec (``aidm.experiments.spec.Spec``) and, when it has a
``[global_sensitivity]`` table, turns the design's points into ordinary ``param_sets``
(``aidm.experiments.gsa.apply_design``); ``load_spec(name_or_path, overrides)`` reads a spec
file (or a shipped spec by name) and merges ``--set`` overrides. This module sits above both
the spec's schema (``aidm.experiments.spec``) and the global designs (``aidm.experiments.gsa``,
which builds on the schema), so neither imports the other's caller.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from aidm.experiments.gsa import apply_design
from aidm.experiments.spec import LoadedSpec, Spec, SpecError, _checked_overrides, format_errors, spec_path


def parse_spec(data: dict[str, Any], *, source: str = "spec", default_name: str = "spec", base: Path | None = None) -> LoadedSpec:
    """Validate a parsed spec (a dict); ``base`` is where relative scenario files are looked up."""
    try:
        spec = Spec.model_validate(data)
    except ValidationError as e:
        raise SpecError(f"{source}: {format_errors(e)}") from None
    except SpecError as e:
        raise SpecError(f"{source}: {e}") from None
    if spec.global_sensitivity is not None:
        spec = apply_design(spec, source)  # the design's samples become ordinary param_sets
    return LoadedSpec(spec=spec, name=spec.name or default_name, source=source, base=base or Path.cwd())


def load_spec(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> LoadedSpec:
    """Read and validate a spec file (or a shipped spec by name: ``paper``, ``quick``,
    ``sensitivity``).

    ``overrides`` (dotted path -> value, e.g. from ``aidm run --set``) are merged over the
    spec's own ``overrides`` and validated with them. They change every run, so the spec is
    renamed ``<name>+<8 hex digits of their hash>``: its default results folder and the
    ``spec`` column of its summaries then differ from the unchanged spec's, so by default a
    report does not pool runs of the two configurations."""
    path = spec_path(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: malformed TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SpecError(f"{path}: cannot be read: {e}") from None
    if not overrides:
        return parse_spec(data, source=str(path), default_name=path.stem, base=path.parent)
    try:
        extra = _checked_overrides(overrides)  # flat dotted paths, however they were given
        merged = {**_checked_overrides(data.get("overrides")), **extra}
    except ValueError as e:
        raise SpecError(f"set: {e}") from None
    data = {**data, "overrides": merged}
    loaded = parse_spec(data, source=str(path), default_name=path.stem, base=path.parent)
    digest = hashlib.sha256(json.dumps(extra, sort_keys=True).encode()).hexdigest()[:8]
    listed = ", ".join(f"{k}={v!r}" for k, v in extra.items())
    spec = loaded.spec.model_copy(update={"description": f"{loaded.spec.description} [--set {listed}]".strip()})
    return loaded.model_copy(update={"spec": spec, "name": f"{loaded.name}+{digest}"})
