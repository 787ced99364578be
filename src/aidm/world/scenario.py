"""Scenario description as data: road, initial states, the other vehicle's script and norms.

The driver receives from a scenario only the road (for its lateral preferences) and the
other vehicle's norms (for its predictions); never the script or the true state.
``driver_overrides`` holds parameter overrides that the released code applies in this
scenario only (e.g. the front-to-rear OV steering noise 0.0045 rad/s, docs/model.md §9.2); the
``published`` preset applies them, the ``documented`` preset does not.

Norm geometry may be written by name (a string naming one of ``road.regions`` or
``road.stop_lines``; ``"carriageway"`` is the road strip): the scenario resolves the names
when it is validated (see ``aidm.world.norms``), so ``other_norms`` always holds
self-contained norms. The paper's scenarios are built in ``aidm.world.scenarios_lib`` (the
front-to-rear builder too) and shipped as TOML files (``aidm.world.loader``); docs/scenarios.md describes all of it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field, field_validator, model_validator

from aidm._model import StrictModel, param
from aidm.world.norms import LaneNorm, Norm
from aidm.world.road import StraightRoad
from aidm.world.scripts import BrakingScript, Script
from aidm.world.visibility import HiddenPrior, Occluder


class VehicleInit(StrictModel):
    """Initial state of a vehicle (centre position, heading, steering angle, speed)."""

    x: float = param(0.0, "m", "scenario", "centre x")
    y: float = param(0.0, "m", "scenario", "centre y")
    theta: float = param(0.0, "rad", "scenario", "heading (0 = +x)")
    delta: float = param(0.0, "rad", "scenario", "steering angle")
    v: float = param(0.0, "m/s", "scenario", "speed", ge=0)


class OtherVehicle(StrictModel):
    """One other road user of a scenario with several (``Scenario.others``): its initial state,
    its scripted behaviour and the norms the driver expects it to follow. Every field is
    required (an empty ``norms`` list: the driver expects nothing of it)."""

    start: VehicleInit = Field(description="initial state (centre x, y [m], theta, delta [rad], v [m/s])")
    script: Script = Field(description="its scripted behaviour (aidm.world.scripts)")
    norms: tuple[Norm, ...] = Field(description="norms the driver expects it to follow (aidm.world.norms)")


MAX_OTHERS = 8
"""Most other vehicles a scenario may hold (``aidm.agent.layout.MAX_OTHERS``: the driver's
slots, each with its own belief filter and prediction tournament per step)."""

_START_LENGTH, _START_WIDTH = 4.2, 1.72
"""m: the vehicle box (``VehicleParams`` defaults) of the start-overlap check."""

MAX_STEPS = 3000
"""Upper bound of ``Scenario.n_steps``: 3 000 steps of 0.2 s are 10 minutes of driving, 50x the
paper's 12-s runs and an hour or more of compute; a larger number is a typo, not a study."""


class HiddenUser(StrictModel):
    """A road user that may be hidden behind the occluders (issue 25, ``aidm.agent.hidden``):
    the driver's expectation of it (``prior``) and, in the world, which entry of
    ``Scenario.others`` it is (``index``; None: nobody is there, e.g. the ``absent`` variant)."""

    prior: HiddenPrior = Field(description="what the driver expects of it (aidm.world.visibility.HiddenPrior)")
    index: int | None = Field(None, description="the entry of others that is the hidden road user (None: nobody there)")


