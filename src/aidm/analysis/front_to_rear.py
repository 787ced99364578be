"""Measurements of one front-to-rear run (docs/model.md §7.1–7.4).

Small pure functions of a ``Trace``; each states its definition. Most are the deposit-style
proxies of the OSF analysis (docs/model.md §7.1, §7.4); the paper's own measures (§7.2–7.3) are the
piecewise-linear brake response time ``brake_rt_fit``, the fitted deceleration
``decel_slope`` (both from one ``speed_fit``, over the first braking phase only) and
``inverse_ttc_at_brake``. The paper's I_Delta and I_a use the ``brake_only`` and
``brake_steer`` runs only (``FIT_OUTCOMES``; decision D4 of the maintainers, checked on the
deposit's own Fig. 6 points in ``aidm/data/source_data``). Times are in seconds; a
measurement that does not occur in the run is ``None``.

Step conventions: arrays are indexed by step k at t_k = k dt (``aidm.sim.trace``). The lead's
acceleration ``other[k, 5]`` is the acceleration it applied over the step ending at t_k, and
``action[k]`` is what the ego executes over [t_k, t_k + dt]. "At or after onset" means
k >= k_onset; a run without a lead onset has no "after onset" (every such measure is
``None`` and the outcome can only be leave_road, collision, braking_pre or none).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from aidm.agent import layout as L
from aidm.sim.trace import Trace
from aidm.world import geometry

ONSET_ACCEL = -0.1
"""m/s^2: the lead's braking onset is the first step with a_OV below this (the deposit analysis; docs/model.md §7.1)."""
PERCEIVED_ACCEL = -0.5
"""m/s^2: the lead's braking is perceived when the belief mean of a_OV drops below this (the deposit analysis; §7.1)."""
BRAKE_ACCEL = -1.0
"""m/s^2: the ego brakes at an executed a_long at or below this (the deposit analysis; §7.1)."""
LOOMING_THRESHOLD = 0.00215
"""rad/s: detection threshold phi0 on the looming rate (Paper Table 1)."""
VEHICLE_WIDTH = geometry.VEHICLE_WIDTH
"""m: vehicle width d (Paper Table 1; ``aidm.world.geometry``)."""
LANE_LINE_Y = geometry.HALF_LANE_WIDTH
"""m: lane line between the ego lane (y = 0) and the left lane (y = 3.65), w / 2 (docs/scenarios.md)."""
STEER_LATERAL = 0.5
"""m: a braking run "also steered" when max |y_ego| after onset reaches this. Our choice: the
deposit's steering threshold of its brake_steer_post class is not reported (docs/model.md §7.4)."""
VEHICLE_LENGTH = geometry.VEHICLE_LENGTH
"""m: vehicle length of both vehicles (Paper; ``aidm.world.geometry``); bumper-to-bumper gap = centre distance - 4.2 m."""
FIT_RESOLUTION = 0.01
"""s: spacing of the breakpoint grid of ``speed_fit`` before its continuous refinement."""
FALL_DECEL = 0.5
"""m/s^2: the ego's speed is "falling" over a step when it drops faster than this. The first
falling segment of ``speed_fit`` ends at the first sample after which the speed stops falling
so (a standstill, creeping, a brake release, the a0 hold before a new braking phase). Our
choice: half the -1 m/s^2 braking threshold, above the -0.2 m/s^2 pedal hold."""

PEAK_TOLERANCE = 0.05
"""m/s^2: steps whose deceleration is within this of the largest count as its plateau (``ramp_end``)."""

OUTCOMES = ("leave_road", "collision", "braking_pre", "lane_change", "brake_steer", "brake_only", "none")
FIT_OUTCOMES = ("brake_only", "brake_steer")
"""Outcome classes whose runs enter I_Delta and I_a (the paper's Fig. 6 points: the deposit has
files for these and for collisions, and only brake + brake_steer reproduce its I values)."""


def _first(mask: np.ndarray, start: int = 0) -> int | None:
    """First index k >= start where mask is true, else None."""
    hits = np.flatnonzero(np.asarray(mask, dtype=bool)[start:])
    return int(hits[0]) + start if hits.size else None


def lead_onset_step(trace: Trace, threshold: float = ONSET_ACCEL) -> int | None:
    """First step k with the lead's true acceleration other[k, 5] < threshold (-0.1 m/s^2)."""
    return _first(trace.other[:, 5] < threshold)


