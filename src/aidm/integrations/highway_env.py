"""highway-env integration: ``AIDMVehicle``, a highway-env vehicle driven by an
``aidm.HumanDriver``.

Use it as highway-env's own traffic class::

    env = gymnasium.make("highway-v0", config={"other_vehicles_type": "aidm.integrations.highway_env.AIDMVehicle"})

or put a few into a scene (``replace_vehicles(env, 3)`` after ``env.reset()``), or place one
yourself (``AIDMVehicle(road, position, heading, speed)``, appended to ``road.vehicles``).
``AIDMVehicle.configure(name, preset=, variant=, config=, overrides=, norms=)`` makes a
subclass with another driver, importable by the path it returns (for ``other_vehicles_type``).

What it does, per highway-env simulation step (``act()`` then ``step(dt)``):

- every ``PERIOD`` = 0.2 s of simulated time (highway-env's steps are usually shorter:
  1/15 s in ``highway-v0``, 0.2 s in ``highway-fast-v0``) it calls its driver with the true
  states of itself and of the K other vehicles it perceives (``N_PERCEIVED``, below), and
  holds the command (acceleration, steering rate) in between;
- it integrates the steering rate into highway-env's steering angle (``action["steering"]``,
  the front-wheel angle of highway-env's kinematic bicycle), limited to the driver's
  ``vehicle.w_max`` and ``vehicle.delta_max``, and applies the acceleration (limited to
  ``vehicle.a_max``, no reversing).

Perception (``N_PERCEIVED`` = K other-vehicle slots of the driver, a class option, default 3,
at most ``aidm.agent.layout.MAX_OTHERS``). The vehicles it perceives, in order of priority:

1. *the leader*: the nearest vehicle ahead (centre ahead, within ``ATTENTION_RANGE``) whose
   centre is in the AIDMVehicle's current lane, or whose body is laterally within
   ``PATH_MARGIN`` of its own (in its path, e.g. the vehicle it is steering around), or whose
   lateral motion brings its centre into that lane within ``CONFLICT_HORIZON`` while still
   ahead (a cut-in) (``attended_vehicle``). With no such vehicle, a phantom vehicle
   ``PHANTOM_DISTANCE`` ahead in its lane at its own speed (no conflict), so the leader's
   place is never empty.
2. (K >= 2) *the nearest vehicle ahead or alongside in each adjacent lane* (the lanes one lane
   width to the left and to the right of its own, where the road has them): among the
   vehicles whose centre is in that lane, the one with the smallest longitudinal centre
   distance |dx| that is ahead, alongside, or behind by at most the bodies' half lengths plus
   ``ALONGSIDE_MARGIN`` car lengths plus the distance it closes in ``CLOSING_HORIZON`` (a
   faster vehicle coming up from behind in the lane the AIDMVehicle may change into); with
   K = 2 only the nearer of the two.
3. (K >= 4) the K - 3 nearest of the remaining vehicles (centre distance) that are ahead or
   alongside by the same rule, in any lane.

Slots the rules leave empty are inactive (they cost the driver nothing). A vehicle keeps its
slot while it stays perceived (its belief carries on); a vehicle that starts being perceived
takes a free slot, and its belief is built from its first look (a slot that held another
vehicle at the last call is rebuilt with ``HumanDriver.attend(slot=...)``, one that was empty
by the driver itself). ``N_PERCEIVED = 1`` is the one-vehicle driver of the published model:
it perceives the leader (or the phantom) only, the attention rule of this module before
issue 24, and ``HumanDriver`` gets one state (the same driver, bit for bit). Vehicles further
behind, or two lanes away (K <= 3), are not perceived.

Frames: highway-env's x runs along the road and its y to the right of the +x direction (y
down on screen; lane 0 is the leftmost); the driver's frame has y to the left, with its
rightmost lane centred on y = 0 (aidm's convention). A vehicle driving toward +x sees
(x, y_r - y) (y_r: highway-env's y of the rightmost lane), headings and steering angles
negated; one driving toward -x (two-way roads) sees (-x, y - y_r'), headings turned by pi. The road description is built from highway-env's straight
lanes along x (``StraightLane``: centre lines, width, driving direction), between the
outermost lane edges; the other vehicles' norms are "keep to some lane"
(``aidm.api.any_lane_norm``, the same for every slot; ``norms="own-lane"``: keep the
leader's current lane, which recompiles the driver for every new lane, and needs
``N_PERCEIVED = 1``).

Geometry: the driver's vehicle model takes the class's ``LENGTH`` and ``WIDTH`` (highway-env's
5 x 2 m by default; wheelbase split lf = lr = LENGTH / 2 as in highway-env's bicycle), and
it assumes the other vehicles have the same size.

Roads: straight roads along x (``highway-v0``, ``highway-fast-v0``, and the straight parts of
others) work. On a vehicle whose lane is not a straight lane along x (``roundabout-v0``,
``intersection-v0``, ``racetrack-v0``, the merging lane of ``merge-v0``, ...) ``act`` raises
``UnsupportedRoadError``: the driver's road model is a straight multi-lane road.
"""

