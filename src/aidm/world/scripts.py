"""Scripted behaviour of the other vehicle (non-reactive; it never responds to the ego).

A script is data with a ``kind`` (a pydantic discriminated union). ``controls(script, t, dt,
memory, other=, ego=, vehicle=)`` returns the commanded acceleration and steering rate applied
over the step [t, t + dt] and the script's new memory, which the world carries between steps
(``WorldState.commanded``; it starts at 0.0). The states are needed by the triggered scripts:
``other`` is the OV's true state (x, y, theta, delta, v, ...), ``ego`` the ego's.

Library (documented in docs/scenarios.md):

- ``braking``: the released code's front-to-rear lead (jerk ramp, then hold to standstill);
- ``constant``: keep speed and steering angle;
- ``steering_profile``: a table of steering rates (and accelerations) applied from given
  times after a trigger (zero-order hold; the last row holds);
- ``incursion``: the opposite-direction lateral incursion of the paper (two steering pulses,
  then a straight line), built by a rule from the lateral target (docs/scenarios.md, "Lateral incursion");
- ``turn``: a turn through a junction (entry ramp, constant-radius arc, exit ramp, with the
  radius solved so the OV ends on the exit lane's centre line), with an acceleration profile;
- ``replay``: a recorded control sequence or trajectory from a CSV file with named columns.

Triggers (when a script starts): ``time`` (at a given time), ``ttc`` (when the time to
collision between the two vehicles falls to a value), ``tta`` (when the ego's time to
arrive at a point on its road falls to a value). The trigger is evaluated at the start of
each step on the true states; the first step it holds is the first step of the manoeuvre.
The OV state at the trigger fixes the manoeuvre (it is solved once, then played open-loop on
the OV's own state), so the OV never reacts to the ego after its trigger.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import Field, model_validator

from aidm._model import StrictModel, param
from aidm.world.geometry import HALF_LANE_WIDTH, VEHICLE_LENGTH

TOL = 1e-6
"""Tolerance of the trigger comparisons (values computed from rounded initial positions)."""


# ------------------------------------------------------------------------------------------
# Triggers
# ------------------------------------------------------------------------------------------


class TimeTrigger(StrictModel):
    """Fire at the first step starting at or after ``t``."""

    kind: Literal["time"] = "time"
    t: float = param(0.0, "s", "scenario", "time of the first step of the manoeuvre", ge=0)


class TTCTrigger(StrictModel):
    """Fire when the time to collision falls to ``ttc``: (centre gap along the ego's heading -
    contact_distance) / closing speed along it (``time_to_collision``)."""

    kind: Literal["ttc"] = "ttc"
    ttc: float = param(5.15, "s", "SI/Code (ttc_trigger)", "time to collision at which the manoeuvre starts", gt=0)
    contact_distance: float = param(VEHICLE_LENGTH, "m", "Code (x_OV,0 = 4.2 + ...)", "centre distance counted as contact", ge=0)


class TTATrigger(StrictModel):
    """Fire when the ego's time to arrive at x = ``x`` on its road, (x - x_ego) / v_ego,
    falls to ``tta`` (an ego already past x fires it)."""

    kind: Literal["tta"] = "tta"
    x: float = param(..., "m", "scenario", "reference point on the ego's road")
    tta: float = param(..., "s", "scenario", "time to arrival at which the manoeuvre starts", gt=0)


Trigger = Annotated[Union[TimeTrigger, TTCTrigger, TTATrigger], Field(discriminator="kind")]


def time_to_collision(ego: np.ndarray, other: np.ndarray, contact_distance: float = VEHICLE_LENGTH) -> float:
    """Longitudinal time to collision along the ego's heading [s]: (centre gap along the ego
    heading - contact_distance) / closing speed along it; inf when not closing. (The
    released code's definition: 5.150 s exactly at t = 0.4 s in the lateral incursion, where
    the vehicles are 3.65 m apart laterally.)"""
    ux, uy = math.cos(ego[2]), math.sin(ego[2])
    gap = (other[0] - ego[0]) * ux + (other[1] - ego[1]) * uy
    closing = ego[4] - other[4] * (math.cos(other[2]) * ux + math.sin(other[2]) * uy)
    if gap < 0:
        return math.inf
    return (gap - contact_distance) / closing if closing > 0 else math.inf


def time_to_arrival(ego: np.ndarray, x_ref: float) -> float:
    """(x_ref - x_ego) / v_ego [s]; 0 when past x_ref, inf when standing before it."""
    gap = x_ref - float(ego[0])
    if gap <= 0:
        return 0.0
    return gap / float(ego[4]) if ego[4] > 0 else math.inf


def fired(trigger, t: float, ego: np.ndarray | None, other: np.ndarray | None) -> bool:
    if isinstance(trigger, TimeTrigger):
        return t >= trigger.t - TOL
    if ego is None or other is None:
        raise TypeError(f"a {trigger.kind!r} trigger needs the ego and OV states (controls(..., other=, ego=))")
    if isinstance(trigger, TTCTrigger):
        return time_to_collision(ego, other, trigger.contact_distance) <= trigger.ttc + TOL
    return time_to_arrival(ego, trigger.x) <= trigger.tta + TOL


# ------------------------------------------------------------------------------------------
# Scripts
# ------------------------------------------------------------------------------------------


class BrakingScript(StrictModel):
    """Drive straight, then ramp the deceleration with a constant jerk and hold it to standstill.

    Released-code rear-end lead (docs/model.md §0.5): the jerk phase starts at 0.6 s, so
    the step 0.6 -> 0.8 s applies -2 m/s^2, then -4, then -6 m/s^2 until the lead stops.
    """

    kind: Literal["braking"] = "braking"
    t_start: float = param(0.6, "s", "Code (simulation_rear_end.py:209)", "start of the jerk phase", ge=0)
    jerk: float = param(-10.0, "m/s^3", "Code via FITWMAMS audit", "deceleration ramp", lt=0)
    a_target: float = param(-6.0, "m/s^2", "Code (a_tar_brake)", "held deceleration", lt=0)


class ConstantScript(StrictModel):
    """Keep the initial speed and steering angle (no control)."""

    kind: Literal["constant"] = "constant"


class SteeringProfileScript(StrictModel):
    """Tabulated controls: from ``t[i]`` (seconds after the trigger) until ``t[i+1]`` apply
    ``omega[i]`` and ``a[i]``; before ``t[0]`` nothing, after the last row its values hold.

    ``speed = "keep_progress"`` ignores ``a`` and instead keeps the speed component along the
    OV's heading at the trigger constant (the paper's incursion OV does this: its Fig. 4
    Source Data keep the x-velocity at 17.88 m/s throughout).
    """

    kind: Literal["steering_profile"] = "steering_profile"
    trigger: Trigger = Field(default_factory=TimeTrigger)
    t: tuple[float, ...] = param(..., "s", "scenario", "row start times after the trigger, increasing", min_length=1)
    omega: tuple[float, ...] = param(..., "rad/s", "scenario", "steering rate of each row")
    a: tuple[float, ...] = param((), "m/s^2", "scenario", "acceleration of each row (empty: 0)")
    speed: Literal["table", "keep_progress"] = param("table", "-", "scenario", "where the acceleration comes from")

    @model_validator(mode="after")
    def _check(self) -> "SteeringProfileScript":
        if self.t[0] < 0:
            raise ValueError(f"t: the profile starts at t = {self.t[0]:g} s, before t = 0 (times count from the trigger, >= 0)")
        if any(b <= a for a, b in zip(self.t, self.t[1:])):
            raise ValueError("t: row times must increase strictly")
        if len(self.omega) != len(self.t):
            raise ValueError(f"omega: needs one value per row of t ({len(self.t)}), got {len(self.omega)}")
        if self.a and len(self.a) != len(self.t):
            raise ValueError(f"a: needs one value per row of t ({len(self.t)}) or none, got {len(self.a)}")
        return self


INCURSION_PULSE1 = (0.0, 0.5376, 0.9422, 1.0, 0.8963, 0.4546, 0.2018, 0.1314, 0.1054, 0.0225, 0.0)
"""Shape of the first steering pulse: steering angle / its peak at 0.2 s knots over 2.0 s. Mean
of the area-normalised first pulses of the two published runs (steep Exp_0-case=30, medium
Exp_1-case=24 of the paper's Fig. 4 Source Data), rescaled to peak 1."""
INCURSION_PULSE2 = (0.0, 0.1533, 0.4449, 0.7054, 1.0, 0.7893, 0.0)
"""Shape of the second steering pulse (0.2 s knots over 1.2 s), built the same way."""


class IncursionScript(StrictModel):
    """Opposite-direction lateral incursion (the paper's path rule; docs/scenarios.md).

    From the trigger the OV steers in two pulses of fixed shape (steering angle = amplitude x
    shape), then drives straight at constant heading with no return; throughout it keeps the
    speed component along its initial heading. The two amplitudes are solved at the trigger so
    that (1) the OV centre crosses the lane line ``lane_line_y`` ``cross_delay`` seconds after
    the trigger and (2) at the nominal contact time (trigger + the TTC at the trigger +
    ``target_delay``) its centre is at ``ego_lane_y + rel_target * half_lane_width``.
    """

    kind: Literal["incursion"] = "incursion"
    rel_target: float = param(..., "half-lane widths", "OSF rel_target", "OV centre offset from the ego-lane centre at nominal contact (-0.8 steep, 0 medium, +0.9 shallow)")
    trigger: Trigger = Field(default_factory=TTCTrigger)
    ego_lane_y: float = param(0.0, "m", "scenario", "centre line of the ego lane")
    half_lane_width: float = param(HALF_LANE_WIDTH, "m", "Paper (w/2)", "unit of rel_target", gt=0)
    lane_line_y: float = param(HALF_LANE_WIDTH, "m", "scenario", "lane line between the OV's lane and the ego's")
    cross_delay: float = param(3.18, "s", "Source Data (3.17 steep, 3.19 medium)", "time after the trigger at which the OV centre crosses the lane line", gt=0)
    target_delay: float = param(0.01, "s", "Source Data (target met at 5.56 s, contact 5.55 s)", "offset of the target time from the nominal contact", ge=0)
    pulse1_duration: float = param(2.0, "s", "Source Data (0.4-2.4 s)", "duration of the first steering pulse", gt=0)
    pulse2_duration: float = param(1.2, "s", "Source Data (2.4-3.6 s)", "duration of the second steering pulse", gt=0)
    pulse1_shape: tuple[float, ...] = param(INCURSION_PULSE1, "-", "Source Data (mean of steep and medium)", "steering-angle shape of pulse 1, evenly spaced knots", min_length=2)
    pulse2_shape: tuple[float, ...] = param(INCURSION_PULSE2, "-", "Source Data (mean of steep and medium)", "steering-angle shape of pulse 2, evenly spaced knots", min_length=2)

    @model_validator(mode="after")
    def _check(self) -> "IncursionScript":
        for name in ("pulse1_shape", "pulse2_shape"):
            shape = getattr(self, name)
            if shape[0] != 0 or shape[-1] != 0:
                raise ValueError(f"{name}: must start and end at 0 (the steering angle is continuous)")
            if max(abs(v) for v in shape) == 0:
                raise ValueError(f"{name}: is all zeros")
        return self


class TurnScript(StrictModel):
    """Turn through a junction: entry ramp, constant-radius arc, exit ramp (steering angle
    piecewise linear in the distance driven since the trigger), then straight.

    The arc's radius and length are solved at the trigger so that the OV ends heading along
    ``exit_heading`` with its centre on the exit lane's centre line (lateral coordinate
    ``exit_lateral`` along the left normal of the exit heading; for exit heading 0 this is y).
    Speed: from the trigger it approaches ``v_target`` at ``accel`` (0 keeps the speed); before
    the trigger the OV keeps its speed (waits if at rest).
    """

    kind: Literal["turn"] = "turn"
    trigger: Trigger = Field(default_factory=TimeTrigger)
    direction: Literal["right", "left"] = param("right", "-", "scenario", "turn direction")
    exit_heading: float = param(0.0, "rad", "scenario", "heading after the turn")
    exit_lateral: float = param(0.0, "m", "scenario", "exit lane centre line: lateral coordinate along the exit heading's left normal")
    entry_length: float = param(3.5, "m", "fitted to Source Data (RS)", "distance over which the steering angle ramps up", gt=0)
    exit_length: float = param(4.2, "m", "fitted to Source Data (RS)", "distance over which it ramps back to 0", gt=0)
    accel: float = param(1.4715, "m/s^2", "Source Data (0.15 g)", "acceleration toward v_target (0: keep the speed)", ge=0)
    v_target: float = param(6.802, "m/s", "OSF / Source Data", "speed the OV accelerates to", gt=0)


class ReplayScript(StrictModel):
    """Replay a recording from a CSV file with named columns (header row; ``#`` comments).

    ``mode = "controls"``: columns ``t, a, omega``; ``convention`` says whether a row's controls
    act over [t, t + dt] (``forward``, the ego convention) or produced the state at t
    (``backward``, the Source Data target convention). ``mode = "states"``: columns
    ``t, x, y, theta, v`` and optionally ``delta``; each step the OV is steered so that its
    speed and heading (steering angle, if given) at t + dt equal the recording's (linear
    interpolation in time); positions then follow to within the integration error. Headings
    are ``theta_offset + theta``. Outside the recorded times the controls are 0.
    """

    kind: Literal["replay"] = "replay"
    file: str = param(..., "-", "scenario", "CSV file (relative paths: to the scenario file, else the working directory)")
    mode: Literal["controls", "states"] = param("controls", "-", "scenario", "what the file records")
    convention: Literal["forward", "backward"] = param("forward", "-", "Source Data (recording conventions)", "timing of recorded controls")
    theta_offset: float = param(0.0, "rad", "Source Data (recording conventions)", "added to recorded headings (the Source Data store them relative)")

    @model_validator(mode="after")
    def _load(self) -> "ReplayScript":
        need = ("t", "a", "omega") if self.mode == "controls" else ("t", "x", "y", "theta", "v")
        data = read_csv_columns(self.file)
        missing = [c for c in need if c not in data]
        if missing:
            raise ValueError(f"file {self.file!r}: missing column(s) {', '.join(missing)} (has {', '.join(data) or 'none'})")
        t = data["t"]
        if len(t) < 2:
            raise ValueError(f"file {self.file!r}: needs at least two rows")
        if t[0] < 0:
            raise ValueError(f"file {self.file!r}: the recording starts at t = {t[0]:g} s, before t = 0")
        if np.any(np.diff(t) <= 0):
            raise ValueError(f"file {self.file!r}: column t must increase strictly")
        return self


def read_csv_columns(path: str | os.PathLike) -> dict[str, np.ndarray]:
    p = Path(path)
    try:
        stat = p.stat()
    except OSError as e:
        raise ValueError(f"file {str(path)!r}: cannot be read ({e.strerror or e})") from None
    return dict(_read_csv(str(p.resolve()), stat.st_mtime_ns))


@lru_cache(maxsize=32)
def _read_csv(path: str, _mtime: int) -> tuple[tuple[str, np.ndarray], ...]:
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(line for line in fh if line.strip() and not line.lstrip().startswith("#"))]
    if not rows:
        raise ValueError(f"file {path!r}: is empty")
    head = [h.strip() for h in rows[0]]
    cols: dict[str, list[float]] = {h: [] for h in head}
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(head):
            raise ValueError(f"file {path!r}: row {i} has {len(r)} fields, the header {len(head)}")
        for h, v in zip(head, r):
            try:
                cols[h].append(float(v))
            except ValueError:
                raise ValueError(f"file {path!r}: row {i}, column {h!r}: {v!r} is not a number") from None
    return tuple((h, np.asarray(v, dtype=float)) for h, v in cols.items())


