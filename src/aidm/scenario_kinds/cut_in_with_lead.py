"""Cut-in with a lead (issue 24): a vehicle cuts in between the ego and a lead at constant speed.

- **Scenarios**: ``Scenario.name == "cut-in-with-lead"``, the shipped file
  ``aidm/scenarios/cut_in_with_lead.toml`` (slot 0: the cut-in vehicle of ``cut_in.toml``;
  slot 1: a lead in the ego lane at constant speed, 45.8 m ahead bumper to bumper). Two hazards
  for one plan.
- **Onset**: the scenario's ``onset_time`` (the cut-in's lane change starts, 1.0 s).
- **Measurements**: ``measure`` gives the summary row's common fields (outcome ``collision``,
  ``leave_road`` or ``none``; the threshold brake / steer RTs from the onset; the flags);
  ``details`` adds, for the run record: ``cut_in_collision``, ``lead_collision`` (with which
  vehicle the ego collided), ``first_replan_after_onset`` [s] (the lead keeps its speed, so a
  re-plan after the onset answers the cut-in), ``min_gap_cut_in`` / ``min_gap_lead`` [m]
  (smallest centre-to-centre distance along x while the vehicle is ahead and within half a
  lane of the ego's centre line), ``min_acceleration`` [m/s^2].
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aidm.analysis import responses as R
from aidm.scenario_kinds.registry import ScenarioKind, register
from aidm.world.geometry import LANE_WIDTH, VEHICLE_LENGTH, VEHICLE_WIDTH

NAME = "cut-in-with-lead"
OUTCOMES = ("leave_road", "collision", "none")


def _hits(trace: Any) -> list[bool]:
    from aidm.world.collision import boxes_overlap

    others = trace.others if getattr(trace, "others", None) is not None else trace.other[:, None]
    return [any(boxes_overlap(e, o, VEHICLE_LENGTH, VEHICLE_WIDTH) for e, o in zip(trace.ego, others[:, k]))
            for k in range(others.shape[1])]


def _min_gap(trace: Any, k: int) -> float | None:
    others = trace.others if getattr(trace, "others", None) is not None else trace.other[:, None]
    if k >= others.shape[1]:
        return None
    dx = others[:, k, 0] - trace.ego[:, 0]
    in_lane = (dx > 0) & (np.abs(others[:, k, 1] - trace.ego[:, 1]) < LANE_WIDTH / 2)
    return float(dx[in_lane].min()) if in_lane.any() else None


def onset(trace: Any, scenario: Any) -> float | None:
    """The scenario's onset [s] (the cut-in starts), as the generic kind reads it."""
    return R.onset_of(trace, getattr(scenario, "onset_time", None))


def details(trace: Any, scenario: Any) -> dict[str, Any]:
    """Every cut-in-with-lead measurement (module doc), for the run record."""
    t0 = onset(trace, scenario)
    hits = _hits(trace)
    replans = trace.t[np.asarray(trace.replanned, dtype=bool) & (trace.t >= t0 - 1e-9)]
    after = trace.t >= t0 - 1e-9
    collided, departed = bool(np.any(trace.collided)), bool(np.any(trace.departed))
    return {
        "outcome": "leave_road" if departed else ("collision" if collided else "none"),
        "collided": collided,
        "departed": departed,
        "brake_rt": R.brake_response_time(trace, t0),
        "steer_rt": R.steer_response_time(trace, t0),
        "cut_in_collision": hits[0],
        "lead_collision": hits[1] if len(hits) > 1 else False,
        "first_replan_after_onset": float(replans[0] - t0) if replans.size else None,
        "min_gap_cut_in": _min_gap(trace, 0),
        "min_gap_lead": _min_gap(trace, 1),
        "min_acceleration": float(trace.action[after, 0].min()) if after.any() else None,
    }


def measure(trace: Any, scenario: Any) -> dict[str, Any]:
    """The summary row's values: the common fields of ``details``."""
    d = details(trace, scenario)
    return {k: d[k] for k in ("outcome", "collided", "departed", "brake_rt", "steer_rt")}


KIND = register(ScenarioKind(
    name=NAME,
    description="Cut-in between the ego and a lead at constant speed (aidm/scenarios/cut_in_with_lead.toml).",
    measure=measure,
    names=(NAME,),
    outcomes=OUTCOMES,
    onset=onset,
    details=details,
    report_title="Cut-in with a lead",
    module=__name__,
))
