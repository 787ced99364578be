"""Exact float64 replacements for XLA-CPU transcendentals on the hot path.

XLA's CPU ``arctan`` costs ~15 ns per float64 element on this project's machine, four times a
rational evaluation. ``atan`` below is the Cephes ``atan`` (range reduction to |x| <= 0.66 and
a (4,5) rational approximation); its relative error against ``jnp.arctan`` is below 1e-15
(tests/test_fastmath.py), i.e. exact at float64 precision for every decision the model makes.
``running_min_mean_sum`` is the collision term's running minimum reduced as it is built.
"""

from __future__ import annotations

import os

import jax.numpy as jnp

#: ``AIDM_REFERENCE_PATHS=1`` (read at import) swaps every hot-path rewrite of issue 5 for the
#: plain formula it replaced: ``jnp.arctan``, ``lax.cummin`` for the collision running
#: minimum, atan-based bicycle trigonometry, direct cos/sin of summed headings in the conflict terms, whole-policy scoring in the
#: extension CEM, and a plain loop of bicycle steps for the tournament's held-control
#: projection. It exists so the optimised step can be checked against the unoptimised one
#: (scripts/equivalence.py); it is slower and never needed otherwise.
REFERENCE_PATHS = os.environ.get("AIDM_REFERENCE_PATHS", "") == "1"

_P = (-8.750608600031904122785e-01, -1.615753718733365076637e1, -7.500855792314704667340e1,
      -1.228866684490136173410e2, -6.485021904942025371773e1)
_Q = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
      4.853903996359136964868e2, 1.945506571482613964425e2)
_MOREBITS = 6.123233995736765886130e-17
_T3P8 = 2.41421356237309504880


def atan(x):
    """Elementwise arctan (float64, relative error < 1e-15)."""
    if REFERENCE_PATHS:
        return jnp.arctan(x)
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


def running_min_mean_sum(x, start):
    """Sum over steps of the particle mean of the running minimum, and the final minimum.

    ``x`` (M, T, N) per (policy, step, particle) values, ``start`` (M, N) the running minimum
    before step 0. Returns (sum_t mean_n min(start, x[:, :t+1]) (M,), running minimum after the
    last step (M, N)). A scan over T with an (M, N) carry: cheaper than materialising the
    (M, T, N) running minimum by an associative scan and reducing it afterwards.
    """
    import jax

    if REFERENCE_PATHS:
        run = jnp.minimum(jax.lax.cummin(x, axis=1), start[:, None, :])
        return run.mean(-1).sum(-1), run[:, -1, :]

    def body(carry, xt):
        carry = jnp.minimum(carry, xt)
        return carry, carry.mean(-1)

    last, means = jax.lax.scan(body, start, jnp.swapaxes(x, 0, 1), unroll=5)
    return means.sum(0), last