Script = Annotated[
    Union[BrakingScript, ConstantScript, SteeringProfileScript, IncursionScript, TurnScript, ReplayScript],
    Field(discriminator="kind"),
]


# ------------------------------------------------------------------------------------------
# Runtime
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Active:
    """Memory of a triggered script after its trigger: the trigger time, the OV state then and
    the solved manoeuvre parameters (``params``); ``s`` is the distance driven (turn)."""

    t0: float
    state0: tuple[float, ...]
    params: tuple[float, ...] = ()
    s: float = 0.0
    info: dict = field(default_factory=dict, compare=False)


def _vehicle(vehicle):
    if vehicle is None:
        from aidm.world.vehicle import VehicleParams

        vehicle = VehicleParams()
    return vehicle


def bicycle_np(state, a: float, w: float, dt: float, vp) -> np.ndarray:
    """NumPy copy of ``aidm.world.vehicle.bicycle_step`` for one state (the scripts' own
    prediction; tested to agree with the world's JAX step)."""
    x, y, th, de, v = (float(s) for s in state[:5])
    a = min(max(a, -vp.a_max), vp.a_max)
    w = min(max(w, -vp.w_max), vp.w_max)
    a_eff = max(a, -v / dt)
    v1 = min(max(v + a_eff * dt, 0.0), vp.v_max)
    de1 = min(max(de + w * dt, -vp.delta_max), vp.delta_max)
    ratio = vp.lr / (vp.lf + vp.lr)
    u0, u1 = ratio * math.tan(de), ratio * math.tan(de1)
    r0, r1 = 1.0 / math.sqrt(1.0 + u0 * u0), 1.0 / math.sqrt(1.0 + u1 * u1)
    sb0, cb0, sb1, cb1 = u0 * r0, r0, u1 * r1, r1
    th1 = th + 0.5 * dt * (v * sb0 + v1 * sb1) / vp.lr
    c0, s0, c1, s1 = math.cos(th), math.sin(th), math.cos(th1), math.sin(th1)
    x1 = x + 0.5 * dt * (v * (c0 * cb0 - s0 * sb0) + v1 * (c1 * cb1 - s1 * sb1))
    y1 = y + 0.5 * dt * (v * (s0 * cb0 + c0 * sb0) + v1 * (s1 * cb1 + c1 * sb1))
    return np.array([x1, y1, th1, de1, v1])


