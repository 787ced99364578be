"""Eclipse SUMO integration: chosen SUMO vehicles driven by ``aidm.HumanDriver``.

``AIDMSumo`` runs a SUMO simulation (a ``.sumocfg`` file, or a shipped scenario of
``aidm.integrations.sumo_scenarios``) and drives the vehicles of one vehicle type (``aidm``
by default) or of given ids with one ``HumanDriver`` each (own seed); every other vehicle
stays SUMO-driven. One code path serves both connections: ``backend="libsumo"`` (SUMO in this
process, the fast path) and ``backend="traci"`` (a separate ``sumo`` / ``sumo-gui`` process,
e.g. for watching); both modules have the same functions.

Per SUMO step (``step_length`` 0.2 s, or 0.2 s / n: the driver's period must be a whole
number of SUMO steps; the command is held in between, as ``aidm.integrations.highway_env``
does):

1. one context subscription per aidm vehicle (``vehicle.subscribeContext``, range
   ``PERCEPTION_RANGE``) brings position, angle, speed, acceleration, lane, length and width
   of every vehicle around it in one call (not one call per vehicle per step);
2. every ``PERIOD`` = 0.2 s of the vehicle's own clock (t = 0 at its first step in the
   network) its driver is called with its own state and the states of the vehicles it
   perceives (below), in its driver frame;
3. the held command (acceleration [m/s^2], steering rate [rad/s]) is integrated by aidm's own
   kinematic bicycle (``aidm.world.vehicle.bicycle_step``, the driver's vehicle parameters:
   limits on a, steering rate, steering angle, speed) over the SUMO step, and the result is
   put into SUMO with ``vehicle.setSpeed`` (the new speed) and ``vehicle.moveToXY`` (the new
   front-bumper position and angle, ``keepRoute=1``: on the vehicle's route, at any lateral
   offset the sublane model allows).

Why ``moveToXY`` and not ``changeSublane``: ``changeSublane(latDist)`` asks SUMO's
lane-change model to move sideways at its own lateral speed (``maxSpeedLat``, its own
dynamics and checks), so the heading and steering of the human model would be lost and the
lateral path would be SUMO's. ``moveToXY`` places the body at the exact pose the bicycle
model reached (position and angle), so SUMO draws, records (FCD) and collision-checks what
the human model did. It needs the sublane model (``--lateral-resolution``, added as
``LATERAL_RESOLUTION`` when the configuration has none): without it SUMO keeps vehicles on
lane centres.

SUMO's own checks are off for aidm vehicles: ``speedMode 0`` (no safe speed, no accel/decel
limits, no right of way: the speed is exactly the model's) and ``laneChangeMode 0`` (no
strategic, cooperative, speed-gain or keep-right changes: the lateral motion is the model's
alone). Collisions are then possible and are SUMO's to report: the simulation runs with
``--collision.action warn`` (vehicles go on), ``--collision.mingap-factor 0`` (a collision is
a physical overlap, not an intrusion into ``minGap``) and ``--collision.check-junctions``;
``collision_output`` adds SUMO's collision XML. ``AIDMSumo.collisions`` lists the collisions
involving aidm vehicles, one entry per aidm vehicle and collision (SUMO reports an overlap
on every step it lasts; an entry spans ``time`` .. ``until``, ``steps`` SUMO steps), each with
a ``cause`` (``collision_cause``) read at first contact.

Frames (SUMO -> driver; every conversion is in ``EdgeFrame``):

- SUMO network coordinates: x east, y north [m]; a vehicle's position
  (``VAR_POSITION``, ``moveToXY``) is the middle of its FRONT bumper; its angle is in degrees
  clockwise from north (90 = east). The driver's positions are body centres: centre = front -
  length / 2 * (heading unit vector); the math heading is theta = radians(90 - angle).
- The driver frame of an aidm vehicle is that of its edge: x along the edge's rightmost lane
  (lane 0 in SUMO) from the start of that lane's shape, y to the left of it, so that lane 0 is
  centred on y = 0 and lane i on y = i w (aidm's convention), heading 0 along the edge and
  positive counter-clockwise. The road description (``RoadDescription``): the edge's lanes,
  all in the edge's direction (SUMO edges are one-way), one lane width, the road edges at the
  outer lane borders; the perceived vehicles' norms "keep to some lane" (``norms="any-lane"``,
  one compilation for every slot) or, with ``norms="own-lane"``, "keep your current lane"
  for each slot (recompiles when a perceived vehicle's lane changes; what the front-to-rear
  scenario uses, as ``aidm simulate front-to-rear`` does).
- Steering angle: SUMO vehicles have none; a SUMO vehicle is perceived with steering angle and
  steering rate 0, an aidm vehicle with its own (from its bicycle state). Accelerations are
  SUMO's ``VAR_ACCELERATION`` (clipped to the driver's ``vehicle.a_max``), speeds clipped to
  ``vehicle.v_max``.
- Body size: the driver's vehicle model takes the aidm vehicle's vType length and width (and
  assumes the vehicles it perceives have the same size, a limit of the model).

What is perceived (the K slots of the many-road-users driver, ``slots``, default 3; the choice
of ``select_slots``): slot 0 the leader (the nearest vehicle ahead within ``PERCEPTION_RANGE``
whose centre is in the ego's lane, whose body is laterally within ``PATH_MARGIN`` of the
ego's, or that cuts into the ego's lane within ``CONFLICT_HORIZON``; with none, a phantom
``PHANTOM_DISTANCE`` ahead in the ego's lane at its speed); slot 1 the nearest vehicle
ahead or alongside (centre ahead of the ego's rear bumper) in the lane to the left, slot 2 the
same in the lane to the right; further slots the next nearest vehicles ahead or alongside in
any lane. Vehicles behind, off the ego's road strip, on edges not collinear with the ego's,
and beyond the range are not perceived. A slot whose vehicle changes is re-attended
(``HumanDriver.attend(slot=...)``: a fresh belief from the first look at the new one).

Roads: straight multi-lane edges, and chains of collinear edges (junction internal lanes
included) within ``STRAIGHT_TOLERANCE`` [m] of one straight line and with the same lanes. On any
other lane (a curve, a turn, a lane count or width change) ``on_unsupported="error"`` (default)
raises ``UnsupportedRoadError`` naming the vehicle and the lane; ``"handback"`` hands the
vehicle back to SUMO's own model for the rest of its trip (default speed mode 31 and lane
change mode 1621, ``setSpeed(-1)``), logged in ``AIDMSumo.handbacks``.

Scripted SUMO vehicles (``scripts``): a ``BrakingSchedule`` per vehicle id makes a SUMO
vehicle brake like aidm's front-to-rear lead (``aidm.world.scripts.BrakingScript``: from
``t_start`` the deceleration ramps by ``jerk`` per 0.2 s to ``decel`` and holds to standstill)
through ``setSpeed`` with speed mode 0 (exact). ``RandomBraking`` makes the SUMO leader of an
aidm vehicle brake now and then (``slowDown``), for the dense-motorway scenario.

Outputs: ``traces()`` gives one ``aidm.sim.Trace`` per aidm vehicle (one row per driver call,
the same columns as ``aidm simulate``'s, ``others`` (T, K, 7) with NaN for empty slots,
``collided`` from SUMO's collisions, ``departed`` from the road edges), ``explain(id)`` the
driver's ``aidm.Explanation`` of its last call.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from aidm.api import HumanDriver, InputError, RoadDescription, VehicleState, any_lane_norm
from aidm.world.norms import LaneNorm
from aidm.world.road import Lane, StraightRoad

__all__ = [
    "AIDMSumo", "BrakingSchedule", "EdgeFrame", "RandomBraking", "Seen", "UnsupportedRoadError", "collision_cause", "select_slots",
    "sumo_binary",
]

PERIOD = 0.2
"""s: the driver's step (its parameters are calibrated for it)."""
PERCEPTION_RANGE = 200.0
"""m: radius of the context subscription; vehicles further away are not perceived."""
PHANTOM_DISTANCE = 200.0
"""m: with no leader, slot 0 holds a phantom vehicle this far ahead in the ego's lane at its speed."""
CONFLICT_HORIZON = 3.0
"""s: a vehicle whose centre enters the ego's lane within this time (constant lateral speed)
while still ahead is a cut-in, i.e. the leader (as in the highway-env integration)."""
PATH_MARGIN = 0.3
"""m: a vehicle ahead whose body comes laterally within this of the ego's is in its path."""
STRAIGHT_TOLERANCE = 0.05
"""m: a lane is on the ego's straight road if its shape lies within this of the frame's lane line
(direction and offset), i.e. a straight lane; anything else is an unsupported edge."""
LATERAL_RESOLUTION = 0.4
"""m: ``--lateral-resolution`` added when the configuration has none (the sublane model)."""
SPEED_MODE_OFF = 0
LANE_CHANGE_MODE_OFF = 0
SPEED_MODE_DEFAULT = 31
LANE_CHANGE_MODE_DEFAULT = 1621
_SUMO_OPTIONS = ("--collision.action", "warn", "--collision.mingap-factor", "0", "--collision.check-junctions", "true",
                 "--step-method.ballistic", "true", "--no-step-log", "true")
