"""Scripted behaviour of the other vehicle (non-reactive; it never responds to the ego).

A script is data with a ``kind``; ``controls(script, t, commanded)`` returns the commanded
acceleration and steering rate applied over the step [t, t + dt]. ``commanded`` is the script's
own memory (the last commanded acceleration), which the world carries between steps.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field

from aidm._model import StrictModel, param


class BrakingScript(StrictModel):
    """Drive straight, then ramp the deceleration with a constant jerk and hold it to standstill.

    Released-code rear-end lead (spec/experiments.md §2.3): the jerk phase starts at 0.6 s, so
    the step 0.6 -> 0.8 s applies -2 m/s^2, then -4, then -6 m/s^2 until the lead stops.
    """

    kind: Literal["braking"] = "braking"
    t_start: float = param(0.6, "s", "Code (simulation_rear_end.py:209)", "start of the jerk phase", ge=0)
    jerk: float = param(-10.0, "m/s^3", "Code via FITWMAMS audit", "deceleration ramp", lt=0)
    a_target: float = param(-6.0, "m/s^2", "Code (a_tar_brake)", "held deceleration", lt=0)


class ConstantScript(StrictModel):
    """Keep the initial speed and steering angle (no control)."""

    kind: Literal["constant"] = "constant"


Script = Annotated[Union[BrakingScript, ConstantScript], Field(discriminator="kind")]


def controls(script: Script, t: float, dt: float, commanded: float) -> tuple[float, float, float]:
    """Commanded (a [m/s^2], omega [rad/s], new memory) for the step starting at time ``t`` [s]."""
    if isinstance(script, BrakingScript):
        if t >= script.t_start - 1e-9:
            a = max(commanded + script.jerk * dt, script.a_target)
            return a, 0.0, a
        return 0.0, 0.0, commanded
    return 0.0, 0.0, commanded