def progress_accel(state, w: float, theta0: float, u0: float, dt: float, vp) -> float:
    """Acceleration that keeps the speed component along heading ``theta0`` at ``u0`` after
    this step (steering rate ``w``): v' cos(theta' - theta0) = u0."""
    a = 0.0
    for _ in range(3):
        nxt = bicycle_np(state, a, w, dt, vp)
        c = math.cos(nxt[2] - theta0)
        a = (u0 / max(c, 1e-3) - float(state[4])) / dt
    return a


def _knots(shape: tuple[float, ...], duration: float, tau: float) -> float:
    if tau <= 0.0 or tau >= duration:
        return 0.0
    pos = tau / duration * (len(shape) - 1)
    return float(np.interp(pos, np.arange(len(shape)), shape))


def _incursion_delta(script: IncursionScript, a1: float, a2: float, tau: float) -> float:
    d1 = script.pulse1_duration
    return a1 * _knots(script.pulse1_shape, d1, tau) + a2 * _knots(script.pulse2_shape, script.pulse2_duration, tau - d1)


def _incursion_controls(script: IncursionScript, mem: Active, t: float, ov, dt: float, vp) -> tuple[float, float]:
    a1, a2, theta0, u0 = mem.params[:4]
    w = (_incursion_delta(script, a1, a2, t + dt - mem.t0) - float(ov[3])) / dt
    return progress_accel(ov, w, theta0, u0, dt, vp), w


