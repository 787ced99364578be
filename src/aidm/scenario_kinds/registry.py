"""The registry of scenario kinds: the declaration types, ``register``, lookup and the field tables.

A *scenario kind* is a family of conflicts that shares its measurements and fit metrics
(front-to-rear, lateral incursion, ...). It is declared once, as a ``ScenarioKind``, in one
module of ``aidm.scenario_kinds`` (or in any module outside the package) and registered with
``register``; everything that used to branch on the kind loops over the registry instead
(``aidm.analysis.summaries``, ``aidm.scenario_kinds.fit_metrics.all_metrics`` / ``METRICS``, the
store's ``SUMMARY_SCHEMA``, the spec's scenario names, the report's sections).

A declaration holds:

- ``name``: the kind's name, the ``scenario`` column of the summary rows and the builder's name
  in specs (``scenario = "front-to-rear"``);
- recognition from ``Scenario.name``: exact ``names`` and/or name ``prefixes``
  (``lateral-incursion-steep`` starts with ``lateral-incursion-``); the scenario variant of a
  prefixed name is its last ``-``-separated part after the prefix (``steep``). Kinds are tried
  in registration order, first match wins; one kind may be the ``fallback`` (``custom``: every
  other scenario file);
- ``builder`` (``Scenario`` from keyword arguments) and ``variants``: scenario-variant name ->
  builder keyword arguments, ``default_variant``;
- ``measure(trace, scenario) -> dict``: the kind's values of the common measurement fields
  (``COMMON_FIELDS``: ``outcome``, ``brake_rt``, ``steer_rt``, ``collided``, ``departed``) and
  of its own declared ``fields``; a key it does not declare is refused, a field it leaves out is
  None; ``collided`` / ``departed`` default to the trace's flags;
- ``fields``: its own summary columns, each a ``Field`` (name, Python type ``float`` / ``int``
  / ``str`` / ``bool`` -> Arrow float64 / int64 / string / bool, unit or None, one-line meaning);
- ``metrics`` (``Metric``: key, label, unit, the human reference as the report states it, the
  paper's value) and ``compute_metrics(rows, *, rng, n_samples) -> {key: MetricResult}``;
- optional: ``outcomes`` (its outcome classes), ``onset(trace, scenario)`` (the time its
  response times count from), ``details(trace, scenario)`` (extra measurements for
  ``aidm simulate``'s JSON record), ``report_rows()`` (``Descriptive`` rows of the report's
  table), ``figures`` and ``report_sections`` (callables or ``"module:function"`` names,
  resolved when the report is built, so a kind module never imports the plotting code;
  ``report_sections(default_rows)`` returns ``[(title, html)]``, and is also given
  ``results_dir=`` where it takes that keyword, to read the stored traces).

``register`` refuses, with a ``RegistryError`` that names both sides: a second kind of the same
name; a field whose name is the store's (``RESERVED``) or a description column, or that another
kind (or the common table) declares with another type or unit; a metric key another kind has; a
name or prefix another kind recognises; a second fallback. Iteration (``kinds()``) is in
registration order; the field and metric tables follow it, which fixes the column order of the
summary table: ``DESCRIPTION_FIELDS``, then (in ``measurement_fields()``) ``outcome``,
``brake_rt``, ``steer_rt``, every kind's own fields in registration order, ``collided``,
``departed``.

This module imports nothing of ``aidm`` and defines no kind; ``aidm.scenario_kinds`` registers
the built-in ones on import (``aidm.analysis.summaries`` fills the rows, ``aidm.analysis.statistics``
computes the metrics, ``aidm.experiments.store`` generates the schema from these tables).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

PYTHON_TYPES = (float, int, str, bool)
"""The field types a kind may declare."""
_ARROW_NAMES = {float: "float64", int: "int64", str: "string", bool: "bool"}


class RegistryError(ValueError):
    """A declaration that the registry refuses (the message names the clash)."""


@dataclass(frozen=True)
class Field:
    """One column of the summary table: ``name``, Python ``type`` (float, int, str, bool),
    ``unit`` (None for a category, a flag or a count) and a one-line ``meaning``."""

    name: str
    type: type
    unit: str | None
    meaning: str

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise RegistryError(f"field name {self.name!r}: must be an identifier (it is a column name)")
        if self.type not in PYTHON_TYPES:
            raise RegistryError(f"field {self.name!r}: type must be one of float, int, str, bool, not {self.type!r}")

    @property
    def arrow_name(self) -> str:
        """The Arrow type's name: float64, int64, string or bool."""
        return _ARROW_NAMES[self.type]

    def arrow_type(self):
        """The ``pyarrow.DataType`` of the column."""
        import pyarrow as pa

        return {"float64": pa.float64(), "int64": pa.int64(), "string": pa.string(), "bool": pa.bool_()}[self.arrow_name]

    def coerce(self, value: Any) -> Any:
        """``value`` as this field stores it: floats finite or None (NaN and inf are None),
        ints and strings as such, flags as Python bools; None stays None."""
        if value is None:
            return None
        if self.type is float:
            v = float(value)
            return v if math.isfinite(v) else None
        if self.type is bool:
            return bool(value)
        return self.type(value)


