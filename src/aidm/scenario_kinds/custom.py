"""The fallback kind ``custom``: every scenario that no other registered kind recognises.

A scenario file needs no code to run (docs/scenarios.md, "Writing a scenario"); its runs get
the generic measurements: the threshold brake / steer RTs from ``Scenario.onset_time`` (or the
trace's ``meta["onset_time"]``), the collision and departure flags, and the outcome
``collision`` (boxes overlapped), else ``leave_road`` (the ego left the road), else ``none``.
No builder, variants, fields or metrics.
"""

from __future__ import annotations

from typing import Any

from aidm.analysis import responses as R
from aidm.scenario_kinds.registry import ScenarioKind, register

NAME = "custom"
OUTCOMES = ("collision", "leave_road", "none")


def measure(trace: Any, scenario: Any) -> dict[str, Any]:
    """Generic RTs from the scenario's onset and the outcome from the flags (module doc)."""
    onset = R.onset_of(trace, getattr(scenario, "onset_time", None))
    collided, departed = R.collided(trace), R.departed(trace)
    return {
        "brake_rt": R.brake_response_time(trace, onset),
        "steer_rt": R.steer_response_time(trace, onset),
        "outcome": "collision" if collided else ("leave_road" if departed else "none"),
    }


KIND = register(ScenarioKind(
    name=NAME,
    description="Any other scenario file: generic response times, flags and outcome.",
    measure=measure,
    fallback=True,
    outcomes=OUTCOMES,
    module=__name__,
))
