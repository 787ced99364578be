"""Blocked escape (issue 24): the front-to-rear conflict with the adjacent lane occupied.

- **Scenarios**: ``blocked-escape-{none,alongside,approaching}``; builder
  ``aidm.world.scenarios_lib.blocked_escape(speed, gap, variant)``: the lead of the front-to-rear
  condition (slot 0) and, unless ``none``, a vehicle in the adjacent lane at constant speed
  (slot 1): ``alongside`` beside the ego at its speed, ``approaching`` one car length behind it
  5 m/s faster. The grid is the 28 front-to-rear conditions x the three variants.
- **Measurements**: ``measure`` gives the summary row's common fields (the front-to-rear
  outcome class and RTs from the lead's braking onset, ``aidm.analysis.front_to_rear`` on the
  lead, collision and departure flags); ``details`` adds the kind's own measurements
  ``FIELDS`` to the run record (``aidm simulate``'s JSON). They are not declared as summary
  columns: a kind's fields become columns of the results store's schema, which stays as it is
  in this change. ``FIELDS``: which vehicle the ego collided with (``lead_collision``, ``adjacent_collision``),
  when its lane change started (``lane_change_start``: the first step whose ego centre is more
  than (w - d)/2 = 0.965 m from its lane centre *toward the adjacent (left) lane*, i.e. its body
  reaches the marking it crosses to change lane; from the lead onset [s]. An evasion to the right,
  onto the shoulder and off the road, is no lane change into the occupied lane:
  ``right_excursion`` flags a run whose ego centre went more than 0.965 m to the right) and whether the adjacent vehicle then overlapped the ego longitudinally
  with one car length of margin (``lane_change_while_blocked``: |x_adj - x_ego| < 2 L), the
  brake onset (a <= -1 m/s^2) relative to that lane-change start (``brake_before_lane_change``),
  and the minimum acceleration. Where the adjacent vehicle was at the lane-change start and how
  the ego then sits beside it (the acceptance's 2 L criterion is a geometric one; these say
  whether a 'blocked' start cuts in ahead of the adjacent vehicle or merges behind it):
  ``lane_change_dx`` (x_adj - x_ego then, centre to centre; > 0: the adjacent vehicle ahead),
  ``lane_change_opening_speed`` (v_adj - v_ego then; with dx > 0, > 0: the gap opens),
  ``adjacent_min_gap_in_lane`` (the smallest bumper-to-bumper gap |x_adj - x_ego| - L over the
  steps where the two bodies overlap laterally, |y_adj - y_ego| < d: the ego in the adjacent
  vehicle's lane; null if it never is).
- **Report**: the default per-kind table (no metrics: there are no human data for it).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aidm.analysis import front_to_rear as F2R
from aidm.analysis import responses as R
from aidm.scenario_kinds.registry import Field, ScenarioKind, register
from aidm.world.geometry import LANE_WIDTH, VEHICLE_LENGTH, VEHICLE_WIDTH
from aidm.world.scenarios_lib import BLOCKED_ESCAPE_VARIANTS
from aidm.world.scenarios_lib import blocked_escape as build_blocked_escape

NAME = "blocked-escape"

LANE_LEAVE_OFFSET = (LANE_WIDTH - VEHICLE_WIDTH) / 2
"""m: the ego's centre this far from its lane centre has its body at the lane marking."""

OVERLAP_MARGIN = VEHICLE_LENGTH
"""m: the adjacent vehicle 'overlaps' while |x_adj - x_ego| < L + this (one car length margin)."""

FIELDS = (
    Field("lead_collision", bool, None, "the ego collided with the lead (slot 0)"),
    Field("adjacent_collision", bool, None, "the ego collided with the adjacent-lane vehicle (slot 1)"),
    Field("lane_change_start", float, "s", "lead onset to the first step with the ego centre > 0.965 m left of its lane centre (toward the adjacent lane)"),
    Field("right_excursion", bool, None, "the ego centre went > 0.965 m right of its lane centre (toward the shoulder)"),
    Field("lane_change_while_blocked", bool, None, "at that step the adjacent vehicle overlapped the ego longitudinally (one car length margin)"),
    Field("brake_before_lane_change", bool, None, "the ego braked (a <= -1 m/s^2) before its lane change started (null: no lane change)"),
    Field("min_acceleration", float, "m/s^2", "minimum executed a_long at or after the lead onset"),
    Field("lane_change_dx", float, "m", "x_adj - x_ego at the lane-change start, centre to centre (> 0: the adjacent vehicle ahead)"),
    Field("lane_change_opening_speed", float, "m/s", "v_adj - v_ego at the lane-change start (with dx > 0, > 0: the gap opens)"),
    Field("adjacent_min_gap_in_lane", float, "m", "smallest bumper-to-bumper |dx| - L while the bodies overlap laterally (|dy| < d)"),
)


