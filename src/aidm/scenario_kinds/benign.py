"""The benign control: the lateral-incursion road and start, the oncoming vehicle keeps its lane.

- **Scenarios**: ``Scenario.name == "benign"``; builder ``aidm.world.scenarios_lib.benign()``
  (no variants, no condition).
- **Measurements**: those of the lateral incursion (``aidm.scenario_kinds.lateral_incursion
  .measure``: outcome ``passed_left`` / ``passed_right`` / ``collision``, RTs from the
  incursion's trigger time 0.4 s, flags); any brake or steer response is one the conflict did
  not ask for. No fields and no fit metrics of its own (no human data).
"""

from __future__ import annotations

from aidm.analysis import lateral_incursion as LI
from aidm.scenario_kinds import lateral_incursion as _incursion
from aidm.scenario_kinds.registry import ScenarioKind, register
from aidm.world.scenarios_lib import benign as build_benign

NAME = "benign"

KIND = register(ScenarioKind(
    name=NAME,
    description="Benign control: the oncoming vehicle simply passes in its own lane (docs/scenarios.md, \"Benign control\").",
    measure=_incursion.measure,
    names=(NAME,),
    builder=build_benign,
    outcomes=LI.OUTCOMES,
    onset=_incursion.onset,
    details=_incursion.details,
    module=__name__,
))
