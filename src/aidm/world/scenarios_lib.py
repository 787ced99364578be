"""The paper's scenarios as instances of the scenario description (docs/scenarios.md).

``build(name, **kwargs)`` builds one by name from ``SCENARIOS``:

- ``front-to-rear(speed, gap)``: lead vehicle braking;
- ``lateral-incursion(variant)``: opposite-direction lateral incursion, ``steep`` / ``medium`` /
  ``shallow`` (path rule fitted to the paper's Fig. 4 Source Data);
- ``intersection(variant, speed)``: right turn into the ego's path, ``rs`` / ``rns``, ego speed
  14.66 / 15.50 / 16.33 m/s in the paper (geometry fitted to the Fig. 5 Source Data);
- ``benign()``: the lateral-incursion road with the oncoming vehicle simply passing in its
  own lane (the SI's benign scenario);
- ``blocked-escape(speed, gap, variant)``: front-to-rear with the adjacent lane empty
  (``none``), occupied beside the ego (``alongside``) or by a faster vehicle from behind
  (``approaching``); two other vehicles (issue 24).

docs/scenarios.md describes each (its sections "The paper's scenarios").

The same scenarios ship as TOML files (``aidm/scenarios/*.toml``, ``aidm.world.loader``).
``REFERENCE_PATHS`` holds the other vehicle's published example paths (the paper's Source
Data for Figs. 4 and 5: steep Exp_0-case=30, medium Exp_1-case=24, RS Exp_2-case=0, RNS
Exp_3-case=0) for checks and figures.
"""

from __future__ import annotations

import math
from typing import Callable

from aidm.world.geometry import LANE_WIDTH, VEHICLE_LENGTH, VEHICLE_WIDTH
from aidm.world.norms import LaneNorm, PavedNorm, RegionNorm, SpeedNorm, StopLineNorm
from aidm.world.road import ArcBand, Lane, Rect, StopLine, StraightRoad, fillet
from aidm.world.scenario import OtherVehicle, Scenario, VehicleInit
from aidm.world.scripts import BrakingScript, ConstantScript, IncursionScript, TimeTrigger, TTATrigger, TTCTrigger, TurnScript

# LANE_WIDTH, VEHICLE_LENGTH, VEHICLE_WIDTH (Paper Table 1) are aidm.world.geometry's, re-exported here.

# --- front-to-rear (docs/scenarios.md, "Front-to-rear") -----------------------------------


def front_to_rear(speed: float, gap: float, *, n_steps: int = 60, dt: float = 0.2) -> Scenario:
    """Lead vehicle braking (docs/scenarios.md, "Front-to-rear").

    Args:
      speed: common initial speed v0 of ego and lead [m/s], > 0.
      gap: bumper-to-bumper time gap [s], > 0; the lead centre starts at v0 * gap + 4.2 m
        (``VEHICLE_LENGTH``).
    """
    if not speed > 0:
        raise ValueError(f"speed must be > 0 m/s, got {speed}")
    if not gap > 0:
        raise ValueError(f"gap must be > 0 s, got {gap}")
    w, d, length = LANE_WIDTH, VEHICLE_WIDTH, VEHICLE_LENGTH
    road = StraightRoad(
        lane_width=w,
        lanes=(Lane(centre_y=0.0, direction=1), Lane(centre_y=w, direction=1)),
        edge_right_y=-w / 2,
        edge_left_y=1.5 * w,
    )
    return Scenario(
        name="front-to-rear",
        dt=dt,
        n_steps=n_steps,
        road=road,
        ego=VehicleInit(x=0.0, y=0.0, v=speed),
        other=VehicleInit(x=speed * gap + length, y=0.0, v=speed),
        other_script=BrakingScript(),
        other_norms=(LaneNorm(centre_y=0.0, normal_half_width=(w - d) / 2, marginal_width=0.2 * d),),
        onset_time=0.8,
        driver_overrides={"prediction": {"w_sd_model": 0.0045}},
        condition={"speed": speed, "gap": gap},
    )