def lead_onset_time(trace: Trace, threshold: float = ONSET_ACCEL) -> float | None:
    """t at ``lead_onset_step`` [s] (0.8 s in every deposited run)."""
    k = lead_onset_step(trace, threshold)
    return None if k is None else float(trace.t[k])


def _after_onset(trace: Trace, onset: int | None, mask: np.ndarray) -> float | None:
    """Time from onset to the first k >= onset where mask holds [s]."""
    if onset is None:
        return None
    k = _first(mask, onset)
    return None if k is None else round(float(trace.t[k] - trace.t[onset]), 9)


def perception_delay(trace: Trace, threshold: float = PERCEIVED_ACCEL) -> float | None:
    """Time from the lead onset to the first step k >= onset at which the belief mean of the
    lead's acceleration (belief_mean[k, 10], mean over the particles) is below ``threshold``
    (-0.5 m/s^2) [s]; the deposit counts this in steps (= this / dt)."""
    return _after_onset(trace, lead_onset_step(trace), trace.belief_mean[:, L.OV_A] < threshold)


def replan_times(trace: Trace) -> list[float]:
    """Times t_k of every full re-plan (the steps with E >= 1, or every step without
    accumulation) [s]."""
    return [float(t) for t in trace.t[np.asarray(trace.replanned, dtype=bool)]]


def first_replan_after_onset(trace: Trace) -> float | None:
    """Time from the lead onset to the first re-plan at or after it [s] (the deposit's "re-plan
    onset", docs/model.md §7.1: the first step at which the executed plan is a new plan, not the extended one)."""
    return _after_onset(trace, lead_onset_step(trace), trace.replanned)


def brake_onset(trace: Trace, threshold: float = BRAKE_ACCEL) -> float | None:
    """Time from the lead onset to the first executed a_long <= ``threshold`` (-1 m/s^2) at or
    after the onset [s] (docs/model.md §7.1)."""
    return _after_onset(trace, lead_onset_step(trace), trace.action[:, 0] <= threshold)


def min_acceleration_after_onset(trace: Trace) -> float | None:
    """Minimum executed a_long over the steps k >= onset [m/s^2] (Fig. 3e "lowest observed
    deceleration", docs/model.md §7.1)."""
    k = lead_onset_step(trace)
    return None if k is None else float(np.min(trace.action[k:, 0]))


def looming_rate(trace: Trace, width: float = VEHICLE_WIDTH) -> np.ndarray:
    """(T,) true looming rate d (v_ego - v_lead) / (dx^2 + d^2 / 4) [rad/s] with dx the
    centre-to-centre longitudinal distance x_lead - x_ego (docs/model.md §1.1; straight road)."""
    dx = trace.other[:, 0] - trace.ego[:, 0]
    closing = trace.ego[:, 4] - trace.other[:, 4]
    return width * closing / (dx**2 + width**2 / 4)


def detection_prediction(
    trace: Trace, threshold: float = LOOMING_THRESHOLD, width: float = VEHICLE_WIDTH
) -> float | None:
    """Time from the lead onset to the first step k >= onset at which the true closing speed
    v_ego - v_lead exceeds phi0 (dx^2 + d^2 / 4) / d, i.e. the true looming rate exceeds the
    detection threshold phi0 (0.00215 rad/s) [s]. What the threshold mechanism predicts for
    ``perception_delay``."""
    return _after_onset(trace, lead_onset_step(trace), looming_rate(trace, width) > threshold)


@dataclass(frozen=True)
class SpeedFit:
    """Continuous two-segment fit of the ego speed over its first braking phase (docs/model.md §7.2):
    v(t) = level for t <= breakpoint, level + slope (t - breakpoint) after it, least squares
    over the samples of [window_start, window_end]."""

    breakpoint: float  # t_b [s]
    slope: float  # s [m/s^2], the fitted deceleration (negative when braking)
    level: float  # c [m/s]
    window_start: float  # the lead onset [s]
    window_end: float  # end of the braking ramp within the first falling segment [s]
    sse: float  # sum of squared residuals [(m/s)^2]

    @property
    def response_time(self) -> float:
        """Brake RT = breakpoint - lead onset (the window start) [s]."""
        return round(self.breakpoint - self.window_start, 9)


