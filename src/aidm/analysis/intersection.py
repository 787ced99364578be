"""Measurements of one intersection run (docs/model.md §7.5, §7.7; docs/scenarios.md).

- **Onset** (time zero of the RTs): the moment the other vehicle's front bumper crosses its
  stop line (Ziraldo et al.'s definition; data/human/README.md: the human time zero is most
  likely the OV crossing or leaving its stop line). In RS the vehicle waits with its bumper at
  the line, so the onset is the start of its motion (t = 0.4 s); in RNS it is the crossing at
  constant speed, t = 0.7045 s. The scenario stores it as ``onset_time`` (``meta``); the
  helpers below read both events off a trace.
- **Brake / steer RT**: ``aidm.analysis.responses`` (-1 m/s^2, 0.0077 rad, interpolated),
  from the onset; responses before it are negative.
- **Outcome** (mutually exclusive): ``collision`` if the boxes overlap at any step; else
  ``avoided_by_steering`` if the ego's centre crossed the lane line into the escape lane
  (max y_ego > ``ESCAPE_Y``); else ``avoided_by_braking``. The deposit's non-exclusive
  ``braked`` / ``steered`` flags are reported too (a brake / steer RT exists).
- **Road departure**: flag, beside the outcome.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aidm.analysis import responses as R
from aidm.sim.trace import Trace
from aidm.world import geometry

OUTCOMES = ("collision", "avoided_by_steering", "avoided_by_braking")
ESCAPE_Y = geometry.HALF_LANE_WIDTH
"""m: lane line between the ego lane (y = 0) and the escape lane (y = 3.65)."""
VEHICLE_LENGTH = geometry.VEHICLE_LENGTH
"""m: the OV's length (its front bumper is the centre + length / 2; ``aidm.world.geometry``)."""


def motion_start_time(trace: Trace) -> float | None:
    """When an OV that starts at rest begins to move [s]: t_{k-1} for the first step k with
    v_OV > 0 (its recorded acceleration is backward-looking); None if it never moves or is
    moving from the start."""
    moving = np.flatnonzero(trace.other[:, 4] > 1e-9)
    if moving.size == 0 or moving[0] == 0:
        return None
    return float(trace.t[moving[0] - 1])


def stop_line_crossing_time(trace: Trace, line, length: float = VEHICLE_LENGTH) -> float | None:
    """First time [s] the OV's front bumper passes ``line`` (an ``aidm.world.road.StopLine``),
    interpolated linearly between steps; t_0 if it starts past it."""
    o = trace.other
    fx = o[:, 0] + 0.5 * length * np.cos(o[:, 2])
    fy = o[:, 1] + 0.5 * length * np.sin(o[:, 2])
    return R.crossing_time(trace.t, line.beyond(fx, fy), 0.0, below=False)


def outcome(trace: Trace, escape_y: float = ESCAPE_Y) -> str:
    if R.collided(trace):
        return "collision"
    if float(np.max(trace.ego[:, 1])) > escape_y:
        return "avoided_by_steering"
    return "avoided_by_braking"


def summary(trace: Trace, onset: float | None = None) -> dict[str, Any]:
    onset = R.onset_of(trace, onset)
    brake, steer = R.brake_response_time(trace, onset), R.steer_response_time(trace, onset)
    return {
        "onset_time": onset,
        "brake_rt": brake,
        "steer_rt": steer,
        "outcome": outcome(trace),
        "braked": brake is not None,
        "steered": steer is not None,
        "collision_time": R.collision_time(trace),
        "departed": R.departed(trace),
        "departure_time": R.departure_time(trace),
        "min_speed": float(np.min(trace.ego[:, 4])),
        "max_y": float(np.max(trace.ego[:, 1])),
    }
