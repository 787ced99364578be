"""Measurements of one lateral-incursion run (docs/model.md §7.5–7.6; docs/scenarios.md).

- **Onset**: the incursion trigger, read off the trace: the OV's recorded steering rate
  ``other[k, 6]`` is backward-looking (it produced the state at t_k), so the first step k with
  a nonzero value means the manoeuvre started at t_{k-1}. Runs in which the OV never steers
  fall back to ``meta["onset_time"]`` (0.4 s in the paper's set-up).
- **Brake / steer RT**: ``aidm.analysis.responses`` (-1 m/s^2, 0.0077 rad, interpolated),
  from this onset.
- **Outcome** (mutually exclusive): ``collision`` if the boxes overlap at any step; otherwise
  the side on which the ego passed the OV: the sign of y_ego - y_OV at the moment the two
  centres pass each other longitudinally (x_ego - x_OV changes sign; both y interpolated
  linearly to that instant). ``passed_left`` (y_ego > y_OV: toward the opposite lane, via the
  road centre; the deposit's ``ego_pass_via_center``) or ``passed_right`` (toward the
  shoulder; ``ego_pass_via_shoulder``). A run that ends before the vehicles pass uses the
  last step.
- **Road departure**: flag, reported beside the outcome (not a class; the deposit has none).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aidm.analysis import responses as R
from aidm.sim.trace import Trace

OUTCOMES = ("passed_left", "passed_right", "collision")
DEPOSIT_NAMES = {"passed_left": "ego_pass_via_center", "passed_right": "ego_pass_via_shoulder", "collision": "collision"}
"""Column names of the OSF deposit's Analysis_oncoming table."""


def incursion_onset(trace: Trace) -> float:
    """The trigger time [s] (see module doc)."""
    steering = np.flatnonzero(np.abs(trace.other[:, 6]) > 1e-12)
    if steering.size and steering[0] > 0:
        return float(trace.t[steering[0] - 1])
    return R.onset_of(trace)


def passing(trace: Trace) -> tuple[float, float] | None:
    """(time [s], y_ego - y_OV [m]) when the centres pass longitudinally; None if they do not."""
    dx = trace.ego[:, 0] - trace.other[:, 0]
    after = np.flatnonzero(dx >= 0)
    if after.size == 0:
        return None
    k = int(after[0])
    dy = trace.ego[:, 1] - trace.other[:, 1]
    if k == 0:
        return float(trace.t[0]), float(dy[0])
    f = -dx[k - 1] / (dx[k] - dx[k - 1])
    return float(trace.t[k - 1] + f * (trace.t[k] - trace.t[k - 1])), float(dy[k - 1] + f * (dy[k] - dy[k - 1]))


def outcome(trace: Trace) -> str:
    """``collision``, ``passed_left`` or ``passed_right`` (see module doc)."""
    if R.collided(trace):
        return "collision"
    p = passing(trace)
    dy = p[1] if p is not None else float(trace.ego[-1, 1] - trace.other[-1, 1])
    return "passed_left" if dy > 0 else "passed_right"


def summary(trace: Trace) -> dict[str, Any]:
    onset = incursion_onset(trace)
    p = passing(trace)
    return {
        "onset_time": onset,
        "brake_rt": R.brake_response_time(trace, onset),
        "steer_rt": R.steer_response_time(trace, onset),
        "outcome": outcome(trace),
        "collision_time": R.collision_time(trace),
        "departed": R.departed(trace),
        "departure_time": R.departure_time(trace),
        "passing_time": None if p is None else p[0],
        "passing_offset": None if p is None else p[1],
        "min_speed": float(np.min(trace.ego[:, 4])),
        "min_y": float(np.min(trace.ego[:, 1])),
        "max_y": float(np.max(trace.ego[:, 1])),
    }
