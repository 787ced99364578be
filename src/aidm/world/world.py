"""The closed world: true states of both vehicles, their dynamics and the true observation.

World state (``WorldState``): ego (5,) ``x, y, theta, delta, v``; other (7,) ``x, y, theta,
delta, v, a, omega`` where ``a, omega`` are the controls that produced the current state
(backward-looking, as the paper's Source Data record them); plus the script's memory.
The observation handed to the driver is the 12-vector ``ego(5), other(7)`` plus Gaussian
noise of the given standard deviations (the released code's Decoder_true: the driver's
assumed noise x 0.001, i.e. practically exact).

A scenario with several other vehicles (``Scenario.others``) moves each by its own script;
``WorldState.others`` (K, 7) holds them all (``other`` is the first). The single form runs
exactly the one-vehicle code.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from aidm.world.collision import boxes_overlap
from aidm.world.scenario import Scenario
from aidm.world.scripts import controls
from aidm.world.vehicle import VehicleParams, bicycle_step

_step = jax.jit(bicycle_step)


@dataclass(frozen=True)
class WorldState:
    t: float
    ego: np.ndarray  # (5,)
    other: np.ndarray  # (7,) the (first) other vehicle
    commanded: Any  # the OV script's memory (aidm.world.scripts.controls)
    others: np.ndarray | None = None  # (K, 7) every other vehicle (Scenario.others; None: the single form)
    commanded_all: tuple | None = None  # K script memories (Scenario.others)

    @property
    def all_others(self) -> np.ndarray:
        """(K, 7) every other vehicle's state, in either form."""
        return self.other[None] if self.others is None else self.others


class World:
    """Generative process of one scenario."""

    def __init__(self, scenario: Scenario, vehicle: VehicleParams | None = None):
        self.scenario = scenario
        self.vehicle = vehicle or VehicleParams()

    def reset(self) -> WorldState:
        e, o = self.scenario.ego, self.scenario.other
        if self.scenario.others is not None:
            others = np.array([[v.start.x, v.start.y, v.start.theta, v.start.delta, v.start.v, 0.0, 0.0]
                               for v in self.scenario.others], dtype=float)
            memory = (0.0,) * len(others)
            return WorldState(t=0.0, ego=np.array([e.x, e.y, e.theta, e.delta, e.v], dtype=float), other=others[0],
                              commanded=memory[0], others=others, commanded_all=memory)
        return WorldState(
            t=0.0,
            ego=np.array([e.x, e.y, e.theta, e.delta, e.v], dtype=float),
            other=np.array([o.x, o.y, o.theta, o.delta, o.v, 0.0, 0.0], dtype=float),
            commanded=0.0,
        )

    def _advance(self, state5: np.ndarray, control: np.ndarray) -> tuple[np.ndarray, float]:
        vp, dt = self.vehicle, self.scenario.dt
        new, a_eff = _step(state5, control, dt, vp.lf, vp.lr, vp.a_max, vp.w_max, vp.delta_max, vp.v_max)
        return np.asarray(new), float(a_eff)

    def script_controls(self, state: WorldState) -> tuple[float, float, Any]:
        """The OV script's commanded (a [m/s^2], omega [rad/s], new memory) for the step
        starting at ``state`` (``aidm.world.scripts.controls``)."""
        return controls(
            self.scenario.other_script, state.t, self.scenario.dt, state.commanded, other=state.other, ego=state.ego, vehicle=self.vehicle
        )

    def step(self, state: WorldState, ego_action: np.ndarray, other_control: np.ndarray | None = None) -> WorldState:
        """Advance both vehicles by one step; ``ego_action`` (2,) = (a, omega).

        ``other_control`` (2,) = (a, omega) drives the OV instead of its script (the script's
        memory is then left as it is); both controls are clipped to the vehicle's limits. With
        several other vehicles it drives the first; the others follow their scripts."""
        dt = self.scenario.dt
        ego, _ = self._advance(state.ego, np.asarray(ego_action, dtype=float))
        if state.others is not None:
            return self._step_many(state, ego, other_control)
        if other_control is None:
            a_cmd, w_cmd, memory = self.script_controls(state)
            control = np.array([a_cmd, w_cmd])
        else:
            control, memory = np.asarray(other_control, dtype=float), state.commanded
        other5, a_eff = self._advance(state.other[:5], control)
        w_eff = (other5[3] - state.other[3]) / dt
        other = np.concatenate([other5, [a_eff, w_eff]])
        return WorldState(t=round(state.t + dt, 10), ego=ego, other=other, commanded=memory)

    def _step_many(self, state: WorldState, ego: np.ndarray, other_control: np.ndarray | None) -> WorldState:
        dt = self.scenario.dt
        new, memories = [], []
        for k, (veh, o, mem) in enumerate(zip(self.scenario.others, state.others, state.commanded_all)):
            if k == 0 and other_control is not None:
                control = np.asarray(other_control, dtype=float)
            else:
                a_cmd, w_cmd, mem = controls(veh.script, state.t, dt, mem, other=o, ego=state.ego, vehicle=self.vehicle)
                control = np.array([a_cmd, w_cmd])
            o5, a_eff = self._advance(o[:5], control)
            new.append(np.concatenate([o5, [a_eff, (o5[3] - o[3]) / dt]]))
            memories.append(mem)
        others = np.stack(new)
        return WorldState(t=round(state.t + dt, 10), ego=ego, other=others[0], commanded=memories[0], others=others,
                          commanded_all=tuple(memories))

    @staticmethod
    def observe(state: WorldState, rng: np.random.Generator, noise_sd: np.ndarray) -> np.ndarray:
        """True 12-vector observation ``ego(5), other(7)`` plus N(0, noise_sd^2)."""
        truth = np.concatenate([state.ego, state.other])
        return truth + rng.standard_normal(12) * noise_sd

    def collided(self, state: WorldState) -> bool:
        vp = self.vehicle
        if getattr(state, "others", None) is not None:
            return bool(self.collided_with(state))
        return boxes_overlap(state.ego, state.other, vp.length, vp.width)

    def collided_with(self, state: WorldState) -> list[int]:
        """Indices of the other vehicles whose boxes overlap the ego's at ``state`` (a hidden
        road user, ``Scenario.hidden``, with its own body size)."""
        vp = self.vehicle
        others = getattr(state, "others", None)
        others = state.other[None] if others is None else others
        hidden = getattr(self.scenario, "hidden", None)
        if hidden is not None and hidden.index is not None:
            from aidm.world.collision import bodies_overlap

            body = (hidden.prior.body_length, hidden.prior.body_width)
            return [k for k, o in enumerate(others)
                    if (bodies_overlap(state.ego, (vp.length, vp.width), o, body) if k == hidden.index
                        else boxes_overlap(state.ego, o, vp.length, vp.width))]
        return [k for k, o in enumerate(others) if boxes_overlap(state.ego, o, vp.length, vp.width)]

    def departed(self, state: WorldState) -> bool:
        return bool(self.scenario.road.departed(state.ego[1], self.vehicle.width))