@dataclass(frozen=True)
class Metric:
    """One fit metric: ``key`` (the column of the report's tables and of ``all_metrics``),
    ``label``, ``unit``; ``human``: the human reference as the report states it (a string, or
    a function returning it, called when the report is built: it may read the human data);
    ``paper``: the paper's full-model value (mean, SD or None) where it gives one;
    ``computable``: False where no human data exist (global sensitivity and fits skip it)."""

    key: str
    label: str
    unit: str
    human: str | Callable[[], str] = "—"
    paper: tuple[float, float | None] | None = None
    computable: bool = True

    def human_text(self) -> str:
        return self.human() if callable(self.human) else str(self.human)


@dataclass(frozen=True)
class Descriptive:
    """One descriptive row of the report's table for a kind's runs (finished runs only).

    ``statistic``: ``share`` (the share of runs whose ``field`` equals ``value``, with its
    bootstrap SD) or ``median`` (the median of ``field`` over the runs that have it);
    ``where``: only the runs with these column values (numbers compared as finite floats);
    ``skip_missing``: a share leaves out the runs whose ``field`` is None; ``what``: what the
    median's values are called in "no <what>". ``human`` / ``target``: the reference columns."""

    label: str
    unit: str
    statistic: str
    field: str
    value: Any = None
    where: Mapping[str, Any] = field(default_factory=dict)
    skip_missing: bool = False
    human: str = "—"
    target: str = "—"
    what: str = "runs"

    def __post_init__(self) -> None:
        if self.statistic not in ("share", "median"):
            raise RegistryError(f"descriptive {self.label!r}: statistic must be 'share' or 'median', not {self.statistic!r}")


def median_rt_rows(label: str, variant: str, human_medians: Mapping[str, float], target: str) -> list[Descriptive]:
    """The report's "median brake RT" and "median steer RT" rows of one scenario variant.

    ``label``: the variant as the row names it (e.g. ``"RS"``); ``variant``: its
    ``scenario_variant`` value; ``human_medians``: ``{"brake": s, "steer": s}``, the human
    medians [s]; ``target``: the target column's text (shared by both rows)."""
    return [Descriptive(f"{label}: median {resp} RT", "s", "median", f"{resp}_rt", where={"scenario_variant": variant},
                        human=f"median {human_medians[resp]:.2f} s", target=target, what=f"{resp} responses")
            for resp in ("brake", "steer")]


Measure = Callable[[Any, Any], Mapping[str, Any]]
"""``measure(trace, scenario) -> {field: value}``."""
ComputeMetrics = Callable[..., Mapping[str, Any]]
"""``compute_metrics(rows, *, rng, n_samples) -> {metric key: MetricResult}``."""