from __future__ import annotations

import copy
import math
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Mapping, Sequence

import numpy as np

try:
    import highway_env  # noqa: F401
    from highway_env.road.lane import StraightLane
    from highway_env.vehicle.kinematics import Vehicle
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("aidm.integrations.highway_env needs highway-env, an optional dependency: pip install -e '.[integrations]'") from e

from aidm.agent.presets import deep_merge
from aidm.api import HumanDriver, InputError, RoadDescription, VehicleState, any_lane_norm
from aidm.world.norms import LaneNorm
from aidm.world.road import Lane, StraightRoad

__all__ = ["AIDMVehicle", "BrakingVehicle", "PHANTOM", "UnsupportedRoadError", "assign_slots", "attended_vehicle", "perceived_vehicles",
           "replace_vehicles", "road_description"]

ATTENTION_RANGE = 200.0
"""m: vehicles whose centre is further ahead than this are not attended to."""
CONFLICT_HORIZON = 3.0
"""s: a vehicle whose centre enters the AIDMVehicle's lane within this time (constant lateral
speed) while still ahead is on a conflicting path (a cut-in)."""
PATH_MARGIN = 0.3
"""m: a vehicle ahead whose body comes laterally within this of the AIDMVehicle's body is in
its path (whichever lane either is in: e.g. the vehicle it is steering around)."""
PHANTOM_DISTANCE = 200.0
"""m: with no vehicle to attend to, the driver sees a phantom vehicle this far ahead."""
ALONGSIDE_MARGIN = 1.0
"""car lengths (the AIDMVehicle's ``LENGTH``): a vehicle in an adjacent lane counts as
alongside while its centre is behind the AIDMVehicle's by at most the two half lengths plus
this margin (one car length: the margin the blocked-escape acceptance of issue 24 uses for
"overlapping longitudinally")."""
CLOSING_HORIZON = 3.0
"""s: a vehicle behind in an adjacent lane that is faster is perceived from as far back as it
closes in this time (beyond ``ALONGSIDE_MARGIN``); the same 3 s as ``CONFLICT_HORIZON``."""
_ALIGNED = 1e-6


class _Phantom:
    """The phantom leader (module doc): one object, kept by copies."""

    def __repr__(self) -> str:
        return "PHANTOM"

    def __copy__(self) -> "_Phantom":
        return self

    def __deepcopy__(self, memo: dict) -> "_Phantom":
        return self


PHANTOM = _Phantom()
"""Stands for the phantom leader in ``perceived_vehicles`` and ``AIDMVehicle.perceived``."""


_POOL: list[ThreadPoolExecutor] = []


def _pool() -> ThreadPoolExecutor:
    if not _POOL:
        _POOL.append(ThreadPoolExecutor(max_workers=max(1, os.cpu_count() or 1), thread_name_prefix="aidm-driver"))
    return _POOL[0]


class UnsupportedRoadError(InputError):
    """The AIDMVehicle is on a lane the driver's road model cannot describe."""


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _x_aligned(lane: Any) -> bool:
    """A straight lane along x (a StraightLane whose geometry is StraightLane's own: the
    SineLane subclass is not straight)."""
    return (isinstance(lane, StraightLane) and type(lane).position is StraightLane.position
            and abs(math.sin(float(lane.heading))) < _ALIGNED)


