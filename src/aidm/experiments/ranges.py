"""Parameter ranges for the global sensitivity analysis and for fitting (docs/sensitivity.md,
docs/fitting.md).

A ``ParamRange`` names one driver parameter (a dotted path of ``aidm.agent.params.DriverParams``),
its bounds and its scale, and maps the unit interval onto the range: ``value(u)`` for u in
[0, 1] is linear (``log = false``) or log-uniform in |value| (``log = true``; both bounds of one
sign, so negative ranges such as g_C in [-30 000, -3 000] work too). Integer parameters are
rounded. ``scale_with`` names parameters that are multiplied by value / (the preset's value of
the parameter), as the one-at-a-time spec couples sigma_omega,0 to sigma_a,0.

``range_problems`` checks a range against the parameter model's own constraints (the
``ge``/``gt``/``le``/``lt`` of its pydantic field) and returns (field, problem) pairs, so a
caller can report ``parameters[2].low: ...`` in one line.

``TUNED`` are the paper's 13 tuned parameters (Table 1) with the ranges of the shipped
one-at-a-time grids (docs/experiments.md, "The sensitivity grids"): from the smallest to the
largest tested value, on a log scale where the grid is a factor grid (x 0.3 ... x 3).
"""

from __future__ import annotations

import math
import typing
from typing import Any, Optional

from pydantic import BaseModel, ConfigDict, Field

from aidm.agent.params import DriverParams
from aidm.experiments.spec import _model_of, check_path


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


def field_of(path: str):
    """The pydantic ``FieldInfo`` of a parameter path (``check_path`` first)."""
    check_path(path)
    model: type[BaseModel] = DriverParams
    parts = path.split(".")
    for part in parts[:-1]:
        model = _model_of(model.model_fields[part].annotation)
    return model.model_fields[parts[-1]]


def kind_of(path: str) -> str:
    """'int', 'float' or 'other' (bool, string choices) for a parameter path."""
    ann = field_of(path).annotation
    if ann is bool:
        return "other"
    if ann is int:
        return "int"
    if ann is float:
        return "float"
    args = typing.get_args(ann)
    if args and all(a is float or a is int for a in args):
        return "float"
    return "other"


def constraints_of(path: str) -> dict[str, float]:
    """The numeric constraints of a parameter's field: {'ge'|'gt'|'le'|'lt': bound}."""
    out: dict[str, float] = {}
    for m in field_of(path).metadata:
        for name in ("ge", "gt", "le", "lt"):
            v = getattr(m, name, None)
            if v is not None:
                out[name] = float(v)
    return out


def describe_constraints(c: dict[str, float]) -> str:
    sym = {"ge": ">=", "gt": ">", "le": "<=", "lt": "<"}
    return ", ".join(f"{sym[k]} {v:g}" for k, v in c.items()) or "any number"


def within(value: float, c: dict[str, float]) -> bool:
    return (("ge" not in c or value >= c["ge"]) and ("gt" not in c or value > c["gt"])
            and ("le" not in c or value <= c["le"]) and ("lt" not in c or value < c["lt"]))


def preset_value(path: str, preset: str = "published") -> Any:
    """The preset's value of a parameter (no scenario overrides, variant ``full``)."""
    from aidm.agent.presets import resolve

    node: Any = resolve(preset)
    for part in path.split("."):
        node = getattr(node, part)
    return node


class ParamRange(_Strict):
    """One parameter with bounds (module doc)."""

    param: str = Field(description="dotted parameter path (aidm config show)")
    low: float
    high: float
    log: bool = Field(False, description="log-uniform in |value| (bounds of one sign, nonzero)")
    scale_with: list[str] = Field(default_factory=list, description="parameters multiplied by value / the preset's value")
    label: Optional[str] = Field(None, description="short name in tables and figures (default: the path)")

    @property
    def name(self) -> str:
        return self.label or self.param

    @property
    def integer(self) -> bool:
        return kind_of(self.param) == "int"

    def value(self, u: float) -> float | int:
        """The parameter value at u in [0, 1] (0: low, 1: high)."""
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            sign = -1.0 if self.low < 0 else 1.0
            a, b = math.log(abs(self.low)), math.log(abs(self.high))
            v = sign * math.exp(a + u * (b - a))
        else:
            v = self.low + u * (self.high - self.low)
        v = min(max(v, self.low), self.high)  # rounding noise of exp/log at the ends
        return int(round(v)) if self.integer else float(f"{v:.12g}")  # no exp/log rounding noise in labels

    def unit(self, value: float) -> float:
        """Inverse of ``value`` (without the integer rounding)."""
        if self.log:
            a, b = math.log(abs(self.low)), math.log(abs(self.high))
            return (math.log(abs(value)) - a) / (b - a)
        return (float(value) - self.low) / (self.high - self.low)

    def changes(self, value: float, preset: str = "published") -> tuple[dict[str, Any], dict[str, float]]:
        """(set, scale) of a parameter set that gives this parameter ``value``."""
        scale: dict[str, float] = {}
        if self.scale_with:
            base = preset_value(self.param, preset)
            for path in self.scale_with:
                scale[path] = float(value) / float(base)
        return {self.param: value}, scale


