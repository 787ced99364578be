"""The public driver API: one simulated human driver that any simulator can drive with.

Stable names (exported at the package top level, ``aidm.HumanDriver`` etc.):

- ``HumanDriver``: one driver. ``reset(road, ego, other)`` starts it; ``act(ego, other)``
  takes the *true* states of its own vehicle and of the other vehicle it attends to (one
  ``VehicleState``: the published one-vehicle driver) or of up to 8 others (a list, one per
  slot, ``None`` for an empty slot; docs/model.md §6.5) and returns the ``Action`` it applies
  over the next ``dt`` (0.2 s); ``explain()`` says what it believed and why it acted on the
  last step.
- ``VehicleState``: the true state of one vehicle (frozen, validated, units below).
- ``Action``: (accel [m/s^2], steer_rate [rad/s]).
- ``RoadDescription``: what the driver knows of its surroundings: a straight road with lanes,
  their width and driving directions (``aidm.world.road.StraightRoad``) and the traffic norms
  it expects the other vehicle to follow (``aidm.world.norms``).
- ``Explanation``: the last step's belief, surprise, evidence, re-plan decision, predicted
  particles and plan.
- ``InputError``: bad input, a ``ValueError`` whose one-line message names the field.

Frame (the driver's road frame, as everywhere in ``aidm``): x along the road in the driving
direction of the lanes with ``direction = +1``, y positive to the left (right-hand traffic),
heading 0 along +x and positive counter-clockwise (toward +y), positions are the centres of
the vehicle bodies (length x width of ``params.vehicle``, 4.2 x 1.72 m by default).

Perception: ``act`` does not hand the true states to the driver. It builds the world's
12-vector observation ``ego(x, y, theta, delta, v), other(x, y, theta, delta, v, a, omega)``
plus Gaussian noise (the driver's assumed state noise x ``perception.world_noise_factor``),
exactly as ``aidm.sim.run`` does, and the driver perceives it through its own looming and
threshold model. Random numbers: a NumPy generator for the observation noise and a JAX key
for the driver, both derived from the seed as in ``aidm.sim.run`` (``reset`` draws the first
look, which the first ``act`` reuses; step k uses ``fold_in(key, k)``). So a loop that calls
``act`` with the states of an ``aidm`` world reproduces ``aidm.sim.run`` bit for bit; that
loop is ``aidm.sim.ClosedLoop``, on which ``aidm.sim.run`` is built.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Mapping, NamedTuple, Sequence

import numpy as np
from pydantic import Field, ValidationError, model_validator

from aidm._model import StrictModel, param
from aidm.world.geometry import LANE_WIDTH, VEHICLE_WIDTH
from aidm.world.norms import LaneNorm, Norm, RegionNorm, SpeedNorm
from aidm.world.road import Band, Lane, StraightRoad
from aidm.world.visibility import HiddenPrior, Occluder

__all__ = ["Action", "Explanation", "HumanDriver", "InputError", "RoadDescription", "VehicleState"]

MAX_PLAUSIBLE_SPEED = 100.0
"""m/s: a VehicleState faster than this is refused (km/h given for m/s?)."""
MAX_PLAUSIBLE_ACCEL = 30.0
"""m/s^2: |accel| above this is refused (about 3 g)."""
MAX_PLAUSIBLE_STEER_RATE = 10.0
"""rad/s: |steer_rate| above this is refused (degrees given for radians?)."""
MAX_STEERING_ANGLE = math.pi / 2
"""rad: |steering_angle| above this is refused."""
MAX_HEADING = 2 * math.pi
"""rad: |heading| above this is refused (degrees given for radians?)."""
_INIT_KEY = 10_000_000
"""fold_in index of the key that builds the first belief (as aidm.sim.run)."""
_ATTEND_KEY = 20_000_000
"""fold_in offset of the keys that rebuild the belief after ``HumanDriver.attend``."""



class InputError(ValueError):
    """Bad input to the driver API: ``field`` names what is wrong, ``problem`` says why; the
    message is one line, ``field: problem``."""

    def __init__(self, field: str, problem: str):
        super().__init__(f"{field}: {problem}")
        self.field, self.problem = field, problem


def _one_line(err: ValidationError) -> str:
    from aidm.world.loader import format_validation_error

    return "; ".join(format_validation_error(err).splitlines())


def _number(field: str, value: Any, unit: str) -> float:
    """A finite real number (int, float, NumPy scalar or 0-d array; not a bool)."""
    if type(value) is float or type(value) is np.float64:  # the common case, fast
        if value - value == 0.0:  # finite (nan - nan and inf - inf are nan)
            return float(value)
        raise InputError(field, f"must be finite [{unit}], got {value}")
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "fiu":
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(field, f"must be a number [{unit}], got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(field, f"must be finite [{unit}], got {v}")
    return v


# ------------------------------------------------------------------------------------------
# States and actions
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class VehicleState:
    """True state of one vehicle in the driver's road frame (module doc).

    Attributes:
      x: centre position along the road [m].
      y: lateral centre position [m], positive to the left.
      heading: yaw angle [rad], 0 along +x, positive counter-clockwise; |heading| <= 2 pi.
      speed: speed along the heading [m/s], 0 <= speed <= 100.
      steering_angle: road-wheel steering angle [rad], positive to the left; |.| <= pi/2.
      accel: longitudinal acceleration over the last step [m/s^2] (read for the *other*
        vehicle, whose acceleration the driver perceives; ignored for the driver's own).
      steer_rate: steering-angle rate over the last step [rad/s] (other vehicle only).

    Every field is checked on construction (a finite number, in range); a bad one raises
    ``InputError`` naming it (``VehicleState.speed: ...``).
    """

    x: float
    y: float
    heading: float
    speed: float
    steering_angle: float = 0.0
    accel: float = 0.0
    steer_rate: float = 0.0

    _UNITS = {"x": "m", "y": "m", "heading": "rad", "speed": "m/s", "steering_angle": "rad", "accel": "m/s^2", "steer_rate": "rad/s"}

    def __post_init__(self) -> None:
        for name, unit in self._UNITS.items():
            object.__setattr__(self, name, _number(f"VehicleState.{name}", getattr(self, name), unit))
        if self.speed < 0:
            raise InputError("VehicleState.speed", f"must be >= 0 m/s (no reversing), got {self.speed:g}")
        if self.speed > MAX_PLAUSIBLE_SPEED:
            raise InputError("VehicleState.speed", f"{self.speed:g} m/s is implausible (> {MAX_PLAUSIBLE_SPEED:g} m/s): speeds are in m/s, not km/h")
        if abs(self.heading) > MAX_HEADING:
            raise InputError("VehicleState.heading", f"{self.heading:g} rad is outside [-2 pi, 2 pi]: angles are in radians, not degrees")
        if abs(self.steering_angle) > MAX_STEERING_ANGLE:
            raise InputError("VehicleState.steering_angle", f"{self.steering_angle:g} rad is outside [-pi/2, pi/2]: angles are in radians")
        if abs(self.accel) > MAX_PLAUSIBLE_ACCEL:
            raise InputError("VehicleState.accel", f"{self.accel:g} m/s^2 is implausible (|accel| > {MAX_PLAUSIBLE_ACCEL:g} m/s^2)")
        if abs(self.steer_rate) > MAX_PLAUSIBLE_STEER_RATE:
            raise InputError("VehicleState.steer_rate", f"{self.steer_rate:g} rad/s is implausible (> {MAX_PLAUSIBLE_STEER_RATE:g} rad/s): radians, not degrees?")

    def ego_array(self) -> np.ndarray:
        """(5,) ``x, y, theta, delta, v``: the world's ego layout (aidm.world.world)."""
        return np.array([self.x, self.y, self.heading, self.steering_angle, self.speed], dtype=float)

    def other_array(self) -> np.ndarray:
        """(7,) ``x, y, theta, delta, v, a, omega``: the world's other-vehicle layout."""
        return np.array([self.x, self.y, self.heading, self.steering_angle, self.speed, self.accel, self.steer_rate], dtype=float)

    @classmethod
    def from_array(cls, values: Sequence[float]) -> "VehicleState":
        """From the world's layout: (5,) ``x, y, theta, delta, v`` or (7,) with ``a, omega``."""
        arr = np.asarray(values, dtype=float)
        if arr.shape not in ((5,), (7,)):
            raise InputError("VehicleState", f"an array state needs shape (5,) or (7,), got {arr.shape}")
        extra = {"accel": arr[5], "steer_rate": arr[6]} if arr.shape == (7,) else {}
        return cls(x=arr[0], y=arr[1], heading=arr[2], steering_angle=arr[3], speed=arr[4], **extra)


class Action(NamedTuple):
    """The driver's command, applied over the next ``dt`` (0.2 s).

    accel: longitudinal acceleration [m/s^2] (negative: braking).
    steer_rate: rate of change of the road-wheel steering angle [rad/s] (positive: toward
      the left). Integrate it into the steering angle of your vehicle model
      (delta(t + dt) = delta(t) + steer_rate dt, clipped to ``params.vehicle.delta_max``).
    """

    accel: float
    steer_rate: float


# ------------------------------------------------------------------------------------------
# The road description
# ------------------------------------------------------------------------------------------


class RoadDescription(StrictModel):
    """What the driver knows of its surroundings: the road (for its lateral preferences) and
    the traffic norms it expects the other vehicle to follow (for its predictions). It never
    knows the other vehicle's intentions.

    ``road``: a ``StraightRoad`` (lanes of width ``lane_width`` [m] with centre lines
    ``centre_y`` [m] and driving ``direction`` +1 / -1, between the edges ``edge_right_y`` and
    ``edge_left_y`` [m]; optional junction parts). ``other_norms``: norms of
    ``aidm.world.norms`` (lane keeping, speed keeping, stay on the paved area, yield at a stop
    line, stay in regions); names of the road's regions and stop lines are resolved as in a
    scenario. ``driver_overrides``: driver parameters the ``published`` preset applies on this
    road only (a scenario's ``driver_overrides``).

    Build one with ``RoadDescription.straight(...)`` or ``RoadDescription.from_scenario(sc)``.
    """

    road: StraightRoad = Field(default_factory=StraightRoad)
    other_norms: tuple[Norm, ...] = (LaneNorm(),)
    others_norms: tuple[tuple[Norm, ...], ...] | None = Field(
        None, description="per other-vehicle slot, the norms that slot's vehicle is expected to follow (None: other_norms for every slot)")
    driver_overrides: dict[str, Any] = param({}, "-", "scenario", "driver parameters the published preset applies on this road")
    occluders: tuple[Occluder, ...] = Field((), description="static sight-blocking rectangles the driver knows (aidm.world.visibility)")
    hidden: HiddenPrior | None = Field(None, description="what the driver expects of a road user that may be hidden behind them")

    def __init__(self, **data: Any):
        try:
            super().__init__(**data)
        except ValidationError as e:
            raise InputError("road", _one_line(e)) from None

    @model_validator(mode="before")
    @classmethod
    def _resolve_names(cls, data: Any) -> Any:
        """Resolve region / stop-line names in the norms against the road (as a Scenario does)."""
        if not isinstance(data, dict) or not data.get("other_norms"):
            return data
        if all(not isinstance(n, dict) for n in data["other_norms"]):
            return data
        from aidm.world.scenario import Scenario

        road = data.get("road", StraightRoad())
        resolved = Scenario._resolve_norm_names({"road": road, "other_norms": data["other_norms"]})
        return {**data, "other_norms": resolved["other_norms"]}

    @classmethod
    def straight(
        cls,
        lanes: int = 2,
        lane_width: float = LANE_WIDTH,
        directions: Sequence[int] | Literal["same", "two-way"] = "same",
        shoulder: float = 0.0,
        other_lane: int | Literal["any"] | None = 0,
        other_speed: float | None = None,
        vehicle_width: float = VEHICLE_WIDTH,
    ) -> "RoadDescription":
        """A straight road of ``lanes`` lanes, lane 0 (the rightmost) centred on y = 0 and lane i
        on y = i ``lane_width`` [m] (to the left).

        Args:
          directions: ``"same"`` (every lane +1, toward +x), ``"two-way"`` (the right half +1,
            the left half -1) or one +1 / -1 per lane.
          shoulder: paved width beyond each outer lane edge [m] (the road edges).
          other_lane: the lane the other vehicle is expected to keep (a lane norm on its
            centre line), ``"any"`` (any lane: normal inside a lane, marginal near its
            markings, a violation between lanes) or None (no lane norm).
          other_speed: the speed the other vehicle is expected to keep [m/s] (a speed norm), or None.
          vehicle_width: the other vehicle's width [m] (sets the lane norm's bands: normal while
            the body is inside the lane, (w - d)/2; marginal 0.2 d beyond).
        """
        if isinstance(lanes, bool) or not isinstance(lanes, numbers.Integral) or lanes < 1:
            raise InputError("lanes", f"must be an integer >= 1, got {lanes!r}")
        w = _number("lane_width", lane_width, "m")
        shoulder = _number("shoulder", shoulder, "m")
        d = _number("vehicle_width", vehicle_width, "m")
        if w <= 0:
            raise InputError("lane_width", f"must be > 0 m, got {w:g}")
        if shoulder < 0:
            raise InputError("shoulder", f"must be >= 0 m, got {shoulder:g}")
        if not 0 < d < w:
            raise InputError("vehicle_width", f"must be > 0 m and narrower than the lane ({w:g} m), got {d:g}")
        n = int(lanes)
        if directions == "same":
            dirs = (1,) * n
        elif directions == "two-way":
            dirs = tuple(1 if i < (n + 1) // 2 else -1 for i in range(n))
        else:
            if isinstance(directions, str) or len(directions) != n or any(x not in (1, -1) or isinstance(x, bool) for x in directions):
                raise InputError("directions", f"must be 'same', 'two-way' or one +1/-1 per lane ({n}), got {directions!r}")
            dirs = tuple(int(x) for x in directions)
        road = StraightRoad(
            lane_width=w,
            lanes=tuple(Lane(centre_y=i * w, direction=dirs[i]) for i in range(n)),
            edge_right_y=-w / 2 - shoulder,
            edge_left_y=(n - 0.5) * w + shoulder,
        )
        norms: list[Any] = []
        half, marginal = (w - d) / 2, 0.2 * d
        if other_lane == "any":
            norms.append(any_lane_norm(road, d))
        elif other_lane is not None:
            if isinstance(other_lane, bool) or not isinstance(other_lane, numbers.Integral) or not 0 <= other_lane < n:
                raise InputError("other_lane", f"must be a lane index 0..{n - 1}, 'any' or None, got {other_lane!r}")
            norms.append(LaneNorm(centre_y=int(other_lane) * w, normal_half_width=half, marginal_width=marginal))
        if other_speed is not None:
            v = _number("other_speed", other_speed, "m/s")
            if v <= 0:
                raise InputError("other_speed", f"must be > 0 m/s, got {v:g}")
            norms.append(SpeedNorm(v_ref=v))
        return cls(road=road, other_norms=tuple(norms))

    @classmethod
    def from_scenario(cls, scenario: Any) -> "RoadDescription":
        """The road, the other vehicle's norms and the driver overrides of an
        ``aidm.world.scenario.Scenario`` (with several other vehicles, each one's norms per slot)."""
        if getattr(scenario, "hidden", None) is not None:  # the hidden road user is no slot (aidm.agent.hidden)
            visible = [o for i, o in enumerate(scenario.others) if i != scenario.hidden.index]
            per_slot = tuple(tuple(o.norms) for o in visible)
            return cls(road=scenario.road, other_norms=per_slot[0], others_norms=per_slot, driver_overrides=dict(scenario.driver_overrides),
                       occluders=tuple(scenario.occluders), hidden=scenario.hidden.prior)
        if scenario.others is not None:
            per_slot = tuple(tuple(o.norms) for o in scenario.others)
            return cls(road=scenario.road, other_norms=per_slot[0], others_norms=per_slot,
                       driver_overrides=dict(scenario.driver_overrides))
        return cls(road=scenario.road, other_norms=tuple(scenario.other_norms), driver_overrides=dict(scenario.driver_overrides))


def any_lane_norm(road: StraightRoad, vehicle_width: float) -> RegionNorm:
    """The norm "keep to some lane of ``road``": normal while the centre is within
    (w - d)/2 of a lane's centre line (the body inside that lane), marginal 0.2 d beyond,
    a violation elsewhere (between lanes or off the road). One norm for every lane, so a
    driver that attends to vehicles in different lanes keeps one compilation."""
    w, d = road.lane_width, vehicle_width
    half, marginal = (w - d) / 2, 0.2 * d
    centres = sorted({lane.centre_y for lane in road.lanes})
    normal = tuple(Band(y_min=c - half, y_max=c + half) for c in centres)
    margin = tuple(Band(y_min=c - half - marginal, y_max=c + half + marginal) for c in centres)
    return RegionNorm(normal=normal, marginal=margin)


# ------------------------------------------------------------------------------------------
# What the driver believed
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Explanation:
    """What the driver believed and why it acted, for its last ``act`` (shapes: H horizon
    steps, N belief particles; states in the world layout, ``VehicleState.ego_array``).

    Attributes:
      step: index k of the step (0 for the first ``act`` after ``reset``); t = k dt [s].
      action: the returned ``Action``.
      observation: (12,) what it perceived: ego(5) and other(7) plus observation noise; with
        K other-vehicle slots (K, 12), one row per slot (a padded slot's row is a placeholder).
      surprise: surprise of the plan it was following [nats] (minus its pragmatic value).
      evidence: accumulated evidence against that plan, after this step's increment.
      threshold: the evidence at which it re-plans (``accumulator.threshold``).
      replanned: whether it re-planned on this step (evidence >= threshold, or no evidence
        accumulation), else it extended its previous plan.
      belief_mean, belief_sd: (12,) mean and sd over the particles (``belief_ego`` and
        ``belief_other``: the means as states, the other's with accel and steer_rate); with K
        slots those of slot 0 (every slot's: ``belief_others``, ``info.belief_mean_all`` (K, 12)).
      particles: (N, 12) belief particles after the update.
      predicted_other_xy: (H, N, 2) predicted centre positions of the other vehicle [m]
        (norm-conditioned prediction, one trajectory per particle); slot 0's with K slots
        (every slot's: ``predicted_others_xy`` (K, H, N, 2)).
      plan: (H, 2) the planned (accel [m/s^2], steer_rate [rad/s]) sequence; ``plan[0]`` is
        the returned action.
      planned_ego: (H, 5) the ego states the plan leads to (driver's own model).
      components: expected-free-energy components of the plan it follows (name -> nats).
      components_reference: the same for the extended previous plan (the surprise's source).
      wall_s: wall time of the driver's step [s] (perception and planning, no validation).
      info: the raw ``aidm.agent.driver.StepInfo``.
    """

    step: int
    t: float
    action: Action
    observation: np.ndarray
    surprise: float
    evidence: float
    threshold: float
    replanned: bool
    belief_mean: np.ndarray
    belief_sd: np.ndarray
    particles: np.ndarray
    predicted_other_xy: np.ndarray
    plan: np.ndarray
    planned_ego: np.ndarray
    components: dict[str, float]
    components_reference: dict[str, float]
    wall_s: float
    info: Any

    @property
    def belief_others(self) -> list[VehicleState | None]:
        """The belief mean of every other-vehicle slot's state (None for a padded slot or an
        invalid mean), in the order of ``act``'s ``other`` list."""
        info = self.info
        return [_belief_state(m[5:], True) if a else None for m, a in zip(info.belief_mean_all, info.active)]

    @property
    def predicted_others_xy(self) -> np.ndarray:
        """(K, H, N, 2) predicted centre positions of every slot's vehicle [m]."""
        return self.info.predicted_xy_all

    @property
    def belief_ego(self) -> VehicleState | None:
        """The belief mean of the driver's own state (None if it is not a valid state)."""
        return _belief_state(self.belief_mean[:5], False)

    @property
    def belief_other(self) -> VehicleState | None:
        """The belief mean of the other vehicle's state, with accel and steer_rate."""
        return _belief_state(self.belief_mean[5:], True)


def _belief_state(values: np.ndarray, other: bool) -> VehicleState | None:
    """A belief mean as a VehicleState (None if it is not a valid state, e.g. a negative
    mean speed or a wild heading early in a run)."""
    try:
        return VehicleState.from_array(values if other else values[:5])
    except InputError:
        return None


# ------------------------------------------------------------------------------------------
# The driver
# ------------------------------------------------------------------------------------------


def _nest(overrides: Mapping[str, Any], field: str = "overrides") -> dict[str, Any]:
    """Nested overrides from a mapping whose keys may be dotted (``"belief.n_particles"``)."""
    from aidm.agent.presets import deep_merge

    if not isinstance(overrides, Mapping):
        raise InputError(field, f"must be a mapping of parameter sections, got {type(overrides).__name__}")
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        if not isinstance(key, str) or not key:
            raise InputError(field, f"keys must be parameter names, got {key!r}")
        if key.startswith("driver."):
            key = key[len("driver."):]
        if isinstance(value, Mapping):
            value = _nest(value, f"{field}.{key}")
        for part in reversed(key.split(".")[1:]):
            value = {part: value}
        out = deep_merge(out, {key.split(".")[0]: value})
    return out


def _read_config(config: Any) -> Any:
    """None, a DriverParams, or the ``--config`` structure ({preset, variant, driver,
    variants}) from a mapping or a TOML / JSON file."""
    from aidm.agent.params import DriverParams

    if config is None or isinstance(config, DriverParams):
        return config
    if isinstance(config, (str, Path)):
        from aidm.config import InputError as CliInputError, load_config

        try:
            return load_config(Path(config))
        except CliInputError as e:
            raise InputError(e.field, e.problem) from None
    if isinstance(config, Mapping):
        allowed = ("preset", "variant", "driver", "variants")
        cfg: dict[str, Any] = {"preset": None, "variant": None, "driver": {}, "variants": {}}
        for key, value in config.items():
            if key not in allowed:
                raise InputError(f"config.{key}", f"unknown key; allowed: {', '.join(allowed)}")
            if key in ("preset", "variant") and not isinstance(value, str):
                raise InputError(f"config.{key}", f"must be a string, got {value!r}")
            if key in ("driver", "variants") and not isinstance(value, Mapping):
                raise InputError(f"config.{key}", f"must be a table, got {value!r}")
            cfg[key] = value
        cfg["driver"] = _nest(cfg["driver"], "config.driver")
        return cfg
    raise InputError("config", f"must be None, a file path, a mapping or a DriverParams, got {type(config).__name__}")


_FOLD_IN: list = []


def _fold_in():
    """``jax.random.fold_in``, compiled (the same keys; ~0.1 ms a call instead of ~0.8 ms)."""
    if not _FOLD_IN:
        import jax

        _FOLD_IN.append(jax.jit(jax.random.fold_in))
    return _FOLD_IN[0]


def _seed(value: Any, field: str = "seed") -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise InputError(field, f"must be an integer >= 0, got {value!r}")
    return int(value)


class HumanDriver:
    """One simulated human driver (the active-inference model of Schumann et al.).

    Args:
      preset: ``"published"`` (the released configuration, default) or ``"documented"``.
      variant: ``"full"`` or an ablation (``aidm.agent.presets.VARIANTS``) or a variant
        defined in ``config``.
      config: None; a TOML / JSON file in the format of ``aidm simulate --config`` (its
        ``preset`` / ``variant`` apply where the arguments are left at their defaults); the
        same structure as a mapping; or a resolved ``aidm.agent.params.DriverParams`` (used as
        it is: no preset, variant or road overrides are applied on top, only ``overrides``).
      overrides: parameter overrides applied last, nested (``{"belief": {"n_particles": 50}}``)
        or dotted (``{"belief.n_particles": 50}``); names as in ``aidm config show``.
      seed: the driver's random seed (observation noise and its own sampling), an int >= 0.
        ``aidm simulate --seed r`` runs with ``aidm.seeding.run_seed(scenario, condition,
        variant, r)``.
      dt: the driver's step [s] (0.2: its parameters are calibrated for it).

    Bad configuration raises ``InputError`` (one line naming the parameter) here, before any
    compilation. The first ``reset`` on a new road (or with new shapes) compiles the
    driver's step (tens of seconds; cached on disk, see README); later ones reuse it.
    """

    def __init__(self, preset: str = "published", variant: str = "full", config: Any = None,
                 overrides: Mapping[str, Any] | None = None, seed: int = 0, *, dt: float = 0.2, _driver: Any = None):
        from aidm.agent.params import DriverParams

        self._seed = _seed(seed)
        self.dt = _number("dt", dt, "s")
        if self.dt <= 0:
            raise InputError("dt", f"must be > 0 s, got {self.dt:g}")
        if not isinstance(preset, str):
            raise InputError("preset", f"must be a string, got {preset!r}")
        if not isinstance(variant, str):
            raise InputError("variant", f"must be a string, got {variant!r}")
        cfg = _read_config(config)
        self._overrides = _nest(overrides or {})
        self._fixed: DriverParams | None = None
        if isinstance(cfg, DriverParams):
            if preset != "published" or variant != "full":
                raise InputError("config", "a resolved DriverParams is used as it is; do not pass preset or variant with it")
            self._fixed = self._validate(cfg.model_dump(), self._overrides) if self._overrides else cfg
            self.preset, self.variant, self._cfg = None, None, None
        else:
            cfg = cfg or {"preset": None, "variant": None, "driver": {}, "variants": {}}
            self.preset = preset if preset != "published" else (cfg.get("preset") or "published")
            self.variant = variant if variant != "full" else (cfg.get("variant") or "full")
            self._cfg = cfg
        self._prebuilt = _driver
        self._params = self._resolve({})  # validates now
        self._road: RoadDescription | None = None
        self._driver = None
        self._state = None
        self._last: Explanation | None = None
        self._k = 0
        self._retarget = False
        self._single = True

    # --- parameters --------------------------------------------------------------------

    @classmethod
    def from_params(cls, params: Any, seed: int = 0, *, dt: float = 0.2, driver: Any = None) -> "HumanDriver":
        """A driver with resolved parameters (``aidm.agent.presets.resolve``), as
        ``aidm.sim.run`` takes them. ``driver``: an already built ``aidm.agent.driver.Driver``
        for the same parameters (used when its road, norms and dt match the reset's)."""
        return cls(config=params, seed=seed, dt=dt, _driver=driver)

    @staticmethod
    def _validate(base: Mapping[str, Any], overrides: Mapping[str, Any]):
        from aidm.agent.params import DriverParams
        from aidm.agent.presets import deep_merge, format_validation_error

        try:
            return DriverParams.model_validate(deep_merge(base, overrides))
        except ValidationError as e:
            raise InputError("overrides", format_validation_error(e)) from None

    def _resolve(self, road_overrides: Mapping[str, Any]):
        from aidm.agent.presets import ConfigError, deep_merge, resolve

        if self._fixed is not None:
            return self._fixed
        cfg = self._cfg
        custom = cfg.get("variants") or {}
        user = deep_merge(cfg.get("driver") or {}, self._overrides)
        try:
            return resolve(self.preset, self.variant, user, road_overrides or None, custom)
        except ConfigError as e:
            msg = str(e)
            field, _, problem = msg.partition(": ")
            raise InputError(field, problem or msg) from None

    @property
    def params(self):
        """The resolved ``DriverParams`` (after ``reset``: those for its road)."""
        return self._params

    @property
    def seed(self) -> int:
        return self._seed

    @property
    def road(self) -> RoadDescription | None:
        return self._road

    @property
    def step_index(self) -> int:
        """Number of ``act`` calls since the last ``reset``."""
        return self._k

    @property
    def t(self) -> float:
        """Time [s] of the next ``act`` since the last ``reset`` (k dt)."""
        return self._k * self.dt

    # --- running -----------------------------------------------------------------------

    def reset(self, road: RoadDescription, ego: VehicleState, other: "VehicleState | Sequence[VehicleState | None]", *,
              seed: int | None = None, slots: int | None = None, hidden: "VehicleState | None" = None) -> None:
        """Start (or restart) the driver at t = 0: its belief is built from a first look at
        ``ego`` and ``other``, its plan is empty (hold), its desired speed is the ego's speed
        (plus ``preferences.speed_offset``).

        Args:
          road: a ``RoadDescription`` (or an ``aidm.world.scenario.Scenario``, whose road,
            norms and driver overrides are used).
          ego: the true state of its own vehicle at t = 0 (``VehicleState``).
          other: the true state of the one other vehicle (``VehicleState``), or a list of the
            other vehicles it perceives (list position = slot; ``None`` = an empty slot), at
            least one and at most ``aidm.agent.layout.MAX_OTHERS``.
          seed: this run's seed (default: the constructor's). The same seed and the same
            inputs give the same actions.
          slots: K, the number of other-vehicle slots the driver is compiled for (default:
            the length of the list, 1 for a single state); a list shorter than K is padded
            with empty slots, which cost nothing. One slot is the one-vehicle driver exactly.
          hidden: with ``road.hidden`` (a road user that may be hidden behind ``road.occluders``),
            its true state, or None where nobody is there; the driver perceives it only while
            it is in sight (``aidm.agent.hidden``).

        The ego's centre must lie between the road edges and the other vehicles' on the paved
        area (the road strip or a paved region): a state outside usually means another frame
        or unit (is y positive to the left, in metres?).
        """
        import jax

        from aidm.agent.driver import Driver
        from aidm.agent.perception import state_sds

        if not isinstance(road, RoadDescription):
            from aidm.world.scenario import Scenario

            if not isinstance(road, Scenario):
                raise InputError("road", f"expected an aidm.RoadDescription, got {type(road).__name__}")
            road = RoadDescription.from_scenario(road)
        seed = self._seed if seed is None else _seed(seed)
        params = self._resolve(road.driver_overrides)
        others, n_slots = self._others_list(other, slots)
        if all(o is None for o in others):
            raise InputError("other", "needs at least one other vehicle at reset (an empty list or only empty slots)")
        ego5, others7 = self._checked(ego, others)
        r = road.road
        if not r.edge_right_y <= ego5[1] <= r.edge_left_y:
            raise InputError("ego.y", f"{ego5[1]:g} m is off the road: its edges are at y = {r.edge_right_y:g} and {r.edge_left_y:g} m "
                                      "(y is positive to the left, in metres)")
        for i, o7 in enumerate(others7):
            if o7 is not None and not bool(r.on_paved(np.asarray(o7[0]), np.asarray(o7[1]))):
                raise InputError(self._other_field(i), f"({o7[0]:g}, {o7[1]:g}) m is off the paved area of the road description "
                                                       f"(road strip y in [{r.edge_right_y:g}, {r.edge_left_y:g}] m and {len(r.paved)} paved region(s))")
        pre = self._prebuilt
        norms = self._slot_norms(road, n_slots)
        hidden_model = None
        if road.hidden is not None:
            from aidm.agent.hidden import HiddenModel

            if not road.occluders:
                raise InputError("road.hidden", "a hidden road user needs at least one occluder (road.occluders)")
            hidden_model = HiddenModel(occluders=tuple(road.occluders), prior=road.hidden)
        if (pre is not None and pre.params == params and pre.road == r and pre.norms == norms and pre.dt == self.dt
                and pre.n_others == n_slots and getattr(pre, "hidden", None) == hidden_model):
            driver = pre
        elif (self._driver is not None and self._driver.params == params and self._driver.road == r
              and self._driver.norms == norms and self._driver.n_others == n_slots
              and getattr(self._driver, "hidden", None) == hidden_model):
            driver = self._driver
        else:
            driver = Driver(params, r, norms, self.dt, n_others=n_slots, hidden=hidden_model)
        self._params, self._road, self._driver = params, road, driver
        seq = np.random.SeedSequence(seed)
        self._rng = np.random.default_rng(seq.spawn(1)[0])
        self._key = jax.random.key(int(seq.generate_state(1)[0]))
        sd = np.asarray(state_sds(driver.num)) * params.perception.world_noise_factor
        # ego(5) then 7 per slot; with one slot the world's 12-vector noise exactly
        self._noise_sd = sd if n_slots == 1 else np.concatenate([sd[:5], np.tile(sd[5:], n_slots)])
        self._first_noise = self._rng.standard_normal(self._noise_sd.size) * self._noise_sd
        obs = self._observation(ego5, others7, self._first_noise)
        self._state = driver.init(obs, _fold_in()(self._key, _INIT_KEY))
        self._k = 0
        self._last = None
        self._retarget = False
        self._retarget_slots: set[int] = set()

    @staticmethod
    def _slot_norms(road: RoadDescription, n_slots: int) -> tuple:
        """The norms handed to the driver: one vehicle's norms, or one tuple per slot."""
        if road.others_norms is None or n_slots == 1 and len(road.others_norms) == 1:
            return tuple(road.other_norms if road.others_norms is None else road.others_norms[0])
        if len(road.others_norms) > n_slots:
            raise InputError("road.others_norms", f"{len(road.others_norms)} norm sets for {n_slots} other-vehicle slot(s)")
        per_slot = tuple(road.others_norms) + (tuple(road.other_norms),) * (n_slots - len(road.others_norms))
        return per_slot if n_slots > 1 else per_slot[0]

    @property
    def slots(self) -> int:
        """K, the number of other-vehicle slots of the driver (after ``reset``)."""
        return 0 if self._driver is None else self._driver.n_others

    def attend(self, other: VehicleState | None = None, road: RoadDescription | None = None, *, slot: int | None = None) -> None:
        """Tell the driver that from the next ``act`` on it attends to a *different* other
        vehicle: its belief is rebuilt from its first look at that vehicle (its plan, evidence
        and desired speed are kept). Without this, a jump in the other vehicle's state reads
        as an impossible motion of the same vehicle. ``other`` is only checked (the next
        ``act`` brings the state). ``road``: a new road description (e.g. the new vehicle's
        norms); the parameters stay those of ``reset`` (a road with other driver overrides is
        refused), and a road not seen before compiles the driver's step anew. ``slot``: with
        K > 1 slots, the slot whose vehicle changed (required there); only that slot's belief
        is rebuilt."""
        from aidm.agent.driver import Driver

        if self._state is None:
            raise RuntimeError("HumanDriver.attend() before reset()")
        n_slots = self._driver.n_others
        if n_slots > 1 or slot not in (None, 0):
            if isinstance(slot, bool) or not isinstance(slot, numbers.Integral) or not 0 <= slot < n_slots:
                raise InputError("slot", f"must be a slot index 0..{n_slots - 1} with {n_slots} other-vehicle slots, got {slot!r}")
        if other is not None:
            self._checked_state(self._other_field(slot or 0), other)
        if road is not None:
            if not isinstance(road, RoadDescription):
                raise InputError("road", f"expected an aidm.RoadDescription, got {type(road).__name__}")
            if self._resolve(road.driver_overrides) != self._params:
                raise InputError("road.driver_overrides", "a new road in attend() must not change the driver's parameters; reset() instead")
            d = self._driver
            norms = self._slot_norms(road, n_slots)
            if d.road != road.road or d.norms != norms:
                self._driver = Driver(self._params, road.road, norms, self.dt, n_others=n_slots)
            self._road = road
        if n_slots == 1:
            self._retarget = True
        else:
            self._retarget_slots.add(int(slot))

    def act(self, ego: VehicleState, other: "VehicleState | Sequence[VehicleState | None]", hidden: "VehicleState | None" = None) -> Action:
        """The driver's action for the next ``dt`` from the true states now.

        Args:
          ego: its own vehicle's state at t = k dt.
          other: the state of the one other vehicle it attends to (with its ``accel`` and
            ``steer_rate`` over the last step where known, else 0), or the list of the other
            vehicles, one per slot as at ``reset`` (``None`` or a shorter list: empty slots).
            A vehicle in a slot that was empty has its belief built from this first look; a
            different vehicle in an occupied slot needs ``attend(slot=...)``.
          hidden: with ``road.hidden``, the true state of the road user that may be hidden (None:
            nobody there); the driver observes it only while it is in sight of its eye.

        Returns:
          ``Action(accel [m/s^2], steer_rate [rad/s])``; apply it over [t, t + dt].
        """
        import jax.numpy as jnp

        if self._state is None:
            raise RuntimeError("HumanDriver.act() before reset(road, ego, other)")
        driver, state = self._driver, self._state
        n_slots = driver.n_others
        others, _ = self._others_list(other, n_slots)
        ego5, others7 = self._checked(ego, others)
        k = self._k
        noise = self._first_noise if k == 0 else self._rng.standard_normal(self._noise_sd.size) * self._noise_sd
        obs = self._observation(ego5, others7, noise)
        if n_slots == 1:
            if others7[0] is None:
                raise InputError("other", "a one-slot driver needs its other vehicle at every step")
            if self._retarget:
                particles = driver._initial(driver.num, jnp.asarray(obs, dtype=jnp.float64), _fold_in()(self._key, _ATTEND_KEY + k))
                state = state._replace(particles=particles, t=jnp.zeros_like(state.t))
                self._retarget = False
        elif self._retarget_slots:
            # a new vehicle in an occupied slot: the driver treats it as entering an empty slot
            # (a belief from this first look)
            gone = np.isin(np.arange(n_slots), sorted(self._retarget_slots))
            state = state._replace(active=jnp.asarray(np.asarray(state.active) & ~gone))
            self._retarget_slots.clear()
        obs_hidden = self._hidden_observation(ego5, hidden) if getattr(driver, "hidden", None) is not None else None
        t0 = time.perf_counter()
        if obs_hidden is None:
            action, self._state, info = driver.step(state, obs, _fold_in()(self._key, k))
        else:
            action, self._state, info = driver.step(state, obs, _fold_in()(self._key, k), hidden_observation=obs_hidden)
        wall = time.perf_counter() - t0
        out = Action(float(action[0]), float(action[1]))
        if not (math.isfinite(out.accel) and math.isfinite(out.steer_rate)):
            raise RuntimeError(f"the driver returned a non-finite action {out} at step {k}")
        comps = driver.components
        self._last = Explanation(
            step=k, t=k * self.dt, action=out, observation=obs, surprise=float(info.surprise), evidence=float(info.evidence),
            threshold=float(self._params.accumulator.threshold), replanned=bool(info.replanned), belief_mean=info.belief_mean, belief_sd=info.belief_sd, particles=info.particles,
            predicted_other_xy=info.predicted_ov_xy, plan=info.policy, planned_ego=info.planned_ego,
            components={c: float(v) for c, v in zip(comps, info.components_executed)},
            components_reference={c: float(v) for c, v in zip(comps, info.components_reference)},
            wall_s=wall, info=info,
        )
        self._k = k + 1
        return out

    def _hidden_observation(self, ego5: np.ndarray, hidden: "VehicleState | None") -> np.ndarray:
        """(7,) what the driver sees of the possibly hidden road user: its state plus the
        world's observation noise while it is in sight of the driver's eye, else NaN (nothing:
        an occluded or absent road user's observation carries no information about it)."""
        from aidm.world.visibility import eye_point, visible

        noise = self._rng.standard_normal(7) * self._noise_sd[5:12]  # drawn every step: the stream does not depend on sight
        if hidden is None:
            return np.full(7, np.nan)
        self._checked_state("hidden", hidden)
        o7 = hidden.other_array()
        prior = self._road.hidden
        ex, ey = eye_point(ego5[0], ego5[1], ego5[2], prior.eye_forward, prior.eye_left)
        boxes = np.array([o.as_array() for o in self._road.occluders]).reshape(-1, 4)
        return o7 + noise if bool(visible(ex, ey, o7[0], o7[1], boxes)) else np.full(7, np.nan)

    def copy(self) -> "HumanDriver":
        """An independent driver in the same state (its random generator copied; the compiled
        code, parameters and road shared), e.g. for a simulator that copies its world to
        plan ahead."""
        import copy as _copy

        new = _copy.copy(self)
        if hasattr(self, "_rng"):
            new._rng = _copy.deepcopy(self._rng)
        return new

    def explain(self) -> Explanation:
        """What the driver believed and why it acted on its last ``act`` (``Explanation``)."""
        if self._last is None:
            raise RuntimeError("HumanDriver.explain() before the first act()")
        return self._last

    # --- input checks ------------------------------------------------------------------

    def _checked_state(self, name: str, state: Any) -> None:
        if not isinstance(state, VehicleState):
            raise InputError(name, f"expected an aidm.VehicleState, got {type(state).__name__}")
        vp = self._params.vehicle
        if state.speed > vp.v_max:
            raise InputError(f"{name}.speed", f"{state.speed:g} m/s is above the vehicle's limit vehicle.v_max = {vp.v_max:g} m/s")

    def _checked(self, ego: Any, others: list) -> tuple[np.ndarray, list]:
        """(5,) ego and one (7,) array (or None: an empty slot) per other-vehicle slot."""
        self._checked_state("ego", ego)
        out = []
        for i, o in enumerate(others):
            if o is not None:
                self._checked_state(self._other_field(i), o)
            out.append(None if o is None else o.other_array())
        return ego.ego_array(), out

    def _other_field(self, i: int) -> str:
        return "other" if self._single else f"other[{i}]"

    def _others_list(self, other: Any, slots: int | None) -> tuple[list, int]:
        """The other vehicles as a list of length K (padded with None) and K."""
        from aidm.agent.layout import MAX_OTHERS

        self._single = isinstance(other, VehicleState)
        if self._single:
            others = [other]
        elif isinstance(other, Sequence) and not isinstance(other, (str, bytes)):
            others = list(other)
        else:
            raise InputError("other", f"expected an aidm.VehicleState or a list of them, got {type(other).__name__}")
        if not others:
            raise InputError("other", "needs at least one other vehicle (got an empty list)")
        n = len(others) if slots is None else slots
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 1 <= n <= MAX_OTHERS:
            what = "slots" if slots is not None else "other"
            raise InputError(what, f"the number of other-vehicle slots must be 1..{MAX_OTHERS}, got {n!r}")
        if len(others) > n:
            raise InputError("other", f"{len(others)} other vehicles for a driver with {n} slot(s)")
        return others + [None] * (int(n) - len(others)), int(n)

    def _observation(self, ego5: np.ndarray, others7: list, noise: np.ndarray) -> np.ndarray:
        """The noisy observation: (12,) with one slot, else (K, 12) (module doc); an empty slot's
        other-vehicle part is NaN (``aidm.agent.driver.Driver``: the slot costs nothing)."""
        if len(others7) == 1:
            return np.concatenate([ego5, others7[0]]) + noise
        ego_obs = ego5 + noise[:5]
        rows = []
        for i, o7 in enumerate(others7):
            ov = np.full(7, np.nan) if o7 is None else o7 + noise[5 + 7 * i:12 + 7 * i]
            rows.append(np.concatenate([ego_obs, ov]))
        return np.stack(rows)
