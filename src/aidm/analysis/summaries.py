"""One summary row per run: ``summarise(trace, scenario) -> dict``.

A dispatcher over the per-scenario measurement modules (``front_to_rear``,
``lateral_incursion``, ``intersection``, ``responses``); it computes nothing itself beyond
picking and renaming their results, so every definition lives (and is tested) there.

The row fields (``MEASUREMENT_FIELDS``; all times in seconds, accelerations in m/s^2, None
where the quantity does not occur or is not defined for the scenario):

- ``scenario``: ``front-to-rear``, ``lateral-incursion``, ``intersection``, ``benign`` or
  ``custom`` (``scenario_kind``: from the scenario's ``name``);
- ``scenario_variant``: ``steep`` / ``medium`` / ``shallow`` (lateral incursion), ``rs`` /
  ``rns`` (intersection), else None; ``speed`` [m/s] and ``gap`` [s]: the condition's values
  where it has them (front-to-rear: both; intersection: the ego speed), else None;
- ``outcome``: the scenario module's outcome class (front-to-rear ``front_to_rear.OUTCOMES``,
  lateral incursion and benign ``lateral_incursion.OUTCOMES``, intersection
  ``intersection.OUTCOMES``; custom scenarios: ``collision``, ``leave_road`` or ``none``);
- ``brake_rt`` / ``steer_rt``: threshold response times (``responses``: a_long < -1 m/s^2,
  |delta| > 0.0077 rad, interpolated) from the scenario's onset (front-to-rear: the lead's
  braking onset, first a_OV < -0.1 m/s^2; lateral incursion: the incursion trigger;
  intersection, benign and custom: ``meta["onset_time"]``);
- front-to-rear only (``front_to_rear.summary``): ``brake_onset``, ``perception_delay``,
  ``detection_prediction`` (when the true looming rate crosses the threshold, the delay the
  threshold mechanism predicts),
  ``first_replan_after_onset``, ``min_acceleration`` (the deposit-style proxies, docs/model.md §7.1) and
  ``brake_rt_fit``, ``decel_slope``, ``inverse_ttc_at_brake`` (the paper's piecewise-linear
  speed fit, docs/model.md §7.2–7.3);
- ``collided`` / ``departed``: the boxes overlapped / the ego left the road at some step.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from aidm.analysis import front_to_rear, intersection, lateral_incursion
from aidm.analysis import responses as R
from aidm.sim.trace import Trace

SCENARIO_KINDS = ("front-to-rear", "lateral-incursion", "intersection", "benign", "custom")

MEASUREMENT_FIELDS = (
    "scenario", "scenario_variant", "speed", "gap", "outcome", "brake_rt", "steer_rt", "brake_onset",
    "perception_delay", "detection_prediction", "first_replan_after_onset", "min_acceleration", "brake_rt_fit",
    "decel_slope", "inverse_ttc_at_brake", "collided", "departed",
)
"""The keys of ``summarise``'s result, in column order."""

FIT_FIELDS = ("brake_rt_fit", "decel_slope", "inverse_ttc_at_brake")


def scenario_kind(scenario: Any) -> str:
    """``SCENARIO_KINDS`` entry of a scenario, from its ``name`` (the names the builders of
    ``aidm.world.scenarios_lib`` give: ``front-to-rear``, ``lateral-incursion-<variant>``,
    ``intersection-<variant>``, ``benign``; anything else is ``custom``)."""
    name = str(getattr(scenario, "name", ""))
    if name == "front-to-rear":
        return "front-to-rear"
    if name.startswith("lateral-incursion-"):
        return "lateral-incursion"
    if name.startswith("intersection-"):
        return "intersection"
    if name == "benign":
        return "benign"
    return "custom"


def _finite_or_none(value: Any) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def describe_scenario(scenario: Any) -> dict[str, Any]:
    """``scenario``, ``scenario_variant``, ``speed``, ``gap`` of a scenario (no trace needed;
    rows of runs that failed carry these too)."""
    kind = scenario_kind(scenario)
    name = str(getattr(scenario, "name", ""))
    variant = None
    if kind in ("lateral-incursion", "intersection"):
        variant = name.split("-")[-1]
    condition = dict(getattr(scenario, "condition", {}) or {})
    return {
        "scenario": kind,
        "scenario_variant": variant,
        "speed": _finite_or_none(condition.get("speed")),
        "gap": _finite_or_none(condition.get("gap")),
    }


def _empty() -> dict[str, Any]:
    return {k: None for k in MEASUREMENT_FIELDS}


def summarise(trace: Trace, scenario: Any) -> dict[str, Any]:
    """The measurement fields of one run's summary row (``MEASUREMENT_FIELDS``; see module
    doc). ``scenario`` is the ``aidm.world.scenario.Scenario`` the trace was simulated in."""
    row = _empty()
    row.update(describe_scenario(scenario))
    kind = row["scenario"]
    row["collided"] = R.collided(trace)
    row["departed"] = R.departed(trace)
    if kind == "front-to-rear":
        m = front_to_rear.summary(trace)
        onset = front_to_rear.lead_onset_time(trace)
        for key in ("outcome", "brake_onset", "perception_delay", "detection_prediction", "first_replan_after_onset",
                    "min_acceleration") + FIT_FIELDS:
            row[key] = m[key]
        if onset is not None:
            row["brake_rt"] = R.brake_response_time(trace, onset)
            row["steer_rt"] = R.steer_response_time(trace, onset)
        row["collided"], row["departed"] = bool(m["collided"]), bool(m["departed"])
    elif kind in ("lateral-incursion", "benign"):
        m = lateral_incursion.summary(trace)
        row.update(outcome=m["outcome"], brake_rt=m["brake_rt"], steer_rt=m["steer_rt"], departed=bool(m["departed"]))
    elif kind == "intersection":
        m = intersection.summary(trace, onset=getattr(scenario, "onset_time", None))
        row.update(outcome=m["outcome"], brake_rt=m["brake_rt"], steer_rt=m["steer_rt"], departed=bool(m["departed"]))
    else:
        onset = R.onset_of(trace, getattr(scenario, "onset_time", None))
        row["brake_rt"] = R.brake_response_time(trace, onset)
        row["steer_rt"] = R.steer_response_time(trace, onset)
        row["outcome"] = "collision" if row["collided"] else ("leave_road" if row["departed"] else "none")
    for key in ("brake_rt", "steer_rt", "brake_onset", "perception_delay", "detection_prediction", "first_replan_after_onset",
                "min_acceleration") + FIT_FIELDS:
        row[key] = _finite_or_none(row[key])
    row["collided"] = bool(np.bool_(row["collided"]))
    row["departed"] = bool(np.bool_(row["departed"]))
    return row
