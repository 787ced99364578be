"""The occluded-crossing scenario (issue 25; docs/scenarios.md, "Occluded crossing").

The ego drives at ``EGO_SPEED`` in the right lane of a two-way road and passes a bus stopped
on the parking strip at the kerb. In front of the bus, out of the ego's sight, a pedestrian may
wait. ``present``: a pedestrian waits there and steps out at ``STEP_OUT_TIME`` toward the road,
timed so that it comes into sight (crosses the bus's lane-side edge) ``SIGHT_LEAD`` s before an
ego that kept ``EGO_SPEED`` would reach it: at 10 m/s that is 15 m, close to the 13.3 m an ego
needs to stop with a 0.5-s reaction and 6 m/s^2 (critical, not impossible). ``absent``: nobody
is there; the driver cannot know which (its prior: ``aidm.world.visibility.HiddenPrior``).

Every value is our choice (the Supplementary demonstration of the paper is not available;
Engström et al. 2024 give only the qualitative set-up and the speed preference of 10 m/s).
The bus is also the driver's visible slot-0 road user (standing, no norms expected of it).
"""

from __future__ import annotations

import math

from aidm.world.geometry import LANE_WIDTH, VEHICLE_LENGTH
from aidm.world.road import Lane, StraightRoad
from aidm.world.scenario import HiddenUser, OtherVehicle, Scenario, VehicleInit
from aidm.world.scripts import ConstantScript, SteeringProfileScript, TimeTrigger
from aidm.world.visibility import HiddenPrior, Occluder

VARIANTS = ("present", "absent")
EGO_SPEED = 10.0
"""m/s: the ego's initial (and desired) speed: Engström et al. 2024's speed preference mu_v."""
PARKING_STRIP = 3.0
"""m: paved parking strip beyond the right lane edge (where the bus stands)."""
BUS_X, BUS_LENGTH, BUS_WIDTH = 80.0, 12.0, 2.55
"""m: the bus's rear end x, its length and width (a city bus). The rear end 80 m ahead of the
ego's start (8 s at 10 m/s): with it at 50 m the driver's evidence reached 0.62 of the re-plan
threshold before the pavement came into sight (seed 0, measured), so no model re-planned and
the hold plan of t = 0 was driven past the bus unchanged; the longer approach leaves the
evidence accumulator time to reach its threshold (for every model alike)."""
BUS_KERB_GAP = 0.2
"""m: between the bus's right side and the road's right edge (the kerb)."""
PED_AHEAD_OF_BUS = 1.0
"""m: the waiting pedestrian's centre ahead of the bus's front end."""
PED_Y = -3.2
"""m: the waiting pedestrian's centre y (behind the bus's lane-side edge, unseen from the lane)."""
PED_SPEED, PED_ACCEL = 1.4, 2.0
"""m/s, m/s^2: the pedestrian's walking speed and the acceleration that reaches it."""
SIGHT_LEAD = 1.5
"""s: the pedestrian comes into sight this long before an ego at EGO_SPEED reaches it."""
HIDDEN_REGION_DEPTH = 4.0
"""m: the driver's hidden region extends this far ahead of the bus's front end (x)."""
N_STEPS = 60
"""steps of 0.2 s (12 s, as the paper's runs: an ego at 10 m/s passes the bus's front at 9.2 s)."""


def road() -> StraightRoad:
    w = LANE_WIDTH
    return StraightRoad(lane_width=w, lanes=(Lane(centre_y=0.0, direction=1), Lane(centre_y=w, direction=-1)),
                        edge_right_y=-w / 2 - PARKING_STRIP, edge_left_y=1.5 * w + 1.0)


def bus() -> Occluder:
    y_min = -LANE_WIDTH / 2 - PARKING_STRIP + BUS_KERB_GAP
    return Occluder(name="bus", x_min=BUS_X, x_max=BUS_X + BUS_LENGTH, y_min=y_min, y_max=y_min + BUS_WIDTH)


def step_out_time(ego_speed: float = EGO_SPEED) -> float:
    """s: when the pedestrian starts walking (module doc): it crosses the bus's lane-side edge
    ``SIGHT_LEAD`` s before the front of an ego keeping ``ego_speed`` reaches the pedestrian's
    back (its centre minus half its body length)."""
    b, prior = bus(), HiddenPrior(region=bus())
    ped_x = b.x_max + PED_AHEAD_OF_BUS
    t_contact = (ped_x - prior.body_length / 2 - VEHICLE_LENGTH / 2) / ego_speed
    ramp = PED_SPEED / PED_ACCEL
    walk = b.y_max - PED_Y  # to the bus's lane-side edge
    t_walk = ramp + (walk - 0.5 * PED_ACCEL * ramp**2) / PED_SPEED
    return t_contact - SIGHT_LEAD - t_walk


STEP_OUT_TIME = round(step_out_time(), 1)
"""s: 6.4 (``step_out_time()`` = 6.41 s, on the 0.2-s grid)."""


def occluded_crossing(variant: str = "present", *, ego_speed: float = EGO_SPEED, presence_prior: float = 0.5,
                      n_steps: int = N_STEPS, dt: float = 0.2) -> Scenario:
    """The scenario of the module doc. ``presence_prior``: the driver's prior probability that
    someone waits in front of the bus (``HiddenPrior.presence_prior``)."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown occluded-crossing variant {variant!r}; choose one of {', '.join(VARIANTS)}")
    b = bus()
    region = Occluder(name="pavement ahead of the bus", x_min=b.x_max + 0.3, x_max=b.x_max + HIDDEN_REGION_DEPTH,
                      y_min=b.y_min, y_max=b.y_max - 0.3)
    prior = HiddenPrior(region=region, presence_prior=presence_prior)
    bus_vehicle = OtherVehicle(start=VehicleInit(x=(b.x_min + b.x_max) / 2, y=(b.y_min + b.y_max) / 2, v=0.0),
                               script=ConstantScript(), norms=())
    others = [bus_vehicle]
    if variant == "present":
        ped = OtherVehicle(
            start=VehicleInit(x=b.x_max + PED_AHEAD_OF_BUS, y=PED_Y, theta=math.pi / 2, v=0.0),
            script=SteeringProfileScript(trigger=TimeTrigger(t=STEP_OUT_TIME), t=(0.0, PED_SPEED / PED_ACCEL), omega=(0.0, 0.0),
                                         a=(PED_ACCEL, 0.0)),
            norms=())
        others.append(ped)
    return Scenario(
        name=f"occluded-crossing-{variant}",
        description=("Ego at {:g} m/s passes a bus stopped at the kerb; ".format(ego_speed)
                     + ("a pedestrian steps out from in front of it" if variant == "present" else "nobody is behind it")
                     + " (docs/scenarios.md, \"Occluded crossing\")."),
        dt=dt, n_steps=n_steps, road=road(),
        ego=VehicleInit(x=0.0, y=0.0, v=ego_speed),
        others=tuple(others),
        occluders=(b,),
        hidden=HiddenUser(prior=prior, index=1 if variant == "present" else None),
        onset_time=STEP_OUT_TIME,
        condition={"ego_speed": ego_speed, "presence_prior": presence_prior},
    )
