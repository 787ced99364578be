"""Traffic norms of the other vehicle as data (spec/model.md §6.4).

A norm maps an OV state to a normative probability with three levels: 1 in the normal region,
``marginal_level`` in a marginal band, ``marginal_level * violation_factor`` beyond (the levels
belong to the driver's prediction parameters). Several norms multiply. The scenario lists its
norms; the driver compiles them into a pure function (``aidm.agent.norms``).
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field

from aidm._model import StrictModel, param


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


Norm = Annotated[Union[LaneNorm, SpeedNorm], Field(discriminator="kind")]