class Scenario(StrictModel):
    """A complete conflict: everything the world needs and what the driver may know."""

    name: str = param("scenario", "-", "scenario", "identifier used in run keys and file names")
    description: str = param("", "-", "scenario", "one-paragraph description (free text)")
    dt: float = param(0.2, "s", "Paper Table 1", "time step", gt=0)
    n_steps: int = param(60, "-", "OSF deposit (60 steps = 12 s)", "number of simulated steps", ge=1)
    road: StraightRoad = Field(default_factory=StraightRoad)
    ego: VehicleInit = Field(default_factory=VehicleInit)
    other: VehicleInit = Field(default_factory=VehicleInit)
    other_script: Script = Field(default_factory=BrakingScript)
    other_norms: tuple[Norm, ...] = (LaneNorm(),)
    onset_time: float = param(0.8, "s", "OSF analysis (first a_OV < -0.1)", "conflict onset used by the measurements", ge=0)
    driver_overrides: dict[str, Any] = Field(default_factory=dict)
    condition: dict[str, float] = Field(default_factory=dict)
    others: tuple[OtherVehicle, ...] | None = Field(
        None, description="several other vehicles (each: start, script, norms), instead of other / other_script / other_norms")
    occluders: tuple[Occluder, ...] = Field((), description="static sight-blocking rectangles (aidm.world.visibility); none: full visibility")
    hidden: HiddenUser | None = Field(None, description="a road user that may be hidden behind the occluders (issue 25)")

    @model_validator(mode="after")
    def _check_occluders(self) -> "Scenario":
        """Occluders inside the road's extent and clear of the ego's start; a hidden road user
        needs an occluder and the ``others`` form, and its index must name an entry."""
        from aidm.world.collision import bodies_overlap

        road = self.road
        ego = np.array([self.ego.x, self.ego.y, self.ego.theta])
        for i, o in enumerate(self.occluders):
            corners = np.array([[o.x_min, o.y_min], [o.x_max, o.y_min], [o.x_max, o.y_max], [o.x_min, o.y_max]])
            if not bool(np.all(road.on_paved(corners[:, 0], corners[:, 1]))):
                raise ValueError(f"occluders[{i}]: ({o.x_min:g}..{o.x_max:g}, {o.y_min:g}..{o.y_max:g}) m lies outside the road's "
                                 f"extent (road strip y in [{road.edge_right_y:g}, {road.edge_left_y:g}] m and its paved regions)")
            centre = np.array([(o.x_min + o.x_max) / 2, (o.y_min + o.y_max) / 2, 0.0])
            if bodies_overlap(ego, (_START_LENGTH, _START_WIDTH), centre, (o.x_max - o.x_min, o.y_max - o.y_min)):
                raise ValueError(f"occluders[{i}]: overlaps the ego's start at ({self.ego.x:g}, {self.ego.y:g}) m")
        if self.hidden is not None:
            if not self.occluders:
                raise ValueError("hidden: needs at least one occluder (nothing can be hidden without one)")
            if self.hidden.index is not None and (self.others is None or not 0 < self.hidden.index < len(self.others)):
                have = 0 if self.others is None else len(self.others)
                raise ValueError(f"hidden.index: {self.hidden.index} names no entry 1..{have - 1} of others "
                                 "(entry 0 is the driver's visible slot)")
        return self

    @property
    def other_vehicles(self) -> tuple[OtherVehicle, ...]:
        """Every other vehicle, in either form (the single form as one entry)."""
        if self.others is not None:
            return self.others
        return (OtherVehicle(start=self.other, script=self.other_script, norms=self.other_norms),)

    @property
    def n_others(self) -> int:
        return len(self.other_vehicles)

    @model_validator(mode="after")
    def _check_others(self) -> "Scenario":
        if self.others is None:
            return self
        single = sorted({"other", "other_script", "other_norms"} & self.model_fields_set)
        if single:
            raise ValueError(f"others: give either {', '.join(single)} (one other vehicle) or others (a list), not both")
        if not self.others:
            raise ValueError("others: needs at least one other vehicle (got an empty list)")
        if len(self.others) > MAX_OTHERS:
            raise ValueError(f"others: at most {MAX_OTHERS} other vehicles, got {len(self.others)}")
        from aidm.world.collision import boxes_overlap

        starts = [("ego", self.ego)] + [(f"others[{i}]", o.start) for i, o in enumerate(self.others)]
        arr = [np.array([v.x, v.y, v.theta]) for _, v in starts]
        for j in range(1, len(starts)):
            for i in range(j):
                if boxes_overlap(arr[i], arr[j], _START_LENGTH, _START_WIDTH):
                    raise ValueError(f"{starts[j][0]}.start: overlaps {starts[i][0]} at the start "
                                     f"(({arr[j][0]:g}, {arr[j][1]:g}) m against ({arr[i][0]:g}, {arr[i][1]:g}) m)")
        return self

    @field_validator("n_steps")
    @classmethod
    def _bounded_steps(cls, v: int) -> int:
        if v > MAX_STEPS:
            raise ValueError(f"at most {MAX_STEPS} steps ({MAX_STEPS * 0.2:.0f} s of driving at 0.2 s, 50x the paper's 12-s runs); "
                             f"got {v}")
        return v

    @model_validator(mode="before")
    @classmethod
    def _resolve_norm_names(cls, data: Any) -> Any:
        """Replace names in the norms by the road's regions / stop lines (see module doc)."""
        if not isinstance(data, dict):
            return data
        others = data.get("others")
        norms = data.get("other_norms")
        has_norms = isinstance(norms, (list, tuple)) and norms  # anything else: the field validation reports it
        if not has_norms and not (isinstance(others, (list, tuple)) and others):
            return data
        road = data.get("road", None)
        try:
            road = road if isinstance(road, StraightRoad) else StraightRoad.model_validate(road if road is not None else {})
        except Exception:
            return data  # the road's own errors are reported by the field validation
        out = dict(data)
        if has_norms:
            out["other_norms"] = _resolve_norms(road, norms, "other_norms")
        if isinstance(others, (list, tuple)):
            entries = []
            for i, o in enumerate(others):
                if isinstance(o, dict) and isinstance(o.get("norms"), (list, tuple)):
                    o = {**o, "norms": _resolve_norms(road, o["norms"], f"others[{i}].norms")}
                entries.append(o)
            out["others"] = tuple(entries)
        return out


def _resolve_norms(road: StraightRoad, norms_in: Any, field: str) -> tuple:
    """The norms ``norms_in`` with region / stop-line names resolved against ``road``."""
    norms = list(norms_in)
    for i, norm in enumerate(norms):
        if not isinstance(norm, dict):
            continue
        norm = dict(norm)
        kind = norm.get("kind")
        where = f"{field}[{i}]"
        for key in ("normal", "marginal", "protected", "regions"):
            if key in norm and isinstance(norm[key], (list, tuple)):
                norm[key] = tuple(_region(road, r, f"{where}.{key}[{j}]") for j, r in enumerate(norm[key]))
        if kind == "stop_line":
            if isinstance(norm.get("line"), str):
                name = norm["line"]
                try:
                    norm["line"] = road.stop_line(name)
                except KeyError:
                    have = ", ".join(repr(s.name) for s in road.stop_lines) or "none"
                    raise ValueError(f"{where}.line: no stop line named {name!r} on the road (stop lines: {have})") from None
            if not norm.get("protected"):
                norm["protected"] = (road.strip(),)
        if kind == "paved" and not norm.get("regions"):
            norm["regions"] = road.paved_area()
        norms[i] = norm
    return tuple(norms)


def _region(road: StraightRoad, ref: Any, where: str) -> Any:
    if not isinstance(ref, str):
        return ref
    try:
        return road.region(ref)
    except KeyError:
        have = ", ".join(repr(r.name) for r in road.regions) or "none"
        raise ValueError(f"{where}: no region named {ref!r} on the road (regions: {have}, and 'carriageway')") from None