def first_braking_window(t, v, start: int, anchor: int | None = None, fall_decel: float = FALL_DECEL) -> tuple[int, int] | None:
    """Sample range (start, end) of the speed up to the end of its first falling segment:
    the first falling step (v drops faster than ``fall_decel`` m/s^2 over it) at or after
    ``anchor`` (default ``start``; ``speed_fit`` passes the brake onset, so that a noise dip
    before the braking cannot end the window); ``end`` = the last sample before the first
    later sample at which the speed stops falling (that sample itself when the segment would
    otherwise keep fewer than two samples), or the last sample. None when the speed never
    falls.
    ``t``, ``v``: (T,) [s], [m/s]; ``start``, ``anchor``: sample indices."""
    t, v = np.asarray(t, dtype=float), np.asarray(v, dtype=float)
    falling = (v[:-1] - v[1:]) >= fall_decel * np.diff(t)  # (T-1,) step k -> k+1 falls
    k_fall = _first(falling, start if anchor is None else max(anchor, start))
    if k_fall is None:
        return None
    k_stop = _first(~falling, k_fall)
    if k_stop is None:
        return start, len(v) - 1
    # The kink into whatever follows lies inside the step before k_stop (or at it), so the
    # sample k_stop is usually off the falling line (a standstill clamped at 0, a released
    # brake) and would pull the fit; it is left out while the segment keeps two samples.
    return start, (k_stop - 1 if k_stop - 1 > k_fall else k_stop)


def ramp_end(t, v, k_brake: int, k_phase_end: int, min_steps: int = 2) -> int:
    """End sample of the braking ramp: the sample after the step of largest deceleration
    (v_k - v_{k+1}) / dt among the steps k_brake .. k_phase_end - 1 (the earliest step within
    ``PEAK_TOLERANCE`` of the largest, so a constant deceleration ends at its first step), and
    at least ``min_steps`` samples after ``k_brake`` so that the line has two samples to rest
    on; never past the phase end unless the phase is that short, never past the last sample.

    Markkula et al. (2016) describe a brake response as its onset and a ramp of deceleration up
    to its maximum; fitting the "constant, then falling" line up to that maximum keeps the
    line's knee where the speed leaves its constant value. A window over the whole braking
    phase does not: after a hard first step the deceleration fades, the speed curve is convex,
    and the best single line meets the constant level up to 0.5 s before the speed has changed
    at all (measured on our runs, docs/model_choices.md)."""
    t, v = np.asarray(t, dtype=float), np.asarray(v, dtype=float)
    dec = (v[:-1] - v[1:]) / np.diff(t)
    last = max(k_phase_end, k_brake + 1)
    seg = dec[k_brake:last]
    k_peak = k_brake + int(np.argmax(seg >= seg.max() - PEAK_TOLERANCE))  # a plateau's first step, not rounding's pick
    return int(min(max(k_peak + 1, k_brake + min_steps), len(v) - 1))


def two_segment_fit(ts, vs, resolution: float = FIT_RESOLUTION) -> tuple[float, float, float, float]:
    """Least-squares continuous "constant, then linear" fit of ``vs`` (n,) over ``ts`` (n,),
    n >= 3: returns (breakpoint, slope, level, sse).

    For a fixed breakpoint t_b the model c + s max(t - t_b, 0) is linear in (c, s), solved in
    closed form; t_b is searched over a grid of spacing <= ``resolution`` from ts[0] to ts[-2]
    (every grid value leaves at least one sample on the sloped side) and the best grid value
    is refined to the continuous optimum by bounded Brent minimisation
    (``scipy.optimize.minimize_scalar``) over the neighbouring grid cells. A one-dimensional
    problem with a closed-form inner solution needs no global optimiser: pwlf's differential
    evolution finds the same breakpoint (tests/test_statistics.py) at 0.1-3 s per run against
    about a millisecond here, which matters over the paper's 10 000 runs.
    """
    from scipy.optimize import minimize_scalar

    ts, vs = np.asarray(ts, dtype=float), np.asarray(vs, dtype=float)
    n = ts.size

    def solve(tb):
        tb = np.atleast_1d(np.asarray(tb, dtype=float))
        h = np.maximum(ts[None, :] - tb[:, None], 0.0)  # (G, n) sloped-segment regressor
        sh, shh = h.sum(axis=1), (h**2).sum(axis=1)
        sv, shv = vs.sum(), (h * vs).sum(axis=1)
        det = n * shh - sh**2  # > 0 while at least one sample lies after t_b
        c = (shh * sv - sh * shv) / det
        s = (n * shv - sh * sv) / det
        sse = ((c[:, None] + s[:, None] * h - vs[None, :]) ** 2).sum(axis=1)
        return c, s, sse

    n_grid = int(np.ceil((ts[-2] - ts[0]) / resolution - 1e-9)) + 1
    grid = np.linspace(ts[0], ts[-2], max(n_grid, 2))
    _, _, sse = solve(grid)
    i = int(np.argmin(sse))  # the earliest on a tie
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    tb = float(grid[i])
    if hi > lo:
        res = minimize_scalar(lambda x: float(solve(x)[2][0]), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-6})
        if res.success and res.fun < sse[i]:
            tb = float(res.x)
    c, s, e = solve(tb)
    return tb, float(s[0]), float(c[0]), float(e[0])


