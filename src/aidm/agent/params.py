"""Validated, frozen parameter models of the driver, one per concern.

Every field carries its unit and source (Paper Table 1, SI, released Code, or "our choice"
where no source gives the value ("NOT FOUND"); those choices are explained in
docs/model_choices.md; docs/model.md describes every mechanism with its parameters). The
defaults are the ``published`` preset; ``aidm.agent.presets`` builds the ``documented`` preset
and the ablation variants as overrides of these.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field

from aidm._model import StrictModel, param
from aidm.world.vehicle import VehicleParams


class PerceptionParams(StrictModel):
    """Observation model p(o|s): looming perception with a detection threshold (docs/model.md §1)."""

    looming: bool = param(True, "-", "Code (Loom_perc)", "observe the OV's longitudinal state through looming")
    looming_threshold: float = param(0.00215, "rad/s", "Paper Table 1", "detection threshold on |dphi/dt|", ge=0)
    perception_gate_widths: float = param(3.0, "vehicle widths", "Code (decoder.py:121-128)", "looming applies while |dy| < this x d", gt=0)
    noise_factor: float = param(0.01, "-", "Code (perc_noise_factor)", "multiplies every assumed noise scale", gt=0)
    x_sd: float = param(0.5, "m", "our choice (NOT FOUND; << 1 m effective)", "position noise, base value", gt=0)
    y_sd: float = param(0.003, "m", "our choice (the review's order-of-magnitude estimate)", "lateral position noise, base", gt=0)
    theta_sd: float = param(0.03, "rad", "our choice (the review's order-of-magnitude estimate)", "heading noise, base", gt=0)
    delta_sd: float = param(0.003, "rad", "our choice (NOT FOUND)", "steering-angle noise, base", gt=0)
    v_sd: float = param(0.5, "m/s", "our choice (NOT FOUND; << 1 m/s effective)", "speed noise, base", gt=0)
    a_sd: float = param(0.002, "m/s^2", "our choice (the review's order-of-magnitude estimate)", "OV acceleration noise, base", gt=0)
    w_sd: float = param(0.003, "rad/s", "our choice (NOT FOUND)", "OV steering-rate noise, base", gt=0)
    phi_sd: float = param(1e-3, "rad", "SI Eq. 37 via Review", "visual-angle noise, base (LA_sd)", gt=0)
    dphi_sd: float = param(1e-3, "rad/s", "SI Eq. 37 via Review", "looming-rate noise, base (d_LA_sd)", gt=0)
    ddphi_sd: float = param(1e-3, "rad/s^2", "our choice (NOT FOUND, dd_LA_sd)", "looming-acceleration noise, base", gt=0)
    subthreshold_dphi_sd_factor: float = param(2.0, "x threshold", "Review (meeting notes)", "sd of the dphi channel below threshold", gt=0)
    subthreshold_ddphi_mode: Literal["zero-velocity", "zero"] = param(
        "zero-velocity", "-", "Paper Methods (our reading; NOT FOUND)",
        "below threshold a particle's predicted ddphi is its value at zero relative velocity, d a_c/D ('zero-velocity'), or 0 ('zero'); the observation's is always 0")
    subthreshold_ddphi_sd: float = param(5e-4, "rad/s^2", "calibrated (NOT FOUND): 0.2 m/s^2 belief spread at 26.7 m", "sd of the ddphi channel below threshold (absolute)", gt=0)
    subthreshold_ddphi_sd_space: Literal["angle", "acceleration"] = param(
        "acceleration", "-", "maintainers' decision D2 (docs/model_choices.md): 'acceleration' in published, 'angle' in documented",
        "below threshold the ddphi sd is subthreshold_ddphi_sd at every distance ('angle', the paper's constant-in-angle-space noise) "
        "or subthreshold_accel_sd mapped to angle space at the particle's distance, d/(dx^2 + d^2/4) x it ('acceleration': the same "
        "believed lead-acceleration spread at every distance)")
    subthreshold_accel_sd: float = param(
        0.2, "m/s^2", "Review (the released belief's spread at 15 m/s, 1.5 s)",
        "lead-acceleration sd below threshold with subthreshold_ddphi_sd_space = 'acceleration'", gt=0)
    ego_lateral_clamp_sd: float = param(1e-6, "m, rad", "Code", "ego y, theta, delta sd in the planning layout", gt=0)
    world_noise_factor: float = param(0.001, "-", "Code (Decoder_true)", "true-world noise = assumed x this", ge=0)


class BeliefParams(StrictModel):
    """Particle belief and its KDE -> Gaussian-mixture update (docs/model.md §2)."""

    n_particles: int = param(75, "-", "Paper Table 1", "particles N", ge=1)
    bandwidth_rule: Literal["scott", "silverman"] = param("scott", "-", "our choice (NOT FOUND)", "KDE bandwidth factor rule")
    variance_floor: float = param(1e-9, "state units^2", "our choice (tiny: the released belief keeps degenerate dims exact, Review)", "kernel variance floor; degenerate dims stay degenerate", gt=0)
    degenerate_variance: float = param(1e-12, "state units^2", "our choice", "variance below which a dimension does not count in D of the bandwidth rule", gt=0)


class PredictionParams(StrictModel):
    """Norm-conditioned transition of the OV (tournament) and the prediction roll-out (docs/model.md §3)."""

    a_sd_model: float = param(3.0, "m/s^2", "Paper Table 1", "sigma_a,0: OV acceleration noise in the belief update", gt=0)
    w_sd_model: float = param(0.4575, "rad/s", "Paper Table 1 (rear-end code: 0.0045)", "sigma_omega,0: OV steering-rate noise in the belief update", gt=0)
    noise_pred_fac: float = param(0.2, "-", "Code", "prediction noise = belief noise x this", gt=0)
    horizon: int = param(30, "steps", "Paper Table 1", "prediction/planning horizon H", ge=1)
    n_norm: int = param(32, "-", "SI §2.1, Code (N_norm)", "tournament candidates per particle per step M_n", ge=1)
    norm_horizon: int = param(20, "steps", "Paper Table 1", "held-control projection horizon H_n", ge=1)
    norm_projection: Literal["held-controls", "held-steering-angle"] = param(
        "held-steering-angle", "-", "maintainers' decision D1 (docs/model_choices.md), both presets; 'held-controls' is the first reading",
        "what the H_n projection holds: the candidate's (a, omega), or its a and steering angle (omega = 0 after the first step)")
    norm_projection_speed: Literal["held-acceleration", "held-speed", "per-norm"] = param(
        "held-speed", "-", "NOT FOUND; the deposit's per-step evidence and its Fig. 5a particles (docs/model_choices.md)",
        "what the H_n projection does with the speed: keep the candidate's acceleration, keep the speed it reached (a = 0), "
        "or per norm: path norms (lane, paved, regions) with the speed held, motion norms (speed, stop line) with the acceleration held")
    marginal_level: float = param(1e-3, "-", "Code (weigh_particles)", "normative probability in a marginal band", gt=0, le=1)
    violation_factor: float = param(1e-2, "-", "Code (full_violation_factor)", "gross violation level = marginal_level x this", gt=0, le=1)


class PedalParams(StrictModel):
    """One foot on two pedals (docs/model.md §5.5–5.6; published values from the paper's Source Data)."""

    enabled: bool = param(True, "-", "Code (use_pedals)", "apply the pedal projection")
    a_neutral: float = param(-0.2, "m/s^2", "Source Data (Table 1 says -0.1)", "hold value a0 of every gas<->brake transition", le=0)
    hold_steps: int = param(1, "steps", "Paper", "steps held at a0 before crossing", ge=0)
    brake_release_step: float = param(3.0, "m/s^2 per step", "Source Data", "largest increase while braking (15 m/s^3)", gt=0)
    gas_increase_step: float = param(1.0, "m/s^2 per step", "Source Data", "largest increase while on the gas (5 m/s^3)", gt=0)
    neutral_up_step: float = param(3.0, "m/s^2 per step", "our choice (Source Data outlier +3.10)", "largest increase leaving a0 upward", gt=0)
    brake_apply_step: float = param(math.inf, "m/s^2 per step", "Source Data (no cap seen)", "largest decrease while braking", gt=0)
    gas_release_step: float = param(math.inf, "m/s^2 per step", "Source Data (no cap seen)", "largest decrease while on the gas", gt=0)


class PreferenceParams(StrictModel):
    """Preferred observations p(o) (docs/model.md §4), each log-component with maximum 0."""

    speed_sd: float = param(0.5, "m/s", "Paper Table 1", "sigma_v", gt=0)
    speed_offset: float = param(0.0, "m/s", "Code (v_diff, always 0)", "desired speed = initial speed + this")
    accel_sd: float = param(0.1, "m/s^2", "Paper Table 1", "sigma_a of the effort term", gt=0)
    positive_accel_factor: float = param(2.0, "-", "Code (reward.py:166)", "positive a_long multiplied by this", ge=1)
    effort_total_acceleration: bool = param(True, "-", "Code (reward.py:173)", "penalise sqrt(a_lat^2 + a'^2) instead of a_long")
    steer_rate_sd: float = param(0.02, "rad/s", "Paper Table 1", "sigma_omega", gt=0)
    g_lane_change: float = param(-1000.0, "-", "Paper Table 1", "g_LC: lane boundary or opposing lane", lt=0)
    g_leave_road: float = param(-15000.0, "-", "Paper Table 1, Code (SI: -5000)", "g_LL: leaving the road", lt=0)
    heading_penalty: bool = param(True, "-", "Code (reward.py:108)", "penalise headings beyond heading_free_deg")
    heading_free_deg: float = param(45.0, "deg", "Code via Review", "no heading penalty up to this", ge=0)
    heading_full_deg: float = param(90.0, "deg", "Code via Review", "heading penalty reaches g_LL here", gt=0)
    lane_change_bookkeeping: bool = param(True, "-", "Code (reward.py:221, 231)", "aborted-lane-change and lingering penalties")
    aborted_lane_change_factor: float = param(3.0, "x g_LC", "Code via Review", "charged when returning after straddling", ge=0)
    aborted_min_steps: int = param(2, "steps", "Code via Review ('> 1.5 steps')", "straddle steps that make a return an abort", ge=1)
    linger_factor: float = param(2.0, "x g_LC", "Code via Review", "per step straddling beyond linger_free_steps", ge=0)
    linger_free_steps: int = param(9, "steps", "Code via Review", "consecutive straddle steps without the linger penalty", ge=0)
    linger_growth: Literal["constant", "linear"] = param(
        "constant", "-", "our choice (NOT FOUND); 'linear' reads the deposit's appended straddle steps costing 1000, 3000, 5000, ... (issue 28, C8b)",
        "the lingering penalty of a straddle step with consecutive count c > linger_free_steps: linger_factor x g_LC ('constant') "
        "or linger_factor x g_LC x (c - linger_free_steps) ('linear')")
    edge_lane_cost: Literal["clamped", "linear"] = param(
        "clamped", "-", "our choice (NOT FOUND); 'linear' reads the deposit's in-lane tail costs above g_LC next to the road edge (issue 28, C8c)",
        "the lane cost beyond (w - d)/2 from the outermost lane centre toward the road edge: g_LC ('clamped', as on a lane marker) "
        "or |y_rel| / x0 x g_LC, growing past g_LC ('linear'; SI Eq. 52 clamps only while straddling a lane marker)")
    g_collision: float = param(-10000.0, "-", "Paper Table 1", "g_C: collision at 10 m/s relative speed", lt=0)
    collision_box_factor: float = param(1.15, "-", "Code/SI", "inflation of the collision box", gt=0)
    collision_geometry: Literal["heading-aware", "aligned"] = param(
        "aligned", "-", "Code (aligned); the intersection scenario selects heading-aware (our choice, docs/model.md §4.9)",
        "'aligned': |dy| <= f d and |dx| <= f L (the code's form); 'heading-aware': the OV's extent rotated into the ego frame (identical for aligned or opposing vehicles)")
    severity_floor: float = param(0.2, "-", "SI Eq. 48, Code", "severity at zero relative speed", ge=0)
    severity_ref_speed: float = param(10.0, "m/s", "Paper, SI Eq. 48", "relative speed of severity 1", gt=0)
    severity_form: Literal["code", "si", "handbook"] = param(
        "code", "-", "Code / SI Eq. 48 / a third-party handbook (issue 28, C2)",
        "'code': floor + (1 - floor) |v_e cos th_e - v_o cos th_o| / ref; 'si': the same with v_e - v_o cos(dth); "
        "'handbook': max(|v_e cos th_e - v_o cos th_o| / ref, floor)")
    collision_gate: Literal["none", "path-and-heading"] = param(
        "none", "-", "our choice; 'path-and-heading' is the released code's single collision function as a third-party line-level comparison reads it (issue 28, C1)",
        "'none': an imagined collision is any overlap of the inflated boxes; 'path-and-heading': only while the OV is in the path "
        "(|dy| < conflict_gate_widths x the lateral half extent) and heading the same way (cos(th_o - th_e) > 0)")
    safety_after_collision: bool = param(
        True, "-", "our choice (NOT FOUND; issue 28, C3 is False)",
        "False: a particle pays no safety cost from the step its roll-out first collides (the collision cost already books it); "
        "with several other vehicles per slot: from the step it first collides with that slot's vehicle")
    off_road_adds_lane_cost: bool = param(
        False, "-", "our choice (NOT FOUND); True reads the deposit's +16 000 per appended off-road step (issue 28, C8)",
        "an off-road step costs g_LL (False) or g_LL plus the lane cost at that position, g_LL + g_LC (True)")
    horizon_states: Literal["after-action", "before-action"] = param(
        "after-action", "-", "our choice (SI Eq. 14: o_tau with a_tau-1); 'before-action' reads the deposit's plotted plans "
        "and particle fans (current state + 29 predicted; issue 28, C9a)",
        "which H states a policy is scored on: the states after each of its H actions (t+1 ... t+H), or the current state and "
        "the states before each later action (t ... t+H-1; the last action's consequence is not scored), each paired with the "
        "action taken from it; the OV's predicted observations are aligned the same way")
    inverse_tau_mean: float = param(0.2, "1/s", "SI Eq. 48 (Markkula 2016)", "preferred inverse tau", gt=0)
    inverse_tau_sd: float = param(0.125, "1/s", "SI Eq. 48", "sd of the inverse-tau preference", gt=0)
    inverse_tau_one_sided: bool = param(True, "-", "Code (reward.py:272)", "only closing faster than the mean costs")
    conflict_gate_widths: float = param(1.15, "vehicle widths", "Code (test_looming_viability perc=False)", "collision/safety/inverse-tau apply while |dy| < this x d", gt=0)
    collision_running_min: bool = param(True, "-", "SI Eq. 47", "a roll-out keeps its worst collision value")
    t_react: float = param(1.0, "s", "SI §2.4, Paper", "reaction time of the safety margin", ge=0)
    safety_factor: float = param(0.5, "-", "SI/Code via TrackB", "safety penalty = this x g_C x severity", ge=0)
    a_ov_min: float = param(-8.0, "m/s^2", "Code lookup saturates here (Review; docs/model.md §4.11)", "worst-case OV deceleration in p_safe", lt=0)
    ego_max_brake: float = param(8.0, "m/s^2", "Code (a_max)", "ego braking capability in p_safe", gt=0)
    others_conflict_combination: Literal["min", "sum"] = param(
        "min", "-", "SI Eq. 47 (min over the other agents nu)",
        "how the collision/inverse-tau terms of several other vehicles combine per step and particle: 'min' (the worst vehicle) or 'sum'")
    others_safety_combination: Literal["min", "sum"] = param(
        "min", "-", "our choice (the sources have one other vehicle; docs/model_choices.md)",
        "how the safety terms of several other vehicles combine per step and particle: 'min' (the worst vehicle) or 'sum'")


class PlannerParams(StrictModel):
    """CEM policy selection (docs/model.md §5) and the expected free energy weights (§4.1)."""

    n_policies: int = param(100, "-", "Paper Table 1", "policies M per CEM iteration", ge=1)
    elite_fraction: float = param(0.1, "-", "Paper Table 1", "beta", gt=0, le=1)
    iterations_extend: int = param(10, "-", "Code (Paper K = 10)", "CEM iterations for the extension's last action", ge=1)
    iterations_replan: int = param(20, "-", "Code (SI §1.2)", "CEM iterations for a full re-plan", ge=1)
    a_sd_init: float = param(5.0, "m/s^2", "Paper", "first-iteration sd of sampled accelerations", gt=0)
    w_sd_init: float = param(0.1, "rad/s", "Paper", "first-iteration sd of sampled steering rates", gt=0)
    extension_sampling: Literal["fresh", "around-previous", "acceleration-only"] = param(
        "fresh", "-", "our choice (NOT FOUND; the paper: 'the policy selection mechanism' for the last action; issue 28, C9b/C9c)",
        "the extension's first CEM distribution for the new last action: N(0, a_sd_init^2) x N(0, w_sd_init^2) ('fresh'), the same "
        "spread around the previous plan's last action ('around-previous'), or only the acceleration sampled, the steering rate "
        "held at the previous last action's ('acceleration-only')")
    elite_statistics: Literal["raw", "projected"] = param(
        "raw", "-", "our choice (NOT FOUND); see docs/model_choices.md", "refit the sampling distribution to the elites' raw samples or to their pedal-projected versions")
    min_sd: float = param(0.0, "action units", "our choice (NOT FOUND; TrackB 0.001)", "floor on CEM sampling sd", ge=0)
    epistemic_weight: float = param(1.0, "-", "Code (alpha)", "alpha: weight of the epistemic value", ge=0)
    pedals: PedalParams = Field(default_factory=PedalParams)


class AccumulatorParams(StrictModel):
    """Evidence accumulation and re-planning (docs/model.md §6)."""

    enabled: bool = param(True, "-", "Code (EA_mode)", "False: re-plan at every step")
    log10_rate: float = param(-5.95, "log10", "Paper Table 1 (EA_fac)", "lambda = 10^this", le=5, ge=-20)
    threshold: float = param(1.0, "-", "Paper", "re-plan when E >= threshold", gt=0)


class DriverParams(StrictModel):
    """All parameters of the driver."""

    vehicle: VehicleParams = Field(default_factory=VehicleParams)
    perception: PerceptionParams = Field(default_factory=PerceptionParams)
    belief: BeliefParams = Field(default_factory=BeliefParams)
    prediction: PredictionParams = Field(default_factory=PredictionParams)
    preferences: PreferenceParams = Field(default_factory=PreferenceParams)
    planner: PlannerParams = Field(default_factory=PlannerParams)
    accumulator: AccumulatorParams = Field(default_factory=AccumulatorParams)