"""Always on: SUMO reports collisions (and lets vehicles go on), a collision is an overlap of
bodies, and positions advance ballistically (x += (v0 + v1) / 2 dt, as aidm's own vehicles
move; SUMO's default Euler update x += v1 dt would put SUMO's vehicles ahead of aidm's by
a dt / 2 per step)."""


_LIBSUMO_STARTED: list[bool] = []
"""Set once a libsumo simulation has started in this process (``AIDMSumo.start``)."""


class UnsupportedRoadError(InputError):
    """An aidm vehicle is on a lane the driver's straight-road model cannot describe."""


# ------------------------------------------------------------------------------------------
# SUMO itself
# ------------------------------------------------------------------------------------------


def sumo_binary(name: str = "sumo") -> str:
    """The path of a SUMO binary (``sumo``, ``sumo-gui``, ``netconvert``): the one of the
    ``eclipse-sumo`` wheel (``sumo.SUMO_HOME/bin``), else ``$SUMO_HOME/bin``, else ``PATH``."""
    homes = []
    try:
        import sumo as _sumo_wheel  # the eclipse-sumo wheel

        homes.append(_sumo_wheel.SUMO_HOME)
    except (ImportError, AttributeError):
        pass
    if os.environ.get("SUMO_HOME"):
        homes.append(os.environ["SUMO_HOME"])
    for home in homes:
        path = Path(home) / "bin" / name
        if path.exists():
            return str(path)
    found = shutil.which(name)
    if found is None:
        raise InputError("sumo", f"no {name} binary found: pip install -e '.[sumo]' (the eclipse-sumo wheel brings it)")
    return found


def _backend(name: str, gui: bool):
    """The connection module: ``libsumo`` (in-process) or ``traci`` (a SUMO process)."""
    if gui and name == "libsumo":
        name = "traci"  # libsumo from PyPI has no GUI: sumo-gui runs as its own process
    if name not in ("libsumo", "traci"):
        raise InputError("backend", f"must be 'libsumo' or 'traci', got {name!r}")
    try:
        if name == "libsumo":
            import libsumo as module
        else:
            import traci as module
        import traci.constants  # noqa: F401  (the variable ids; the same for libsumo)
    except ImportError as e:
        raise InputError("backend", f"{name} is not installed: pip install -e '.[sumo]' ({e})") from None
    return module


