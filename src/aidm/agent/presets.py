"""Presets (``published``, ``documented``) and named variants (ablations) as overrides.

Resolution order: preset defaults -> scenario overrides (``published`` only) -> variant ->
user overrides (nested dicts, e.g. from a TOML file). Unknown keys or values out of range raise
``ConfigError`` with a one-line message naming the field.
"""

from __future__ import annotations

import copy
from typing import Any, Mapping

from pydantic import ValidationError

from aidm.agent.params import DriverParams

PRESETS = ("published", "documented")

# The paper/SI text where it differs from the released code (docs/model.md §9.1).
DOCUMENTED_OVERRIDES: dict[str, Any] = {
    # Decision D2: the paper's design statement, noise constant in phi-space.
    "perception": {"subthreshold_ddphi_sd_space": "angle"},
    "preferences": {
        "g_leave_road": -5000.0,
        "inverse_tau_one_sided": False,
        "effort_total_acceleration": False,
        "positive_accel_factor": 1.0,
        "heading_penalty": False,
        "lane_change_bookkeeping": False,
        "severity_form": "si",
    },
    "planner": {"iterations_replan": 10, "pedals": {"a_neutral": -0.1}},
}

VARIANTS: dict[str, dict[str, Any]] = {
    "full": {},
    "no-evidence-accumulation": {"accumulator": {"enabled": False}},
    "no-prediction-noise": {"prediction": {"noise_pred_fac": 0.002}},
    "no-pedal-constraints": {"planner": {"pedals": {"enabled": False}}},
    "no-looming": {"perception": {"looming": False}},
    "no-looming-threshold": {"perception": {"looming_threshold": 0.0}},
    "no-norms": {"prediction": {"n_norm": 1}},
    "no-epistemic": {"planner": {"epistemic_weight": 0.0}},
    "policies-x10": {"planner": {"n_policies": 1000}},
}


class ConfigError(ValueError):
    """Invalid configuration, with a one-line message naming the field."""


def deep_merge(base: Mapping[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(dict(base))
    for k, v in update.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def format_validation_error(err: ValidationError, prefix: str = "") -> str:
    """One line per problem: ``field.path: message``."""
    parts = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"])
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown parameter"
        parts.append(f"{prefix}{loc}: {msg} (got {e.get('input')!r})")
    return "; ".join(parts)


def resolve(
    preset: str = "published",
    variant: str = "full",
    overrides: Mapping[str, Any] | None = None,
    scenario_overrides: Mapping[str, Any] | None = None,
    custom_variants: Mapping[str, Mapping[str, Any]] | None = None,
) -> DriverParams:
    """Build validated driver parameters."""
    if preset not in PRESETS:
        raise ConfigError(f"preset: unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    variants = {**VARIANTS, **(custom_variants or {})}
    if variant not in variants:
        raise ConfigError(f"variant: unknown variant {variant!r}; choose one of {', '.join(variants)}")
    cfg: dict[str, Any] = {}
    if preset == "documented":
        cfg = deep_merge(cfg, DOCUMENTED_OVERRIDES)
    elif scenario_overrides:
        cfg = deep_merge(cfg, scenario_overrides)
    cfg = deep_merge(cfg, variants[variant])
    cfg = deep_merge(cfg, overrides or {})
    try:
        return DriverParams.model_validate(cfg)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err)) from None
