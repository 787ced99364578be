"""Fit statistics (aidm.analysis.statistics) and the paper's front-to-rear measures
(aidm.analysis.front_to_rear.speed_fit & co.) on hand-worked values, numerical integration and
scipy. No simulations: every input is built by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats
from scipy.spatial.distance import jensenshannon

from aidm.analysis import front_to_rear as f2r
from aidm.analysis import human
from aidm.analysis import statistics as S
from aidm import scenario_kinds as K
from aidm.scenario_kinds import front_to_rear as F2R_KIND
from aidm.scenario_kinds import lateral_incursion as LAT_KIND
from aidm.scenario_kinds import intersection as INT_KIND
from aidm.sim.trace import Trace

# --- I: closed form -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "alpha, beta, x0, x1, expected",
    [
        (1.0, 1.0, 0.0, 2.0, 2.0),  # no sign change: |f(1)| = 2
        (0.0, -0.3, 0.0, 1.0, 0.3),  # constant
        (1.0, -1.0, 0.0, 2.0, 0.5),  # root at the midpoint: two triangles of area 1/2, / 2
        (2.0, -1.0, 0.0, 2.0, 1.25),  # root 0.5: areas 0.25 + 2.25 = 2.5, / 2
        (1.0, 0.0, 0.0, 2.0, 1.0),  # root at the edge x0: no sign change inside, |f(1)| = 1
        (0.2, -0.5, 0.9, 3.6, 0.1508 / 1.08),  # root 2.5 in the RT support: (0.32^2 + 0.22^2) / (2 * 0.54)
        (-3.0, 1.2, 0.0, 1.0, (1.2**2 + 1.8**2) / (2 * 3.0)),  # decel support, root 0.4
    ],
)
def test_line_mae_hand_worked(alpha, beta, x0, x1, expected):
    assert S.line_mae(alpha, beta, x0, x1) == pytest.approx(expected, rel=1e-12)


def spec_form(alpha, beta, x0, x1):
    """The two-triangle form of I (docs/model.md §8.1), with the root r = -beta / alpha."""
    f0, f1 = alpha * x0 + beta, alpha * x1 + beta
    if f0 * f1 >= 0:
        return abs(alpha * (x0 + x1) / 2 + beta)
    r = -beta / alpha
    return (abs(f0) * (r - x0) + abs(f1) * (x1 - r)) / (2 * (x1 - x0))


def test_line_mae_against_quadrature_and_the_spec_form():
    rng = np.random.default_rng(7)
    crossings = 0
    for (x0, x1) in (S.RT_SUPPORT, S.DECEL_SUPPORT):
        for alpha, beta in rng.normal(scale=[1.0, 2.0], size=(200, 2)):
            r = -beta / alpha
            points = [r] if x0 < r < x1 else None
            crossings += points is not None
            quad = integrate.quad(lambda x: abs(alpha * x + beta), x0, x1, points=points, epsabs=1e-13)[0] / (x1 - x0)
            got = S.line_mae(alpha, beta, x0, x1)
            assert got == pytest.approx(quad, rel=1e-9, abs=1e-12)
            assert got == pytest.approx(spec_form(alpha, beta, x0, x1), rel=1e-9, abs=1e-12)
    assert crossings > 50  # the sign-change branch is exercised


def test_line_mae_vectorised_and_rejects_empty_support():
    a = np.array([1.0, 2.0, 1.0])
    b = np.array([1.0, -1.0, -1.0])
    np.testing.assert_allclose(S.line_mae(a, b, 0.0, 2.0), [2.0, 1.25, 0.5])
    with pytest.raises(ValueError):
        S.line_mae(1.0, 0.0, 1.0, 1.0)


# --- I: posterior -----------------------------------------------------------------------------


def test_residual_posterior_hand_worked():
    # x = (0, 2), e = (1, 3): sigma_E = sigma_X = 1 (ddof 0); Lambda = diag(4, 4) + [[4, 2], [2, 2]]
    # = [[8, 2], [2, 6]], det 44; m = Lambda^-1 (6, 4) = (7/11, 5/11); cov = [[6, -2], [-2, 8]] / 44.
    post = S.residual_posterior([0.0, 2.0], [1.0, 3.0])
    assert (post.sigma_e, post.sigma_x, post.n) == (1.0, 1.0, 2)
    np.testing.assert_allclose(post.mean, [7 / 11, 5 / 11], rtol=1e-12)
    np.testing.assert_allclose(post.cov, np.array([[6, -2], [-2, 8]]) / 44, rtol=1e-12)


def test_residual_posterior_is_the_textbook_conjugate_update():
    rng = np.random.default_rng(3)
    x = rng.uniform(0.9, 3.6, 40)
    e = 0.3 * x - 0.5 + rng.normal(scale=0.2, size=40)
    post = S.residual_posterior(x, e)
    se, sx = e.std(), x.std()
    prior_prec = np.diag([1 / (se / (2 * sx)) ** 2, 1 / (se / 2) ** 2])
    phi = np.stack([x, np.ones_like(x)], 1)
    lam = prior_prec + phi.T @ phi / se**2
    np.testing.assert_allclose(np.linalg.inv(lam), post.cov, rtol=1e-10)
    np.testing.assert_allclose(np.linalg.solve(lam, phi.T @ e / se**2), post.mean, rtol=1e-10)


def test_regression_mae_zero_spread_residuals_is_a_point_mass():
    # y = human line + 0.5 at x = 1, 2, 3: sigma_E = 0; sigma_X^2 = 2/3, so
    # Lambda * sigma_E^2 = [[14 + 8/3, 6], [6, 3 + 4]], det 242/3, m = (36/242, 21/242), and the
    # posterior-mean line 0.14876 x + 0.08678 is positive on [0.9, 3.6]: I = |f(2.25)|.
    slope, intercept = 0.446, 0.277
    x = np.array([1.0, 2.0, 3.0])
    r = S.regression_mae(x, intercept + slope * x + 0.5, slope, intercept, S.RT_SUPPORT, rng=0)
    np.testing.assert_allclose(r.posterior.mean, [36 / 242, 21 / 242], rtol=1e-12)
    expected = 36 / 242 * 2.25 + 21 / 242
    assert r.mean == pytest.approx(expected, rel=1e-12)
    assert r.sd == pytest.approx(0.0, abs=1e-12)
    assert r.i_of_posterior_mean == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(r.map_line(x), intercept + slope * x + 36 / 242 * x + 21 / 242)


def folded_normal_mean(mu, sd):
    """E|Z| for Z ~ N(mu, sd^2)."""
    return sd * math.sqrt(2 / math.pi) * math.exp(-(mu**2) / (2 * sd**2)) + mu * (1 - 2 * stats.norm.cdf(-mu / sd))


def test_regression_mae_monte_carlo_matches_the_exact_posterior_expectation():
    # Residuals that cross zero inside the support, so the sign-change form dominates.
    # E[I] = 1/(x1-x0) int E|alpha x + beta| dx, with alpha x + beta ~ N(m . (x,1), (x,1) C (x,1)^T).
    rng = np.random.default_rng(11)
    x = np.repeat([1.0, 1.5, 2.0, 2.5, 3.0, 3.5], 5)
    line = (0.446, 0.277)
    y = line[1] + line[0] * x + 0.3 * (x - 2.25) + rng.normal(scale=0.15, size=x.size)
    r = S.regression_mae(x, y, *line, S.RT_SUPPORT, rng=np.random.default_rng(5))
    assert r.samples.shape == (S.N_SAMPLES,) and r.n == x.size and r.n_dropped == 0
    m, c = r.posterior.mean, r.posterior.cov

    def integrand(xx):
        v = np.array([xx, 1.0])
        return folded_normal_mean(m @ v, math.sqrt(v @ c @ v))

    exact = integrate.quad(integrand, *S.RT_SUPPORT)[0] / (S.RT_SUPPORT[1] - S.RT_SUPPORT[0])
    assert abs(r.mean - exact) < 4 * r.sd / math.sqrt(S.N_SAMPLES)
    # the posterior mean line really changes sign inside the support
    assert (m[0] * 0.9 + m[1]) * (m[0] * 3.6 + m[1]) < 0


def test_regression_mae_drops_points_outside_the_support_and_is_seeded():
    line = human.rt_vs_gap_line()
    gaps = np.repeat([0.5, 1.0, 2.0, 3.0, 3.5], 4)
    rts = line(gaps) + np.tile([0.1, -0.1, 0.2, 0.0], 5)
    rts[gaps == 0.5] = 9.0  # outside the support: must not matter
    a = S.rt_vs_gap_mae(gaps, rts, rng=1, n_samples=2000)
    b = S.rt_vs_gap_mae(gaps, rts, rng=np.random.default_rng(1), n_samples=2000)
    assert (a.n, a.n_dropped) == (16, 4)
    assert a.mean == b.mean and a.sd == b.sd
    c = S.rt_vs_gap_mae(gaps[gaps > 0.5], rts[gaps > 0.5], rng=1, n_samples=2000)
    assert c.mean == a.mean
    with pytest.raises(ValueError, match="support"):
        S.rt_vs_gap_mae([0.5], [1.0], rng=0)


def test_model_on_the_human_line_has_zero_I():
    line = human.decel_vs_inverse_ttc_line()
    ittc = np.linspace(0.05, 0.95, 12)
    r = S.decel_vs_inverse_ttc_mae(ittc, line(ittc), rng=0, n_samples=500)
    assert r.mean == pytest.approx(0.0, abs=1e-12) and r.sd == pytest.approx(0.0, abs=1e-12)
    assert r.support == (0.0, 1.0)


def test_regression_mae_rejects_an_improper_posterior():
    with pytest.raises(ValueError, match="improper"):
        S.regression_mae([0.0, 0.0], [1.0, 2.0], 0.0, 0.0, (0.0, 1.0), rng=0)


# --- D_JS -----------------------------------------------------------------------------------


def test_jensen_shannon_hand_worked():
    # P = (1, 0), Q = (1/2, 1/2), M = (3/4, 1/4): KL(P||M) = log2(4/3), KL(Q||M) = (log2(2/3) + 1) / 2
    expected = 0.5 * math.log2(4 / 3) + 0.25 * (math.log2(2 / 3) + 1)
    assert S.jensen_shannon([1, 0], [0.5, 0.5]) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(0.3112781, abs=1e-7)
    assert S.jensen_shannon([1, 0], [0, 1]) == pytest.approx(1.0)  # disjoint: 1 bit
    assert S.jensen_shannon([0.2, 0.8], [0.2, 0.8]) == pytest.approx(0.0, abs=1e-15)
    assert S.jensen_shannon([1, 0], [0.5, 0.5], base=math.e) == pytest.approx(expected * math.log(2), rel=1e-12)
    assert S.jensen_shannon([32, 0], [13, 13]) == pytest.approx(expected, rel=1e-12)  # counts


def test_jensen_shannon_is_scipys_distance_squared():
    rng = np.random.default_rng(2)
    for k in (2, 3, 6):
        for _ in range(20):
            p, q = rng.dirichlet(np.ones(k)), rng.dirichlet(np.ones(k))
            p[rng.integers(k)] = 0.0  # zero cells
            for base in (2.0, math.e):
                assert S.jensen_shannon(p, q, base=base) == pytest.approx(jensenshannon(p, q, base=base) ** 2, rel=1e-9, abs=1e-15)
    rows_p, rows_q = rng.dirichlet(np.ones(3), 5), rng.dirichlet(np.ones(3), 5)
    np.testing.assert_allclose(S.jensen_shannon(rows_p, rows_q), [S.jensen_shannon(a, b) for a, b in zip(rows_p, rows_q)])
    with pytest.raises(ValueError):
        S.jensen_shannon([0, 0], [1, 0])


# --- W --------------------------------------------------------------------------------------


def test_wasserstein_hand_worked():
    # quantile steps 0 | 1 | 3 on thirds vs 1 | 2 on halves: |0-1| 1/3 + 0 + |1-2| 1/6 + |3-2| 1/3
    assert S.wasserstein([0, 1, 3], [1, 2]) == pytest.approx(5 / 6)
    assert S.wasserstein([0, 1], [0.5]) == pytest.approx(0.5)
    x = np.array([3.2, 4.1, 3.9, 5.0])
    assert S.wasserstein(x, x + 0.25) == pytest.approx(0.25)
    assert S.wasserstein(x, x[::-1]) == pytest.approx(0.0)


def test_wasserstein_against_scipy():
    rng = np.random.default_rng(4)
    for n, m in [(1, 1), (5, 7), (32, 21), (64, 26), (13, 13)]:
        u, v = rng.gamma(4, 1, n), rng.normal(3, 1, m)
        assert S.wasserstein(u, v) == pytest.approx(stats.wasserstein_distance(u, v), rel=1e-10, abs=1e-12)
    uu, vv = rng.normal(size=(6, 9)), rng.normal(size=(6, 4))
    np.testing.assert_allclose(S.wasserstein(uu, vv), [stats.wasserstein_distance(a, b) for a, b in zip(uu, vv)], rtol=1e-10)


# --- bootstrap ------------------------------------------------------------------------------


def test_bootstrap_hand_worked_two_point_sample():
    # resampling (0, 1) twice: mean 0 w.p. 1/4, 1/2 w.p. 1/2, 1 w.p. 1/4 -> E = 1/2, SD = sqrt(1/8)
    b = S.bootstrap([np.array([0.0, 1.0])], np.mean, rng=np.random.default_rng(0))
    assert b.replicates.shape == (10_000,)
    assert set(np.unique(b.replicates)) == {0.0, 0.5, 1.0}
    assert b.estimate == 0.5
    assert b.mean == pytest.approx(0.5, abs=0.015)
    assert b.sd == pytest.approx(math.sqrt(1 / 8), abs=0.01)
    assert (b.low, b.high) == (0.0, 1.0)
    again = S.bootstrap([np.array([0.0, 1.0])], np.mean, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(b.replicates, again.replicates)


def test_bootstrap_two_samples_vectorised_matches_scipy_standard_error():
    rng = np.random.default_rng(8)
    a, c = rng.normal(1.0, 1.0, 30), rng.normal(0.0, 2.0, 50)
    diff = lambda x, y: x.mean(axis=-1) - y.mean(axis=-1)  # noqa: E731
    vec = S.bootstrap([a, c], diff, rng=1, vectorized=True)
    loop = S.bootstrap([a, c], lambda x, y: x.mean() - y.mean(), rng=2, n_resamples=4000)
    ref = stats.bootstrap((a, c), lambda x, y, axis=-1: x.mean(axis=axis) - y.mean(axis=axis), n_resamples=10_000,
                          vectorized=True, method="percentile", rng=np.random.default_rng(3))
    assert vec.estimate == pytest.approx(a.mean() - c.mean())
    assert vec.sd == pytest.approx(ref.standard_error, rel=0.05)
    assert loop.sd == pytest.approx(ref.standard_error, rel=0.08)
    theory = math.sqrt(a.var() / a.size + c.var() / c.size)  # the bootstrap SD of a difference of means
    assert vec.sd == pytest.approx(theory, rel=0.05)
    assert vec.low == pytest.approx(ref.confidence_interval.low, abs=0.1)
    assert vec.high == pytest.approx(ref.confidence_interval.high, abs=0.1)
    np.testing.assert_allclose(vec.percentile([5, 95]), np.percentile(vec.replicates, [5, 95]))


def test_bootstrap_rejects_empty_samples():
    with pytest.raises(ValueError):
        S.bootstrap([np.array([])], np.mean, rng=0)


# --- SNR ------------------------------------------------------------------------------------


def test_snr_hand_worked():
    assert S.snr(2.0, 0.3, 1.0, 0.4) == pytest.approx(2.0)  # 1 / 0.5
    assert S.snr(1.0, 0.1, 2.0, 0.2) == pytest.approx(-1 / math.sqrt(0.05))  # -4.47
    # no spread (a degenerate sampling distribution): undefined, never a meaningful difference
    assert math.isnan(S.snr(1.0, 0.0, 0.0, 0.0))
    assert math.isnan(S.snr(1.0, 0.0, 1.0, 0.0))
    assert math.isnan(S.snr(0.566, 6e-17, 0.368, 1e-17))  # the rounding-level "± 0" of a two-run slope
    assert S.snr(0.566, 1e-6, 0.368, 0.0) == pytest.approx(0.198e6)  # a small but real spread still counts

    class R:
        def __init__(self, mean, sd):
            self.mean, self.sd = mean, sd

    assert not S.meaningful_difference(R(2.0, 0.3), R(1.0, 0.4))  # SNR 2
    assert S.meaningful_difference(R(1.0, 0.1), R(2.0, 0.2))  # |SNR| 4.47
    assert not S.meaningful_difference(R(1.5, 0.0), R(0.0, 0.5))  # exactly 3 is not > 3
    assert not S.meaningful_difference(R(1.0, 0.0), R(1.0, 0.0))
    assert not S.meaningful_difference(R(1.0, 0.0), R(0.0, 0.0))  # different, but no spread to judge it by


# --- metrics from summary rows ----------------------------------------------------------------


def f2r_rows(offset_rt=0.0, offset_decel=0.0):
    rt, dec = human.rt_vs_gap_line(), human.decel_vs_inverse_ttc_line()
    rows = []
    for speed in (10.0, 15.0):
        for gap in (0.5, 1.0, 2.0, 3.0):
            for seed in range(3):
                x = 0.1 + 0.2 * seed + 0.1 * gap
                rows.append({"scenario": "front-to-rear", "status": "ok", "speed": speed, "gap": gap, "seed": seed,
                             "outcome": ("brake_only", "brake_steer")[seed % 2], "brake_rt_fit": float(rt(gap)) + offset_rt, "inverse_ttc_at_brake": x,
                             "min_acceleration": float(dec(x)) + offset_decel, "decel_slope": float(dec(x)) + offset_decel})
    rows.append({"scenario": "front-to-rear", "status": "ok", "gap": 2.0, "brake_rt_fit": None,  # steering only
                 "outcome": "lane_change", "inverse_ttc_at_brake": None, "min_acceleration": -0.1, "decel_slope": None})
    for outcome in ("collision", "lane_change", "leave_road", "braking_pre"):  # braked, but not a Fig. 6 point
        rows.append({"scenario": "front-to-rear", "status": "ok", "gap": 2.0, "outcome": outcome, "brake_rt_fit": 5.0,
                     "inverse_ttc_at_brake": 0.5, "min_acceleration": -0.5, "decel_slope": -0.5})
    rows.append({"scenario": "front-to-rear", "status": "error", "gap": 2.0, "brake_rt_fit": 99.0})
    return rows


def test_front_to_rear_metrics_from_rows():
    exact = F2R_KIND.front_to_rear_metrics(f2r_rows(), rng=0, n_samples=500)
    assert exact["I_rt"].mean == pytest.approx(0.0, abs=1e-12) and exact["I_rt"].n == 18  # 0.5 s gap dropped
    assert exact["I_rt"].detail["n_dropped"] == 6
    assert exact["I_decel"].mean == pytest.approx(0.0, abs=1e-12) and exact["I_decel"].n == 24
    shifted = F2R_KIND.front_to_rear_metrics(f2r_rows(offset_rt=0.3, offset_decel=-1.0), rng=0, n_samples=500)
    # constant offsets are shrunk towards 0 by the prior but keep their sign and size order
    assert 0.2 < shifted["I_rt"].mean <= 0.3
    assert 0.6 < shifted["I_decel"].mean <= 1.0
    assert shifted["I_decel_slope"].mean == pytest.approx(shifted["I_decel"].mean, rel=0.05)
    none = F2R_KIND.front_to_rear_metrics([], rng=0, n_samples=10)
    assert none["I_rt"].mean is None and "no run" in none["I_rt"].reason


def lateral_rows():
    rows = []
    for (variant, response), pct in human.rt_percentiles("lateral-incursion").items():
        for i, v in enumerate(pct.pseudo_sample(21)):
            rows.append({"scenario": "lateral-incursion", "status": "ok", "scenario_variant": variant,
                         "response": response, f"{response}_rt": float(v), "outcome": "passed_left"})
    return rows


def test_lateral_incursion_metrics_from_rows():
    res = LAT_KIND.lateral_incursion_metrics(lateral_rows(), rng=0, n_resamples=300)
    assert res["JSD_lateral"].mean is None and "not" in res["JSD_lateral"].reason
    w = res["W_lateral"]
    assert w.detail["estimate"] == pytest.approx(0.0, abs=1e-12)  # the model is the human pseudo-sample
    assert len(w.detail["components"]) == 6 and w.mean > 0 and w.sd > 0  # resampling noise only
    shifted = [dict(r, **{k: r[k] + 0.5 for k in ("brake_rt", "steer_rt") if k in r}) for r in lateral_rows()]
    assert LAT_KIND.lateral_incursion_metrics(shifted, rng=0, n_resamples=300)["W_lateral"].detail["estimate"] == pytest.approx(0.5)


def test_intersection_metrics_from_rows():
    rows = [{"scenario": "intersection", "status": "ok", "scenario_variant": "rs", "outcome": "collision", "brake_rt": 3.0}
            for _ in range(32)]
    rows += [{"scenario": "intersection", "status": "ok", "scenario_variant": "rns",
              "outcome": "collision" if i < 30 else "avoided_by_braking", "brake_rt": 0.7} for i in range(52)]
    res = INT_KIND.intersection_metrics(rows, rng=0, n_resamples=300)
    jsd = res["JSD_intersection"]
    # rs: model 32/32 collided, humans 0/26 -> 1 bit; rns: 30/52 = 15/26 -> 0; mean 0.5
    assert jsd.detail["estimate"] == pytest.approx(0.5, abs=1e-12)
    comps = {c["variant"]: c for c in jsd.detail["components"]}
    assert comps["rs"]["estimate"] == pytest.approx(1.0) and comps["rns"]["estimate"] == pytest.approx(0.0, abs=1e-12)
    w = res["W_intersection"]
    assert {c["response"] for c in w.detail["components"]} == {"brake"}  # no steer RTs: skipped, said so
    assert len(w.detail["skipped"]) == 2


def test_all_metrics_orders_every_metric():
    res = K.all_metrics(f2r_rows() + lateral_rows(), rng=0, n_samples=200)
    assert list(res) == list(K.METRICS)
    assert res["JSD_intersection"].mean is None


# --- front-to-rear: the paper's brake response and inverse TTC -----------------------------------

DT = 0.2


def trace_with_speed(v_ego, brake_from: int | None = 6, onset: int | None = 4, lead_decel: float = -6.0) -> Trace:
    """A front-to-rear trace whose ego speed samples are ``v_ego``; the lead starts 26.7 m
    ahead (centre to centre) at 15 m/s and brakes from step ``onset`` at ``lead_decel``; the
    executed ego acceleration is -3 m/s^2 from step ``brake_from`` (so the ego "braked")."""
    v_ego = np.asarray(v_ego, dtype=float)
    T = v_ego.size
    t = np.arange(T) * DT
    ego, other = np.zeros((T, 5)), np.zeros((T, 7))
    ego[:, 0], ego[:, 4] = 15.0 * t, v_ego
    other[:, 0] = 26.7 + 15.0 * t
    other[:, 4] = 15.0
    action = np.zeros((T, 2))
    if onset is not None:
        other[onset:, 5] = lead_decel
        other[:, 4] = np.maximum(15.0 + lead_decel * np.maximum(t - t[onset], 0.0), 0.0)
    if brake_from is not None:
        action[brake_from:, 0] = -3.0
    z = lambda *s: np.zeros((T, *s))  # noqa: E731
    return Trace(t=t, ego=ego, other=other, action=action, surprise=z(), evidence=z(), replanned=np.zeros(T, bool),
                 components_reference=z(8), components_executed=z(8), belief_mean=z(12), belief_sd=z(12),
                 collided=np.zeros(T, bool), departed=np.zeros(T, bool), predicted_ov_xy=z(1, 1, 2), planned_ego=z(1, 5))


def test_speed_fit_finds_a_breakpoint_between_samples():
    t = np.arange(20) * DT
    v = 15.0 - 5.0 * np.maximum(t - 1.3, 0.0)  # breaks at 1.3 s, half-way between samples
    tr = trace_with_speed(v)
    fit = f2r.speed_fit(tr)
    assert fit.window_start == pytest.approx(0.8)  # the lead onset
    assert fit.breakpoint == pytest.approx(1.3, abs=1e-9)
    assert fit.response_time == pytest.approx(0.5, abs=1e-9)
    assert fit.slope == pytest.approx(-5.0, rel=1e-9) and fit.level == pytest.approx(15.0)
    assert fit.sse == pytest.approx(0.0, abs=1e-18)
    assert fit.window_end == pytest.approx(1.6)  # the ramp's end: the first full step at -5 m/s^2 (1.4-1.6 s),
    # which is also two steps after the brake onset (1.2 s)
    assert f2r.brake_rt_fit(tr) == pytest.approx(0.5, abs=1e-9)
    assert f2r.decel_slope(tr) == pytest.approx(-5.0)


def _piecewise_speed(t, breakpoint, phases, v0=15.0):
    """Speed samples at ``t`` of a run at ``v0`` until ``breakpoint``, then the constant
    accelerations ``phases`` = [(duration [s] or None for the rest, a [m/s^2]), ...], never
    below 0 (exact integration, so the breakpoint can fall between samples)."""
    v = np.full(t.shape, v0)
    edges, start = [], breakpoint
    for duration, a in phases:
        end = np.inf if duration is None else start + duration
        edges.append((start, end, a))
        start = end
    for i, ti in enumerate(t):
        speed = v0
        for s0, s1, a in edges:
            if ti <= s0:
                break
            speed = max(speed + a * (min(ti, s1) - s0), 0.0)
        v[i] = speed
    return v


@pytest.mark.parametrize("case, breakpoint, phases, creep", [
    # a stop, then creeping at 0.02-0.1 m/s for seconds (the no-pedal-constraints run)
    ("stop then creep", 1.37, [(None, -6.0)], True),
    # braking released: the speed then stays constant
    ("brake release", 1.51, [(1.2, -5.0), (None, 0.0)], False),
    # a lane change: braking, then the ego speeds up again past the lead
    ("lane change", 2.13, [(1.0, -3.0), (0.2, -0.2), (None, 1.0)], False),
    # a second, harder braking phase after a release through the a0 hold
    ("second braking phase", 1.29, [(1.0, -3.0), (0.2, -0.2), (0.4, 0.0), (None, -6.0)], False),
    # a stop right on a sample
    ("stop on a sample", 1.4, [(None, -6.25)], False),
])
def test_speed_fit_finds_the_first_falling_segment_whatever_follows(case, breakpoint, phases, creep):
    t = np.arange(60) * DT
    v = _piecewise_speed(t, breakpoint, phases)
    if creep:
        stopped = np.flatnonzero(v <= 0.0)
        first = stopped[0]
        v[first + 3:first + 20] = 0.02 + 0.08 * np.abs(np.sin(np.arange(17)))  # creeping after the stop
    brake_from = int(np.ceil(breakpoint / DT))
    fit = f2r.speed_fit(trace_with_speed(v, brake_from=brake_from))
    assert fit is not None, case
    assert fit.breakpoint == pytest.approx(breakpoint, abs=0.02), case
    assert fit.response_time == pytest.approx(breakpoint - 0.8, abs=0.02), case
    first_decel = phases[0][1]
    assert fit.slope == pytest.approx(first_decel, rel=0.05), case  # the first falling segment's slope
    assert fit.window_end <= breakpoint + (phases[0][0] or 15.0 / -first_decel) + DT + 1e-9, case


def test_speed_fit_knee_of_a_fading_hard_brake():
    """A hard first braking step whose deceleration then fades (a convex speed curve), after the
    one-step a0 hold: the knee is where the speed leaves its constant value, not a compromise
    line through the whole braking phase (which put it up to 0.5 s early)."""
    t = np.arange(40) * DT
    accel = np.zeros(40)
    accel[7] = -0.2  # the a0 hold over [1.4, 1.6]
    accel[8:17] = [-6.74, -5.03, -5.2, -4.09, -4.43, -1.68, -1.2, -1.0, -0.9]
    v = 10.0 + np.concatenate([[0.0], np.cumsum(accel[:-1] * DT)])
    v = np.maximum(v, 0.0)
    fit = f2r.speed_fit(trace_with_speed(v, brake_from=8))
    assert fit.breakpoint == pytest.approx(1.6, abs=0.02)  # the first braking step starts at 1.6 s
    assert fit.slope < -5.0


def test_speed_fit_agrees_with_pwlf_global_fit():
    """The grid + Brent search finds the least-squares breakpoint that pwlf's global optimiser
    (differential evolution over the continuous breakpoint, a constant then a linear segment)
    finds, on noisy braking traces."""
    pwlf = pytest.importorskip("pwlf")
    rng = np.random.default_rng(0)
    t = np.arange(0, 3.01, DT)
    for breakpoint in (1.23, 1.61, 2.05):
        v = 20.0 - 4.0 * np.maximum(t - breakpoint, 0.0) + rng.normal(scale=0.05, size=t.size)
        ts, vs = t[4:], v[4:]
        ours = f2r.two_segment_fit(ts, vs)
        model = pwlf.PiecewiseLinFit(ts, vs, degree=[0, 1])
        breaks = model.fit(2, seed=1, popsize=20, tol=0, atol=1e-10, polish=True, maxiter=200)
        assert ours[0] == pytest.approx(breaks[1], abs=1e-3)
        assert ours[3] == pytest.approx(model.ssr, rel=1e-6, abs=1e-12)
        assert ours[1] == pytest.approx(model.slopes[1], rel=1e-3)


def test_speed_fit_ignores_a_noise_dip_before_braking():
    rng = np.random.default_rng(3)
    t = np.arange(25) * DT
    v = 20.0 - 4.0 * np.maximum(t - 1.9, 0.0) + rng.normal(scale=0.05, size=t.size)
    v[5] -= 0.2  # a dip of -1 m/s^2 over one step before the braking starts
    fit = f2r.speed_fit(trace_with_speed(v, brake_from=10))
    assert fit.breakpoint == pytest.approx(1.9, abs=0.05)
    assert fit.window_end >= 2.4 - 1e-9  # at least two steps after the brake onset, not ended by the dip


def test_speed_fit_is_none_without_braking_or_onset():
    t = np.arange(20) * DT
    coast = 15.0 - 0.1 * t  # steering-only run coasting at a_0: no a_long <= -1 m/s^2
    assert f2r.speed_fit(trace_with_speed(coast, brake_from=None)) is None
    assert f2r.brake_rt_fit(trace_with_speed(coast, brake_from=None)) is None
    assert f2r.inverse_ttc_at_brake(trace_with_speed(coast, brake_from=None)) is None
    assert f2r.speed_fit(trace_with_speed(15.0 - 5.0 * np.maximum(t - 1.3, 0), onset=None)) is None
    assert f2r.speed_fit(trace_with_speed(np.full(20, 15.0))) is None  # braked command, speed flat: no falling segment


def test_inverse_ttc_at_brake_hand_worked():
    # breakpoint 1.3 s: lead speed 15 - 6 (1.3 - 0.8) = 12 m/s (linear between its samples), ego speed
    # from the fit 15 m/s, bumper gap = 26.7 - 4.2 = 22.5 m -> (15 - 12) / 22.5 = 0.1333 1/s
    t = np.arange(20) * DT
    tr = trace_with_speed(15.0 - 5.0 * np.maximum(t - 1.3, 0.0))
    assert f2r.inverse_ttc_at_brake(tr) == pytest.approx(3.0 / 22.5, rel=1e-9)
    # the chord between the samples would give the ego 14.75 m/s at 1.3 s
    assert f2r.inverse_ttc(tr, 1.3) == pytest.approx(2.75 / 22.5, rel=1e-9)
    assert f2r.inverse_ttc(tr, 0.0) == 0.0  # no closing speed: max(0, .)
    tr.other[:, 0] = tr.ego[:, 0] + 4.0  # boxes overlap longitudinally
    assert f2r.inverse_ttc(tr, 1.3) is None


def test_summary_has_the_paper_measures():
    t = np.arange(20) * DT
    s = f2r.summary(trace_with_speed(15.0 - 5.0 * np.maximum(t - 1.3, 0.0)))
    assert s["brake_rt_fit"] == pytest.approx(0.5, abs=1e-9)
    assert s["decel_slope"] == pytest.approx(-5.0)
    assert s["inverse_ttc_at_brake"] == pytest.approx(3.0 / 22.5)
    assert s["min_acceleration"] == -3.0 and s["brake_onset"] == pytest.approx(0.4)