# ------------------------------------------------------------------------------------------
# Frames
# ------------------------------------------------------------------------------------------


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class EdgeFrame:
    """The driver frame of one straight SUMO edge (module doc, "Frames").

    ``origin`` (2,): the start of lane 0's shape [m, SUMO x/y]; ``u`` (2,): unit vector along
    the edge; ``n`` (2,): unit vector to its left; ``n_lanes``, ``lane_width`` [m]."""

    origin: tuple[float, float]
    u: tuple[float, float]
    n: tuple[float, float]
    n_lanes: int
    lane_width: float
    edge: str

    @classmethod
    def from_lanes(cls, edge: str, shapes: Sequence[Sequence[tuple[float, float]]], widths: Sequence[float]) -> "EdgeFrame":
        """From the shapes (SUMO x/y points, lane 0 first) and widths of an edge's lanes;
        ``UnsupportedRoadError`` unless they are straight, parallel and of one width."""
        p = np.asarray(shapes[0], dtype=float)
        d = p[-1] - p[0]
        length = float(np.hypot(*d))
        if length <= 0:
            raise UnsupportedRoadError("road", f"edge {edge!r} has a lane of length 0")
        u = d / length
        n = np.array([-u[1], u[0]])
        frame = cls((float(p[0, 0]), float(p[0, 1])), (float(u[0]), float(u[1])), (float(n[0]), float(n[1])), len(shapes),
                    float(widths[0]), edge)
        if max(widths) - min(widths) > 1e-6:
            raise UnsupportedRoadError("road", f"edge {edge!r} has lanes of different widths ({', '.join(f'{w:g}' for w in widths)} m); "
                                               "the driver's road has one width")
        for i, shape in enumerate(shapes):
            if not frame.holds(shape, i):
                raise UnsupportedRoadError("road", f"lane {i} of edge {edge!r} is not straight and parallel to lane 0 "
                                                   f"within {STRAIGHT_TOLERANCE} m")
        return frame

    def holds(self, shape: Sequence[tuple[float, float]], index: int) -> bool:
        """Whether a lane shape lies on this frame's line of lane ``index`` (y = index w)
        within ``STRAIGHT_TOLERANCE`` (a straight, collinear lane)."""
        pts = np.asarray(shape, dtype=float) - np.asarray(self.origin)
        y = pts @ np.asarray(self.n)
        return bool(np.all(np.abs(y - index * self.lane_width) <= STRAIGHT_TOLERANCE))

    @property
    def phi(self) -> float:
        """The edge's direction, math angle [rad] (counter-clockwise from SUMO's +x, east)."""
        return math.atan2(self.u[1], self.u[0])

    def road(self, vehicle_width: float, norms: str = "any-lane", lane_ys: Sequence[float | None] = (None,),
             driver_overrides: Mapping[str, Any] | None = None) -> RoadDescription:
        """The driver's ``RoadDescription`` of this edge (module doc); with ``norms="own-lane"``
        one lane norm per slot, on the lane nearest each ``lane_ys`` entry (None: any lane)."""
        w = self.lane_width
        lanes = tuple(Lane(centre_y=i * w, direction=1) for i in range(self.n_lanes))
        straight = StraightRoad(lane_width=w, lanes=lanes, edge_right_y=-w / 2, edge_left_y=(self.n_lanes - 0.5) * w)
        d = float(vehicle_width)
        anyl = any_lane_norm(straight, d)
        over = dict(driver_overrides or {})
        if norms == "any-lane":
            return RoadDescription(road=straight, other_norms=(anyl,), driver_overrides=over)
        if norms != "own-lane":
            raise InputError("norms", f"must be 'any-lane' or 'own-lane', got {norms!r}")
        per_slot = []
        for y in lane_ys:
            if y is None:
                per_slot.append((anyl,))
            else:
                c = min(range(self.n_lanes), key=lambda i: abs(i * w - y)) * w
                per_slot.append((LaneNorm(centre_y=c, normal_half_width=(w - d) / 2, marginal_width=0.2 * d),))
        return RoadDescription(road=straight, other_norms=per_slot[0], others_norms=tuple(per_slot) if len(per_slot) > 1 else None,
                               driver_overrides=over)

    def to_driver(self, front: tuple[float, float], angle_deg: float, length: float) -> tuple[float, float, float]:
        """SUMO front-bumper position [m] and angle [deg clockwise from north] -> the body
        centre (x, y) [m] and heading [rad] in this frame."""
        th_world = math.radians(90.0 - angle_deg)
        cx = front[0] - 0.5 * length * math.cos(th_world) - self.origin[0]
        cy = front[1] - 0.5 * length * math.sin(th_world) - self.origin[1]
        return (cx * self.u[0] + cy * self.u[1], cx * self.n[0] + cy * self.n[1], _wrap(th_world - self.phi))

    def to_sumo(self, x: float, y: float, theta: float, length: float) -> tuple[float, float, float]:
        """The inverse of ``to_driver``: body centre (x, y) [m] and heading [rad] in this frame
        -> SUMO front-bumper position [m] and angle [deg clockwise from north, 0..360)."""
        th_world = theta + self.phi
        cx = self.origin[0] + x * self.u[0] + y * self.n[0]
        cy = self.origin[1] + x * self.u[1] + y * self.n[1]
        front = (cx + 0.5 * length * math.cos(th_world), cy + 0.5 * length * math.sin(th_world))
        return front[0], front[1], (90.0 - math.degrees(th_world)) % 360.0


# ------------------------------------------------------------------------------------------
# Which vehicles the driver perceives
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Seen:
    """One vehicle around an aidm vehicle, in its driver frame: ``id``, centre ``x``, ``y``
    [m], ``heading`` [rad], ``speed`` [m/s], ``accel`` [m/s^2], ``length``, ``width`` [m],
    ``delta`` / ``omega``: steering angle [rad] and rate [rad/s] (0 for SUMO vehicles)."""

    id: str
    x: float
    y: float
    heading: float
    speed: float
    accel: float
    length: float
    width: float
    delta: float = 0.0
    omega: float = 0.0


def select_slots(ego: VehicleState, ego_length: float, ego_width: float, seen: Sequence[Seen], lane_width: float, n_lanes: int,
                 slots: int) -> list[Seen | None]:
    """The perceived vehicles per slot (module doc, "What is perceived"): slot 0 the leader
    (None: none, the caller puts the phantom there), slot 1 left and slot 2 right adjacent
    lane (nearest ahead or alongside), further slots the next nearest ahead or alongside.
    ``seen``: the candidates in the ego's frame, already on its road strip. Returns a list of
    length ``slots``."""
    w = lane_width
    ego_lane = min(range(n_lanes), key=lambda i: abs(i * w - ego.y))
    lane_y = ego_lane * w
    leader, best = None, math.inf
    for s in seen:
        dx = s.x - ego.x
        if not 0.0 < dx < PERCEPTION_RANGE or dx >= best:
            continue
        lat = s.y - lane_y
        hit = abs(lat) < w / 2 or abs(s.y - ego.y) < (ego_width + s.width) / 2 + PATH_MARGIN
        if not hit:
            vy = s.speed * math.sin(s.heading)
            if vy * lat < 0:
                t_in = (abs(lat) - w / 2) / abs(vy)
                closing = s.speed * math.cos(s.heading) - ego.speed
                hit = t_in <= CONFLICT_HORIZON and dx + closing * t_in > 0
        if hit:
            leader, best = s, dx
    out: list[Seen | None] = [leader]
    if slots == 1:
        return out
    used = {leader.id} if leader is not None else set()

    def ahead_or_alongside(s: Seen) -> bool:
        return s.x - ego.x > -(ego_length + s.length) / 2 and s.x - ego.x < PERCEPTION_RANGE

    def nearest(lane: int | None) -> Seen | None:
        cands = [s for s in seen if s.id not in used and ahead_or_alongside(s)
                 and (lane is None or abs(s.y - lane * w) < w / 2)]
        return min(cands, key=lambda s: abs(s.x - ego.x)) if cands else None

    sides = [ego_lane + 1, ego_lane - 1]  # left, right
    if slots == 2:  # one slot for the nearer of the two adjacent lanes' vehicles
        picks = [nearest(lane) for lane in sides if 0 <= lane < n_lanes]
        picks = [p for p in picks if p is not None]
        out.append(min(picks, key=lambda s: abs(s.x - ego.x)) if picks else None)
        return out
    for lane in sides:
        pick = nearest(lane) if 0 <= lane < n_lanes else None
        if pick is not None:
            used.add(pick.id)
        out.append(pick)
    while len(out) < slots:
        pick = nearest(None)
        if pick is not None:
            used.add(pick.id)
        out.append(pick)
    return out