def _solve_incursion(script: IncursionScript, t0: float, ov, ego, dt: float, vp) -> Active:
    ov = np.asarray(ov[:5], dtype=float)
    theta0, u0 = float(ov[2]), float(ov[4])
    ttc = time_to_collision(np.asarray(ego), ov, getattr(script.trigger, "contact_distance", VEHICLE_LENGTH)) if ego is not None else math.inf
    if not math.isfinite(ttc):
        ttc = script.trigger.ttc if isinstance(script.trigger, TTCTrigger) else 5.15
    t_cross = script.cross_delay
    t_target = ttc + script.target_delay
    y_target = script.ego_lane_y + script.rel_target * script.half_lane_width
    n = int(math.ceil(max(t_cross, t_target) / dt - 1e-9)) + 1

    def path(a1, a2):
        mem = Active(t0, tuple(ov), (a1, a2, theta0, u0))
        s, ys = ov.copy(), [ov[1]]
        for k in range(n):
            a, w = _incursion_controls(script, mem, t0 + k * dt, s, dt, vp)
            s = bicycle_np(s, a, w, dt, vp)
            ys.append(s[1])
        return np.asarray(ys)

    taus = np.arange(n + 1) * dt

    def resid(p):
        ys = path(*p)
        return np.array([np.interp(t_cross, taus, ys) - script.lane_line_y, np.interp(t_target, taus, ys) - y_target])

    p = np.zeros(2)
    for _ in range(8):
        f = resid(p)
        if np.max(np.abs(f)) < 1e-9:
            break
        jac = np.empty((2, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = 1e-6
            jac[:, j] = (resid(p + e) - f) / 1e-6
        p = p - np.linalg.solve(jac, f)
    f = resid(p)
    if np.max(np.abs(f)) > 1e-6:
        raise RuntimeError(f"incursion script: cannot meet the lateral targets from the trigger state (residual {f})")
    return Active(t0, tuple(ov), (float(p[0]), float(p[1]), theta0, u0), info={"ttc": ttc, "t_cross": t0 + t_cross, "t_target": t0 + t_target, "y_target": y_target})


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _turn_speed(script: TurnScript, v: float, dt: float) -> float:
    return min(max((script.v_target - v) / dt, -script.accel), script.accel)


def _turn_delta(script: TurnScript, radius: float, hold: float, s: float, wheelbase: float) -> float:
    peak = math.atan(wheelbase / radius) * (-1.0 if script.direction == "right" else 1.0)
    s_in, s_out = script.entry_length, script.exit_length
    if s <= 0:
        return 0.0
    if s < s_in:
        return peak * s / s_in
    if s < s_in + hold:
        return peak
    if s < s_in + hold + s_out:
        return peak * (1.0 - (s - s_in - hold) / s_out)
    return 0.0


def _turn_step(script: TurnScript, mem: Active, ov, dt: float, vp) -> tuple[float, float, float]:
    radius, hold = mem.params[:2]
    a = _turn_speed(script, float(ov[4]), dt)
    v1 = max(float(ov[4]) + a * dt, 0.0)
    s1 = mem.s + 0.5 * dt * (float(ov[4]) + v1)
    w = (_turn_delta(script, radius, hold, s1, vp.lf + vp.lr) - float(ov[3])) / dt
    return a, w, s1


def _solve_turn(script: TurnScript, t0: float, ov, dt: float, vp) -> Active:
    from scipy.optimize import fsolve

    ov = np.asarray(ov[:5], dtype=float)
    sign = -1.0 if script.direction == "right" else 1.0
    turn = ((ov[2] - script.exit_heading) if sign < 0 else (script.exit_heading - ov[2])) % (2 * math.pi)
    if turn < 1e-6:
        raise ValueError("turn script: the OV already heads along exit_heading at the trigger")
    hx, hy = math.cos(script.exit_heading), math.sin(script.exit_heading)
    end = script.entry_length + script.exit_length

    def final(p):
        radius, hold = float(p[0]), float(p[1])
        mem = Active(t0, tuple(ov), (radius, hold))
        s = ov.copy()
        for _ in range(100000):
            a, w, s1 = _turn_step(script, mem, s, dt, vp)
            s = bicycle_np(s, a, w, dt, vp)
            mem = Active(t0, mem.state0, mem.params, s1)
            if s1 >= end + max(hold, 0.0) and abs(s[3]) < 1e-12:
                break
            if s[4] <= 0 and script.accel == 0:
                raise ValueError("turn script: the OV is at rest and accel = 0; it can never turn")
        lateral = -hy * s[0] + hx * s[1]
        return np.array([_wrap(s[2] - script.exit_heading), lateral - script.exit_lateral])

    # first guess: a circular arc through the turn angle covers the lateral distance to the
    # exit line, R (1 - cos(turn)); the arc length is R turn less half the two ramps
    lat0 = -hy * ov[0] + hx * ov[1]
    r0 = max(abs(script.exit_lateral - lat0) / max(1.0 - math.cos(turn), 0.05), 2.0)
    hold0 = max(r0 * turn - 0.5 * end, 0.5)
    sol, _, ok, msg = fsolve(final, [r0, hold0], full_output=True, xtol=1e-12)
    res = final(sol)
    if ok != 1 or np.max(np.abs(res)) > 1e-6 or sol[0] <= 0 or sol[1] < 0:
        raise ValueError(f"turn script: cannot reach the exit lane from the trigger state ({msg.strip()}; residual {res})")
    return Active(t0, tuple(ov), (float(sol[0]), float(sol[1])), 0.0, info={"radius": float(sol[0]), "arc_length": float(sol[1])})


def _interp(data: dict[str, np.ndarray], col: str, t: float) -> float | None:
    ts = data["t"]
    if t < ts[0] - TOL or t > ts[-1] + TOL:
        return None
    return float(np.interp(t, ts, data[col]))


def _replay_controls(script: ReplayScript, t: float, ov, dt: float, vp) -> tuple[float, float]:
    data = read_csv_columns(script.file)  # cached on (path, modification time)
    if script.mode == "controls":
        tq = t if script.convention == "forward" else t + dt
        a, w = _interp(data, "a", tq), _interp(data, "omega", tq)
        return (0.0, 0.0) if a is None or w is None else (a, w)
    v1 = _interp(data, "v", t + dt)
    if v1 is None:
        return 0.0, 0.0
    v = float(ov[4])
    a = (v1 - v) / dt
    if "delta" in data:
        return a, (_interp(data, "delta", t + dt) - float(ov[3])) / dt
    th1 = script.theta_offset + _interp(data, "theta", t + dt)
    # invert the trapezoid heading update th1 = th + dt (v sin b0 + v1 sin b1) / (2 lr)
    ratio = vp.lr / (vp.lf + vp.lr)
    u0 = ratio * math.tan(float(ov[3]))
    sb0 = u0 / math.sqrt(1 + u0 * u0)
    if v1 <= 1e-6:
        return a, -float(ov[3]) / dt
    sb1 = (2 * vp.lr * _wrap(th1 - float(ov[2])) / dt - v * sb0) / v1
    sb1 = min(max(sb1, -0.99), 0.99)
    de1 = math.atan(sb1 / math.sqrt(1 - sb1 * sb1) / ratio)
    return a, (de1 - float(ov[3])) / dt


def controls(script: Script, t: float, dt: float, commanded: Any, other=None, ego=None, vehicle=None) -> tuple[float, float, Any]:
    """Commanded (a [m/s^2], omega [rad/s], new memory) for the step starting at time ``t`` [s].

    ``commanded`` is the script's memory (0.0 at the start): the last commanded acceleration
    for ``braking``, an ``Active`` record once a triggered script has fired. ``other`` and
    ``ego`` are the true states (needed by triggers and by the OV-state feedback of the
    triggered scripts); ``vehicle`` the ``VehicleParams`` (default: the paper's).
    """
    if isinstance(script, BrakingScript):
        if t >= script.t_start - 1e-9:
            a = max(commanded + script.jerk * dt, script.a_target)
            return a, 0.0, a
        return 0.0, 0.0, commanded
    if isinstance(script, ConstantScript):
        return 0.0, 0.0, commanded
    if isinstance(script, ReplayScript):
        if other is None:
            raise TypeError("the replay script needs the OV state (controls(..., other=))")
        a, w = _replay_controls(script, t, other, dt, _vehicle(vehicle))
        return a, w, commanded
    if other is None:
        raise TypeError(f"the {script.kind!r} script needs the OV state (controls(..., other=, ego=))")
    vp = _vehicle(vehicle)
    mem = commanded if isinstance(commanded, Active) else None
    if mem is None:
        if not fired(script.trigger, t, ego, other):
            return 0.0, 0.0, commanded
        if isinstance(script, IncursionScript):
            mem = _solve_incursion(script, t, other, ego, dt, vp)
        elif isinstance(script, TurnScript):
            mem = _solve_turn(script, t, other, dt, vp)
        else:
            st = np.asarray(other[:5], dtype=float)
            mem = Active(t, tuple(st), (float(st[2]), float(st[4])))
    if isinstance(script, IncursionScript):
        a, w = _incursion_controls(script, mem, t, other, dt, vp)
        return a, w, mem
    if isinstance(script, TurnScript):
        a, w, s1 = _turn_step(script, mem, other, dt, vp)
        return a, w, Active(mem.t0, mem.state0, mem.params, s1, mem.info)
    # steering profile
    tau = t - mem.t0
    i = int(np.searchsorted(np.asarray(script.t), tau + 1e-9, side="right")) - 1
    if i < 0:
        return 0.0, 0.0, mem
    w = float(script.omega[i])
    if script.speed == "keep_progress":
        a = progress_accel(other, w, mem.params[0], mem.params[1], dt, vp)
    else:
        a = float(script.a[i]) if script.a else 0.0
    return a, w, mem