@dataclass(frozen=True)
class ScenarioKind:
    """The declaration of one scenario kind (module doc)."""

    name: str
    description: str
    measure: Measure
    fields: tuple[Field, ...] = ()
    names: tuple[str, ...] = ()
    prefixes: tuple[str, ...] = ()
    fallback: bool = False
    builder: Callable[..., Any] | None = None
    variants: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    default_variant: str | None = None
    outcomes: tuple[str, ...] = ()
    metrics: tuple[Metric, ...] = ()
    compute_metrics: ComputeMetrics | None = None
    onset: Callable[[Any, Any], float | None] | None = None
    details: Callable[[Any, Any], Mapping[str, Any]] | None = None
    report_title: str | None = None
    report_rows: Callable[[], Sequence[Descriptive]] | None = None
    figures: str | Callable[..., Any] | None = None
    report_sections: str | Callable[..., Any] | None = None
    module: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise RegistryError("a scenario kind needs a non-empty name")
        object.__setattr__(self, "fields", tuple(self.fields))
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "prefixes", tuple(self.prefixes))
        object.__setattr__(self, "outcomes", tuple(self.outcomes))
        object.__setattr__(self, "metrics", tuple(self.metrics))
        object.__setattr__(self, "variants", MappingProxyType({str(k): dict(v) for k, v in dict(self.variants).items()}))
        where = f"scenario kind {self.name!r}"
        seen: set[str] = set()
        for f in self.fields:
            if not isinstance(f, Field):
                raise RegistryError(f"{where}: fields must be Field declarations, got {f!r}")
            if f.name in seen:
                raise RegistryError(f"{where}: field {f.name!r} declared twice")
            seen.add(f.name)
        keys = [m.key for m in self.metrics]
        if len(set(keys)) != len(keys):
            raise RegistryError(f"{where}: a metric key is declared twice ({', '.join(keys)})")
        if self.metrics and self.compute_metrics is None:
            raise RegistryError(f"{where}: declares metrics but no compute_metrics")
        if self.variants and self.builder is None:
            raise RegistryError(f"{where}: declares variants but no builder")
        if self.default_variant is not None and self.default_variant not in self.variants:
            raise RegistryError(f"{where}: default_variant {self.default_variant!r} is not one of its variants")
        if not self.fallback and not (self.names or self.prefixes):
            raise RegistryError(f"{where}: needs names or prefixes to recognise its scenarios (or fallback=True)")
        for p in self.prefixes:
            if not p:
                raise RegistryError(f"{where}: an empty prefix would match every scenario (use fallback=True)")

    # -- recognition
    def matches(self, scenario_name: str) -> bool:
        """Whether a scenario of this ``Scenario.name`` is of this kind (the fallback: False;
        ``kind_of`` falls back to it)."""
        return scenario_name in self.names or any(scenario_name.startswith(p) for p in self.prefixes)

    def variant_of(self, scenario_name: str) -> str | None:
        """The scenario variant of a name of this kind: the last ``-``-separated part after
        the matched prefix (``intersection-rns`` -> ``rns``); None for exact names."""
        if scenario_name in self.names:
            return None
        for p in self.prefixes:
            if scenario_name.startswith(p):
                rest = scenario_name[len(p):]
                return rest.rsplit("-", 1)[-1] if rest else None
        return None

    def own_field_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)


# --- the fields every summary row has -----------------------------------------------------------

DESCRIPTION_FIELDS: tuple[Field, ...] = (
    Field("scenario", str, None, "the scenario kind (its registry name; custom for other scenario files)"),
    Field("scenario_variant", str, None, "the kind's scenario variant (lateral incursion steep / medium / shallow, intersection rs / rns), else null"),
    Field("speed", float, "m/s", "the condition's speed (front-to-rear: both vehicles; intersection: the ego), else null"),
    Field("gap", float, "s", "the condition's bumper-to-bumper time gap (front-to-rear), else null"),
)
"""What the scenario says about itself (no trace needed: failed runs carry these too)."""

COMMON_HEAD: tuple[Field, ...] = (
    Field("outcome", str, None, "the kind's outcome class (custom scenarios: collision, leave_road or none)"),
    Field("brake_rt", float, "s", "brake response time: executed a_long < -1 m/s^2 (interpolated) minus the kind's onset"),
    Field("steer_rt", float, "s", "steer response time: |delta| > 0.0077 rad (interpolated) minus the kind's onset"),
)
COMMON_TAIL: tuple[Field, ...] = (
    Field("collided", bool, None, "the two vehicle boxes overlapped at some step"),
    Field("departed", bool, None, "the ego body crossed a road edge at some step"),
)
COMMON_FIELDS: tuple[Field, ...] = COMMON_HEAD + COMMON_TAIL
"""The measurement fields every kind's ``measure`` fills (its outcome, RTs and flags)."""