def collision_cause(dx: float, dy: float, length: float, lane_change: bool) -> str:
    """The cause class of a collision involving aidm vehicle ``aidm_id``: ``rear-end`` (it
    ran into a vehicle ahead), ``struck-from-behind`` (a vehicle behind ran into it; in SUMO's
    terms it is the victim), ``sideswipe-own-lane-change`` (the bodies met side by side while
    the aidm vehicle was between lanes), ``sideswipe`` (side by side otherwise). ``dx``, ``dy``
    [m]: the other vehicle's centre relative to the aidm vehicle's, in its frame; ``length``
    [m]: the aidm vehicle's (bodies more than 3/4 of a length apart along the road, or less
    than 0.5 m apart across it, met end to end)."""
    if abs(dx) >= 0.75 * length or abs(dy) < 0.5:
        if dx > 0:
            return "rear-end"
        return "struck-from-behind"
    return "sideswipe-own-lane-change" if lane_change else "sideswipe"


# ------------------------------------------------------------------------------------------
# Scripted SUMO vehicles
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BrakingSchedule:
    """A SUMO vehicle that brakes like aidm's front-to-rear lead
    (``aidm.world.scripts.BrakingScript``): on its own clock (t = 0 at its first step in the
    network), from ``t_start`` [s] the commanded acceleration steps by ``jerk`` [m/s^3] x 0.2 s
    per 0.2 s (zero-order hold) down to ``decel`` [m/s^2] and holds to a standstill."""

    t_start: float = 0.6
    jerk: float = -10.0
    decel: float = -6.0

    def accel(self, t: float) -> float:
        """Commanded acceleration over the 0.2 s step containing ``t`` [m/s^2]."""
        k0 = round(self.t_start / PERIOD)
        k = math.floor(t / PERIOD + 1e-9)
        if k < k0:
            return 0.0
        return max(self.jerk * PERIOD * (k - k0 + 1), self.decel)


