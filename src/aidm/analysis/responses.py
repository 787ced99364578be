"""Response times and flags shared by the lateral-incursion and intersection measurements.

Definitions (Paper, Methods: Metrics; docs/model.md §7.5; aidm/data/human/README.md; docs/scenarios.md):

- **Brake time**: the first time the ego's executed longitudinal acceleration falls below
  -1 m/s^2. ``trace.action[k, 0]`` is the acceleration executed over [t_k, t_k + dt]; it is
  taken as the sample at t_k and the crossing is found by linear interpolation between the
  last sample at or above the threshold and the first one below it.
- **Steer time**: the first time the absolute road-wheel steering angle |delta| of the ego
  (``trace.ego[k, 3]``, the state at t_k) exceeds 0.0077 rad (5 deg at the steering wheel
  under Johnson et al.'s ~11.3:1 ratio), interpolated the same way.
- **Response time** = that time minus the scenario's onset (``trace.meta["onset_time"]`` unless
  given). The whole run is searched, so a response before the onset gives a negative RT (the
  human intersection data have such responses). A run that never crosses has no RT (None).
- If the very first sample is already past the threshold the crossing time is t_0.
- **Collision**: the two 4.2 x 1.72 m boxes overlap at some step (``trace.collided``).
- **Road departure**: the ego body crosses a road edge at some step (``trace.departed``).
"""

from __future__ import annotations

import numpy as np

from aidm.sim.trace import Trace

BRAKE_THRESHOLD = -1.0
"""m/s^2: braking starts when the executed a_long falls below this."""
STEER_THRESHOLD = 0.0077
"""rad: steering starts when |delta| exceeds this (road wheel)."""


def crossing_time(t: np.ndarray, values: np.ndarray, threshold: float, *, below: bool) -> float | None:
    """First time ``values`` falls below (``below=True``) or rises above ``threshold``, by
    linear interpolation between the two samples that bracket the crossing; None if never."""
    t = np.asarray(t, dtype=float)
    v = np.asarray(values, dtype=float)
    past = v < threshold if below else v > threshold
    hits = np.flatnonzero(past)
    if hits.size == 0:
        return None
    k = int(hits[0])
    if k == 0:
        return float(t[0])
    v0, v1 = v[k - 1], v[k]
    frac = (v0 - threshold) / (v0 - v1) if v0 != v1 else 1.0
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def onset_of(trace: Trace, onset: float | None = None) -> float:
    """The onset time [s]: ``onset`` if given, else the trace's ``meta["onset_time"]``."""
    if onset is not None:
        return float(onset)
    if "onset_time" not in trace.meta:
        raise ValueError("the trace has no meta['onset_time']; pass onset=")
    return float(trace.meta["onset_time"])


def brake_time(trace: Trace, threshold: float = BRAKE_THRESHOLD) -> float | None:
    """Time [s] the executed a_long first falls below ``threshold`` (interpolated)."""
    return crossing_time(trace.t, trace.action[:, 0], threshold, below=True)


def steer_time(trace: Trace, threshold: float = STEER_THRESHOLD) -> float | None:
    """Time [s] |delta_ego| first exceeds ``threshold`` (interpolated)."""
    return crossing_time(trace.t, np.abs(trace.ego[:, 3]), threshold, below=False)


def _minus(t: float | None, onset: float) -> float | None:
    return None if t is None else round(t - onset, 9)


def brake_response_time(trace: Trace, onset: float | None = None, threshold: float = BRAKE_THRESHOLD) -> float | None:
    """Brake RT [s] = brake time - onset (None without braking)."""
    return _minus(brake_time(trace, threshold), onset_of(trace, onset))


def steer_response_time(trace: Trace, onset: float | None = None, threshold: float = STEER_THRESHOLD) -> float | None:
    """Steer RT [s] = steer time - onset (None without steering)."""
    return _minus(steer_time(trace, threshold), onset_of(trace, onset))


def first_time(trace: Trace, mask: np.ndarray) -> float | None:
    hits = np.flatnonzero(np.asarray(mask, dtype=bool))
    return float(trace.t[hits[0]]) if hits.size else None


def collision_time(trace: Trace) -> float | None:
    """t_k of the first step with overlapping boxes [s]."""
    return first_time(trace, trace.collided)


def collided(trace: Trace) -> bool:
    return bool(np.any(trace.collided))


def departure_time(trace: Trace) -> float | None:
    """t_k of the first step with the ego body across a road edge [s]."""
    return first_time(trace, trace.departed)


def departed(trace: Trace) -> bool:
    """Road-departure flag: the ego body crossed a road edge at some step."""
    return bool(np.any(trace.departed))
