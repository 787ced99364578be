"""Traffic norms of the other vehicle as data (docs/model.md §3.4–3.5).

A norm maps an OV state to a normative probability with three levels: 1 in the normal region,
``marginal_level`` in a marginal band, ``marginal_level * violation_factor`` beyond (the levels
belong to the driver's prediction parameters, ``prediction.marginal_level`` and
``prediction.violation_factor``). Several norms multiply. The scenario lists its norms; the
driver compiles them into a pure function (``aidm.agent.norms``).

Library:

- ``lane``: stay in a straight lane (normal: |y - centre| < normal_half_width; marginal band
  beyond; violation further out);
- ``speed``: keep the reference speed (a continuous compliance factor, not three levels);
- ``paved``: stay on the paved area (normal: all four body corners on it; marginal: the centre
  on it but a corner off; violation: the centre off);
- ``stop_line``: yield at a stop line (normal: front bumper not past the line; marginal: past
  the line but the front bumper not yet in the protected area, e.g. the ego's carriageway;
  violation: front bumper in the protected area);
- ``regions``: stay within regions of the junction plan, e.g. turning within the turning
  corridor (normal: centre in a ``normal`` region; marginal: in a ``marginal`` region;
  violation: elsewhere).

Inside a ``Scenario`` the geometry may be given by name: a region name (a string) refers to
``road.regions`` (``"carriageway"`` is the road strip between the edges), a stop line name to
``road.stop_lines``, and a ``paved`` norm without regions takes the road's paved area. The
scenario resolves the names when it is validated, so the compiled norms are self-contained.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field, model_validator

from aidm._model import StrictModel, param
from aidm.world.geometry import VEHICLE_LENGTH, VEHICLE_WIDTH
from aidm.world.road import Region, StopLine


class LaneNorm(StrictModel):
    """Stay in a straight lane: normal while |y - centre_y| < normal_half_width."""

    kind: Literal["lane"] = "lane"
    centre_y: float = param(0.0, "m", "scenario", "lane centre line the OV should keep")
    normal_half_width: float = param(0.965, "m", "Code via czb norm_math.js", "(w - d)/2: body fully inside the lane", gt=0)
    marginal_width: float = param(0.344, "m", "Code via czb norm_math.js", "0.2 d marginal band beyond the normal band", ge=0)


class SpeedNorm(StrictModel):
    """Keep the reference speed: factor clip(1 - coefficient (v/v_ref - 1)^2, floor, 1)."""

    kind: Literal["speed"] = "speed"
    v_ref: float = param(17.88, "m/s", "scenario", "speed the OV is expected to keep", gt=0)
    coefficient: float = param(2.25, "-", "Code via Review", "curvature of the speed-compliance factor", ge=0)
    floor: float = param(0.0316227766, "-", "Code via Review (sqrt(1e-3))", "lowest compliance factor", gt=0, le=1)


class PavedNorm(StrictModel):
    """Stay on the paved area (the union of ``regions``)."""

    kind: Literal["paved"] = "paved"
    regions: tuple[Region, ...] = param((), "-", "scenario (default: the road's paved area)", "regions whose union is the paved area")
    length: float = param(VEHICLE_LENGTH, "m", "Paper Table 1", "OV body length (for its corners)", gt=0)
    width: float = param(VEHICLE_WIDTH, "m", "Paper Table 1", "OV body width (for its corners)", gt=0)

    @model_validator(mode="after")
    def _check(self) -> "PavedNorm":
        if not self.regions:
            raise ValueError("paved norm needs regions (inside a scenario they default to the road's paved area)")
        return self


class StopLineNorm(StrictModel):
    """Yield at a stop line: do not enter the protected area past the line."""

    kind: Literal["stop_line"] = "stop_line"
    line: StopLine = param(..., "-", "scenario", "the stop line (inside a scenario: its name on the road)")
    protected: tuple[Region, ...] = param((), "-", "scenario (default: the road strip)", "area the yielding vehicle must not enter")
    length: float = param(VEHICLE_LENGTH, "m", "Paper Table 1", "OV body length (front bumper = centre + length/2 along the heading)", gt=0)

    @model_validator(mode="after")
    def _check(self) -> "StopLineNorm":
        if not self.protected:
            raise ValueError("stop_line norm needs protected regions (inside a scenario they default to the road strip)")
        return self


class RegionNorm(StrictModel):
    """Stay within regions of the plan (e.g. the turning corridor of a junction)."""

    kind: Literal["regions"] = "regions"
    normal: tuple[Region, ...] = param(..., "-", "scenario", "the OV centre in any of these: normal")
    marginal: tuple[Region, ...] = param((), "-", "scenario", "else in any of these: marginal; elsewhere: violation")

    @model_validator(mode="after")
    def _check(self) -> "RegionNorm":
        if not self.normal:
            raise ValueError("normal: needs at least one region")
        return self


Norm = Annotated[Union[LaneNorm, SpeedNorm, PavedNorm, StopLineNorm, RegionNorm], Field(discriminator="kind")]

PATH_NORMS = (LaneNorm, PavedNorm, RegionNorm)
"""Norms on where the vehicle is (its path): judged on the projection with the speed held
under ``prediction.norm_projection_speed = "per-norm"``."""
MOTION_NORMS = (SpeedNorm, StopLineNorm)
"""Norms on how the vehicle moves (its speed, whether it stops to yield): judged on the
projection with the acceleration held under ``"per-norm"``."""


def split_norms(norms) -> tuple[tuple, tuple]:
    """(path norms, motion norms) of ``norms``, each in the given order."""
    norms = tuple(norms)
    return tuple(n for n in norms if isinstance(n, PATH_NORMS)), tuple(n for n in norms if isinstance(n, MOTION_NORMS))
