"""Compile the scenario's norm descriptions into the normative probability p_n (docs/model.md §3.4–3.5).

``make_normative_probability(norms)`` returns ``p_n(num, ov) -> (...)`` for OV states
``ov (..., >=5)`` (x, y, theta, delta, v, ...): the product of the norms' levels. Every norm is
pure ``jax.numpy`` over the state arrays; region tests use the regions' own ``contains``
with ``xp = jax.numpy`` (``aidm.world.road``).
"""

from __future__ import annotations

import jax.numpy as jnp

from aidm.fastmath import sincos
from aidm.world.norms import LaneNorm, PavedNorm, RegionNorm, SpeedNorm, StopLineNorm
from aidm.world.road import in_any


def _three_levels(normal, marginal_ok, marginal, violation):
    return jnp.where(normal, 1.0, jnp.where(marginal_ok, marginal, violation))


def _corners(ov, length, width):
    """(..., 4) x and y of the body corners."""
    x, y, th = ov[..., 0], ov[..., 1], ov[..., 2]
    s, c = sincos(th)
    hl, hw = length / 2, width / 2
    lx = jnp.array([hl, -hl, -hl, hl])
    ly = jnp.array([hw, hw, -hw, -hw])
    return x[..., None] + lx * c[..., None] - ly * s[..., None], y[..., None] + lx * s[..., None] + ly * c[..., None]


def make_normative_probability(norms):
    norms = tuple(norms)

    def p_n(num, ov):
        marginal = num.prediction.marginal_level
        violation = marginal * num.prediction.violation_factor
        p = jnp.ones(ov.shape[:-1])
        for norm in norms:
            if isinstance(norm, LaneNorm):
                off = jnp.abs(ov[..., 1] - norm.centre_y)
                level = _three_levels(off < norm.normal_half_width, off < norm.normal_half_width + norm.marginal_width, marginal, violation)
            elif isinstance(norm, SpeedNorm):
                f = 1.0 - norm.coefficient * (ov[..., 4] / norm.v_ref - 1.0) ** 2
                level = jnp.clip(f, norm.floor, 1.0)
            elif isinstance(norm, PavedNorm):
                cx, cy = _corners(ov, norm.length, norm.width)
                corners_on = jnp.all(in_any(norm.regions, cx, cy, jnp), axis=-1)
                centre_on = in_any(norm.regions, ov[..., 0], ov[..., 1], jnp)
                level = _three_levels(corners_on, centre_on, marginal, violation)
            elif isinstance(norm, StopLineNorm):
                s_th, c_th = sincos(ov[..., 2])
                fx = ov[..., 0] + 0.5 * norm.length * c_th
                fy = ov[..., 1] + 0.5 * norm.length * s_th
                behind = norm.line.beyond(fx, fy, jnp) <= 0.0
                outside = ~in_any(norm.protected, fx, fy, jnp)
                level = _three_levels(behind, outside, marginal, violation)
            elif isinstance(norm, RegionNorm):
                x, y = ov[..., 0], ov[..., 1]
                level = _three_levels(in_any(norm.normal, x, y, jnp), in_any(norm.marginal, x, y, jnp), marginal, violation)
            else:  # pragma: no cover - guarded by the pydantic union
                raise TypeError(f"unknown norm {norm!r}")
            p = p * level
        return p

    return p_n