RESERVED = frozenset({"run_key", "spec", "variant", "param_set", "repetition", "seed", "status", "error", "wall_s",
                      "version", "run_id", "model_fingerprint", "config_json"})
"""The results store's own columns (``aidm.experiments.store.BOOKKEEPING_FIELDS``): no kind may declare them."""


# --- the registry ---------------------------------------------------------------------------------

_KINDS: dict[str, ScenarioKind] = {}


def _common_by_name() -> dict[str, Field]:
    return {f.name: f for f in DESCRIPTION_FIELDS + COMMON_FIELDS}


def _check(kind: ScenarioKind) -> None:
    where = f"scenario kind {kind.name!r}"
    if kind.name in _KINDS:
        other = _KINDS[kind.name]
        raise RegistryError(f"{where} is already registered (by {other.module or 'an unnamed module'}); "
                            f"unregister it first or choose another name")
    description = {f.name for f in DESCRIPTION_FIELDS}
    common = _common_by_name()
    for f in kind.fields:
        if f.name in RESERVED:
            raise RegistryError(f"{where}: field {f.name!r} is a column of the results store itself; choose another name")
        if f.name in description:
            raise RegistryError(f"{where}: field {f.name!r} is a description column that the registry fills from the scenario")
        clash = common.get(f.name)
        owner = "the common fields declare"
        if clash is None:
            for k in _KINDS.values():
                for g in k.fields:
                    if g.name == f.name:
                        clash, owner = g, f"scenario kind {k.name!r} declares"
                        break
                if clash is not None:
                    break
        if clash is not None and (clash.type is not f.type or clash.unit != f.unit):
            raise RegistryError(
                f"{where}: field {f.name!r} is declared as {f.type.__name__} [{f.unit or '-'}], but {owner} it as "
                f"{clash.type.__name__} [{clash.unit or '-'}]; one column has one type and unit: rename the field or match them")
    taken = {m.key: k.name for k in _KINDS.values() for m in k.metrics}
    for m in kind.metrics:
        if m.key in taken:
            raise RegistryError(f"{where}: metric {m.key!r} is already declared by scenario kind {taken[m.key]!r}")
    for k in _KINDS.values():
        both = set(kind.names) & set(k.names)
        if both:
            raise RegistryError(f"{where}: scenario name(s) {', '.join(sorted(both))} already recognised by scenario kind {k.name!r}")
        for p in kind.prefixes:
            if p in k.prefixes:
                raise RegistryError(f"{where}: prefix {p!r} already recognised by scenario kind {k.name!r}")
        if kind.fallback and k.fallback:
            raise RegistryError(f"{where}: scenario kind {k.name!r} is already the fallback (only one kind may be)")


def register(kind: ScenarioKind) -> ScenarioKind:
    """Add ``kind`` to the registry (after the kinds registered before it) and return it;
    ``RegistryError`` for a clash (module doc)."""
    if not isinstance(kind, ScenarioKind):
        raise RegistryError(f"register() takes a ScenarioKind, got {type(kind).__name__}")
    _check(kind)
    _KINDS[kind.name] = kind
    return kind


def unregister(name: str) -> ScenarioKind:
    """Remove the kind ``name`` (KeyError if none) and return it (tests register toy kinds)."""
    try:
        return _KINDS.pop(name)
    except KeyError:
        raise KeyError(f"no scenario kind {name!r} is registered (registered: {', '.join(_KINDS)})") from None


def get(name: str) -> ScenarioKind:
    """The kind registered as ``name``; KeyError naming the registered kinds otherwise."""
    try:
        return _KINDS[name]
    except KeyError:
        raise KeyError(f"unknown scenario kind {name!r}; registered: {', '.join(_KINDS)}") from None


def kinds() -> tuple[ScenarioKind, ...]:
    """Every registered kind, in registration order."""
    return tuple(_KINDS.values())


def names() -> tuple[str, ...]:
    """The registered kinds' names, in registration order."""
    return tuple(_KINDS)