BLOCKED_ESCAPE_VARIANTS = ("none", "alongside", "approaching")
"""The adjacent lane of the blocked-escape scenario: empty, a vehicle beside the ego at its
speed, or a vehicle one car length behind the ego (bumper to bumper) 5 m/s faster."""

APPROACH_SPEED_EXCESS = 5.0
"""m/s: the ``approaching`` vehicle's speed above the ego's (issue 24)."""


def blocked_escape(speed: float, gap: float, variant: str = "alongside", *, n_steps: int = 60, dt: float = 0.2) -> Scenario:
    """The front-to-rear conflict with the adjacent (left) lane occupied (docs/scenarios.md,
    "Blocked escape"): the lead of ``front_to_rear(speed, gap)`` (slot 0) and, unless
    ``variant`` is ``"none"``, a vehicle in the adjacent lane at constant speed (slot 1):
    ``alongside`` beside the ego at its speed, ``approaching`` one car length behind it
    (bumper to bumper) ``APPROACH_SPEED_EXCESS`` faster. The driver expects the adjacent
    vehicle to keep its lane and speed. ``speed`` [m/s], ``gap`` [s] as in ``front_to_rear``.
    """
    if variant not in BLOCKED_ESCAPE_VARIANTS:
        raise ValueError(f"unknown blocked-escape variant {variant!r}; choose one of {', '.join(BLOCKED_ESCAPE_VARIANTS)}")
    base = front_to_rear(speed, gap, n_steps=n_steps, dt=dt)
    w, d, length = LANE_WIDTH, VEHICLE_WIDTH, VEHICLE_LENGTH
    others = [OtherVehicle(start=base.other, script=base.other_script, norms=base.other_norms)]
    if variant != "none":
        x0, v0 = (0.0, speed) if variant == "alongside" else (-2 * length, speed + APPROACH_SPEED_EXCESS)
        others.append(OtherVehicle(
            start=VehicleInit(x=x0, y=w, v=v0), script=ConstantScript(),
            norms=(LaneNorm(centre_y=w, normal_half_width=(w - d) / 2, marginal_width=0.2 * d), SpeedNorm(v_ref=v0)),
        ))
    data = base.model_dump(exclude={"other", "other_script", "other_norms", "others"})
    return Scenario(**{**data, "name": f"blocked-escape-{variant}", "road": base.road, "others": tuple(others),
                       "description": f"Front-to-rear with the adjacent lane {variant if variant != 'none' else 'empty'}."})


# --- lateral incursion (docs/scenarios.md, "Lateral incursion") ----------------------------

INCURSION_SPEED = 17.88
"""m/s, both vehicles (40 mph)."""
INCURSION_TTC = 5.15
"""s, the incursion trigger (ttc_trigger)."""
INCURSION_TRIGGER_TIME = 0.4
"""s, the trigger time when nobody reacts before it (TTC = 5.15 s exactly at t = 0.4 s)."""
INCURSION_VARIANTS = {"steep": -0.8, "medium": 0.0, "shallow": 0.9}
"""rel_target: OV centre offset from the ego-lane centre at nominal contact, in half-lane widths."""
SHOULDER = 1.0
"""m, paved shoulder beyond each outer lane edge of the two-lane road (our choice; the road
edges are not in the sources, docs/scenarios.md)."""


def _two_way_road(shoulder: float) -> StraightRoad:
    w = LANE_WIDTH
    return StraightRoad(
        lane_width=w,
        lanes=(Lane(centre_y=0.0, direction=1), Lane(centre_y=w, direction=-1)),
        edge_right_y=-w / 2 - shoulder,
        edge_left_y=1.5 * w + shoulder,
    )


def _oncoming_norms() -> tuple:
    w, d = LANE_WIDTH, VEHICLE_WIDTH
    return (
        LaneNorm(centre_y=w, normal_half_width=(w - d) / 2, marginal_width=0.2 * d),
        SpeedNorm(v_ref=INCURSION_SPEED),
    )