class _Frame:
    """highway-env -> driver frame for a vehicle driving toward ``sign`` x (module doc): x' =
    sign x, y' = y_ref - sign y with ``y_ref`` chosen so that the rightmost lane (as seen
    driving toward sign x) is centred on y' = 0, as in aidm's scenarios."""

    def __init__(self, sign: int, y_ref: float = 0.0):
        self.sign, self.y_ref = sign, y_ref

    @classmethod
    def for_road(cls, road: Any, sign: int) -> "_Frame":
        ys = [float(lane.start[1]) for lane in road.network.lanes_list() if _x_aligned(lane)]
        return cls(sign, max(sign * y for y in ys) if ys else 0.0)

    def xy(self, position) -> tuple[float, float]:
        return self.sign * float(position[0]), self.y_ref - self.sign * float(position[1])

    def heading(self, heading: float) -> float:
        return _wrap(-float(heading) + (0.0 if self.sign > 0 else math.pi))


def road_description(road: Any, sign: int = 1, vehicle_width: float = Vehicle.WIDTH, norms: str = "any-lane",
                     other_lane_y: float | None = None) -> RoadDescription:
    """The driver's ``RoadDescription`` of a highway-env road, for a vehicle driving toward
    ``sign`` x: the straight lanes along x (centre lines and directions in the driver's
    frame, the rightmost lane on y = 0; one lane width), between the outermost lane edges.
    ``norms``: ``"any-lane"`` (keep to some lane) or ``"own-lane"`` (keep the lane whose
    centre is nearest ``other_lane_y``, driver frame [m])."""
    frame = _Frame.for_road(road, sign)
    lanes: dict[float, tuple[int, float]] = {}
    for lane in road.network.lanes_list():
        if not _x_aligned(lane):
            continue
        centre = frame.xy(lane.start)[1]
        direction = sign * (1 if math.cos(float(lane.heading)) > 0 else -1)
        key = round(centre, 6)
        if key in lanes and lanes[key][0] != direction:
            direction = -1  # traffic both ways on one strip (two-way-v0's passing lane): oncoming to the driver
        lanes[key] = (direction, float(lane.width))
    if not lanes:
        raise UnsupportedRoadError("road", "the highway-env road has no straight lane along x")
    widths = sorted({w for _, w in lanes.values()})
    if widths[-1] - widths[0] > 1e-9:
        raise UnsupportedRoadError("road", f"the straight lanes have different widths ({', '.join(f'{w:g}' for w in widths)} m); the driver's road has one")
    w = widths[0]
    centres = sorted(lanes)
    try:
        straight = StraightRoad(lane_width=w, lanes=tuple(Lane(centre_y=c, direction=lanes[c][0]) for c in centres),
                                edge_right_y=centres[0] - w / 2, edge_left_y=centres[-1] + w / 2)
    except ValueError as e:
        raise UnsupportedRoadError("road", f"the straight lanes along x do not form one road: {'; '.join(str(e).splitlines()[1:2]).strip()}") from None
    d = float(vehicle_width)
    if norms == "any-lane":
        norm = any_lane_norm(straight, d)
    elif norms == "own-lane":
        y = 0.0 if other_lane_y is None else float(other_lane_y)
        c = min(centres, key=lambda c: abs(c - y))
        norm = LaneNorm(centre_y=c, normal_half_width=(w - d) / 2, marginal_width=0.2 * d)
    else:
        raise InputError("norms", f"must be 'any-lane' or 'own-lane', got {norms!r}")
    return RoadDescription(road=straight, other_norms=(norm,))


def attended_vehicle(ego: Any, ego_state: VehicleState, frame: Any, road: RoadDescription, current: Any = None) -> Any:
    """The vehicle of ``ego.road`` that ``ego`` attends to, or None (module doc): the nearest
    one ahead in its lane, in its path or cutting into its lane. ``ego_state`` is ``ego``'s
    state in the driver frame ``frame``; ``current`` (the vehicle attended so far) is kept
    for the interface."""
    lanes = np.array([lane.centre_y for lane in road.road.lanes])
    w = road.road.lane_width
    lane_y = float(lanes[np.argmin(np.abs(lanes - ego_state.y))])
    best, best_dx = None, math.inf
    for v in ego.road.vehicles:
        if v is ego:
            continue
        x, y = frame.xy(v.position)
        dx = x - ego_state.x
        if not 0.0 < dx < ATTENTION_RANGE or dx >= best_dx:
            continue
        lat = y - lane_y
        hit = abs(lat) < w / 2 or abs(y - ego_state.y) < (float(ego.WIDTH) + float(v.WIDTH)) / 2 + PATH_MARGIN
        if not hit:
            th = frame.heading(v.heading)
            vy = float(v.speed) * math.sin(th)
            if vy * lat < 0:
                t_in = (abs(lat) - w / 2) / abs(vy)
                closing = float(v.speed) * math.cos(th) - ego_state.speed
                hit = t_in <= CONFLICT_HORIZON and dx + closing * t_in > 0
        if hit:
            best, best_dx = v, dx
    return best


