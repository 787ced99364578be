"""Compile the scenario's norm descriptions into the normative probability p_n (model §6.4).

``make_normative_probability(norms)`` returns ``p_n(num, ov) -> (...)`` for OV states
``ov (..., >=5)`` (x, y, theta, delta, v, ...): the product of the norms' levels.
"""

from __future__ import annotations

import jax.numpy as jnp

from aidm.world.norms import LaneNorm, SpeedNorm


def make_normative_probability(norms):
    norms = tuple(norms)

    def p_n(num, ov):
        marginal = num.prediction.marginal_level
        violation = marginal * num.prediction.violation_factor
        p = jnp.ones(ov.shape[:-1])
        for norm in norms:
            if isinstance(norm, LaneNorm):
                off = jnp.abs(ov[..., 1] - norm.centre_y)
                level = jnp.where(
                    off < norm.normal_half_width,
                    1.0,
                    jnp.where(off < norm.normal_half_width + norm.marginal_width, marginal, violation),
                )
                p = p * level
            elif isinstance(norm, SpeedNorm):
                f = 1.0 - norm.coefficient * (ov[..., 4] / norm.v_ref - 1.0) ** 2
                p = p * jnp.clip(f, norm.floor, 1.0)
            else:  # pragma: no cover - guarded by the pydantic union
                raise TypeError(f"unknown norm {norm!r}")
        return p

    return p_n