@dataclass
class RandomBraking:
    """Random braking events of SUMO vehicles (dense-motorway scenario): per driver period
    and aidm vehicle, with probability ``rate`` [1/s] x 0.2 s, that vehicle's SUMO leader
    (slot 0) is told to slow down by ``decel`` [m/s^2] x ``duration`` [s] over ``duration``
    (``vehicle.slowDown``; its own model keeps it safe from its own leader). Draws from a
    generator seeded by ``seed``."""

    rate: float = 0.05
    decel: float = 4.0
    duration: float = 2.0
    seed: int = 0
    events: list[dict[str, Any]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(np.random.SeedSequence([int(self.seed), 0x5EED]))


# ------------------------------------------------------------------------------------------
# The vehicles and the simulation
# ------------------------------------------------------------------------------------------


_STEP = []


def _bicycle():
    """``aidm.world.vehicle.bicycle_step``, compiled once (the world's vehicle model)."""
    if not _STEP:
        import jax

        from aidm.world.vehicle import bicycle_step

        _STEP.append(jax.jit(bicycle_step))
    return _STEP[0]


@dataclass
class _Vehicle:
    """One aidm vehicle's integration state (``AIDMSumo`` internals)."""

    id: str
    driver: HumanDriver
    length: float
    width: float
    frame: EdgeFrame | None = None
    state: np.ndarray | None = None  # (5,) x, y, theta, delta, v in the driver frame
    clock: float = 0.0  # s since its first step
    next_call: float = 0.0
    command: tuple[float, float] = (0.0, 0.0)
    slot_ids: list[Any] = field(default_factory=list)  # per slot: a vehicle id, "phantom" or None
    lane_ys: tuple = ()  # per slot: the lane centre y of its vehicle at the last call [m]
    road: RoadDescription | None = None
    roads: dict[tuple, RoadDescription] = field(default_factory=dict)
    started: bool = False
    handed_back: bool = False
    rec: dict[str, list] = field(default_factory=dict)
    log: list[dict[str, Any]] = field(default_factory=list)
    collided_now: bool = False
    integration_s: float = 0.0  # wall time of the integration's own work for this vehicle [s]
    driver_s: float = 0.0  # wall time of its driver's steps (HumanDriver.act) [s]


_REC_FIELDS = ("t", "ego", "other", "others", "action", "surprise", "evidence", "replanned", "cref", "cexe", "bm", "bs", "coll", "dep",
               "pred", "plan")


class AIDMSumo:
    """A SUMO simulation with aidm-driven vehicles (module doc).

    Args:
      sumo_args: SUMO's command line without the binary (e.g. ``["-c", "run.sumocfg"]``);
        the collision and integration options of ``_SUMO_OPTIONS`` are added, and
        ``--lateral-resolution`` unless it is given (``lateral_resolution_given``).
      aidm_type: the vType id whose vehicles aidm drives (None: only ``ids``).
      ids: further vehicle ids aidm drives, whatever their type.
      backend: ``"libsumo"`` or ``"traci"``; ``gui=True`` runs ``sumo-gui`` through traci.
      step_length: SUMO's step [s]: 0.2 / n for a whole n >= 1 (checked).
      slots: K, other-vehicle slots of each driver (1..``aidm.agent.layout.MAX_OTHERS``).
      norms: ``"any-lane"`` or ``"own-lane"`` (module doc, "Frames").
      driver: ``HumanDriver`` keyword arguments (``preset``, ``variant``, ``config``,
        ``overrides``); the vType's length and width come first, these win.
      road_overrides: driver parameters the road applies (``RoadDescription.driver_overrides``;
        e.g. the front-to-rear scenario's ``prediction.w_sd_model``).
      seeds: vehicle id -> its driver's seed; ``seed_of`` (a function of the id) for the rest.
      scripts: vehicle id -> ``BrakingSchedule`` for scripted SUMO vehicles.
      random_braking: a ``RandomBraking`` or None.
      on_unsupported: ``"error"`` or ``"handback"`` (module doc, "Roads").
      particles: keep the per-step predicted particles and plans in the traces.
    """

    def __init__(self, sumo_args: Sequence[str], *, aidm_type: str | None = "aidm", ids: Sequence[str] = (), backend: str = "libsumo",
                 gui: bool = False, step_length: float = PERIOD, slots: int = 3, norms: str = "any-lane",
                 driver: Mapping[str, Any] | None = None, road_overrides: Mapping[str, Any] | None = None,
                 seeds: Mapping[str, int] | None = None, seed_of: Any = None, scripts: Mapping[str, BrakingSchedule] | None = None,
                 random_braking: RandomBraking | None = None, on_unsupported: str = "error", particles: bool = False,
                 lateral_resolution_given: bool = False, label: str | None = None):
        from aidm.agent.layout import MAX_OTHERS

        n = PERIOD / float(step_length) if step_length > 0 else 0.0
        if not (step_length > 0 and abs(n - round(n)) < 1e-6 and round(n) >= 1):
            raise InputError("step-length", f"SUMO's step length must be the driver's period {PERIOD:g} s divided by a whole number "
                                            f"(0.2, 0.1, 0.05, ...), got {step_length:g} s")
        if isinstance(slots, bool) or not isinstance(slots, int) or not 1 <= slots <= MAX_OTHERS:
            raise InputError("slots", f"must be an integer 1..{MAX_OTHERS}, got {slots!r}")
        if norms not in ("any-lane", "own-lane"):
            raise InputError("norms", f"must be 'any-lane' or 'own-lane', got {norms!r}")
        if on_unsupported not in ("error", "handback"):
            raise InputError("on-unsupported", f"must be 'error' or 'handback', got {on_unsupported!r}")
        unknown = set(driver or {}) - {"preset", "variant", "config", "overrides"}
        if unknown:
            raise InputError(sorted(unknown)[0], "unknown driver argument; allowed: preset, variant, config, overrides")
        self.step_length = float(step_length)
        self.substeps = int(round(n))
        self.slots, self.norms, self.on_unsupported, self.particles = int(slots), norms, on_unsupported, bool(particles)
        self.aidm_type, self.ids = aidm_type, set(ids)
        self.driver_kwargs = dict(driver or {})
        self.road_overrides = dict(road_overrides or {})
        self.seeds, self.seed_of = dict(seeds or {}), seed_of or (lambda vid: 0)
        self.scripts = dict(scripts or {})
        self.random_braking = random_braking
        self.label = label
        HumanDriver(**self.driver_kwargs)  # bad driver configuration: fail before SUMO starts
        self._sumo = _backend(backend, gui)
        self.backend = self._sumo.__name__
        import traci.constants as tc

        self._tc = tc
        self._errors = tuple(e for e in (getattr(self._sumo, "TraCIException", None),) if e is not None) or (Exception,)
        args = list(sumo_args) + list(_SUMO_OPTIONS) + ["--step-length", f"{self.step_length:g}"]
        if not lateral_resolution_given:
            args += ["--lateral-resolution", f"{LATERAL_RESOLUTION:g}"]
        self._cmd = [sumo_binary("sumo-gui" if gui else "sumo")] + args
        self.vehicles: dict[str, _Vehicle] = {}
        self.finished: dict[str, _Vehicle] = {}
        self.collisions: list[dict[str, Any]] = []
        self.teleports: list[dict[str, Any]] = []
        self.handbacks: list[dict[str, Any]] = []
        self.sumo_vehicles_seen: set[str] = set()
        self._script_clock: dict[str, float] = {}
        self._lane_shapes: dict[str, tuple] = {}
        self._edge_frames: dict[str, EdgeFrame] = {}
        self._on: dict[tuple, bool] = {}
        self._ongoing: set = set()
        self._new_pairs: set = set()
        self._vars = [tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_LANE_ID, tc.VAR_LENGTH, tc.VAR_WIDTH]
        self._started = False
        # wall times [s]: SUMO's own steps; the drivers' steps (HumanDriver's planning, Explanation.wall_s);
        # HumanDriver.act around them (input checks, observation noise, Explanation); everything
        # else this integration does (reading, converting, choosing slots, moving the vehicles,
        # reset / attend: the first reset compiles)
        self.wall = {"sumo_step_s": 0.0, "driver_s": 0.0, "driver_api_s": 0.0, "integration_s": 0.0, "steps": 0}

    # --- life cycle --------------------------------------------------------------------

    def start(self) -> "AIDMSumo":
        """Start SUMO (``InputError`` with SUMO's own message when it refuses its input)."""
        s = self._sumo
        if self.backend == "libsumo":
            if _LIBSUMO_STARTED:
                raise RuntimeError(
                    "libsumo runs one simulation per Python process here: a second libsumo simulation after the drivers of a "
                    "first one have run crashes inside libsumo 1.28 (segmentation fault or 'This is not a string vector-option' "
                    "in simulationStep). Use backend='traci' for further simulations in this process, or one process per run "
                    "(aidm sumo does that).")
            _LIBSUMO_STARTED.append(True)
        try:
            if self.backend == "traci":
                s.start(self._cmd, label=self.label or f"aidm-{id(self)}")
            else:
                s.start(self._cmd)
        except Exception as e:  # SUMO's FatalTraCIError / TraCIException: its input was refused
            raise InputError("sumo", " ".join(str(e).split()) or type(e).__name__) from None
        self._started = True
        return self

    def close(self) -> None:
        """Close the connection (SUMO writes its outputs now)."""
        if self._started:
            self._started = False
            # libsumo keeps context subscriptions past close(): a later simulation in this
            # process with a vehicle of the same id then crashes in simulationStep (seen with
            # libsumo 1.28), so they are removed first
            for veh in self.vehicles.values():
                if not veh.handed_back:
                    try:
                        self._sumo.vehicle.unsubscribeContext(veh.id, self._tc.CMD_GET_VEHICLE_VARIABLE, PERCEPTION_RANGE)
                    except Exception:  # the vehicle is gone already
                        pass
            try:
                self._sumo.close()
            except Exception:  # already closed by SUMO at the end of the simulation
                pass

    def __enter__(self) -> "AIDMSumo":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @property
    def time(self) -> float:
        """SUMO's simulation time [s]."""
        return float(self._sumo.simulation.getTime())

    def run(self, steps: int | None = None, until: float | None = None, progress: Any = None) -> None:
        """Step ``steps`` SUMO steps (None: until ``until`` [s] or until no vehicle is left)."""
        k = 0
        while steps is None or k < steps:
            if until is not None and self.time >= until - 1e-9:
                break
            if steps is None and until is None and self.time > 0 and self._sumo.simulation.getMinExpectedNumber() <= 0:
                break
            self.step()
            k += 1
            if progress is not None:
                progress(k)

    # --- one step ------------------------------------------------------------------------

    def step(self) -> None:
        """One SUMO step: advance SUMO, take in new aidm vehicles, read what each perceives,
        call the drivers whose period is due, and set their vehicles' next speed and pose."""
        s, tc = self._sumo, self._tc
        t0 = time.perf_counter()
        s.simulationStep()
        t1 = time.perf_counter()
        self.wall["sumo_step_s"] += t1 - t0
        self.wall["steps"] += 1
        now = float(s.simulation.getTime())
        for vid in s.simulation.getArrivedIDList():
            if vid in self.vehicles:
                self.finished[vid] = self.vehicles.pop(vid)
        for vid in s.simulation.getDepartedIDList():
            self.sumo_vehicles_seen.add(vid)
            if vid in self.ids or (self.aidm_type is not None and s.vehicle.getTypeID(vid) == self.aidm_type):
                self._take(vid)
            elif vid in self.scripts:
                s.vehicle.setSpeedMode(vid, SPEED_MODE_OFF)
                self._script_clock[vid] = 0.0
        for vid in s.simulation.getStartingTeleportIDList():
            self.teleports.append({"time": now, "vehicle": vid, "aidm": vid in self.vehicles or vid in self.finished})
        collisions = s.simulation.getCollisions()
        hit: dict[str, list] = {}
        pairs = set()
        for c in collisions:
            for vid in (c.collider, c.victim):
                if vid in self.vehicles:
                    hit.setdefault(vid, []).append(c)
            pairs.add(frozenset((c.collider, c.victim)))
        # with --collision.action warn SUMO reports an overlap on every step it lasts: one
        # collision (event) is a pair's run of consecutive steps; its cause is read at first contact
        self._ongoing, self._new_pairs = pairs, pairs - self._ongoing
        own = time.perf_counter() - t1
        for vid, veh in list(self.vehicles.items()):
            if veh.handed_back:
                continue
            own += self._advance(veh, now, hit.get(vid, ()))
        t2 = time.perf_counter()
        for vid, clock in list(self._script_clock.items()):
            try:
                v = s.vehicle.getSpeed(vid)
            except Exception:  # arrived
                del self._script_clock[vid]
                continue
            a = self.scripts[vid].accel(clock)
            s.vehicle.setSpeed(vid, max(v + a * self.step_length, 0.0))
            self._script_clock[vid] = clock + self.step_length
        self.wall["integration_s"] += own + time.perf_counter() - t2

    def _take(self, vid: str) -> None:
        """Make ``vid`` an aidm vehicle: SUMO's checks off, its context subscription, its driver."""
        s, tc = self._sumo, self._tc
        length, width = float(s.vehicle.getLength(vid)), float(s.vehicle.getWidth(vid))
        kw = dict(self.driver_kwargs)
        from aidm.agent.presets import deep_merge
        from aidm.api import _nest

        geometry = {"vehicle": {"length": length, "width": width}}
        kw["overrides"] = deep_merge(geometry, _nest(kw.get("overrides") or {}))
        seed = self.seeds.get(vid, None)
        seed = int(self.seed_of(vid)) if seed is None else int(seed)
        driver = HumanDriver(**kw, seed=seed, dt=PERIOD)
        s.vehicle.setSpeedMode(vid, SPEED_MODE_OFF)
        s.vehicle.setLaneChangeMode(vid, LANE_CHANGE_MODE_OFF)
        s.vehicle.subscribeContext(vid, tc.CMD_GET_VEHICLE_VARIABLE, PERCEPTION_RANGE, self._vars)
        veh = _Vehicle(id=vid, driver=driver, length=length, width=width)
        veh.rec = {k: [] for k in _REC_FIELDS}
        self.vehicles[vid] = veh

    def _frame_of_lane(self, lane: str) -> tuple[EdgeFrame | None, str]:
        """The frame of a lane's edge, or (None, why) if the edge is not a straight road."""
        s = self._sumo
        edge = s.lane.getEdgeID(lane)
        if edge not in self._edge_frames:
            n = s.edge.getLaneNumber(edge)
            shapes = [self._shape(f"{edge}_{i}") for i in range(n)]
            widths = [float(s.lane.getWidth(f"{edge}_{i}")) for i in range(n)]
            try:
                self._edge_frames[edge] = EdgeFrame.from_lanes(edge, shapes, widths)
            except UnsupportedRoadError as e:
                return None, e.problem
        return self._edge_frames[edge], ""

    def _shape(self, lane: str) -> tuple:
        if lane not in self._lane_shapes:
            self._lane_shapes[lane] = tuple(tuple(p) for p in self._sumo.lane.getShape(lane))
        return self._lane_shapes[lane]

    def _on_frame(self, frame: EdgeFrame, lane: str) -> bool:
        """Whether ``lane`` (any edge's, internal lanes included) lies on ``frame``'s road:
        straight, collinear with one of its lanes (cached per frame and lane)."""
        key = (frame, lane)
        hit = self._on.get(key)
        if hit is None:
            shape = self._shape(lane)
            hit = self._on[key] = any(frame.holds(shape, i) for i in range(frame.n_lanes))
        return hit

    def _unsupported(self, veh: _Vehicle, lane: str, why: str, force_handback: bool = False) -> None:
        if self.on_unsupported == "error" and not force_handback:
            raise UnsupportedRoadError("road", f"aidm vehicle {veh.id!r} is on lane {lane!r}, which the driver's straight-road model "
                                               f"cannot describe ({why}); run with on_unsupported='handback' to give it back to SUMO there")
        s = self._sumo
        s.vehicle.setSpeedMode(veh.id, SPEED_MODE_DEFAULT)
        s.vehicle.setLaneChangeMode(veh.id, LANE_CHANGE_MODE_DEFAULT)
        s.vehicle.setSpeed(veh.id, -1)
        s.vehicle.unsubscribeContext(veh.id, self._tc.CMD_GET_VEHICLE_VARIABLE, PERCEPTION_RANGE)
        veh.handed_back = True
        self.handbacks.append({"time": self.time, "vehicle": veh.id, "lane": lane, "why": why})

    def _advance(self, veh: _Vehicle, now: float, collisions: Sequence[Any]) -> float:
        """Perceive, maybe decide, and move one aidm vehicle; returns the integration's own
        wall time [s] (the driver's step excluded)."""
        s, tc = self._sumo, self._tc
        t0 = time.perf_counter()
        ctx = s.vehicle.getContextSubscriptionResults(veh.id)
        me = ctx.get(veh.id)
        if me is None:
            return time.perf_counter() - t0
        lane = me[tc.VAR_LANE_ID]
        if veh.frame is None:
            frame, why = self._frame_of_lane(lane) if not lane.startswith(":") else (None, "a junction's internal lane")
            if frame is None:
                self._unsupported(veh, lane, why)
                return time.perf_counter() - t0
            veh.frame = frame
            x, y, th = frame.to_driver(me[tc.VAR_POSITION], me[tc.VAR_ANGLE], veh.length)
            veh.state = np.array([x, y, th, 0.0, float(me[tc.VAR_SPEED])])
        elif not self._on_frame(veh.frame, lane):
            self._unsupported(veh, lane, "not straight and collinear with the road it came from")
            return time.perf_counter() - t0
        frame = veh.frame
        veh.collided_now = veh.collided_now or bool(collisions)
        for c in collisions:
            self._record_collision(veh, c, ctx, now)
        spent = 0.0
        if veh.clock + 1e-9 >= veh.next_call:
            spent = self._decide(veh, ctx, now)
            veh.next_call += PERIOD
        # the held command over one SUMO step, by aidm's own vehicle model
        vp = veh.driver.params.vehicle
        new = np.asarray(_bicycle()(veh.state, np.asarray(veh.command, dtype=float), self.step_length, vp.lf, vp.lr, vp.a_max,
                                    vp.w_max, vp.delta_max, vp.v_max)[0], dtype=float)
        veh.state = new
        fx, fy, angle = frame.to_sumo(new[0], new[1], new[2], veh.length)
        s.vehicle.setSpeed(veh.id, float(new[4]))
        try:
            s.vehicle.moveToXY(veh.id, "", -1, fx, fy, angle, 1)
        except self._errors as e:  # SUMO found no place on the route (the vehicle left the road far)
            self._unsupported(veh, str(me[tc.VAR_LANE_ID]), f"SUMO cannot place it at the human model's pose: {' '.join(str(e).split())}",
                              force_handback=True)
            return time.perf_counter() - t0 - spent
        veh.clock += self.step_length
        own = time.perf_counter() - t0 - spent
        veh.integration_s += own
        return own

    def _seen(self, veh: _Vehicle, ctx: Mapping[str, Any]) -> list[Seen]:
        """The vehicles of the context subscription on the ego's road strip, in its frame."""
        tc, frame = self._tc, veh.frame
        vp = veh.driver.params.vehicle
        lo, hi = -frame.lane_width / 2, (frame.n_lanes - 0.5) * frame.lane_width
        out = []
        for vid, r in ctx.items():
            if vid == veh.id:
                continue
            lane = r[tc.VAR_LANE_ID]
            if not lane or not self._on_frame(frame, lane):
                continue
            length = float(r[tc.VAR_LENGTH])
            x, y, th = frame.to_driver(r[tc.VAR_POSITION], r[tc.VAR_ANGLE], length)
            if not lo <= y <= hi:
                continue
            other = self.vehicles.get(vid)
            delta = omega = 0.0
            if other is not None and other.state is not None and other.frame == frame:
                delta, omega = float(other.state[3]), float(other.command[1])
            out.append(Seen(vid, x, y, th, min(max(float(r[tc.VAR_SPEED]), 0.0), vp.v_max),
                            float(np.clip(r[tc.VAR_ACCELERATION], -vp.a_max, vp.a_max)), length, float(r[tc.VAR_WIDTH]), delta, omega))
        return out

    def _decide(self, veh: _Vehicle, ctx: Mapping[str, Any], now: float) -> float:
        """One driver call; returns the wall time of ``HumanDriver.act`` [s]."""
        st = veh.state
        ego = VehicleState(x=float(st[0]), y=float(st[1]), heading=float(st[2]), speed=float(st[4]), steering_angle=float(st[3]))
        seen = self._seen(veh, ctx)
        picks = select_slots(ego, veh.length, veh.width, seen, veh.frame.lane_width, veh.frame.n_lanes, self.slots)
        if picks[0] is None:
            lane_y = min(range(veh.frame.n_lanes), key=lambda i: abs(i * veh.frame.lane_width - ego.y)) * veh.frame.lane_width
            phantom = VehicleState(x=ego.x + PHANTOM_DISTANCE, y=lane_y, heading=0.0, speed=ego.speed)
        states: list[VehicleState | None] = []
        ids: list[Any] = []
        for i, p in enumerate(picks):
            if p is None:
                states.append(phantom if i == 0 else None)
                ids.append("phantom" if i == 0 else None)
            else:
                states.append(VehicleState(x=p.x, y=p.y, heading=p.heading, speed=p.speed, steering_angle=p.delta, accel=p.accel,
                                           steer_rate=p.omega))
                ids.append(p.id)
        road = self._road(veh, states)
        drv = veh.driver
        other_arg: Any = states[0] if self.slots == 1 else states
        if not veh.started:
            drv.reset(road, ego, other_arg, slots=None if self.slots == 1 else self.slots)
            veh.started = True
        else:
            new_road = road if road is not drv.road else None
            changed = [i for i, (a, b) in enumerate(zip(ids, veh.slot_ids)) if a is not None and b is not None and a != b]
            if self.slots == 1:
                if changed or new_road is not None:
                    drv.attend(states[0], road=new_road)
            else:
                for j, i in enumerate(changed):
                    drv.attend(states[i], road=new_road if j == 0 else None, slot=i)
                if not changed and new_road is not None:
                    # same vehicles, but one changed lane ("own-lane" norms): that slot's norm
                    # changed, so its belief is rebuilt with the new road
                    moved = [i for i, (a, b) in enumerate(zip(veh.lane_ys, self._lane_ys(veh, states))) if a != b]
                    drv.attend(None, road=new_road, slot=moved[0] if moved else 0)
        veh.lane_ys = self._lane_ys(veh, states)
        veh.slot_ids = ids
        t0 = time.perf_counter()
        a = drv.act(ego, other_arg)
        act_s = time.perf_counter() - t0
        ex = drv.explain()
        veh.driver_s += ex.wall_s
        self.wall["driver_s"] += ex.wall_s
        self.wall["driver_api_s"] += act_s - ex.wall_s
        veh.command = (a.accel, a.steer_rate)
        self._record(veh, ego, states, a, ex)
        if self.random_braking is not None:
            self._random_brake(veh, picks[0], now)
        return act_s

    def _lane_ys(self, veh: _Vehicle, states: Sequence[VehicleState | None]) -> tuple:
        """Per slot the centre y [m] of the lane its vehicle is in (None: an empty slot)."""
        w, n = veh.frame.lane_width, veh.frame.n_lanes
        return tuple(None if s is None else min(max(round(s.y / w), 0), n - 1) * w for s in states)

    def _road(self, veh: _Vehicle, states: Sequence[VehicleState | None]) -> RoadDescription:
        """The road description for these slot states (cached per lane assignment)."""
        if self.norms == "any-lane":
            key: tuple = ("any",)
            lane_ys: tuple = (None,)
        else:
            lane_ys = self._lane_ys(veh, states)
            key = lane_ys
        key = (veh.frame.edge,) + key
        if key not in veh.roads:
            veh.roads[key] = veh.frame.road(veh.width, self.norms, lane_ys, self.road_overrides)
        return veh.roads[key]

    def _record(self, veh: _Vehicle, ego: VehicleState, states: Sequence[VehicleState | None], a: Any, ex: Any) -> None:
        rec, info = veh.rec, ex.info
        others = np.array([np.full(7, np.nan) if s is None else s.other_array() for s in states])
        road = veh.driver.road.road
        rec["t"].append(round(ex.t, 9))
        rec["ego"].append(ego.ego_array())
        rec["other"].append(others[0])
        rec["others"].append(others)
        rec["action"].append(np.array([a.accel, a.steer_rate]))
        rec["surprise"].append(ex.surprise)
        rec["evidence"].append(ex.evidence)
        rec["replanned"].append(ex.replanned)
        rec["cref"].append(np.asarray(info.components_reference))
        rec["cexe"].append(np.asarray(info.components_executed))
        rec["bm"].append(np.asarray(ex.belief_mean))
        rec["bs"].append(np.asarray(ex.belief_sd))
        rec["coll"].append(veh.collided_now)
        veh.collided_now = False
        rec["dep"].append(bool(road.departed(ego.y, veh.width)))
        if self.particles:
            rec["pred"].append(np.asarray(ex.predicted_other_xy))
            rec["plan"].append(np.asarray(ex.planned_ego))
        veh.log.append({"t": round(ex.t, 9), "sumo_time": self.time, "accel": a.accel, "steer_rate": a.steer_rate,
                        "slots": list(veh.slot_ids), "replanned": ex.replanned, "wall_s": ex.wall_s})

    def _record_collision(self, veh: _Vehicle, c: Any, ctx: Mapping[str, Any], now: float) -> None:
        tc = self._tc
        other = c.victim if c.collider == veh.id else c.collider
        r = ctx.get(other)
        dx = dy = float("nan")
        if r is not None and veh.frame is not None:
            x, y, _ = veh.frame.to_driver(r[tc.VAR_POSITION], r[tc.VAR_ANGLE], float(r[tc.VAR_LENGTH]))
            dx, dy = x - float(veh.state[0]), y - float(veh.state[1])
        w = veh.frame.lane_width if veh.frame is not None else 3.2
        y_ego = float(veh.state[1]) if veh.state is not None else 0.0
        between = abs(y_ego / w - round(y_ego / w)) * w > (w - veh.width) / 2
        entry = {"time": now, "vehicle": veh.id, "other": other, "role": "collider" if c.collider == veh.id else "victim",
                 "other_is_aidm": other in self.vehicles, "sumo_type": c.type, "dx": dx, "dy": dy,
                 "cause": collision_cause(dx, dy, veh.length, between) if math.isfinite(dx) else "unknown",
                 "aidm_time": round(veh.clock, 9)}
        pair = frozenset((c.collider, c.victim))
        if pair not in self._new_pairs:  # the same collision going on: extend its entry
            for e in reversed(self.collisions):
                if e["vehicle"] == veh.id and e["other"] == other:
                    e["until"], e["steps"] = now, e["steps"] + 1
                    return
        if not any((e["time"], e["vehicle"], e["other"]) == (now, veh.id, other) for e in self.collisions):
            entry["until"], entry["steps"] = now, 1
            self.collisions.append(entry)

    def _random_brake(self, veh: _Vehicle, leader: Seen | None, now: float) -> None:
        rb = self.random_braking
        if leader is None or leader.id in self.vehicles or rb._rng.random() >= rb.rate * PERIOD:
            return
        target = max(leader.speed - rb.decel * rb.duration, 0.0)
        self._sumo.vehicle.slowDown(leader.id, target, rb.duration)
        rb.events.append({"time": now, "vehicle": leader.id, "ahead_of": veh.id, "from_speed": leader.speed, "to_speed": target})

    # --- results -------------------------------------------------------------------------

    def explain(self, vehicle_id: str):
        """The ``aidm.Explanation`` of the last call of ``vehicle_id``'s driver."""
        veh = self.vehicles.get(vehicle_id) or self.finished.get(vehicle_id)
        if veh is None:
            raise InputError("vehicle", f"{vehicle_id!r} is not an aidm vehicle of this simulation "
                                        f"(aidm vehicles: {', '.join(sorted({**self.vehicles, **self.finished})) or 'none yet'})")
        return veh.driver.explain()

    def all_vehicles(self) -> dict[str, _Vehicle]:
        return {**self.finished, **self.vehicles}

    def traces(self) -> dict[str, Any]:
        """vehicle id -> ``aidm.sim.Trace`` of its driver calls (module doc, "Outputs")."""
        from aidm.sim.trace import Trace

        out = {}
        for vid, veh in sorted(self.all_vehicles().items()):
            rec = veh.rec
            T = len(rec["t"])
            if T == 0:
                continue
            a = np.asarray
            meta = {"scenario": f"sumo:{self.label or 'sumo'}", "vehicle": vid, "seed": veh.driver.seed, "dt": PERIOD,
                    "sumo_step_length": self.step_length, "slots": self.slots, "norms": self.norms, "backend": self.backend,
                    "handed_back": veh.handed_back, "slot_ids": [list(e["slots"]) for e in veh.log]}
            out[vid] = Trace(
                t=a(rec["t"]), ego=a(rec["ego"]), other=a(rec["other"]), action=a(rec["action"]), surprise=a(rec["surprise"]),
                evidence=a(rec["evidence"]), replanned=a(rec["replanned"]), components_reference=a(rec["cref"]),
                components_executed=a(rec["cexe"]), belief_mean=a(rec["bm"]), belief_sd=a(rec["bs"]), collided=a(rec["coll"]),
                departed=a(rec["dep"]),
                predicted_ov_xy=a(rec["pred"]) if self.particles else np.zeros((T, 0, 0, 2)),
                planned_ego=a(rec["plan"]) if self.particles else np.zeros((T, 0, 5)),
                meta=meta, others=a(rec["others"]) if self.slots > 1 else None,
                timing={"extend": [e["wall_s"] for e in veh.log if not e["replanned"]],
                        "replan": [e["wall_s"] for e in veh.log if e["replanned"]]},
            )
        return out