def _oncoming_start() -> float:
    """OV centre x at t = 0: 4.2 + (5.15 + 0.4) * 2 * 17.88 = 202.668 m (simulation_oncoming.py:439)."""
    return VEHICLE_LENGTH + (INCURSION_TTC + INCURSION_TRIGGER_TIME) * 2 * INCURSION_SPEED


def lateral_incursion(variant: str = "medium", *, n_steps: int = 60, dt: float = 0.2, shoulder: float = SHOULDER) -> Scenario:
    """Opposite-direction lateral incursion (docs/scenarios.md, "Lateral incursion").

    Args:
      variant: ``steep`` (rel_target -0.8), ``medium`` (0.0) or ``shallow`` (+0.9).
      n_steps, dt: duration (60 steps of 0.2 s, as the Source Data runs).
      shoulder: paved shoulder width beyond each outer lane edge [m] (our choice).
    """
    if variant not in INCURSION_VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(INCURSION_VARIANTS)}, got {variant!r}")
    rel = INCURSION_VARIANTS[variant]
    return Scenario(
        name=f"lateral-incursion-{variant}",
        description=f"Opposite-direction lateral incursion, {variant} variant (rel_target {rel:+g}): the oncoming vehicle "
        "steers into the ego lane at TTC 5.15 s in two pulses and then drives straight (docs/scenarios.md, \"Lateral incursion\").",
        dt=dt,
        n_steps=n_steps,
        road=_two_way_road(shoulder),
        ego=VehicleInit(x=0.0, y=0.0, theta=0.0, v=INCURSION_SPEED),
        other=VehicleInit(x=_oncoming_start(), y=LANE_WIDTH, theta=math.pi, v=INCURSION_SPEED),
        other_script=IncursionScript(rel_target=rel, trigger=TTCTrigger(ttc=INCURSION_TTC, contact_distance=VEHICLE_LENGTH)),
        other_norms=_oncoming_norms(),
        onset_time=INCURSION_TRIGGER_TIME,
        driver_overrides={},
        condition={"rel_target": rel},
    )


def benign(*, n_steps: int = 60, dt: float = 0.2, shoulder: float = SHOULDER) -> Scenario:
    """Benign control (docs/scenarios.md, "Benign control"): the lateral-incursion road and start, the
    oncoming vehicle keeps its lane and speed. ``onset_time`` is the incursion's trigger time
    (0.4 s), so any brake or steer response counts from the same instant."""
    return Scenario(
        name="benign",
        description="Benign control: the lateral-incursion road and initial states, the oncoming vehicle simply passes in its own lane at constant speed (docs/scenarios.md, \"Benign control\").",
        dt=dt,
        n_steps=n_steps,
        road=_two_way_road(shoulder),
        ego=VehicleInit(x=0.0, y=0.0, theta=0.0, v=INCURSION_SPEED),
        other=VehicleInit(x=_oncoming_start(), y=LANE_WIDTH, theta=math.pi, v=INCURSION_SPEED),
        other_script=ConstantScript(),
        other_norms=_oncoming_norms(),
        onset_time=INCURSION_TRIGGER_TIME,
        driver_overrides={},
        condition={},
    )


# --- intersection (docs/scenarios.md, "Intersection, right turn into path") -----------------

