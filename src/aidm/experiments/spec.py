"""Experiment specifications as data: TOML files validated by pydantic (docs/experiments.md).

A specification is a list of *blocks*; a block is one scenario (the name of a registered
scenario kind with a builder, ``aidm.scenario_kinds.builders()``, with keyword arguments, or a
scenario TOML file) x a grid of the scenario's keyword arguments x driver variants x parameter sets x
repetitions. Example::

    name = "my-study"
    preset = "published"
    repetitions = 8                       # per condition, variant and parameter set
    n_steps = 30                          # optional: every scenario runs this many steps

    [overrides]                           # dotted parameter paths, applied to every run
    "planner.n_policies" = 50

    [variants.cautious]                   # a user-defined variant (dotted overrides)
    "preferences.g_collision" = -20000.0

    [[blocks]]
    scenario = "front-to-rear"
    variants = ["full", "cautious"]
    [blocks.grid]                         # Cartesian product of builder arguments
    speed = [10.0, 15.0]
    gap = [1.0, 2.0]

    [[blocks]]
    scenario = "my_scenarios/cut_in.toml" # a scenario file (relative to this spec file)
    repetitions = 4
    [[blocks.sweeps]]                     # one-at-a-time parameter grid
    param = "accumulator.log10_rate"
    values = [-6.25, -5.65]

Parameter overrides are written as dotted paths (``"belief.n_particles" = 8``) or as nested
tables (``[overrides.belief]``); both name fields of ``aidm.agent.params.DriverParams``.
Unknown keys anywhere are rejected with a ``SpecError`` whose message names the key.
"""

from __future__ import annotations

import inspect
import math
import typing
from importlib import resources
from pathlib import Path
from typing import Any, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from aidm.agent.params import DriverParams
from aidm.agent.presets import PRESETS, VARIANTS
from aidm.world.scenario import MAX_STEPS

Scalar = Union[bool, int, float, str]

MAX_REPETITIONS = 10_000
"""Upper bound of a block's repetitions: 10 000 per condition is 300x the paper's 32; more is a
typo (a sweep of that size would run for weeks on a laptop)."""


class SpecError(ValueError):
    """An invalid specification; the message names the file and the offending key."""


class _Strict(BaseModel):
    # strict: `repetitions = "8"` or `particles = 1` is refused, not coerced (see aidm._model)
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, strict=True)


# ----------------------------------------------------------------------------- parameter paths


def flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    """``{"belief": {"n_particles": 8}, "planner.n_policies": 10}`` ->
    ``{"belief.n_particles": 8, "planner.n_policies": 10}``."""
    out: dict[str, Any] = {}
    if not isinstance(tree, dict):
        raise SpecError(f"{prefix or 'overrides'}: must be a table of parameters, got {tree!r}")
    for key, value in tree.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict):
            out.update(flatten(value, path))
        else:
            out[path] = value
    return out


def nest(flat: dict[str, Any]) -> dict[str, Any]:
    """Inverse of ``flatten``: dotted paths -> the nested dicts ``resolve`` reads."""
    out: dict[str, Any] = {}
    for path, value in flat.items():
        node = out
        parts = path.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


