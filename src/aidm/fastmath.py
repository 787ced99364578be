"""Exact float64 replacements for XLA-CPU transcendentals on the hot path.

XLA's CPU ``arctan``, ``sin``, ``cos`` and ``tan`` are not vectorised for float64: measured
on this project's machine (2026-12-15, 225 000 elements) they cost 15, 19, 16 and 21 ns per
element, against 1.4 ns for a division and 2.6 ns for ``exp``. The functions below are the
Cephes algorithms (range reduction with a three-part pi/4, then the Cephes polynomial or
rational approximation), written with selects only so that XLA vectorises them. Their error
against ``jnp`` is at the last bits of a float64 (tests/test_fastmath.py: relative 1e-15,
or absolute 1e-16 next to a zero of the function), i.e. exact at float64 precision for every
decision the model makes. Valid for |x| < 1e9 (beyond that the reduction loses bits; no
angle in a simulation comes near it).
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


# Cephes sin.c / cos.c (double precision)
_SIN = (1.58962301576546568060e-10, -2.50507477628578072866e-8, 2.75573136213857245213e-6,
        -1.98412698295895385996e-4, 8.33333333332211858878e-3, -1.66666666666666307295e-1)
_COS = (-1.13585365213876817300e-11, 2.08757008419747316778e-9, -2.75573141792967388112e-7,
        2.48015872888517045348e-5, -1.38888888888730564116e-3, 4.16666666666665929218e-2)
_SC_DP = (7.85398125648498535156e-1, 3.77489470793079817668e-8, 2.69515142907905952645e-15)
_FOPI = 1.27323954473516268615  # 4 / pi
# Cephes tan.c
_TAN_P = (-1.30936939181383777646e4, 1.15351664838587416140e6, -1.79565251976484877988e7)
_TAN_Q = (1.36812963470692954678e4, -1.32089234440210967447e6, 2.50083801823357915839e7,
          -5.38695755929454629881e7)
_TAN_DP = (7.853981554508209228515625e-1, 7.94662735614792836714e-9, 3.06161699786838294307e-17)


def _octant(ax, dp):
    """Cephes range reduction of ax >= 0: (z, j) with z = ax - y pi/4 in [-pi/4, pi/4] and j =
    the even octant index y mod 8 (float)."""
    y = jnp.floor(ax * _FOPI)
    y = y + jnp.where(y - 2.0 * jnp.floor(0.5 * y) > 0.5, 1.0, 0.0)  # odd octant -> next even one
    j = y - 8.0 * jnp.floor(0.125 * y)
    z = ((ax - y * dp[0]) - y * dp[1]) - y * dp[2]
    return z, j


def _sin_cos_kernels(z):
    zz = z * z
    ps = ((((_SIN[0] * zz + _SIN[1]) * zz + _SIN[2]) * zz + _SIN[3]) * zz + _SIN[4]) * zz + _SIN[5]
    pc = ((((_COS[0] * zz + _COS[1]) * zz + _COS[2]) * zz + _COS[3]) * zz + _COS[4]) * zz + _COS[5]
    return z + z * zz * ps, 1.0 - 0.5 * zz + zz * zz * pc


def sincos(x):
    """(sin x, cos x) elementwise (float64), sharing one range reduction."""
    if REFERENCE_PATHS:
        return jnp.sin(x), jnp.cos(x)
    z, j = _octant(jnp.abs(x), _SC_DP)
    s, c = _sin_cos_kernels(z)
    swap = (j == 2.0) | (j == 6.0)  # octants where sin and cos exchange kernels
    sin_abs = jnp.where(swap, c, s) * jnp.where(j >= 4.0, -1.0, 1.0)
    cos_v = jnp.where(swap, s, c) * jnp.where((j == 2.0) | (j == 4.0), -1.0, 1.0)
    return jnp.where(x < 0, -sin_abs, sin_abs), cos_v


def sin(x):
    """Elementwise sin (float64, see the module docstring for the accuracy)."""
    return sincos(x)[0]


def cos(x):
    """Elementwise cos (float64, see the module docstring for the accuracy)."""
    return sincos(x)[1]


def tan(x):
    """Elementwise tan (float64, Cephes tan.c; see the module docstring for the accuracy)."""
    if REFERENCE_PATHS:
        return jnp.tan(x)
    z, j = _octant(jnp.abs(x), _TAN_DP)
    zz = z * z
    p = (_TAN_P[0] * zz + _TAN_P[1]) * zz + _TAN_P[2]
    q = (((zz + _TAN_Q[0]) * zz + _TAN_Q[1]) * zz + _TAN_Q[2]) * zz + _TAN_Q[3]
    t = jnp.where(zz > 1e-14, z + z * (zz * p / q), z)
    t = jnp.where((j == 2.0) | (j == 6.0), -1.0 / t, t)
    return jnp.where(x < 0, -t, t)


def running_min_mean_sum(x, start):
    """Sum over steps of the particle mean of the running minimum, and the final minimum.

    ``x`` (T, M, N) per (step, policy, particle) values, step-major, ``start`` (M, N) the
    running minimum before step 0. Returns (sum_t mean_n min(start, x[:t+1]) (M,), running
    minimum after the last step (M, N)). A scan over T with an (M, N) carry: cheaper than
    materialising the (T, M, N) running minimum by an associative scan and reducing it
    afterwards.
    """
    import jax

    if REFERENCE_PATHS:
        run = jnp.minimum(jax.lax.cummin(x, axis=0), start[None])
        return run.mean(-1).sum(0), run[-1]

    def body(carry, xt):
        carry = jnp.minimum(carry, xt)
        return carry, carry.mean(-1)

    last, means = jax.lax.scan(body, start, x, unroll=5)
    return means.sum(0), last