INTERSECTION_SPEEDS = (14.66, 15.50, 16.33)
"""m/s, ego initial speeds of the paper (32 repetitions each)."""
OV_TURN_SPEED = 6.802
"""m/s, the turning vehicle's speed (RNS throughout; RS after accelerating at 0.15 g)."""
OV_ACCEL = 1.4715
"""m/s^2, RS acceleration from rest (0.15 g)."""
CONFLICT_X = 4.808
"""m, reference point on the ego's road: RS at 15.5 m/s starts at -66.492 = 4.808 - 4.6 * 15.5."""
EGO_LEAD_TIME = {"rs": 4.6, "rns": (CONFLICT_X + 37.871) / 15.5}
"""s, the ego's time to reach CONFLICT_X at t = 0 (the Source Data starts at 15.5 m/s:
x0 = -66.492 RS, -37.871 RNS); x0(v) = CONFLICT_X - lead * v reproduces the OSF x0 table
(-62.7/-66.5/-70.3 and -35.6/-37.9/-40.1 m) to within 0.07 m."""
RS_WAIT_Y = -13.922
"""m, RS waiting position (centre) on x = 0."""
RNS_START_Y = -18.712
"""m, RNS centre at t = 0 on x = 0."""
STOP_LINE_Y = -11.82
"""m, the OV's stop line: the waiting RS vehicle's front bumper (at -11.822) is at it (Ziraldo
et al.: front bumper at the stop bar), 2 mm behind it."""
RS_TRIGGER_TTA = 4.2
"""s, RS starts when the ego's time to arrive at CONFLICT_X falls to 4.2 s (t = 0.4 s; 4.0 s
at its first visible motion, t = 0.6 s)."""
RNS_STEER_TIME = 0.6
"""s, RNS starts steering on the step 0.6 -> 0.8 s."""
TURN_RAMPS = {"rs": (3.5, 4.2), "rns": (5.2, 5.4)}
"""m, steering ramp-in / ramp-out lengths of the turn, fitted to the two example paths."""
CURB_RADIUS = 12.0
"""m, curb-return radius of the junction's south-east corner (our choice; clears the turning
vehicle's inner body edge in both example paths)."""
TURN_CORRIDOR_RADIUS = 14.0
"""m, nominal radius of the turning corridor (arc tangent to x = 0 and y = 0)."""
CROSS_ROAD_LENGTH = 80.0
"""m, how far south the modelled cross road extends from the ego road's edge."""


def intersection_start_x(variant: str, speed: float) -> float:
    """Ego initial centre x [m] for the variant and speed (docs/scenarios.md)."""
    return CONFLICT_X - EGO_LEAD_TIME[variant] * speed


def intersection_onset(variant: str) -> float:
    """The intersection onset [s]: the moment the OV's front bumper crosses its stop line
    (RS: it waits with the bumper at the line, so the start of its motion)."""
    if variant == "rs":
        return 0.4
    return (STOP_LINE_Y - (RNS_START_Y + VEHICLE_LENGTH / 2)) / OV_TURN_SPEED


def intersection_road(curb_radius: float = CURB_RADIUS) -> StraightRoad:
    """Ego road (two +x lanes, the left one the escape lane) with the cross road from the right,
    the corner fillet, the OV's stop line and the turning-corridor regions."""
    w, d = LANE_WIDTH, VEHICLE_WIDTH
    half, normal, margin = w / 2, (w - d) / 2, 0.2 * d
    rc = TURN_CORRIDOR_RADIUS
    approach = Rect(name="approach", x_min=-normal, x_max=normal, y_min=-half - CROSS_ROAD_LENGTH, y_max=-rc)
    turn = ArcBand(name="turn", centre=(rc, -rc), r_inner=rc - normal, r_outer=rc + normal, angle_start=math.pi / 2, angle_end=math.pi)
    exit_ = Rect(name="exit", x_min=rc, x_max=rc + 400.0, y_min=-normal, y_max=normal)
    return StraightRoad(
        lane_width=w,
        lanes=(Lane(centre_y=0.0, direction=1), Lane(centre_y=w, direction=1)),
        edge_right_y=-half,
        edge_left_y=1.5 * w,
        paved=(
            Rect(name="cross_road", x_min=-1.5 * w, x_max=half, y_min=-half - CROSS_ROAD_LENGTH, y_max=-half),
            fillet((half, -half), curb_radius, (1, -1), name="corner_fillet"),
        ),
        stop_lines=(StopLine(name="ov_stop", start=(-half, STOP_LINE_Y), end=(half, STOP_LINE_Y), heading=math.pi / 2),),
        regions=(
            approach,
            turn,
            exit_,
            Rect(name="approach_marginal", x_min=-normal - margin, x_max=normal + margin, y_min=approach.y_min, y_max=-rc),
            ArcBand(name="turn_marginal", centre=(rc, -rc), r_inner=rc - normal - margin, r_outer=rc + normal + margin,
                    angle_start=math.pi / 2, angle_end=math.pi),
            Rect(name="exit_marginal", x_min=rc, x_max=rc + 400.0, y_min=-normal - margin, y_max=normal + margin),
        ),
    )


