"""The closed world: true states of both vehicles, their dynamics and the true observation.

World state (``WorldState``): ego (5,) ``x, y, theta, delta, v``; other (7,) ``x, y, theta,
delta, v, a, omega`` where ``a, omega`` are the controls that produced the current state
(backward-looking, as the paper's Source Data record them); plus the script's memory.
The observation handed to the driver is the 12-vector ``ego(5), other(7)`` plus Gaussian
noise of the given standard deviations (the released code's Decoder_true: the driver's
assumed noise x 0.001, i.e. practically exact).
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
    other: np.ndarray  # (7,)
    commanded: Any  # the OV script's memory (aidm.world.scripts.controls)


class World:
    """Generative process of one scenario."""

    def __init__(self, scenario: Scenario, vehicle: VehicleParams | None = None):
        self.scenario = scenario
        self.vehicle = vehicle or VehicleParams()

    def reset(self) -> WorldState:
        e, o = self.scenario.ego, self.scenario.other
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
        memory is then left as it is); both controls are clipped to the vehicle's limits."""
        dt = self.scenario.dt
        ego, _ = self._advance(state.ego, np.asarray(ego_action, dtype=float))
        if other_control is None:
            a_cmd, w_cmd, memory = self.script_controls(state)
            control = np.array([a_cmd, w_cmd])
        else:
            control, memory = np.asarray(other_control, dtype=float), state.commanded
        other5, a_eff = self._advance(state.other[:5], control)
        w_eff = (other5[3] - state.other[3]) / dt
        other = np.concatenate([other5, [a_eff, w_eff]])
        return WorldState(t=round(state.t + dt, 10), ego=ego, other=other, commanded=memory)

    @staticmethod
    def observe(state: WorldState, rng: np.random.Generator, noise_sd: np.ndarray) -> np.ndarray:
        """True 12-vector observation ``ego(5), other(7)`` plus N(0, noise_sd^2)."""
        truth = np.concatenate([state.ego, state.other])
        return truth + rng.standard_normal(12) * noise_sd

    def collided(self, state: WorldState) -> bool:
        vp = self.vehicle
        return boxes_overlap(state.ego, state.other, vp.length, vp.width)

    def departed(self, state: WorldState) -> bool:
        return bool(self.scenario.road.departed(state.ego[1], self.vehicle.width))