def _collisions(trace: Any) -> tuple[bool, bool]:
    """(with the lead, with the adjacent vehicle) from the true states of the trace."""
    from aidm.world.collision import boxes_overlap

    others = trace.others if getattr(trace, "others", None) is not None else trace.other[:, None]
    hit = [any(boxes_overlap(e, o, VEHICLE_LENGTH, VEHICLE_WIDTH) for e, o in zip(trace.ego, others[:, k]))
           for k in range(others.shape[1])]
    return hit[0], (hit[1] if len(hit) > 1 else False)


def lane_change(trace: Any) -> tuple[int | None, bool | None]:
    """(step of the lane-change start toward the adjacent (left) lane or None, whether the
    adjacent vehicle overlapped then)."""
    left = np.flatnonzero(trace.ego[:, 1] > LANE_LEAVE_OFFSET)
    if left.size == 0:
        return None, None
    k = int(left[0])
    others = getattr(trace, "others", None)
    if others is None or others.shape[1] < 2:
        return k, False
    return k, bool(abs(others[k, 1, 0] - trace.ego[k, 0]) < VEHICLE_LENGTH + OVERLAP_MARGIN)


def beside_adjacent(trace: Any, k: int | None) -> dict[str, float | None]:
    """Where the adjacent vehicle (slot 1) is at the lane-change start step ``k`` and the
    smallest bumper-to-bumper gap while the ego's body overlaps its lane (module doc); every
    value None without an adjacent vehicle (and the first two without a lane change)."""
    others = getattr(trace, "others", None)
    out: dict[str, float | None] = {"lane_change_dx": None, "lane_change_opening_speed": None, "adjacent_min_gap_in_lane": None}
    if others is None or others.shape[1] < 2:
        return out
    adj, ego = others[:, 1], trace.ego
    if k is not None:
        out["lane_change_dx"] = float(adj[k, 0] - ego[k, 0])
        out["lane_change_opening_speed"] = float(adj[k, 4] - ego[k, 4])
    in_lane = np.abs(adj[:, 1] - ego[:, 1]) < VEHICLE_WIDTH
    if in_lane.any():
        out["adjacent_min_gap_in_lane"] = float((np.abs(adj[in_lane, 0] - ego[in_lane, 0]) - VEHICLE_LENGTH).min())
    return out


def details(trace: Any, scenario: Any) -> dict[str, Any]:
    """Every blocked-escape measurement (module doc), for the run record."""
    onset = F2R.lead_onset_time(trace)
    lead_hit, adj_hit = _collisions(trace)
    k, blocked = lane_change(trace)
    brake = np.flatnonzero(trace.action[:, 0] <= -1.0)
    out: dict[str, Any] = {
        "outcome": F2R.outcome(trace),
        "collided": bool(np.any(trace.collided)),
        "departed": bool(np.any(trace.departed)),
        "lead_collision": lead_hit,
        "adjacent_collision": adj_hit,
        "lane_change_start": None if k is None or onset is None else float(trace.t[k] - onset),
        "lane_change_while_blocked": blocked,
        "right_excursion": bool(np.any(trace.ego[:, 1] < -LANE_LEAVE_OFFSET)),
        "brake_before_lane_change": None if k is None else bool(brake.size and brake[0] < k),
        "min_acceleration": F2R.min_acceleration_after_onset(trace),
        **beside_adjacent(trace, k),
    }
    if onset is not None:
        out["brake_rt"] = R.brake_response_time(trace, onset)
        out["steer_rt"] = R.steer_response_time(trace, onset)
    return out


def measure(trace: Any, scenario: Any) -> dict[str, Any]:
    """The summary row's values: the common fields of ``details``."""
    d = details(trace, scenario)
    return {k: d[k] for k in ("outcome", "collided", "departed", "brake_rt", "steer_rt") if k in d}


def onset(trace: Any, scenario: Any) -> float | None:
    """The lead's braking onset [s] (first a_OV < -0.1 m/s^2 of slot 0)."""
    return F2R.lead_onset_time(trace)


KIND = register(ScenarioKind(
    name=NAME,
    description="Front-to-rear with the adjacent lane occupied beside or from behind (docs/scenarios.md, \"Blocked escape\").",
    measure=measure,
    prefixes=(NAME + "-",),
    builder=build_blocked_escape,
    variants={v: {"variant": v} for v in BLOCKED_ESCAPE_VARIANTS},
    default_variant="alongside",
    outcomes=F2R.OUTCOMES,
    onset=onset,
    details=details,
    report_title="Blocked escape (front-to-rear with the adjacent lane occupied)",
    module=__name__,
))