def kind_of(scenario: Any) -> ScenarioKind:
    """The kind of a scenario (or of a ``Scenario.name`` string): the first registered kind
    that recognises its name, else the fallback; LookupError when neither exists."""
    name = scenario if isinstance(scenario, str) else str(getattr(scenario, "name", ""))
    fallback = None
    for k in _KINDS.values():
        if k.fallback:
            fallback = fallback or k
        elif k.matches(name):
            return k
    if fallback is None:
        raise LookupError(f"no registered scenario kind recognises {name!r} and none is the fallback")
    return fallback


def builders() -> dict[str, Callable[..., Any]]:
    """Kind name -> builder, for the kinds that have one (spec blocks name these)."""
    return {k.name: k.builder for k in _KINDS.values() if k.builder is not None}


def build_from_name(scenario_name: str, condition: Mapping[str, Any] | None = None, **kwargs: Any) -> Any:
    """Rebuild a scenario of a registered kind from its ``Scenario.name`` and ``condition``
    (what a trace's ``meta`` records): the kind's builder with the variant's keyword arguments,
    the condition's values that the builder takes (as floats) and ``kwargs``. ValueError when
    the kind has no builder or does not know the variant; the builder's own errors pass through."""
    import inspect

    kind = kind_of(scenario_name)
    if kind.builder is None:
        raise ValueError(f"scenario kind {kind.name!r} has no builder")
    args: dict[str, Any] = {}
    variant = kind.variant_of(scenario_name)
    if kind.variants and variant is not None:
        if variant not in kind.variants:
            raise ValueError(f"unknown {kind.name} variant {variant!r}; choose one of {', '.join(kind.variants)}")
        args.update(kind.variants[variant])
    accepted = inspect.signature(kind.builder).parameters
    args.update({k: float(v) for k, v in dict(condition or {}).items() if k in accepted and k not in args})
    args.update(kwargs)
    return kind.builder(**args)


def scenario_variants() -> dict[str, tuple[str, ...]]:
    """Kind name -> its scenario variants, for the kinds that have some."""
    return {k.name: tuple(k.variants) for k in _KINDS.values() if k.variants}


# --- the tables generated from the declarations --------------------------------------------------


def measurement_fields() -> tuple[Field, ...]:
    """The measurement columns, in column order: ``COMMON_HEAD``, every kind's own fields in
    registration order (a name shared by two kinds once), ``COMMON_TAIL``."""
    seen = {f.name for f in COMMON_FIELDS}
    own: list[Field] = []
    for k in _KINDS.values():
        for f in k.fields:
            if f.name not in seen:
                seen.add(f.name)
                own.append(f)
    return COMMON_HEAD + tuple(own) + COMMON_TAIL


def summary_fields() -> tuple[Field, ...]:
    """``DESCRIPTION_FIELDS`` + ``measurement_fields()``: the keys of a summary row, in order."""
    return DESCRIPTION_FIELDS + measurement_fields()


def metrics() -> tuple[tuple[ScenarioKind, Metric], ...]:
    """(kind, metric) of every declared metric, in registration order."""
    return tuple((k, m) for k in _KINDS.values() for m in k.metrics)


def metric(key: str) -> Metric:
    for _k, m in metrics():
        if m.key == key:
            return m
    raise KeyError(f"no registered scenario kind declares the metric {key!r}")


def resolve(hook: str | Callable[..., Any] | None) -> Callable[..., Any] | None:
    """A hook given as a callable or as ``"package.module:function"`` (imported now)."""
    if hook is None or callable(hook):
        return hook
    module, sep, attr = str(hook).partition(":")
    if not sep or not module or not attr:
        raise RegistryError(f"hook {hook!r}: expected 'package.module:function'")
    return getattr(importlib.import_module(module), attr)


def share_text(x: float) -> str:
    """A share as the report writes it: ``12.5 %``."""
    return f"{100 * x:.1f} %"


class RegistryView(Mapping):
    """A read-only mapping computed (by ``build()``) from the scenario-kind registry on every
    access, so that it includes kinds registered after it was imported."""

    def __init__(self, build: Callable[[], dict[str, Any]], doc: str):
        self._build = build
        self.__doc__ = doc

    def __getitem__(self, key: str) -> Any:
        return self._build()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._build())

    def __len__(self) -> int:
        return len(self._build())

    def __repr__(self) -> str:
        return repr(self._build())
