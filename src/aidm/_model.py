"""Shared base class for the validated, frozen parameter models.

Every parameter model rejects unknown keys (naming the key) and validates ranges; each field
carries a unit and a one-line description that names its source in ``json_schema_extra``.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class StrictModel(BaseModel):
    """Frozen pydantic model that forbids unknown fields."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


def param(default: Any, unit: str, source: str, description: str, **constraints: Any) -> Any:
    """A model field with its unit, source and description recorded in the schema."""
    return Field(
        default,
        description=f"{description} [{unit}] (source: {source})",
        json_schema_extra={"unit": unit, "source": source},
        **constraints,
    )
