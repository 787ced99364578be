"""Kinematic bicycle model shared by the world and the driver's generative model.

State layout (last axis, 5): ``x [m], y [m], theta [rad], delta [rad], v [m/s]`` with the
reference point at the vehicle centre (mid-wheelbase, lf = lr). Control (last axis, 2):
``a [m/s^2]`` longitudinal acceleration, ``omega [rad/s]`` steering rate. All functions are
pure ``jax.numpy`` and broadcast over leading axes.

Discretisation (no source gives the authors'; our choice, docs/model.md §0.3 and docs/model_choices.md):
controls are clipped inside the dynamics (|a| <= a_max, |omega| <= w_max, |delta| <= delta_max),
no reversing (a_eff = max(a, -v/dt)), speed and steering angle are linear within a step, and
heading and position use the trapezoid rule. This reproduces the straight-line trapezoid
x(t+dt) = x + dt (v + v')/2 that the paper's Source Data show exactly
(the Fig. 3 front-to-rear traces).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from aidm._model import StrictModel, param
from aidm import fastmath as fm
from aidm.fastmath import REFERENCE_PATHS
from aidm.world.geometry import VEHICLE_LENGTH, VEHICLE_WIDTH


class VehicleParams(StrictModel):
    """Geometry and limits of both vehicles (paper Table 1 and the released code)."""

    length: float = param(VEHICLE_LENGTH, "m", "Paper Table 1", "vehicle length", gt=0)
    width: float = param(VEHICLE_WIDTH, "m", "Paper Table 1", "vehicle width d", gt=0)
    lf: float = param(2.1, "m", "Code (lf)", "centre to front axle", gt=0)
    lr: float = param(2.1, "m", "Code (lr)", "centre to rear axle", gt=0)
    a_max: float = param(8.0, "m/s^2", "Code (a_max)", "acceleration/braking limit", gt=0)
    w_max: float = param(1.22, "rad/s", "Code (w_max)", "steering-rate limit", gt=0)
    delta_max: float = param(math.pi / 4, "rad", "Code (bicycle.py)", "steering-angle limit", gt=0)
    v_max: float = param(60.0, "m/s", "our choice (TrackB value)", "speed limit", gt=0)


def side_slip_from_tan(tan_delta, ratio):
    """sin and cos of the side-slip angle beta = atan(ratio tan delta) from tan delta,
    algebraically (exact): u / sqrt(1 + u^2), 1 / sqrt(1 + u^2) with u = ratio tan delta."""
    u = ratio * tan_delta
    cb = 1.0 / jnp.sqrt(1.0 + u * u)
    return u * cb, cb


def side_slip(de, ratio):
    """sin and cos of the side-slip angle of steering angles ``de`` [rad] (...)."""
    return side_slip_from_tan(fm.tan(de), ratio)


def _trapezoid_pose(x, y, th, v, v1, c0, s0, sb0, cb0, sb1, cb1, dt, lr):
    """Heading and position after one step by the trapezoid rule, from the speeds v, v1, the
    heading's cos/sin (c0, s0) at the start and the side slip at both ends. Returns
    (x1, y1, th1, cos th1, sin th1)."""
    th1 = th + 0.5 * dt * (v * sb0 + v1 * sb1) / lr
    s1, c1 = fm.sincos(th1)
    x1 = x + 0.5 * dt * (v * (c0 * cb0 - s0 * sb0) + v1 * (c1 * cb1 - s1 * sb1))
    y1 = y + 0.5 * dt * (v * (s0 * cb0 + c0 * sb0) + v1 * (s1 * cb1 + c1 * sb1))
    return x1, y1, th1, c1, s1


def _speed_and_angle(v, de, control, dt, a_max, w_max, delta_max, v_max):
    """Speed, applied acceleration and steering angle after one step of ``control`` (..., 2)
    (clipped to the limits, no reversing) from speeds ``v`` and angles ``de`` (broadcastable)."""
    a = jnp.clip(control[..., 0], -a_max, a_max)
    w = jnp.clip(control[..., 1], -w_max, w_max)
    a_eff = jnp.maximum(a, -v / dt)  # never reverse
    v1 = jnp.clip(v + a_eff * dt, 0.0, v_max)
    a_eff = (v1 - v) / dt
    de1 = jnp.clip(de + w * dt, -delta_max, delta_max)
    return v1, a_eff, de1


def bicycle_step(state, control, dt, lf, lr, a_max, w_max, delta_max, v_max):
    """Advance the bicycle one step.

    Args:
      state: (..., 5) ``x, y, theta, delta, v``.
      control: (..., 2) ``a, omega`` (clipped to the limits here).
      dt: step [s]; lf, lr [m]; a_max [m/s^2]; w_max [rad/s]; delta_max [rad]; v_max [m/s].

    Returns:
      (new_state (..., 5), a_eff (...)) where ``a_eff`` is the acceleration actually applied
      after the no-reversing guard (what the world records as the vehicle's acceleration).
    """
    x, y, th, de, v = (state[..., i] for i in range(5))
    v1, a_eff, de1 = _speed_and_angle(v, de, control, dt, a_max, w_max, delta_max, v_max)
    ratio = lr / (lf + lr)
    if REFERENCE_PATHS:  # the plain formulas the algebraic form below replaces (equal to rounding)
        b0, b1 = jnp.arctan(ratio * jnp.tan(de)), jnp.arctan(ratio * jnp.tan(de1))
        th1 = th + 0.5 * dt * (v * jnp.sin(b0) + v1 * jnp.sin(b1)) / lr
        x1 = x + 0.5 * dt * (v * jnp.cos(th + b0) + v1 * jnp.cos(th1 + b1))
        y1 = y + 0.5 * dt * (v * jnp.sin(th + b0) + v1 * jnp.sin(th1 + b1))
        return jnp.stack([x1, y1, th1, de1, v1], axis=-1), a_eff
    # beta = atan(ratio tan delta): use sin/cos of beta algebraically (exact) instead of atan.
    sb0, cb0 = side_slip(de, ratio)
    sb1, cb1 = side_slip(de1, ratio)
    s0, c0 = fm.sincos(th)
    x1, y1, th1, _, _ = _trapezoid_pose(x, y, th, v, v1, c0, s0, sb0, cb0, sb1, cb1, dt, lr)
    return jnp.stack([x1, y1, th1, de1, v1], axis=-1), a_eff


def bicycle_step_candidates(state, control, dt, lf, lr, a_max, w_max, delta_max, v_max):
    """:func:`bicycle_step` of several candidate controls from each of a set of states.

    Args:
      state: (..., 5) start states; control: (..., K, 2) K candidate controls per state.

    Returns:
      (new_states (..., K, 5), a_eff (..., K)), equal to ``bicycle_step`` of the broadcast
      states (the same operations; the start's heading cos/sin and side slip, which do not
      depend on the control, are computed once per state instead of once per candidate:
      measured 2026-12-15, the tournament's 30-step prediction ~8 % faster).
    """
    x, y, th, de, v = (state[..., i, None] for i in range(5))
    v1, a_eff, de1 = _speed_and_angle(v, de, control, dt, a_max, w_max, delta_max, v_max)
    ratio = lr / (lf + lr)
    sb0, cb0 = side_slip(de, ratio)
    sb1, cb1 = side_slip(de1, ratio)
    s0, c0 = fm.sincos(th)
    x1, y1, th1, _, _ = _trapezoid_pose(x, y, th, v, v1, c0, s0, sb0, cb0, sb1, cb1, dt, lr)
    shape = de1.shape
    return jnp.stack([jnp.broadcast_to(q, shape) for q in (x1, y1, th1, de1, v1)], axis=-1), a_eff


def roll_held_controls(state, accel, omega, n_steps, dt, lf, lr, a_max, w_max, delta_max, v_max):
    """``n_steps`` bicycle steps with the controls held: ``(accel, omega)``, or with
    ``omega=None`` the acceleration and the steering angle held (omega = 0).

    Equal to ``n_steps`` calls of :func:`bicycle_step` with the same control (to rounding;
    tested to 1e-12 in tests/test_reference_paths.py), but cheaper, which matters because the
    norm tournament's H_n-step projection is most of a driver step: the side-slip terms
    (tan, sqrt) and the heading's cos/sin at the end of one step are carried into the next
    instead of being computed again, with the rate held the steering angle's tan follows from
    the addition formula, and with the angle held the side slip is computed once.

    Args:
      state: (..., 5) ``x, y, theta, delta, v``; accel, omega: (...) [m/s^2], [rad/s] or None;
      n_steps: int >= 0.

    Returns:
      (..., 5) the state after ``n_steps`` steps.
    """
    ratio = lr / (lf + lr)
    x, y, th, de, v = (state[..., i] for i in range(5))
    a = jnp.clip(accel, -a_max, a_max)

    def speed(v):
        return jnp.clip(v + jnp.maximum(a, -v / dt) * dt, 0.0, v_max)

    s, c = fm.sincos(th)
    if omega is None:
        de = jnp.clip(de, -delta_max, delta_max)
        sb, cb = side_slip(de, ratio)

        def body(_, carry):
            x, y, th, v, c0, s0 = carry
            v1 = speed(v)
            x1, y1, th1, c1, s1 = _trapezoid_pose(x, y, th, v, v1, c0, s0, sb, cb, sb, cb, dt, lr)
            return x1, y1, th1, v1, c1, s1

        x, y, th, v, _, _ = jax.lax.fori_loop(0, n_steps, body, (x, y, th, v, c, s))
        return jnp.stack([x, y, th, de, v], axis=-1)
    w = jnp.clip(omega, -w_max, w_max)
    # tan of the steering angle by the addition formula tan(d + w dt) = (t + T) / (1 - t T) with
    # T = tan(w dt) fixed by the held rate: one division per step instead of a tan (equal to
    # rounding, tested); at the steering limit the angle is clipped and its tan is tan(delta_max).
    step_tan = fm.tan(w * dt)
    tan_max = fm.tan(jnp.asarray(delta_max, dtype=de.dtype))

    def body(_, carry):
        x, y, th, de, v, c0, s0, t0, sb0, cb0 = carry
        raw = de + w * dt
        de1 = jnp.clip(raw, -delta_max, delta_max)
        t1 = jnp.where(raw > delta_max, tan_max, jnp.where(raw < -delta_max, -tan_max, (t0 + step_tan) / (1.0 - t0 * step_tan)))
        sb1, cb1 = side_slip_from_tan(t1, ratio)
        v1 = speed(v)
        x1, y1, th1, c1, s1 = _trapezoid_pose(x, y, th, v, v1, c0, s0, sb0, cb0, sb1, cb1, dt, lr)
        return x1, y1, th1, de1, v1, c1, s1, t1, sb1, cb1

    t = fm.tan(de)
    x, y, th, de, v, *_ = jax.lax.fori_loop(0, n_steps, body, (x, y, th, de, v, c, s, t, *side_slip_from_tan(t, ratio)))
    return jnp.stack([x, y, th, de, v], axis=-1)


def roll_held_speed_and_angle(state, n_steps: int, dt, lf, lr, delta_max):
    """``n_steps`` bicycle steps with the speed and the steering angle held (a = 0, omega = 0),
    in closed form: equal to ``roll_held_controls(state, 0, None, n_steps, ...)`` to rounding
    (tested to 1e-10 m in tests/test_reference_paths.py), without the loop.

    With v and beta constant the heading grows by d = dt v sin(beta) / l_r per step and the
    trapezoid position update sums cosines (sines) of an arithmetic progression of angles
    phi + m d, phi = theta + beta:  sum_{m=0..n} cos(phi + m d) = S cos(phi + n d / 2) with
    S = sin((n + 1) d / 2) / sin(d / 2) (n + 1 when d = 0), so
    x_n = x + dt v / 2 (2 S cos(phi + n d / 2) - cos phi - cos(phi + n d)), likewise y with sin.
    This is the norm tournament's H_n-step projection under the default reading
    (held steering angle, held speed), most of a driver step when stepped.

    Args:
      state: (..., 5) ``x, y, theta, delta, v`` (v >= 0; delta clipped to +-delta_max here).
      n_steps: int >= 0.

    Returns:
      (..., 5) the state after ``n_steps`` steps.
    """
    x, y, th, de, v = (state[..., i] for i in range(5))
    de = jnp.clip(de, -delta_max, delta_max)
    sb, cb = side_slip(de, lr / (lf + lr))
    d = dt * v * sb / lr
    n = float(n_steps)
    # fastmath's sin (Cephes, vectorised; jnp.sin is not for float64 on XLA-CPU)
    half = fm.sin(0.5 * d)
    small = jnp.abs(half) < 1e-300
    S = jnp.where(small, n + 1.0, fm.sin(0.5 * (n + 1.0) * d) / jnp.where(small, 1.0, half))
    phi_s, phi_c = fm.sincos(th)
    # cos/sin of phi = theta + beta by the angle-sum identities (beta's sin/cos are algebraic)
    cphi, sphi = phi_c * cb - phi_s * sb, phi_s * cb + phi_c * sb
    sm, cm = fm.sincos(th + 0.5 * n * d)
    sn, cn = fm.sincos(th + n * d)
    cmid, smid = cm * cb - sm * sb, sm * cb + cm * sb
    cend, send = cn * cb - sn * sb, sn * cb + cn * sb
    k = 0.5 * dt * v
    x1 = x + k * (2.0 * S * cmid - cphi - cend)
    y1 = y + k * (2.0 * S * smid - sphi - send)
    return jnp.stack([x1, y1, th + n * d, de, v], axis=-1)


def lateral_acceleration(state, lf, lr):
    """Kinematic lateral acceleration v * dtheta/dt = v^2 sin(beta) / lr [m/s^2], shape (...)."""
    u = lr / (lf + lr) * fm.tan(state[..., 3])
    return state[..., 4] ** 2 * (u / jnp.sqrt(1.0 + u * u)) / lr
