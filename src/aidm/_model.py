"""Shared base class for the validated, frozen parameter models.

Every parameter model rejects unknown keys (naming the key) and validates ranges; each field
carries a unit and a one-line description that names its source in ``json_schema_extra``.

Types are checked strictly (pydantic strict mode): a string, a bool or a float is refused where
an int is expected, a string or a bool where a float is expected, and anything but true/false
where a bool is expected. Lax coercion would turn ``n_particles = true`` into 1 particle or
``use_pedals = "no"`` into False without a word. An int is still a valid float. TOML and JSON
have arrays, not tuples, so arrays given for tuple-typed fields are turned into tuples (at every
depth) before validation; their elements are then checked as strictly as any other value. JSON
has no infinity, so the JSON records write non-finite floats as the strings "inf", "-inf" and
"nan"; exactly these three strings are read back as floats for float-typed fields.
"""

from __future__ import annotations

import math
import types
import typing
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

NON_FINITE = {"inf": float("inf"), "-inf": float("-inf"), "nan": float("nan")}


def _has(annotation: Any, kind: type) -> bool:
    """Whether a field annotation is ``kind`` (tuple: any tuple type), possibly inside a Union."""
    if annotation is kind:
        return True
    origin = typing.get_origin(annotation)
    if origin is kind:
        return True
    if origin in (typing.Union, types.UnionType):
        return any(_has(a, kind) for a in typing.get_args(annotation))
    return False


def _as_tuples(value: Any) -> Any:
    """Lists (at any depth, not inside dicts: those are sub-models) as tuples."""
    if isinstance(value, (list, tuple)):
        return tuple(_as_tuples(v) for v in value)
    return value


def json_safe(value: Any) -> Any:
    """JSON-ready copy of a record: non-finite floats as the strings "inf", "-inf", "nan" (which
    the models read back), NumPy values as Python ones, tuples as lists, paths as strings."""
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, Path):
        return str(value)
    return value


class StrictModel(BaseModel):
    """Frozen pydantic model that forbids unknown fields and checks types strictly."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, strict=True)

    @model_validator(mode="before")
    @classmethod
    def _arrays_as_tuples(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        out = dict(data)
        for name, field in cls.model_fields.items():
            key = field.alias or name
            if key not in out:
                continue
            if _has(field.annotation, tuple):
                out[key] = _as_tuples(out[key])
            elif _has(field.annotation, float) and isinstance(out[key], str) and out[key] in NON_FINITE:
                out[key] = NON_FINITE[out[key]]
        return out


def param(default: Any, unit: str, source: str, description: str, **constraints: Any) -> Any:
    """A model field with its unit, source and description recorded in the schema."""
    return Field(
        default,
        description=f"{description} [{unit}] (source: {source})",
        json_schema_extra={"unit": unit, "source": source},
        **constraints,
    )