def speed_fit(trace: Trace, resolution: float = FIT_RESOLUTION, fall_decel: float = FALL_DECEL) -> SpeedFit | None:
    """The paper's piecewise-linear brake-response fit (Paper, Methods: Metrics; docs/model.md §7.2; after Markkula et al.
    2016): the time at which the initial constant speed switches to the first falling
    segment, and that segment's slope (the fitted deceleration).

    Window: from the lead onset sample to the end of the braking ramp (``ramp_end``: the sample
    after the step of largest deceleration) within the first falling speed segment
    (``first_braking_window``), so whatever follows the first braking (a stop and creeping, a
    brake release, a lane change, a second braking phase) does not enter the fit; then
    ``two_segment_fit`` over the window. The slope is the ramp's fitted deceleration. None when there is no lead onset, the ego never
    brakes at or after it (``brake_onset`` is None: steering-only runs are excluded from the RT
    comparison, Paper), the speed never falls, the window has fewer than 3 samples, or the
    best fit has no falling segment (slope >= 0).
    """
    k0 = lead_onset_step(trace)
    if k0 is None:
        return None
    k_brake = _first(np.asarray(trace.action[:, 0]) <= BRAKE_ACCEL, k0)
    if k_brake is None:
        return None
    t = np.asarray(trace.t, dtype=float)
    v = np.asarray(trace.ego[:, 4], dtype=float)
    window = first_braking_window(t, v, k0, k_brake, fall_decel)
    if window is None or window[1] - window[0] < 2:
        return None
    k_start, k_end = window[0], ramp_end(t, v, k_brake, window[1])
    tb, slope, level, sse = two_segment_fit(t[k_start:k_end + 1], v[k_start:k_end + 1], resolution)
    if not slope < 0:
        return None
    return SpeedFit(breakpoint=tb, slope=slope, level=level, window_start=float(t[k_start]), window_end=float(t[k_end]), sse=sse)


def brake_rt_fit(trace: Trace) -> float | None:
    """The paper's brake response time: ``speed_fit`` breakpoint - lead onset [s]."""
    fit = speed_fit(trace)
    return None if fit is None else fit.response_time


def decel_slope(trace: Trace) -> float | None:
    """The fitted deceleration: slope of the falling segment of ``speed_fit`` [m/s^2] (< 0)."""
    fit = speed_fit(trace)
    return None if fit is None else fit.slope


def inverse_ttc(trace: Trace, time: float, ego_speed: float | None = None, length: float = VEHICLE_LENGTH) -> float | None:
    """max(0, v_ego - v_lead) / dx at ``time`` [1/s], dx the bumper-to-bumper distance
    x_lead - x_ego - ``length`` (centre distance less half of each 4.2 m vehicle; docs/model.md §7.3, our
    choice of the open Delta-x definition, as the human line's x uses the gap). States are
    interpolated linearly between the samples bracketing ``time``; ``ego_speed`` replaces the
    interpolated ego speed if given. None when dx <= 0 (the boxes already overlap
    longitudinally)."""
    t = np.asarray(trace.t, dtype=float)
    at = lambda col: float(np.interp(time, t, col))  # noqa: E731
    dx = at(trace.other[:, 0]) - at(trace.ego[:, 0]) - length
    if dx <= 0:
        return None
    v_ego = at(trace.ego[:, 4]) if ego_speed is None else float(ego_speed)
    return max(0.0, v_ego - at(trace.other[:, 4])) / dx