def range_problems(r: ParamRange, preset: str = "published") -> list[tuple[str, str]]:
    """What is wrong with a range, as (field, problem) pairs (empty: fine)."""
    try:
        check_path(r.param)
    except ValueError as e:
        return [("param", str(e))]
    kind = kind_of(r.param)
    if kind == "other":
        return [("param", f"{r.param} is not a numeric parameter (only int and float parameters have ranges)")]
    out: list[tuple[str, str]] = []
    c = constraints_of(r.param)
    for name in ("low", "high"):
        v = getattr(r, name)
        if not math.isfinite(v):
            out.append((name, f"must be finite, got {v!r}"))
        elif not within(v, c):
            out.append((name, f"{v:g} is outside the valid range of {r.param} ({describe_constraints(c)})"))
        elif kind == "int" and v != int(v):
            out.append((name, f"{r.param} is an integer parameter; give an integer bound, got {v!r}"))
    if out:
        return out
    if not r.low < r.high:
        return [("high", f"must be greater than low ({r.low:g}), got {r.high:g}")]
    if r.log and (r.low == 0 or r.high == 0 or (r.low < 0) != (r.high < 0)):
        return [("log", f"a log scale needs nonzero bounds of one sign, got [{r.low:g}, {r.high:g}]")]
    for i, path in enumerate(r.scale_with):
        try:
            check_path(path)
        except ValueError as e:
            return [(f"scale_with[{i}]", str(e))]
        if kind_of(path) != "float":
            return [(f"scale_with[{i}]", f"{path} is not a real-valued parameter")]
    if r.scale_with:
        base = preset_value(r.param, preset)
        if not base:
            return [("scale_with", f"{r.param} is 0 in the {preset} preset; cannot scale along with it")]
    return []


def _tuned() -> list[ParamRange]:
    rows = [
        ("accumulator.log10_rate", -6.55, -5.35, False, [], "log10 λ"),
        ("planner.n_policies", 30, 300, True, [], "M"),
        ("prediction.a_sd_model", 0.9, 9.0, True, ["prediction.w_sd_model"], "σ_a,0 (σ_ω,0 along)"),
        ("prediction.noise_pred_fac", 0.06, 0.6, True, [], "σ_a/σ_a,0 = σ_ω/σ_ω,0"),
        ("prediction.norm_horizon", 5, 30, False, [], "H_n"),
        ("preferences.speed_sd", 0.15, 1.5, True, [], "σ_v"),
        ("preferences.accel_sd", 0.03, 0.3, True, [], "σ_a (effort)"),
        ("preferences.steer_rate_sd", 0.006, 0.06, True, [], "σ_ω (steering rate)"),
        ("preferences.g_leave_road", -45000.0, -4500.0, True, [], "g_LL"),
        ("preferences.g_lane_change", -3000.0, -300.0, True, [], "g_LC"),
        ("preferences.g_collision", -30000.0, -3000.0, True, [], "g_C"),
        ("planner.a_sd_init", 1.5, 15.0, True, [], "CEM σ_a init"),
        ("planner.w_sd_init", 0.03, 0.3, True, [], "CEM σ_ω init"),
    ]
    return [ParamRange(param=p, low=float(lo), high=float(hi), log=lg, scale_with=sw, label=lab) for p, lo, hi, lg, sw, lab in rows]


TUNED: tuple[ParamRange, ...] = tuple(_tuned())
"""The 13 tuned parameters of the paper's Table 1 with the ranges of the one-at-a-time grids."""
