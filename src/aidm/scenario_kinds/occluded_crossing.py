"""Occluded crossing (issue 25): a bus at the kerb hides a pedestrian who may step out.

- **Scenarios**: ``occluded-crossing-{present,absent}``; builder
  ``aidm.world.occluded_crossing.occluded_crossing(variant)`` (docs/scenarios.md, "Occluded
  crossing"): slot 0 is the bus (also the occluder), the possibly hidden pedestrian is the
  driver's hidden road user (``aidm.agent.hidden``).
- **Onset**: the pedestrian's step-out time (``STEP_OUT_TIME``, in both variants).
- **Measurements**: ``measure`` gives the summary row's common fields (outcome ``collision``,
  ``leave_road`` or ``none``, the threshold brake / steer RTs from the onset, the flags);
  ``details`` adds ``FIELDS`` to the run record (not summary columns: the results store's
  schema stays as it is, as for the other multi-road-user kinds).
- **Report**: ``aidm.viz.occluded_crossing.report_sections``: the ``details`` measured again
  from the stored traces, mean +- SD per model and scenario variant, pedestrian outcome shares,
  and the speed / lateral-offset figure against the distance to the occluder.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aidm.analysis import responses as R
from aidm.scenario_kinds.registry import Field, ScenarioKind, register
from aidm.world.geometry import VEHICLE_LENGTH, VEHICLE_WIDTH
from aidm.world.occluded_crossing import STEP_OUT_TIME, VARIANTS
from aidm.world.occluded_crossing import occluded_crossing as build_occluded_crossing
from aidm.world.visibility import eye_point, occluder_array, visible

NAME = "occluded-crossing"
OUTCOMES = ("leave_road", "collision", "none")
PEDESTRIAN_OUTCOMES = ("collision", "stopped", "passed")
STOPPED_SPEED = 0.1
"""m/s: the ego 'stopped' for the pedestrian when slower than this before reaching its crossing line."""
RECOVERY_DELAY = 2.0
"""s: ``speed_after_sight`` is read this long after the hidden region first came into sight (an
ego near 10 m/s first sees it at about 9.1 s; the 60-step runs end at 11.8 s)."""

FIELDS = (
    Field("min_speed_before", float, "m/s", "minimum ego speed while its centre is short of the occluder's front end"),
    Field("lateral_offset_at_occluder", float, "m", "ego centre y (left +) when its centre first reaches the occluder's rear end"),
    Field("max_lateral_offset_before", float, "m", "largest ego centre y while its centre is short of the occluder's front end"),
    Field("first_visible_time", float, "s", "first time the hidden region's centre is in sight of the driver's eye"),
    Field("speed_at_sight", float, "m/s", "ego speed at first_visible_time"),
    Field("speed_after_sight", float, "m/s", "ego speed 2 s after first_visible_time (null: the run ended before)"),
    Field("pedestrian_outcome", str, None, "collision / stopped / passed (null: nobody there)"),
    Field("min_pedestrian_distance", float, "m", "smallest distance between the ego's and the pedestrian's bodies"),
    Field("epistemic_share", float, "-", "mean over re-plans of the epistemic term's share of the value gain of the chosen plan over the extended one"),
    Field("epistemic_gain", float, "nats", "mean over re-plans of the chosen plan's epistemic value minus the extended plan's"),
    Field("pragmatic_gain", float, "nats", "mean over re-plans of the chosen plan's pragmatic value minus the extended plan's"),
    Field("n_replans", int, None, "re-plans in the run"),
)


def _pedestrian(trace: Any, scenario: Any):
    h = scenario.hidden
    if h is None or h.index is None or getattr(trace, "others", None) is None:
        return None
    return trace.others[:, h.index]


def visibility_times(trace: Any, scenario: Any) -> np.ndarray:
    """(T,) bool: the hidden region's centre in sight of the driver's eye at each step."""
    prior = scenario.hidden.prior
    r = prior.region
    ex, ey = eye_point(trace.ego[:, 0], trace.ego[:, 1], trace.ego[:, 2], prior.eye_forward, prior.eye_left)
    return np.asarray(visible(ex, ey, (r.x_min + r.x_max) / 2, (r.y_min + r.y_max) / 2, occluder_array(scenario.occluders)))


def epistemic_gains(trace: Any) -> tuple[float | None, float | None, float | None, int]:
    """(share, epistemic gain, pragmatic gain, number of re-plans) over the re-plan steps.

    At a re-plan the trace holds the components of the chosen plan (``components_executed``)
    and of the plan it replaced, the extended previous plan (``components_reference``): the one
    alternative the trace records (the CEM's other candidates are not kept). Value = pragmatic
    sum + epistemic (minus the EFE); share = epistemic gain / value gain, averaged over the
    re-plans whose value gain is positive."""
    rep = np.asarray(trace.replanned, dtype=bool)
    if not rep.any():
        return None, None, None, 0
    exe, ref = trace.components_executed[rep], trace.components_reference[rep]
    d_ep = exe[:, 7] - ref[:, 7]
    d_prag = exe[:, :7].sum(axis=1) - ref[:, :7].sum(axis=1)
    total = d_ep + d_prag
    ok = total > 0
    share = float(np.mean(d_ep[ok] / total[ok])) if ok.any() else None
    return share, float(d_ep.mean()), float(d_prag.mean()), int(rep.sum())


def details(trace: Any, scenario: Any) -> dict[str, Any]:
    """Every occluded-crossing measurement (module doc), for the run record."""
    from aidm.world.collision import bodies_distance, bodies_overlap

    occ = scenario.occluders[0]
    x, y, v = trace.ego[:, 0], trace.ego[:, 1], trace.ego[:, 4]
    before = x < occ.x_max
    at_rear = np.flatnonzero(x >= occ.x_min)
    vis = visibility_times(trace, scenario)
    k_vis = int(np.flatnonzero(vis)[0]) if vis.any() else None
    t_vis = float(trace.t[k_vis]) if k_vis is not None else None
    k_after = None if t_vis is None else np.flatnonzero(trace.t >= t_vis + RECOVERY_DELAY - 1e-9)
    ped = _pedestrian(trace, scenario)
    ped_outcome, ped_dist = None, None
    if ped is not None:
        prior = scenario.hidden.prior
        body = (prior.body_length, prior.body_width)
        hit = any(bodies_overlap(e, (VEHICLE_LENGTH, VEHICLE_WIDTH), p, body) for e, p in zip(trace.ego, ped))
        crossing_x = ped[:, 0] - prior.body_width / 2
        short = (x + VEHICLE_LENGTH / 2) < crossing_x
        stopped = bool(np.any(short & (v < STOPPED_SPEED)))
        ped_outcome = "collision" if hit else ("stopped" if stopped else "passed")

        ped_dist = min(bodies_distance(e, (VEHICLE_LENGTH, VEHICLE_WIDTH), p, body) for e, p in zip(trace.ego, ped))
    share, d_ep, d_prag, n_rep = epistemic_gains(trace)
    collided, departed = bool(np.any(trace.collided)), bool(np.any(trace.departed))
    t0 = onset(trace, scenario)
    return {
        "outcome": "leave_road" if departed else ("collision" if collided else "none"),
        "collided": collided,
        "departed": departed,
        "brake_rt": R.brake_response_time(trace, t0),
        "steer_rt": R.steer_response_time(trace, t0),
        "min_speed_before": float(v[before].min()) if before.any() else None,
        "lateral_offset_at_occluder": float(y[at_rear[0]]) if at_rear.size else None,
        "max_lateral_offset_before": float(y[before].max()) if before.any() else None,
        "first_visible_time": t_vis,
        "speed_at_sight": float(v[k_vis]) if k_vis is not None else None,
        "speed_after_sight": float(v[k_after[0]]) if k_after is not None and k_after.size else None,
        "pedestrian_outcome": ped_outcome,
        "min_pedestrian_distance": ped_dist,
        "epistemic_share": share,
        "epistemic_gain": d_ep,
        "pragmatic_gain": d_prag,
        "n_replans": n_rep,
    }


def measure(trace: Any, scenario: Any) -> dict[str, Any]:
    """The summary row's values: the common fields of ``details``."""
    d = details(trace, scenario)
    return {k: d[k] for k in ("outcome", "collided", "departed", "brake_rt", "steer_rt")}


def onset(trace: Any, scenario: Any) -> float | None:
    """The pedestrian's step-out time [s] (the scenario's ``onset_time``)."""
    return R.onset_of(trace, getattr(scenario, "onset_time", STEP_OUT_TIME))


KIND = register(ScenarioKind(
    name=NAME,
    description="A bus at the kerb hides a pedestrian who may step out (docs/scenarios.md, \"Occluded crossing\").",
    measure=measure,
    prefixes=(NAME + "-",),
    builder=build_occluded_crossing,
    variants={v: {"variant": v} for v in VARIANTS},
    default_variant="present",
    outcomes=OUTCOMES,
    onset=onset,
    details=details,
    report_title="Occluded crossing (epistemic value where the driver cannot see)",
    report_sections="aidm.viz.occluded_crossing:report_sections",
    module=__name__,
))
