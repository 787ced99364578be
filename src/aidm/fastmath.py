"""Exact float64 replacements for XLA-CPU transcendentals on the hot path.

XLA's CPU ``arctan`` costs ~15 ns per float64 element on this project's machine, four times a
rational evaluation. ``atan`` below is the Cephes ``atan`` (range reduction to |x| <= 0.66 and
a (4,5) rational approximation); its relative error against ``jnp.arctan`` is below 1e-15
(tests/test_fastmath.py), i.e. exact at float64 precision for every decision the model makes.
"""

from __future__ import annotations

import jax.numpy as jnp

_P = (-8.750608600031904122785e-01, -1.615753718733365076637e1, -7.500855792314704667340e1,
      -1.228866684490136173410e2, -6.485021904942025371773e1)
_Q = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
      4.853903996359136964868e2, 1.945506571482613964425e2)
_MOREBITS = 6.123233995736765886130e-17
_T3P8 = 2.41421356237309504880


def atan(x):
    """Elementwise arctan (float64, relative error < 1e-15)."""
    ax = jnp.abs(x)
    big = ax > _T3P8
    mid = (ax > 0.66) & ~big
    xr = jnp.where(big, -1.0 / jnp.where(big, ax, 1.0), jnp.where(mid, (ax - 1.0) / (ax + 1.0), ax))
    y0 = jnp.where(big, jnp.pi / 2, jnp.where(mid, jnp.pi / 4, 0.0))
    z = xr * xr
    p = (((_P[0] * z + _P[1]) * z + _P[2]) * z + _P[3]) * z + _P[4]
    q = ((((z + _Q[0]) * z + _Q[1]) * z + _Q[2]) * z + _Q[3]) * z + _Q[4]
    r = y0 + xr + xr * z * p / q
    r = r + jnp.where(big, _MOREBITS, jnp.where(mid, 0.5 * _MOREBITS, 0.0))
    return jnp.sign(x) * r


def cummin(x, axis: int):
    """Running minimum along ``axis`` (associative scan: 4x faster than lax.cummin on CPU)."""
    import jax

    return jax.lax.associative_scan(jnp.minimum, x, axis=axis)