def perceived_vehicles(ego: Any, ego_state: VehicleState, frame: Any, road: RoadDescription, k: int) -> list[Any]:
    """The vehicles of ``ego.road`` that ``ego`` perceives with ``k`` slots, in order of
    priority (module doc, "Perception"): the leader (``attended_vehicle``, or ``PHANTOM``),
    then (k >= 2) the nearest vehicle ahead or alongside in each adjacent lane, nearer first,
    then (k >= 4) the k - 3 nearest other vehicles ahead or alongside. At most ``k`` entries,
    no empty ones. ``ego_state``: ``ego``'s state in the driver frame ``frame``."""
    leader = attended_vehicle(ego, ego_state, frame, road)
    chosen: list[Any] = [PHANTOM if leader is None else leader]
    if k < 2:
        return chosen
    w = road.road.lane_width
    lanes = np.array([lane.centre_y for lane in road.road.lanes])
    lane_y = float(lanes[np.argmin(np.abs(lanes - ego_state.y))])
    adjacent = [c for c in (lane_y + w, lane_y - w) if np.min(np.abs(lanes - c)) < 1e-6 * w]
    length = float(ego.LENGTH)
    near: list[tuple[float, float, Any, float]] = []  # (|dx|, centre distance, vehicle, y)
    for v in ego.road.vehicles:
        if v is ego or v is leader:
            continue
        x, y = frame.xy(v.position)
        dx = x - ego_state.x
        if dx >= ATTENTION_RANGE:
            continue
        if dx < 0:
            closing = max(0.0, float(v.speed) * math.cos(frame.heading(v.heading)) - ego_state.speed)
            reach = (length + float(v.LENGTH)) / 2 + ALONGSIDE_MARGIN * length + closing * CLOSING_HORIZON
            if -dx > reach:
                continue
        near.append((abs(dx), math.hypot(dx, y - ego_state.y), v, y))
    side: list[tuple[float, Any]] = []
    for c in adjacent:
        in_lane = [(adx, v) for adx, _, v, y in near if abs(y - c) < w / 2]
        if in_lane:
            side.append(min(in_lane, key=lambda e: e[0]))
    side.sort(key=lambda e: e[0])
    chosen += [v for _, v in side][: k - 1]
    if k > 3:
        rest = sorted((d, i, v) for i, (_, d, v, _) in enumerate(near) if not any(v is c for c in chosen))
        chosen += [v for _, _, v in rest][: k - 3]
    return chosen[:k]


def assign_slots(previous: Sequence[Any], chosen: Sequence[Any]) -> list[Any]:
    """Sticky slot assignment: ``chosen`` (the perceived vehicles, at most K) laid out over the
    K slots of ``previous`` (the last call's layout, ``None`` = empty): a vehicle still chosen
    keeps its slot; a new one takes the first free slot, a slot that was empty before first
    (its belief is then built by the driver itself, not by ``attend``)."""
    k = len(previous)
    out: list[Any] = [None] * k
    new = []
    for v in chosen:
        for i, p in enumerate(previous):
            if p is v:
                out[i] = v
                break
        else:
            new.append(v)
    free = [i for i in range(k) if out[i] is None]
    free.sort(key=lambda i: previous[i] is not None)  # slots empty before first (stable)
    for i, v in zip(free, new):
        out[i] = v
    return out