def intersection(variant: str = "rs", speed: float = 15.5, *, n_steps: int = 50, dt: float = 0.2, curb_radius: float = CURB_RADIUS) -> Scenario:
    """Right turn into the ego's path (docs/scenarios.md, "Intersection, right turn into path").

    Args:
      variant: ``rs`` (the OV waits at its stop line and starts when the ego is 4.2 s from the
        conflict reference) or ``rns`` (it approaches at 6.802 m/s and turns without stopping).
      speed: ego initial speed [m/s] (paper: 14.66, 15.50, 16.33); sets the ego start x.
      n_steps, dt: duration (50 steps of 0.2 s, as the Source Data runs).
      curb_radius: corner fillet radius [m] (our choice).
    """
    if variant not in EGO_LEAD_TIME:
        raise ValueError(f"variant must be one of rs, rns, got {variant!r}")
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be a finite number > 0 m/s, got {speed}")
    road = intersection_road(curb_radius)
    s_in, s_out = TURN_RAMPS[variant]
    if variant == "rs":
        other = VehicleInit(x=0.0, y=RS_WAIT_Y, theta=math.pi / 2, v=0.0)
        trigger = TTATrigger(x=CONFLICT_X, tta=RS_TRIGGER_TTA)
    else:
        other = VehicleInit(x=0.0, y=RNS_START_Y, theta=math.pi / 2, v=OV_TURN_SPEED)
        trigger = TimeTrigger(t=RNS_STEER_TIME)
    script = TurnScript(trigger=trigger, direction="right", exit_heading=0.0, exit_lateral=0.0, entry_length=s_in,
                        exit_length=s_out, accel=OV_ACCEL, v_target=OV_TURN_SPEED)
    norms = (
        StopLineNorm(line=road.stop_line("ov_stop"), protected=(road.strip(),), length=VEHICLE_LENGTH),
        RegionNorm(normal=tuple(road.region(n) for n in ("approach", "turn", "exit")),
                   marginal=tuple(road.region(n) for n in ("approach_marginal", "turn_marginal", "exit_marginal"))),
        PavedNorm(regions=road.paved_area(), length=VEHICLE_LENGTH, width=VEHICLE_WIDTH),
    )
    label = variant.upper()
    return Scenario(
        name=f"intersection-{variant}",
        description=f"Intersection, right turn into path, {label}: a vehicle from the right turns right into the ego lane "
        "without yielding; the ego approaches on green with an escape lane to its left (docs/scenarios.md, \"Intersection, right turn into path\").",
        dt=dt,
        n_steps=n_steps,
        road=road,
        ego=VehicleInit(x=intersection_start_x(variant, speed), y=0.0, theta=0.0, v=speed),
        other=other,
        other_script=script,
        other_norms=norms,
        onset_time=intersection_onset(variant),
        # Crossing traffic: the code's aligned conflict box cannot represent a vehicle at 90
        # degrees (the released per-scenario reward code is not reported); use the OV's box
        # rotated into the ego frame (docs/model_choices.md, "Collision geometry").
        driver_overrides={"preferences": {"collision_geometry": "heading-aware"}},
        condition={"speed": speed},
    )


