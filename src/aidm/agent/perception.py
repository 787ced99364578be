"""Observation model p(o|s): looming geometry, the detection threshold and the two layouts.

Perception layout (belief update, docs/model.md §1.3): ``ego x, y, theta, delta, v``
then ``OV phi, dphi, ddphi, y, theta, delta, omega`` (the OV's x, v, a are seen only through
the visual angle phi, its rate and its second derivative). When looming does not apply (the
OV is not ahead or |dy| >= gate x d) or looming perception is switched off, the state layout
is used instead: ``ego(5), OV x, y, theta, delta, v, a, omega``. Both have 12 channels.

Threshold rule (docs/model.md §1.5): where |dphi| < dphi_0 the means of dphi and ddphi are
replaced by their values at zero relative velocity (dphi 0; ddphi 0 in the observation, d a_c / D
in a particle's predicted observation by default) and their sds by the sub-threshold values;
applied both to the observation and to every particle's predicted observation.

Distances are centre to centre, projected on the ego heading (docs/model.md §1.1).
"""

from __future__ import annotations

import jax.numpy as jnp

from aidm.agent import layout as L
from aidm.fastmath import atan, cos, sincos


def relative_motion(ego, ov):
    """Relative geometry in the ego frame.

    Args:
      ego: (..., 5) ego state; ov: (..., >=7) OV state with controls.
    Returns:
      lon [m] (OV ahead > 0), lat [m] (OV to the left > 0), closing speed v_c [m/s]
      (> 0 when closing), OV longitudinal acceleration in the ego frame [m/s^2]; each (...).
    """
    dx = ov[..., 0] - ego[..., 0]
    dy = ov[..., 1] - ego[..., 1]
    s, c = sincos(ego[..., 2])
    lon = dx * c + dy * s
    lat = -dx * s + dy * c
    rel = cos(ov[..., 2] - ego[..., 2])
    v_c = ego[..., 4] - ov[..., 4] * rel
    a_ov_lon = ov[..., 5] * rel
    return lon, lat, v_c, a_ov_lon


def looming(lon, v_c, a_c, width):
    """Visual angle phi [rad], its rate [rad/s] and second derivative [rad/s^2]; each (...)."""
    lon = jnp.maximum(lon, 1e-3)
    den = lon**2 + width**2 / 4
    phi = 2 * atan(width / (2 * lon))
    dphi = width * v_c / den
    ddphi = width * a_c / den + 2 * width * lon * v_c**2 / den**2
    return phi, dphi, ddphi


def state_sds(num):
    """(12,) state-layout sds: ego x..v then OV x..v, a, omega (x noise factor)."""
    p = num.perception
    f = p.noise_factor
    ego = jnp.stack([p.x_sd, p.y_sd, p.theta_sd, p.delta_sd, p.v_sd]) * f
    ov = jnp.stack([p.x_sd, p.y_sd, p.theta_sd, p.delta_sd, p.v_sd, p.a_sd, p.w_sd]) * f
    return jnp.concatenate([ego, ov])


def planning_sds(num):
    """(12,) planning-layout sds: the state layout with the ego lateral channels clamped."""
    sd = state_sds(num)
    clamp = num.perception.ego_lateral_clamp_sd
    return sd.at[L.EGO_Y].set(clamp).at[L.EGO_TH].set(clamp).at[L.EGO_DE].set(clamp)


def looming_applicable(s, num, width):
    """Scalar/array bool: OV ahead and within the lateral perception gate."""
    lon, lat, _, _ = relative_motion(s[..., L.EGO], s[..., L.OV])
    return (lon > 0) & (jnp.abs(lat) < num.perception.perception_gate_widths * width)


def subthreshold_ddphi_sd(num, lon, width, sd_space: str = "angle"):
    """sd [rad/s^2] of the ddphi channel below the looming threshold at distance ``lon`` [m] (...).

    'angle': ``subthreshold_ddphi_sd`` at every distance, so the lead-acceleration spread it
    allows grows as (lon^2 + d^2/4)/d (0.025 m/s^2 at 9 m, 0.21 at 27 m, 2.4 at 92 m).
    'acceleration': ``subthreshold_accel_sd`` (m/s^2) mapped to angle space at the distance,
    ``d a_sd / (lon^2 + d^2/4)``, the same spread at every distance.
    """
    p = num.perception
    if sd_space == "angle":
        return jnp.broadcast_to(p.subthreshold_ddphi_sd, jnp.shape(lon))
    if sd_space != "acceleration":
        raise ValueError(f"unknown subthreshold_ddphi_sd_space {sd_space!r}")
    return width * p.subthreshold_accel_sd / (jnp.maximum(lon, 1e-3) ** 2 + width**2 / 4)


def perceive(s, a_ego, num, width, use_looming: bool, applicable, observation: bool = False, ddphi_mode: str = "zero-velocity",
             sd_space: str = "angle"):
    """Mean and sd of the perception-layout observation of state ``s``.

    Args:
      s: (12,) particle or physical observation.
      a_ego: ego acceleration executed over the last step [m/s^2] (enters ddphi).
      use_looming: static switch (the ``no-looming`` variant sets it False).
      applicable: traced bool, looming applicability decided on the observation.
      observation: static; True when ``s`` is the observation itself (below threshold its
        dphi and ddphi become 0: nothing about the relative motion is perceived), False for a
        particle's predicted observation (below threshold dphi -> 0 and ddphi -> its value at
        zero relative velocity, d a_c / D, with ``ddphi_mode`` 'zero-velocity', or 0 with 'zero').
      sd_space: static, :func:`subthreshold_ddphi_sd`.
    Returns:
      mean (12,), sd (12,).
    """
    p = num.perception
    sd_state = state_sds(num)
    if not use_looming:
        return s, sd_state
    lon, _, v_c, a_ov_lon = relative_motion(s[L.EGO], s[L.OV])
    phi, dphi, ddphi = looming(lon, v_c, a_ego - a_ov_lon, width)
    below = jnp.abs(dphi) < p.looming_threshold
    dphi_m = jnp.where(below, 0.0, dphi)
    if observation or ddphi_mode == "zero":
        ddphi_sub = 0.0
    else:
        ddphi_sub = width * (a_ego - a_ov_lon) / (jnp.maximum(lon, 1e-3) ** 2 + width**2 / 4)
    ddphi_m = jnp.where(below, ddphi_sub, ddphi)
    f = p.noise_factor
    sd_dphi = jnp.where(below, p.subthreshold_dphi_sd_factor * p.looming_threshold, p.dphi_sd * f)
    sd_ddphi = jnp.where(below, subthreshold_ddphi_sd(num, lon, width, sd_space), p.ddphi_sd * f)
    loom_mean = jnp.concatenate([s[L.EGO], jnp.stack([phi, dphi_m, ddphi_m]), s[jnp.array([L.OV_Y, L.OV_TH, L.OV_DE, L.OV_W])]])
    loom_sd = jnp.concatenate([
        sd_state[L.EGO],
        jnp.stack([p.phi_sd * f, sd_dphi, sd_ddphi]),
        sd_state[jnp.array([L.OV_Y, L.OV_TH, L.OV_DE, L.OV_W])],
    ])
    return jnp.where(applicable, loom_mean, s), jnp.where(applicable, loom_sd, sd_state)