class AIDMVehicle(Vehicle):
    """A highway-env vehicle driven by an ``aidm.HumanDriver`` (module doc).

    Class attributes (override them in a subclass, or use ``configure``):
      DRIVER: keyword arguments of ``HumanDriver`` (``preset``, ``variant``, ``config``,
        ``overrides``; the vehicle geometry overrides come first, yours win).
      NORMS: ``"any-lane"`` (default) or ``"own-lane"`` (needs ``N_PERCEIVED = 1``).
      N_PERCEIVED: K, the number of other vehicles it perceives (the driver's slots; module
        doc, "Perception"): 3 (default: the leader and the nearest ahead / alongside in each
        adjacent lane), 1 (the leader only: the one-vehicle driver), up to ``MAX_OTHERS``.
      PERIOD: the driver's step [s] (0.2).
      PARALLEL: run the driver's step on a worker thread between ``act`` and ``step`` (the
        AIDMVehicles of one simulation step then compute at the same time, on as many
        threads as the machine has CPUs; the results are the same as without).

    Extra constructor arguments of highway-env's other vehicle classes (``target_lane_index``,
    ``target_speed``, ``route``, ``enable_lane_change``, ``timer``) are accepted and ignored.
    ``seed``: the driver's seed (default: drawn from ``road.np_random``).

    After each driver call ``explain()`` is the driver's ``aidm.Explanation``; ``attended``
    is the leader (None: the phantom); ``perceived`` lists the vehicle in each slot (K
    entries: a highway-env vehicle, ``PHANTOM``, or None for an empty slot); ``aidm_log``
    lists one dict per call (``t`` [s], ``accel`` [m/s^2], ``steer_rate`` [rad/s], ``target``
    (``id`` of the leader, None for the phantom), ``targets`` (per slot, ``id`` of its
    vehicle, ``"phantom"`` or None), ``replanned``, ``wall_s`` (the driver step's wall time)).
    """

    DRIVER: Mapping[str, Any] = {}
    NORMS = "any-lane"
    N_PERCEIVED = 3
    PERIOD = 0.2
    PARALLEL = True
    path = "aidm.integrations.highway_env.AIDMVehicle"

    def __init__(self, road, position, heading: float = 0.0, speed: float = 0.0, *args: Any, seed: int | None = None,
                 driver: HumanDriver | None = None, **kwargs: Any):
        super().__init__(road, position, heading, speed)
        self.target_lane_index = kwargs.get("target_lane_index", self.lane_index)
        self.target_speed = kwargs.get("target_speed", speed)
        self.route = kwargs.get("route")
        if driver is None:
            if seed is None:
                rng = getattr(road, "np_random", None) or np.random.default_rng()
                seed = int(rng.integers(0, 2**63 - 1)) if hasattr(rng, "integers") else int(rng.randint(0, 2**31 - 1))
            driver = HumanDriver(**self.driver_kwargs(), seed=seed, dt=self.PERIOD)
        self.driver = driver
        self.attended: Any = None
        self.perceived: list[Any] = []
        self.aidm_log: list[dict[str, Any]] = []
        self._clock = 0.0
        self._next_call = 0.0
        self._command = (0.0, 0.0)
        self._delta = 0.0  # highway-env steering angle [rad]
        self._frame: _Frame | None = None
        self._base: RoadDescription | None = None
        self._roads: dict[float, RoadDescription] = {}
        self._started = False
        self._pending: Any = None
        self._prev: dict[str, Any] = {}

    # --- configuration -----------------------------------------------------------------

    @classmethod
    def driver_kwargs(cls) -> dict[str, Any]:
        geometry = {"vehicle": {"length": float(cls.LENGTH), "width": float(cls.WIDTH), "lf": cls.LENGTH / 2, "lr": cls.LENGTH / 2}}
        kw = dict(cls.DRIVER)
        from aidm.api import _nest

        kw["overrides"] = deep_merge(geometry, _nest(kw.get("overrides") or {}))
        return kw

    @classmethod
    def configure(cls, name: str, *, norms: str | None = None, length: float | None = None, width: float | None = None,
                  n_perceived: int | None = None, **driver: Any) -> type:
        """A subclass with another driver (``driver``: ``HumanDriver`` keyword arguments),
        norms, body size or number of perceived vehicles (``N_PERCEIVED``), registered in
        this module under ``name`` so that highway-env finds it by the path in its ``path``
        attribute (``other_vehicles_type``)."""
        if not name.isidentifier() or name in globals() and not getattr(globals()[name], "_configured", False):
            raise InputError("name", f"must be a new Python identifier, got {name!r}")
        unknown = set(driver) - {"preset", "variant", "config", "overrides"}
        if unknown:
            raise InputError(sorted(unknown)[0], "unknown driver argument; allowed: preset, variant, config, overrides")
        attrs: dict[str, Any] = {"DRIVER": {**cls.DRIVER, **driver}, "_configured": True, "path": f"{__name__}.{name}", "__module__": __name__}
        if norms is not None:
            attrs["NORMS"] = norms
        if length is not None:
            attrs["LENGTH"] = float(length)
        if width is not None:
            attrs["WIDTH"] = float(width)
        if n_perceived is not None:
            attrs["N_PERCEIVED"] = n_perceived
        new = type(name, (cls,), attrs)
        new._checked_options()
        HumanDriver(**new.driver_kwargs())  # check the configuration now
        globals()[name] = new
        return new

    @classmethod
    def _checked_options(cls) -> int:
        """K (``N_PERCEIVED``), checked with ``NORMS``; ``InputError`` naming the option."""
        from aidm.agent.layout import MAX_OTHERS

        k = cls.N_PERCEIVED
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= MAX_OTHERS:
            raise InputError("n_perceived", f"must be an integer 1..{MAX_OTHERS} (aidm.agent.layout.MAX_OTHERS), got {k!r}")
        if cls.NORMS not in ("any-lane", "own-lane"):
            raise InputError("norms", f"must be 'any-lane' or 'own-lane', got {cls.NORMS!r}")
        if cls.NORMS == "own-lane" and k != 1:
            raise InputError("norms", f"'own-lane' norms (the leader's lane, one compilation per lane) need n_perceived = 1, got {k}")
        return int(k)

    def randomize_behavior(self) -> None:
        """highway-env calls this on its traffic; the driver's parameters are not randomised."""

    def plan_route_to(self, destination: str) -> "AIDMVehicle":
        """Accepted for highway-env's other vehicle classes' interface (the driver has no route)."""
        self.route = destination
        return self

    # --- highway-env's interface ---------------------------------------------------------

    def act(self, action: Any = None) -> None:
        """Call the driver when its next 0.2 s step is due (``action`` is ignored: the driver
        decides)."""
        if self.crashed or self._clock + 1e-9 < self._next_call:
            return
        self._decide()
        self._next_call += self.PERIOD

    def step(self, dt: float) -> None:
        self._collect()
        vp = self.driver.params.vehicle
        accel, rate = self._command
        d0 = self._delta
        d1 = float(np.clip(d0 - np.clip(rate, -vp.w_max, vp.w_max) * dt, -vp.delta_max, vp.delta_max))
        a = float(np.clip(accel, -vp.a_max, vp.a_max))
        a = max(a, -float(self.speed) / dt)
        self.action = {"acceleration": a, "steering": 0.5 * (d0 + d1)}  # the angle ramps over the step
        super().step(dt)
        self._delta = d1
        self.action["steering"] = d1
        if self.speed < 0:
            self.speed = 0.0
        self._clock += dt

    def explain(self):
        """The driver's ``aidm.Explanation`` of its last call."""
        self._collect()
        return self.driver.explain()

    # --- internals ---------------------------------------------------------------------

    def _road_for(self, other_y: float | None) -> RoadDescription:
        """The road description for an attended vehicle at lateral position ``other_y``
        (driver frame): one for "any-lane" norms, one per lane for "own-lane"."""
        if self._base is None:
            self._base = road_description(self.road, self._frame.sign, self.WIDTH, "any-lane")
        if self.NORMS == "any-lane" or other_y is None:
            return self._base
        centre = min((lane.centre_y for lane in self._base.road.lanes), key=lambda c: abs(c - other_y))
        if centre not in self._roads:
            self._roads[centre] = road_description(self.road, self._frame.sign, self.WIDTH, self.NORMS, centre)
        return self._roads[centre]

    def _state(self, v: Any, name: str) -> VehicleState:
        """``v``'s state in this vehicle's driver frame; heading unwrapped against the last
        one seen for the same vehicle; the other's steering rate from its steering angle."""
        frame, vp = self._frame, self.driver.params.vehicle
        x, y = frame.xy(v.position)
        th = frame.heading(v.heading)
        prev = self._prev.get(name)
        same = prev is not None and prev["vehicle"] is v
        if same:
            th = prev["heading"] + _wrap(th - prev["heading"])
            if abs(th) > 2 * math.pi:
                th = _wrap(th)
        if v is self:
            delta, accel, rate = -self._delta, 0.0, 0.0
        else:
            act = getattr(v, "action", None) or {}
            delta = float(np.clip(-float(act.get("steering", 0.0)), -1.5, 1.5))
            accel = float(np.clip(float(act.get("acceleration", 0.0)), -vp.a_max, vp.a_max))
            dt = self._clock - prev["t"] if same else 0.0
            rate = float(np.clip((delta - prev["delta"]) / dt, -vp.w_max, vp.w_max)) if same and dt > 0 else 0.0
        speed = min(max(float(v.speed), 0.0), vp.v_max)
        self._prev[name] = {"vehicle": v, "heading": th, "delta": delta, "t": self._clock}
        return VehicleState(x=x, y=y, heading=th, speed=speed, steering_angle=delta, accel=accel, steer_rate=rate)

    def _phantom_state(self, ego: VehicleState, base: RoadDescription) -> VehicleState:
        lanes = np.array([ln.centre_y for ln in base.road.lanes])
        lane_y = float(lanes[np.argmin(np.abs(lanes - ego.y))])
        return VehicleState(x=ego.x + PHANTOM_DISTANCE, y=lane_y, heading=0.0, speed=ego.speed)

    def _decide(self) -> None:
        lane = self.lane
        if not _x_aligned(lane):
            raise UnsupportedRoadError(
                "road", f"AIDMVehicle drives straight roads along x only (highway-v0, highway-fast-v0); its lane {self.lane_index} "
                        f"is a {type(lane).__name__} at heading {float(getattr(lane, 'heading', float('nan'))):.3g} rad")
        if self._frame is None:
            self._checked_options()
            self._frame = _Frame.for_road(self.road, 1 if math.cos(float(lane.heading)) > 0 else -1)
        ego = self._state(self, "ego")
        base = self._road_for(None)
        if self.N_PERCEIVED == 1:
            self._decide_one(ego, base)
        else:
            self._decide_many(ego, base, int(self.N_PERCEIVED))

    def _decide_one(self, ego: VehicleState, base: RoadDescription) -> None:
        """K = 1: the one-vehicle driver (a single state), the leader or the phantom."""
        target = attended_vehicle(self, ego, self._frame, base, self.attended)
        if target is None:
            other = self._phantom_state(ego, base)
            self._prev.pop("other", None)
        else:
            other = self._state(target, "other")
        road = self._road_for(other.y)
        first = not self._started
        if first:  # the first call compiles (for a new configuration): on this thread
            self.driver.reset(road, ego, other)
            self._started = True
        elif target is not self.attended or road is not self.driver.road:
            self.driver.attend(other, road=road if road is not self.driver.road else None)
        self.attended = target
        self.perceived = [PHANTOM if target is None else target]
        self._submit(first, ego, other, target)

    def _decide_many(self, ego: VehicleState, base: RoadDescription, k: int) -> None:
        """K > 1 slots (module doc, "Perception"): a list of K states, None for empty slots."""
        chosen = perceived_vehicles(self, ego, self._frame, base, k)
        previous = self.perceived if len(self.perceived) == k else [None] * k
        slots = assign_slots(previous, chosen)
        others: list[VehicleState | None] = []
        for i, v in enumerate(slots):
            name = f"other{i}"
            if v is None:
                others.append(None)
                self._prev.pop(name, None)
            elif v is PHANTOM:
                others.append(self._phantom_state(ego, base))
                self._prev.pop(name, None)
            else:
                others.append(self._state(v, name))
        first = not self._started
        if first:  # the first call compiles (for a new configuration): on this thread
            self.driver.reset(base, ego, others, slots=k)
            self._started = True
        else:
            for i, (old, new) in enumerate(zip(previous, slots)):
                if old is not None and new is not None and old is not new:
                    self.driver.attend(others[i], slot=i)  # another vehicle in an occupied slot
        self.perceived = slots
        self.attended = None if chosen[0] is PHANTOM else chosen[0]
        self._submit(first, ego, others, self.attended)

    def _submit(self, first: bool, ego: VehicleState, other: Any, target: Any) -> None:
        targets = tuple(None if v is None else "phantom" if v is PHANTOM else id(v) for v in self.perceived)
        if self.PARALLEL and not first:
            # the states are read now (all vehicles before anyone moves); the driver's step runs
            # on a worker thread while highway-env lets the other vehicles act, and step()
            # collects it. Each driver has its own random numbers: the result is the same.
            self._pending = (_pool().submit(self.driver.act, ego, other), target, targets, self._clock)
        else:
            self._finish(self.driver.act(ego, other), target, targets, self._clock)

    def _finish(self, a: Any, target: Any, targets: tuple, t: float) -> None:
        self._command = (a.accel, a.steer_rate)
        ex = self.driver.explain()
        self.aidm_log.append({"t": round(t, 9), "accel": a.accel, "steer_rate": a.steer_rate,
                              "target": None if target is None else id(target), "targets": targets,
                              "replanned": ex.replanned, "wall_s": ex.wall_s})

    def _collect(self) -> None:
        if self._pending is not None:
            future, target, targets, t = self._pending
            self._pending = None
            self._finish(future.result(), target, targets, t)

    def __deepcopy__(self, memo: dict) -> "AIDMVehicle":
        """A copy in the same state (highway-env copies its environment to plan ahead): the
        driver is copied with ``HumanDriver.copy`` (the compiled code and the road
        descriptions are shared)."""
        self._collect()
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        shared = {"_base", "_roads", "_frame"}
        for key, value in self.__dict__.items():
            if key == "driver":
                new.driver = value.copy()
            elif key in shared:
                setattr(new, key, value)
            else:
                setattr(new, key, copy.deepcopy(value, memo))
        return new