SCENARIOS: dict[str, Callable[..., Scenario]] = {
    "front-to-rear": front_to_rear,
    "lateral-incursion": lateral_incursion,
    "intersection": intersection,
    "benign": benign,
    "blocked-escape": blocked_escape,
}

from aidm.world.occluded_crossing import occluded_crossing  # noqa: E402  (issue 25: its own module)

SCENARIOS["occluded-crossing"] = occluded_crossing


def build(name: str, **kwargs) -> Scenario:
    """Build a scenario by registry name (``SCENARIOS``) with its keyword arguments."""
    try:
        builder = SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}") from None
    return builder(**kwargs)


# --- published example paths (t [s], x [m], y [m] of the OV centre) -------------------------

REFERENCE_PATHS: dict[str, tuple[tuple[float, float, float], ...]] = {
    # Fig. 4 Source Data, Exp_0-case=30; y after 4.8 s extrapolated along the final heading there
    "steep": (
        (0.0, 202.668, 3.650), (0.2, 199.092, 3.650), (0.4, 195.516, 3.650), (0.6, 191.940, 3.646), (0.8, 188.362, 3.630),
        (1.0, 184.783, 3.594), (1.2, 181.207, 3.537), (1.4, 177.633, 3.466), (1.6, 174.059, 3.390), (1.8, 170.485, 3.310),
        (2.0, 166.912, 3.226), (2.2, 163.338, 3.140), (2.4, 159.762, 3.053), (2.6, 156.185, 2.957), (2.8, 152.605, 2.833),
        (3.0, 149.026, 2.662), (3.2, 145.449, 2.423), (3.4, 141.874, 2.114), (3.6, 138.300, 1.777), (3.8, 134.724, 1.446),
        (4.0, 131.147, 1.116), (4.2, 127.570, 0.786), (4.4, 123.994, 0.456), (4.6, 120.417, 0.125), (4.8, 116.841, -0.205),
        (5.0, 113.264, -0.535), (5.2, 109.687, -0.866), (5.4, 106.111, -1.196), (5.6, 102.534, -1.526), (5.8, 98.957, -1.856),
        (6.0, 95.381, -2.187), (7.0, 77.498, -3.838), (8.0, 59.615, -5.489), (9.0, 41.731, -7.141), (10.0, 23.848, -8.792),
        (11.0, 5.965, -10.444),
    ),
    # Fig. 4 Source Data, Exp_1-case=24, stored values
    "medium": (
        (0.0, 202.668, 3.650), (0.2, 199.092, 3.650), (0.4, 195.516, 3.650), (0.6, 191.939, 3.641), (0.8, 188.360, 3.605),
        (1.0, 184.780, 3.537), (1.2, 181.202, 3.444), (1.4, 177.625, 3.333), (1.6, 174.048, 3.212), (1.8, 170.474, 3.090),
        (2.0, 166.901, 2.966), (2.2, 163.329, 2.842), (2.4, 159.753, 2.720), (2.6, 156.176, 2.600), (2.8, 152.601, 2.473),
        (3.0, 149.026, 2.335), (3.2, 145.451, 2.178), (3.4, 141.877, 2.000), (3.6, 138.302, 1.813), (3.8, 134.726, 1.628),
        (4.0, 131.150, 1.443), (4.2, 127.574, 1.258), (4.4, 123.998, 1.073), (4.6, 120.422, 0.888), (4.8, 116.846, 0.703),
        (5.0, 113.270, 0.518), (5.2, 109.693, 0.333), (5.4, 106.117, 0.148), (5.6, 102.541, -0.037), (5.8, 98.965, -0.222),
        (6.0, 95.389, -0.407), (7.0, 77.508, -1.333), (8.0, 59.628, -2.258), (9.0, 41.747, -3.183), (10.0, 23.867, -4.108),
        (11.0, 5.986, -5.033),
    ),
    # Fig. 5 Source Data, Exp_2-case=0, y rebuilt from v, theta, delta (anchored at 3.4 s)
    "rs": (
        (0.0, 0.000, -13.922), (0.2, 0.000, -13.922), (0.4, 0.000, -13.922), (0.6, 0.000, -13.893), (0.8, 0.001, -13.805),
        (1.0, 0.003, -13.658), (1.2, 0.008, -13.453), (1.4, 0.017, -13.189), (1.6, 0.035, -12.866), (1.8, 0.068, -12.485),
        (2.0, 0.120, -12.047), (2.2, 0.195, -11.553), (2.4, 0.298, -11.004), (2.6, 0.437, -10.402), (2.8, 0.622, -9.751),
        (3.0, 0.867, -9.057), (3.2, 1.177, -8.325), (3.4, 1.552, -7.557), (3.6, 1.996, -6.760), (3.8, 2.520, -5.941),
        (4.0, 3.139, -5.117), (4.2, 3.862, -4.301), (4.4, 4.693, -3.506), (4.6, 5.635, -2.749), (4.8, 6.691, -2.050),
        (5.0, 7.853, -1.411), (5.2, 9.092, -0.855), (5.4, 10.383, -0.422), (5.6, 11.712, -0.130), (5.8, 13.061, 0.049),
        (6.0, 14.418, 0.144), (6.2, 15.778, 0.176), (6.4, 17.139, 0.176), (6.6, 18.499, 0.158), (6.8, 19.859, 0.127),
        (7.0, 21.219, 0.093), (8.0, 28.020, 0.062), (9.0, 34.822, 0.017),
    ),
    # Fig. 5 Source Data, Exp_3-case=0, y rebuilt (anchored at the recorded position at 1.6 s)
    "rns": (
        (0.0, 0.000, -18.712), (0.2, 0.000, -17.352), (0.4, 0.000, -15.991), (0.6, 0.000, -14.631), (0.8, 0.047, -13.272),
        (1.0, 0.203, -11.920), (1.2, 0.472, -10.587), (1.4, 0.855, -9.281), (1.6, 1.338, -8.009), (1.8, 1.925, -6.781),
        (2.0, 2.644, -5.624), (2.2, 3.496, -4.560), (2.4, 4.455, -3.592), (2.6, 5.512, -2.731), (2.8, 6.651, -1.982),
        (3.0, 7.861, -1.357), (3.2, 9.125, -0.849), (3.4, 10.425, -0.446), (3.6, 11.754, -0.155), (3.8, 13.102, 0.030),
        (4.0, 14.459, 0.132), (4.2, 15.818, 0.168), (4.4, 17.179, 0.167), (4.6, 18.539, 0.143), (4.8, 19.899, 0.107),
        (5.0, 21.259, 0.071), (5.2, 22.619, 0.040), (5.4, 23.979, 0.016), (5.6, 25.339, -0.002), (5.8, 26.700, -0.015),
        (6.0, 28.060, -0.018), (6.2, 29.420, -0.003), (6.4, 30.780, 0.027), (6.6, 32.141, 0.044), (6.8, 33.501, 0.051),
        (7.0, 34.861, 0.062), (8.0, 41.663, 0.085), (9.0, 48.465, 0.027),
    ),
}

REFERENCE_STEER_RATES: dict[str, tuple[float, ...]] = {
    # the OV's steering rate [rad/s] that produced the state at t = 0, 0.2, ..., 3.6 s (backward
    # looking, Fig. 4 Source Data); 0 afterwards
    "steep": (0.0, 0.0, 0.0, 0.01310, 0.01388, 0.00639, 0.0, -0.02072, -0.00393, -0.00282, -0.00025, -0.00324, -0.00089,
              0.02680, 0.03026, 0.03452, 0.03011, -0.03033, -0.09286),
    "medium": (0.0, 0.0, 0.0, 0.03208, 0.01843, -0.00360, -0.00980, -0.01224, -0.01822, -0.00268, -0.00205, -0.00321,
               -0.00473, 0.00896, 0.01197, 0.00864, 0.01218, -0.00634, -0.02939),
}