def _model_of(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        model = _model_of(arg)
        if model is not None:
            return model
    return None


def check_path(path: str) -> None:
    """Raise ``ValueError`` unless ``path`` names a parameter (a leaf) of ``DriverParams``."""
    model: type[BaseModel] = DriverParams
    parts = path.split(".")
    for i, part in enumerate(parts):
        fields = model.model_fields
        where = ".".join(parts[: i + 1])
        if part not in fields:
            known = f"{'.'.join(parts[:i])} has" if i else "the sections are"
            raise ValueError(f"unknown parameter {where!r} ({known}: {', '.join(fields)})")
        sub = _model_of(fields[part].annotation)
        if i == len(parts) - 1:
            if sub is not None:
                raise ValueError(f"{path!r} is a parameter section, not a parameter (give {path}.<name>)")
            return
        if sub is None:
            raise ValueError(f"{where!r} is a parameter, not a section")
        model = sub


def _checked_overrides(value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    flat = flatten(value)
    for path, v in flat.items():
        check_path(path)
        if not isinstance(v, (bool, int, float, str)):
            raise ValueError(f"{path}: must be a number, boolean or string, got {v!r}")
    return flat


# ----------------------------------------------------------------------------- models


class ParamSet(_Strict):
    """A named set of parameter changes: ``set`` gives values, ``scale`` multiplies the
    resolved value (after preset, scenario overrides and variant) by a factor."""

    label: Optional[str] = Field(None, description="name in the summary's param_set column (default: built from the changes)")
    values: dict[str, Any] = Field(default_factory=dict, alias="set", description="dotted path -> value")
    scale: dict[str, float] = Field(default_factory=dict, description="dotted path -> factor")

    @field_validator("values", mode="before")
    @classmethod
    def _paths(cls, v: Any) -> dict[str, Any]:
        return _checked_overrides(v)

    @field_validator("scale", mode="before")
    @classmethod
    def _scale_paths(cls, v: Any) -> dict[str, Any]:
        flat = _checked_overrides(v)
        for path, f in flat.items():
            if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f):
                raise ValueError(f"{path}: a scale factor must be a finite number, got {f!r}")
        return flat

    @model_validator(mode="after")
    def _disjoint(self) -> "ParamSet":
        both = set(self.values) & set(self.scale)
        if both:
            raise ValueError(f"{', '.join(sorted(both))}: both set and scaled")
        if self.label == "default" and (self.values or self.scale):
            raise ValueError("label 'default' is reserved for the unchanged configuration")
        return self

    @property
    def is_default(self) -> bool:
        return not self.values and not self.scale

    def name(self) -> str:
        if self.label:
            return self.label
        if self.is_default:
            return "default"
        parts = [f"{p}={_fmt(v)}" for p, v in self.values.items()] + [f"{p}*{_fmt(f)}" for p, f in self.scale.items()]
        return ",".join(parts)

    def identity(self) -> dict[str, Any]:
        """What enters the run's seed (the changes, not the label)."""
        return {"set": dict(self.values), "scale": dict(self.scale)}


class Sweep(_Strict):
    """One-at-a-time grid over one parameter: one parameter set per value, labelled
    ``<param>=<value>``. ``scale_with`` lists parameters scaled by the same factor
    (value / resolved default), e.g. sigma_omega,0 along with sigma_a,0 (the paper's sensitivity convention, docs/experiments.md)."""

    param: str
    values: list[Scalar] = Field(min_length=1)
    scale_with: list[str] = Field(default_factory=list)

    @field_validator("param")
    @classmethod
    def _param(cls, v: str) -> str:
        check_path(v)
        return v

    @field_validator("scale_with")
    @classmethod
    def _coupled(cls, v: list[str]) -> list[str]:
        for path in v:
            check_path(path)
        return v


class Block(_Strict):
    """One scenario x grid x variants x parameter sets x repetitions."""

    name: Optional[str] = Field(None, description="label of the block (default: the scenario)")
    scenario: str = Field(description="a registered scenario kind (aidm.scenario_kinds: front-to-rear, lateral-incursion, intersection, benign, ...) or a scenario TOML file / shipped scenario name")
    kwargs: dict[str, Any] = Field(default_factory=dict, description="fixed builder arguments")
    grid: dict[str, list[Any]] = Field(default_factory=dict, description="builder argument -> values (Cartesian product)")
    variants: list[str] = Field(default_factory=lambda: ["full"], min_length=1)
    repetitions: Optional[int] = Field(None, ge=1, le=MAX_REPETITIONS)
    n_steps: Optional[int] = Field(None, ge=1, le=MAX_STEPS)
    param_sets: Optional[list[ParamSet]] = None
    sweeps: Optional[list[Sweep]] = None
    include_default: Optional[bool] = None

    @field_validator("grid")
    @classmethod
    def _grid(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for key, values in v.items():
            if not values:
                raise ValueError(f"{key}: a grid axis needs at least one value")
        return v

    @field_validator("variants")
    @classmethod
    def _unique_variants(cls, v: list[str]) -> list[str]:
        dup = sorted({x for x in v if v.count(x) > 1})
        if dup:
            raise ValueError(f"duplicate variants: {', '.join(dup)}")
        return v

    @model_validator(mode="after")
    def _no_overlap(self) -> "Block":
        both = set(self.kwargs) & set(self.grid)
        if both:
            raise ValueError(f"{', '.join(sorted(both))}: given in both kwargs and grid")
        if "n_steps" in self.kwargs or "n_steps" in self.grid:
            raise ValueError("n_steps: use the block's (or the spec's) n_steps key, not a builder argument")
        return self

    @property
    def label(self) -> str:
        return self.name or self.scenario


class Spec(_Strict):
    """A whole experiment (see module doc)."""

    name: Optional[str] = Field(None, description="spec name (default: the file name)")
    description: str = ""
    preset: str = "published"
    repetitions: int = Field(1, ge=1, le=MAX_REPETITIONS, description="default repetitions per block")
    n_steps: Optional[int] = Field(None, ge=1, le=MAX_STEPS, description="default: each scenario's own duration")
    particles: bool = Field(False, description="store the predicted particles and plans in the trace files")
    overrides: dict[str, Any] = Field(default_factory=dict, description="dotted path -> value for every run")
    variants: dict[str, dict[str, Any]] = Field(default_factory=dict, description="user-defined variants: name -> dotted overrides")
    param_sets: Optional[list[ParamSet]] = None
    sweeps: Optional[list[Sweep]] = None
    include_default: bool = Field(True, description="with sweeps/param_sets: also run the unchanged configuration")
    paired_seeds: bool = Field(False, description="every parameter set uses the seeds of the unchanged configuration "
                                                 "(common random numbers; default: each set has its own seeds)")
    global_sensitivity: Optional[dict[str, Any]] = Field(
        None, description="a global sensitivity design (Morris or Sobol, aidm.experiments.gsa) that becomes the spec's param_sets")
    blocks: list[Block] = Field(min_length=1)

    @field_validator("preset")
    @classmethod
    def _preset(cls, v: str) -> str:
        if v not in PRESETS:
            raise ValueError(f"unknown preset {v!r}; choose one of {', '.join(PRESETS)}")
        return v

    @field_validator("overrides", mode="before")
    @classmethod
    def _overrides(cls, v: Any) -> dict[str, Any]:
        return _checked_overrides(v)

    @field_validator("variants", mode="before")
    @classmethod
    def _variants(cls, v: Any) -> dict[str, dict[str, Any]]:
        if not isinstance(v, dict):
            raise ValueError("must be a table of variants")
        out = {}
        for name, body in v.items():
            if name in VARIANTS:
                raise ValueError(f"{name}: is a built-in variant; choose another name")
            if not name or not all(c.isalnum() or c in "-_" for c in name):
                raise ValueError(f"{name!r}: a variant name may use only letters, digits, '-' and '_'")
            try:
                out[name] = _checked_overrides(body)
            except ValueError as e:
                raise ValueError(f"{name}.{e}") from None
        return out

    @model_validator(mode="after")
    def _known_variants(self) -> "Spec":
        known = set(VARIANTS) | set(self.variants)
        for i, block in enumerate(self.blocks):
            for v in block.variants:
                if v not in known:
                    raise ValueError(f"blocks[{i}].variants: unknown variant {v!r}; choose one of {', '.join(VARIANTS)} "
                                     "or define it under [variants.<name>]")
        return self


# ----------------------------------------------------------------------------- loading


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def format_errors(err: ValidationError) -> str:
    lines = []
    for e in err.errors():
        where = _loc(tuple(e.get("loc", ())))
        msg = e["msg"]
        for prefix in ("Value error, ", "Assertion failed, "):
            if msg.startswith(prefix):
                msg = msg[len(prefix):]
        if e.get("type") == "extra_forbidden":
            msg = "unknown key"
        elif e.get("type") == "missing":
            msg = "missing (required key)"
        lines.append(f"{where}: {msg}" if where else msg)
    return "; ".join(lines)


def shipped_specs() -> list[str]:
    """Names of the specifications shipped with the package (``aidm/experiments/specs``)."""
    folder = resources.files("aidm.experiments").joinpath("specs")
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def spec_path(name_or_path: str | Path) -> Path:
    """The file of a spec path or a shipped spec name."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    if p.parent == Path(".") and not p.suffix:
        cand = resources.files("aidm.experiments").joinpath("specs", f"{p.name}.toml")
        if cand.is_file():
            return Path(str(cand))
    raise SpecError(f"spec: no spec file {str(name_or_path)!r} (not a file; shipped specs: {', '.join(shipped_specs())})")


class LoadedSpec(BaseModel):
    """A validated spec with its name and where it came from."""

    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    spec: Spec
    name: str
    source: str
    base: Path


def builder_parameters(builder: Any) -> dict[str, inspect.Parameter]:
    """Keyword parameters a scenario builder accepts."""
    return dict(inspect.signature(builder).parameters)