class BrakingVehicle(Vehicle):
    """A highway-env vehicle that drives straight and then brakes like ``aidm``'s
    front-to-rear lead (``aidm.world.scripts.BrakingScript``): from ``brake_start`` [s] its
    deceleration ramps by ``jerk`` [m/s^3] per ``PERIOD`` step to ``decel`` [m/s^2] and holds
    to a standstill (zero-order hold per 0.2 s step, as the aidm world applies it).
    ``accel_log`` lists (t [s], acceleration over [t, t + 0.2 s] [m/s^2]) per step."""

    PERIOD = 0.2

    def __init__(self, road, position, heading: float = 0.0, speed: float = 0.0, *args: Any, brake_start: float = 0.6,
                 jerk: float = -10.0, decel: float = -6.0, **kwargs: Any):
        super().__init__(road, position, heading, speed)
        self.brake_start, self.jerk, self.decel = float(brake_start), float(jerk), float(decel)
        self._clock, self._next, self._cmd = 0.0, 0.0, 0.0
        self.accel_log: list[tuple[float, float]] = []

    def act(self, action: Any = None) -> None:
        if self._clock + 1e-9 >= self._next:
            if self._next >= self.brake_start - 1e-9:
                self._cmd = max(self._cmd + self.jerk * self.PERIOD, self.decel)
            self.accel_log.append((round(self._next, 9), self._cmd if self.speed > 0 else 0.0))
            self._next += self.PERIOD
        self.action = {"acceleration": self._cmd, "steering": 0.0}

    def step(self, dt: float) -> None:
        self.action["acceleration"] = max(self.action["acceleration"], -float(self.speed) / dt)
        super().step(dt)
        if self.speed < 0:
            self.speed = 0.0
        self._clock += dt


def replace_vehicles(env: Any, n: int, cls: type = AIDMVehicle) -> list[AIDMVehicle]:
    """Replace the ``n`` other vehicles nearest to the environment's controlled vehicle by
    ``cls`` vehicles at the same position, heading and speed (call after ``env.reset()``).
    Returns the new vehicles."""
    base = getattr(env, "unwrapped", env)
    road, ego = base.road, base.vehicle
    others = [v for v in road.vehicles if v is not ego and v not in getattr(base, "controlled_vehicles", [])]
    others.sort(key=lambda v: float(np.linalg.norm(v.position - ego.position)))
    new = []
    for v in others[: int(n)]:
        w = cls.create_from(v)
        road.vehicles[road.vehicles.index(v)] = w
        new.append(w)
    return new
