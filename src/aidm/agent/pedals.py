"""One foot on two pedals: the projection applied to every sampled acceleration sequence (docs/model.md §5.5–5.6).

Rules (published values from the paper's Source Data, the ego acceleration traces of Figs. 3a, 3b,
5a and 5b; docs/model.md §5.5):
- accelerations above ``a_neutral`` are "gas", below are "brake"; cruising at 0 counts as gas;
- a change that would cross ``a_neutral`` first goes to exactly ``a_neutral`` and stays there
  ``hold_steps`` steps (0.2 s each) before it may continue to the other side;
- jerk caps per step: brake release <= ``brake_release_step``, gas increase <=
  ``gas_increase_step``, leaving a_neutral upward <= ``neutral_up_step``; brake application and
  gas release are capped by ``brake_apply_step`` / ``gas_release_step`` (infinite by default).
With ``enabled`` False the projection only clips to +-a_max.

``project(num, enabled, hold_steps, a (..., H), a_prev (...), at_neutral (...))`` runs left to
right from the currently applied acceleration ``a_prev`` and the number of consecutive steps it
has already been held at a_neutral; returns the projected (..., H) and the final carry.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

_TOL = 1e-9


def pedal_step(num, hold_steps: int, a_prev, count, a_des):
    """One step of the projection; all arguments broadcast. Returns (a, new_count)."""
    p = num.planner.pedals
    a0 = p.a_neutral
    a_des = jnp.clip(a_des, -num.vehicle.a_max, num.vehicle.a_max)
    prev_neutral = jnp.abs(a_prev - a0) < _TOL
    prev_gas = (a_prev > a0) & ~prev_neutral
    prev_brake = (a_prev < a0) & ~prev_neutral
    des_gas = a_des > a0 + _TOL
    des_brake = a_des < a0 - _TOL
    held = count >= hold_steps

    up = a_des - a_prev
    cap_up = jnp.where(prev_brake, p.brake_release_step, jnp.where(prev_gas, p.gas_increase_step, p.neutral_up_step))
    cap_down = jnp.where(prev_brake | prev_neutral, p.brake_apply_step, p.gas_release_step)
    limited = a_prev + jnp.clip(up, -cap_down, cap_up)

    # Crossing: from gas to brake or brake to gas, or leaving neutral before the hold is served.
    crossing = (prev_gas & des_brake) | (prev_brake & des_gas)
    leave_early = prev_neutral & ~held & (des_gas | des_brake)
    toward_neutral = jnp.where(prev_brake, jnp.minimum(a0, a_prev + p.brake_release_step), a0)
    toward_neutral = jnp.where(prev_gas, jnp.maximum(a0, a_prev - p.gas_release_step), toward_neutral)
    a = jnp.where(crossing, toward_neutral, jnp.where(leave_early, a0, limited))
    # Landing in the same half as a_prev without crossing never passes a0: keep limited.
    at_neutral = jnp.abs(a - a0) < _TOL
    a = jnp.where(at_neutral, a0, a)
    new_count = jnp.where(at_neutral, count + 1, 0)
    return a, new_count


def project(num, enabled: bool, hold_steps: int, a_seq, a_prev, count):
    """Project (..., H) accelerations; returns (projected (..., H), (a_last, count_last))."""
    if not enabled:
        a = jnp.clip(a_seq, -num.vehicle.a_max, num.vehicle.a_max)
        return a, (a[..., -1], jnp.zeros_like(count))
    a_prev = jnp.broadcast_to(a_prev, a_seq.shape[:-1]).astype(a_seq.dtype)
    count = jnp.broadcast_to(count, a_seq.shape[:-1])

    def body(carry, a_des):
        a_p, c = carry
        a, c = pedal_step(num, hold_steps, a_p, c, a_des)
        return (a, c), a

    (a_last, c_last), out = jax.lax.scan(body, (a_prev, count), jnp.moveaxis(a_seq, -1, 0), unroll=5)
    return jnp.moveaxis(out, 0, -1), (a_last, c_last)