def inverse_ttc_at_brake(trace: Trace, fit: SpeedFit | None = None) -> float | None:
    """``inverse_ttc`` at the brake onset of the paper's definition, the ``speed_fit``
    breakpoint (Fig. 3e) [1/s], with the ego speed there taken from the fit (its level c: the
    speed at which braking starts, not the chord between the two bracketing samples); None
    without a fit. ``fit`` saves refitting."""
    fit = speed_fit(trace) if fit is None else fit
    return None if fit is None else inverse_ttc(trace, fit.breakpoint, ego_speed=fit.level)


def outcome(trace: Trace, steer_lateral: float = STEER_LATERAL, lane_line_y: float = LANE_LINE_Y) -> str:
    """Outcome class of the run (docs/model.md §7.4), one of ``OUTCOMES``, decided in this order:

    1. leave_road (the ego body crossed a road edge: ``departed``, i.e. y < -0.965 m or
       y > 4.615 m on the centre) or collision (``collided``), whichever happens first; a
       tie (both first at the same step) counts as collision;
    2. braking_pre: an executed a_long <= -1 m/s^2 before the lead onset;
    3. lane_change: the ego centre crossed the lane line (y > ``lane_line_y``) at or after
       the onset;
    4. brake_steer: braked (``brake_onset`` exists) and max |y_ego| at or after the onset
       >= ``steer_lateral``;
    5. brake_only: braked;
    6. none.
    """
    k_dep, k_col = _first(trace.departed), _first(trace.collided)
    if k_col is not None and (k_dep is None or k_col <= k_dep):
        return "collision"
    if k_dep is not None:
        return "leave_road"
    onset = lead_onset_step(trace)
    stop = len(trace.t) if onset is None else onset
    if np.any(trace.action[:stop, 0] <= BRAKE_ACCEL):
        return "braking_pre"
    if onset is None:
        return "none"
    y = trace.ego[onset:, 1]
    if np.any(y > lane_line_y):
        return "lane_change"
    if brake_onset(trace) is None:
        return "none"
    return "brake_steer" if np.max(np.abs(y)) >= steer_lateral else "brake_only"


def summary(trace: Trace) -> dict[str, Any]:
    """Every measurement above, JSON-ready (floats, lists, str, bool or None); times after
    onset in seconds."""
    fit = speed_fit(trace)
    return {
        "lead_onset_time": lead_onset_time(trace),
        "perception_delay": perception_delay(trace),
        "detection_prediction": detection_prediction(trace),
        "replan_times": replan_times(trace),
        "first_replan_after_onset": first_replan_after_onset(trace),
        "brake_onset": brake_onset(trace),
        "min_acceleration": min_acceleration_after_onset(trace),
        "outcome": outcome(trace),
        "collided": bool(np.any(trace.collided)),
        "departed": bool(np.any(trace.departed)),
        "max_abs_lateral": float(np.max(np.abs(trace.ego[:, 1]))),
        "min_speed": float(np.min(trace.ego[:, 4])),
        "brake_rt_fit": None if fit is None else fit.response_time,
        "decel_slope": None if fit is None else fit.slope,
        "inverse_ttc_at_brake": None if fit is None else inverse_ttc_at_brake(trace, fit),
    }


def step_timing(trace: Trace) -> dict[str, Any]:
    """Driver wall time per step [s], extension and re-plan steps separately: count, median,
    mean, max, the first call, and the median of the later calls (None where there are no
    such steps). In a fresh process the first call of each kind includes JIT compilation, so
    ``median_after_first_s`` is the steady-state cost; ``aidm bench`` measures it properly."""
    out: dict[str, Any] = {}
    for kind in ("extend", "replan"):
        xs = np.asarray(trace.timing.get(kind, []), dtype=float)
        out[kind] = {
            "count": int(xs.size),
            "median_s": float(np.median(xs)) if xs.size else None,
            "mean_s": float(np.mean(xs)) if xs.size else None,
            "max_s": float(np.max(xs)) if xs.size else None,
            "first_s": float(xs[0]) if xs.size else None,
            "median_after_first_s": float(np.median(xs[1:])) if xs.size > 1 else None,
        }
    return out
