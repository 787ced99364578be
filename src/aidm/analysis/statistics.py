"""Goodness-of-fit statistics of the paper (Paper, Methods: Metrics; docs/model.md §8), and the paper's metrics
assembled from per-run summary rows.

Primitives (small pure functions; every stochastic one takes an explicit
``numpy.random.Generator`` or an int seed):

- ``line_mae``: I(alpha, beta) = 1/(x1 - x0) * int_{x0}^{x1} |alpha x + beta| dx in closed
  form. Without a sign change of f(x) = alpha x + beta on [x0, x1] the mean of |f| is
  |f((x0 + x1) / 2)| (f is linear, so its mean is its midpoint value). With a sign change,
  f(x0) f(x1) < 0, the root r = -beta / alpha splits the support into two triangles of areas
  |f(x0)| (r - x0) / 2 and |f(x1)| (x1 - r) / 2, so

      I = [|f(x0)| (r - x0) + |f(x1)| (x1 - r)] / (2 (x1 - x0))
        = (f(x0)^2 + f(x1)^2) / (2 |f(x1) - f(x0)|)        (using r - x0 = |f(x0)| / |alpha|)

  The second form is what is computed (no division by a small alpha).
- ``residual_posterior`` / ``regression_mae``: the regression-residual MAE I of docs/model.md §8.1 —
  residuals e = y - y_data(x) of the model points inside the support, a Bayesian linear
  regression e = alpha x + beta + eps with eps ~ N(0, sigma_E^2), sigma_E known (the empirical
  SD of the residuals), priors alpha ~ N(0, (sigma_E / (2 sigma_X))^2) and
  beta ~ N(0, (sigma_E / 2)^2) (the paper's second argument read as an SD), the conjugate
  posterior, 10 000 posterior samples of (alpha, beta), and the mean and SD of I over them.
  "Empirical SD" is taken as numpy's default (ddof = 0; a parameter). Because the prior
  precisions scale with 1 / sigma_E^2 like the likelihood, the posterior mean does not depend
  on sigma_E and the covariance is sigma_E^2 (D + Phi^T Phi)^-1, D = diag(4 sigma_X^2, 4); so
  sigma_E = 0 (all residuals equal) is the well-defined limit of a point mass.
- ``jensen_shannon``: D_JS(P || Q) = KL(P || M) / 2 + KL(Q || M) / 2, M = (P + Q) / 2, the
  *divergence* (not the distance that ``scipy.spatial.distance.jensenshannon`` returns, which is
  its square root), in bits (log base 2, so 0 <= D_JS <= 1) by default. The paper does not
  state the base (Methods: Metrics); ``base`` is a parameter.
- ``wasserstein``: the first-order (earth mover's) distance between two 1-D empirical samples,
  W = int_0^1 |Q_u(p) - Q_v(p)| dp, exact (the two quantile step functions are compared on the
  union of their breakpoints k/n and j/m); batched over leading axes for the bootstrap.
- ``bootstrap``: non-parametric bootstrap (10 000 resamples by default): each sample is
  resampled with replacement at its own size, independently; mean, SD (ddof = 1) and
  percentile interval of the replicates, and any percentile (the 5th / 95th for box whiskers).
- ``snr`` / ``meaningful_difference``: SNR = (mean_A - mean_B) / sqrt(sd_A^2 + sd_B^2)
  (Paper, Methods: Statistic significance; docs/model.md §8.5); |SNR| > 3 counts as a
  meaningful difference.

The paper's metrics from summary rows are declared by the scenario kinds (``aidm.scenario_kinds``;
one module per kind, e.g. ``aidm.scenario_kinds.front_to_rear.front_to_rear_metrics``, with the
definitions and our choices there, docs/model.md §8.6); they return ``MetricResult`` objects built
with the helpers here (``regression_metric``, ``wasserstein_metric``, ``missing_metric``). What
loops over the registry (``all_metrics``, ``METRICS``, ``PAPER_FULL_MODEL``) is the registry's
own (``aidm.scenario_kinds.fit_metrics``): this module is below the kinds and imports none of them.

A metric whose human data are missing has ``mean = None`` and a ``reason``; ``mean`` of a
bootstrapped metric is the mean of its replicates (the paper's "expected value"); the estimate on
the original data is ``detail['estimate']``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from aidm.analysis import human

N_SAMPLES = 10_000
"""Posterior samples of (alpha, beta) for I, and bootstrap resamples (Paper, Methods)."""
SNR_THRESHOLD = 3.0
"""|SNR| above this counts as a meaningful difference between two variants (Paper)."""
RT_SUPPORT = (0.9, 3.6)
"""s: support of I_Delta (Paper, Methods)."""
DECEL_SUPPORT = (0.0, 1.0)
"""1/s: support of I_a (Paper, Methods)."""
JSD_BASE = 2.0
"""Log base of D_JS (bits; our choice, the paper does not state it)."""


def _rng(rng: np.random.Generator | int) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)):
        return np.random.default_rng(int(rng))
    raise TypeError("rng must be a numpy.random.Generator or an int seed")


as_generator = _rng
"""``rng`` as a ``numpy.random.Generator`` (a Generator as is, an int as its seed)."""


# --- I: regression-residual mean absolute error -------------------------------------------


def line_mae(alpha, beta, x0: float, x1: float) -> np.ndarray:
    """Mean of |alpha x + beta| over [x0, x1] (closed form, see module doc); broadcasts over
    alpha and beta. Returns a float for scalar input."""
    if not x1 > x0:
        raise ValueError(f"the support needs x1 > x0, got [{x0}, {x1}]")
    a = np.asarray(alpha, dtype=float)
    b = np.asarray(beta, dtype=float)
    f0, f1 = a * x0 + b, a * x1 + b
    mid = np.abs(0.5 * (f0 + f1))
    crosses = f0 * f1 < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        split = (f0**2 + f1**2) / (2.0 * np.abs(f1 - f0))
    out = np.where(crosses, split, mid)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class ResidualPosterior:
    """Gaussian posterior of the residual line (alpha, beta): ``mean`` (2,), ``cov`` (2, 2)."""

    mean: np.ndarray
    cov: np.ndarray
    sigma_e: float
    sigma_x: float
    n: int


def residual_posterior(x, e, ddof: int = 0) -> ResidualPosterior:
    """Conjugate posterior of e = alpha x + beta + N(0, sigma_E^2) with the paper's priors
    (module doc). ``x``, ``e``: (n,), n >= 1. Raises ValueError when the posterior is improper
    (every x = 0, so alpha is unconstrained under its flat prior)."""
    x = np.asarray(x, dtype=float).ravel()
    e = np.asarray(e, dtype=float).ravel()
    if x.shape != e.shape or x.size == 0:
        raise ValueError("x and e need the same non-zero length")
    sigma_e = float(np.std(e, ddof=ddof)) if x.size > ddof else 0.0
    sigma_x = float(np.std(x, ddof=ddof)) if x.size > ddof else 0.0
    phi = np.stack([x, np.ones_like(x)], axis=1)  # (n, 2)
    a = np.diag([4.0 * sigma_x**2, 4.0]) + phi.T @ phi  # = sigma_E^2 Lambda
    if abs(np.linalg.det(a)) < 1e-300:
        raise ValueError("the residual regression is improper: every x is 0 (no spread to fit a slope)")
    mean = np.linalg.solve(a, phi.T @ e)
    cov = sigma_e**2 * np.linalg.inv(a)
    return ResidualPosterior(mean=mean, cov=0.5 * (cov + cov.T), sigma_e=sigma_e, sigma_x=sigma_x, n=int(x.size))


@dataclass(frozen=True)
class RegressionMAE:
    """I of docs/model.md §8.1: ``mean`` and ``sd`` over the posterior samples ``samples`` (n_samples,)."""

    mean: float
    sd: float
    samples: np.ndarray
    posterior: ResidualPosterior
    support: tuple[float, float]
    line: tuple[float, float]  # human line (slope, intercept)
    n: int  # points inside the support
    n_dropped: int  # points outside it

    @property
    def i_of_posterior_mean(self) -> float:
        """I of the posterior-mean (= MAP) residual line."""
        return line_mae(self.posterior.mean[0], self.posterior.mean[1], *self.support)

    def map_line(self, x) -> np.ndarray:
        """The model's MAP regression y_data(x) + m_alpha x + m_beta (Fig. 6 dashed line)."""
        x = np.asarray(x, dtype=float)
        slope, intercept = self.line
        return intercept + slope * x + self.posterior.mean[0] * x + self.posterior.mean[1]


def regression_mae(
    x, y, slope: float, intercept: float, support: tuple[float, float], *,
    rng: np.random.Generator | int, n_samples: int = N_SAMPLES, ddof: int = 0,
) -> RegressionMAE:
    """I of the model points (x, y) against the human line y = intercept + slope x on
    ``support`` (docs/model.md §8.1). Points with a non-finite coordinate or x outside the support are
    dropped first; raises ValueError if none remain."""
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError("x and y need the same length")
    x0, x1 = support
    keep = np.isfinite(x) & np.isfinite(y) & (x >= x0) & (x <= x1)
    if not keep.any():
        raise ValueError(f"no model point inside the support [{x0}, {x1}]")
    xs, ys = x[keep], y[keep]
    post = residual_posterior(xs, ys - (intercept + slope * xs), ddof=ddof)
    draws = _rng(rng).multivariate_normal(post.mean, post.cov, size=int(n_samples), method="eigh")
    samples = line_mae(draws[:, 0], draws[:, 1], x0, x1)
    return RegressionMAE(
        mean=float(np.mean(samples)), sd=float(np.std(samples, ddof=1)) if samples.size > 1 else 0.0,
        samples=samples, posterior=post, support=(float(x0), float(x1)), line=(float(slope), float(intercept)),
        n=int(keep.sum()), n_dropped=int((~keep).sum()),
    )


def rt_vs_gap_mae(gaps, rts, *, rng: np.random.Generator | int, n_samples: int = N_SAMPLES,
                  line: human.HumanLine | None = None) -> RegressionMAE:
    """I_Delta [s]: brake RTs against the human RT line (Engström 2010) over the initial
    bumper-to-bumper time gap, support 0.9-3.6 s (the line's own support)."""
    line = line or human.rt_vs_gap_line()
    return regression_mae(gaps, rts, line.slope, line.intercept, line.support, rng=rng, n_samples=n_samples)


def decel_vs_inverse_ttc_mae(inverse_ttc, decel, *, rng: np.random.Generator | int, n_samples: int = N_SAMPLES,
                             line: human.HumanLine | None = None) -> RegressionMAE:
    """I_a [m/s^2]: decelerations (negative accelerations) against the human line (Markkula et
    al. 2016) over inverse TTC at brake onset, support 0-1 1/s."""
    line = line or human.decel_vs_inverse_ttc_line()
    return regression_mae(inverse_ttc, decel, line.slope, line.intercept, line.support, rng=rng, n_samples=n_samples)


# --- divergences and distances -------------------------------------------------------------


def jensen_shannon(p, q, base: float = JSD_BASE) -> np.ndarray:
    """Jensen–Shannon divergence of two categorical distributions along the last axis (counts or
    probabilities; each is normalised to sum 1). In bits for base 2 (0 <= D_JS <= 1); equals
    ``scipy.spatial.distance.jensenshannon(p, q, base=base) ** 2``. Returns a float for 1-D
    input."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    if p.shape[-1] != q.shape[-1]:
        raise ValueError("p and q need the same categories")
    if np.any(p < 0) or np.any(q < 0):
        raise ValueError("probabilities/counts must be non-negative")
    sp, sq = p.sum(axis=-1, keepdims=True), q.sum(axis=-1, keepdims=True)
    if np.any(sp == 0) or np.any(sq == 0):
        raise ValueError("a distribution with zero total mass")
    p, q = p / sp, q / sq
    m = 0.5 * (p + q)

    def kl(a, b):
        with np.errstate(divide="ignore", invalid="ignore"):
            terms = np.where(a > 0, a * np.log(a / b), 0.0)
        return terms.sum(axis=-1)

    out = (0.5 * kl(p, m) + 0.5 * kl(q, m)) / np.log(base)
    out = np.maximum(out, 0.0)
    return float(out) if out.ndim == 0 else out


def wasserstein(u, v) -> np.ndarray:
    """First-order Wasserstein distance between empirical samples along the last axis: ``u``
    (..., n), ``v`` (..., m) with the same leading shape (or broadcastable). Exact; equals
    ``scipy.stats.wasserstein_distance(u, v)`` for 1-D input. Returns a float for 1-D input."""
    u = np.sort(np.asarray(u, dtype=float), axis=-1)
    v = np.sort(np.asarray(v, dtype=float), axis=-1)
    n, m = u.shape[-1], v.shape[-1]
    if n == 0 or m == 0:
        raise ValueError("both samples need at least one value")
    # breakpoints of the two quantile functions as integers over n*m: k*m and j*n
    grid = np.union1d(np.arange(n + 1) * m, np.arange(m + 1) * n)
    lower, width = grid[:-1], np.diff(grid) / (n * m)
    iu, iv = lower // m, lower // n
    out = np.sum(width * np.abs(u[..., iu] - v[..., iv]), axis=-1)
    return float(out) if out.ndim == 0 else out


# --- bootstrap -----------------------------------------------------------------------------


@dataclass(frozen=True)
class BootstrapResult:
    """Replicates of a statistic: ``mean``, ``sd`` (ddof 1), percentile interval (``low``,
    ``high``) at ``confidence``, and ``estimate`` (the statistic on the original samples)."""

    estimate: float
    mean: float
    sd: float
    low: float
    high: float
    confidence: float
    replicates: np.ndarray

    @property
    def samples(self) -> np.ndarray:
        return self.replicates

    def percentile(self, q) -> np.ndarray:
        return np.percentile(self.replicates, q)


def bootstrap(
    samples: Sequence[Any], statistic: Callable[..., Any], *, rng: np.random.Generator | int,
    n_resamples: int = N_SAMPLES, confidence: float = 0.95, vectorized: bool = False, batch: int = 1000,
) -> BootstrapResult:
    """Non-parametric bootstrap of ``statistic(*samples)``: every sample (an array indexed along
    axis 0) is resampled with replacement at its own size, independently of the others.

    With ``vectorized=True`` the statistic receives resampled arrays with a leading replicate
    axis, shape (b, n_i, ...), and returns (b,); the resamples are drawn in batches of
    ``batch``. Otherwise it is called once per replicate."""
    gen = _rng(rng)
    arrays = [np.asarray(s) for s in samples]
    if not arrays or any(a.shape[0] == 0 for a in arrays):
        raise ValueError("bootstrap needs at least one sample, none of them empty")
    if not 0 < confidence < 1:
        raise ValueError("confidence must be in (0, 1)")
    estimate = float(np.asarray(statistic(*(a[None] if vectorized else a for a in arrays))).reshape(-1)[0])
    reps = np.empty(int(n_resamples))
    done = 0
    while done < n_resamples:
        b = min(batch if vectorized else 1, n_resamples - done)
        idx = [gen.integers(0, a.shape[0], size=(b, a.shape[0])) for a in arrays]
        if vectorized:
            reps[done:done + b] = np.asarray(statistic(*(a[i] for a, i in zip(arrays, idx))), dtype=float).reshape(b)
        else:
            reps[done] = float(statistic(*(a[i[0]] for a, i in zip(arrays, idx))))
        done += b
    alpha = 100 * (1 - confidence) / 2
    low, high = np.percentile(reps, [alpha, 100 - alpha])
    return BootstrapResult(
        estimate=estimate, mean=float(np.mean(reps)), sd=float(np.std(reps, ddof=1)) if reps.size > 1 else 0.0,
        low=float(low), high=float(high), confidence=float(confidence), replicates=reps,
    )


# --- significance of a difference ----------------------------------------------------------


class HasMeanSD(Protocol):
    mean: float
    sd: float


NO_SPREAD_RTOL = 1e-12
"""A combined SD at or below this fraction of the larger |mean| is no spread at all: the
sampling distributions are degenerate (e.g. a slope through two runs, whose posterior has no
residual to scale it), so the SNR is undefined rather than huge."""


def snr(mean_a: float, sd_a: float, mean_b: float, sd_b: float) -> float:
    """(mean_a - mean_b) / sqrt(sd_a^2 + sd_b^2), assuming independence (docs/model.md §8.5).

    nan where the two sampling distributions have no spread (the combined SD is zero, or at the
    rounding level ``NO_SPREAD_RTOL`` of the means): a difference is then not measured against
    any noise, and calling it meaningful (an infinite SNR) would be wrong; nan is never
    ``meaningful_difference``."""
    diff = float(mean_a) - float(mean_b)
    den = float(np.hypot(sd_a, sd_b))
    if not den > NO_SPREAD_RTOL * max(abs(float(mean_a)), abs(float(mean_b))):
        return float("nan")
    return diff / den


def snr_of(a: HasMeanSD, b: HasMeanSD) -> float:
    """``snr`` of two results with ``mean`` and ``sd`` (RegressionMAE, BootstrapResult, MetricResult)."""
    return snr(a.mean, a.sd, b.mean, b.sd)


def meaningful_difference(a: HasMeanSD, b: HasMeanSD, threshold: float = SNR_THRESHOLD) -> bool:
    """|SNR| > ``threshold`` (3): the two variants differ meaningfully in this metric."""
    return bool(abs(snr_of(a, b)) > threshold)  # nan (no difference, no spread) is not


# --- the paper's metrics from per-run summary rows -----------------------------------------


@dataclass(frozen=True)
class MetricResult:
    """One fit metric of one set of runs. ``mean``/``sd`` None means not computable; ``reason``
    then says why. ``samples``: posterior samples (I) or bootstrap replicates (D_JS, W)."""

    key: str
    label: str
    unit: str
    mean: float | None
    sd: float | None
    n: int
    samples: np.ndarray | None = None
    reason: str | None = None
    detail: dict[str, Any] = field(default_factory=dict)

    @property
    def available(self) -> bool:
        return self.mean is not None

    def percentile(self, q) -> np.ndarray | None:
        return None if self.samples is None else np.percentile(self.samples, q)


def finite_or_none(v) -> float | None:
    """A finite float, or None for None / NaN / non-numbers."""
    if v is None or isinstance(v, bool):
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if np.isfinite(f) else None


def ok_rows(rows: Iterable[Mapping[str, Any]], scenario: str) -> list[Mapping[str, Any]]:
    """Rows of ``scenario`` whose run finished (status 'ok')."""
    return [r for r in rows if r.get("scenario") == scenario and r.get("status", "ok") == "ok"]


def missing_metric(key: str, label: str, unit: str, n: int, reason: str, **detail) -> MetricResult:
    """A metric that cannot be computed: ``mean = sd = None`` and the ``reason``."""
    return MetricResult(key=key, label=label, unit=unit, mean=None, sd=None, n=n, reason=reason, detail=detail)


def regression_metric(key: str, label: str, unit: str, pairs: list[tuple[float, float]], line: human.HumanLine,
                      rng, n_samples: int) -> MetricResult:
    """I of the model points ``pairs`` (x, y) against the human ``line`` (``regression_mae`` on
    the line's support); not computable without points or inside-support points."""
    if not pairs:
        return missing_metric(key, label, unit, 0, "no run with a fitted brake response")
    x, y = np.array(pairs, dtype=float).T
    try:
        r = regression_mae(x, y, line.slope, line.intercept, line.support, rng=rng, n_samples=n_samples)
    except ValueError as exc:
        return missing_metric(key, label, unit, len(pairs), str(exc))
    return MetricResult(
        key=key, label=label, unit=unit, mean=r.mean, sd=r.sd, n=r.n, samples=r.samples,
        detail={"result": r, "n_dropped": r.n_dropped, "line": line, "x": x, "y": y,
                "map_alpha_beta": tuple(float(v) for v in r.posterior.mean)},
    )


def wasserstein_metric(key: str, label: str, unit: str, rows: list[Mapping[str, Any]],
                       percentiles: Mapping[tuple[str, str], human.RTPercentiles], gen: np.random.Generator,
                       n_resamples: int) -> MetricResult:
    """W per (scenario variant, response) between the model RTs of ``rows`` and the human
    pseudo-sample of each percentile set, bootstrapped, then the mean over the pairs that have
    model RTs (the others are listed in ``detail['skipped']``)."""
    components, skipped, reps = [], [], []
    for (variant, response), pct in sorted(percentiles.items()):
        model = np.array([v for r in rows if r.get("scenario_variant") == variant
                          for v in [finite_or_none(r.get(f"{response}_rt"))] if v is not None])
        n_cond = sum(1 for r in rows if r.get("scenario_variant") == variant)
        if model.size == 0:
            skipped.append((variant, response, f"no model {response} RT among {n_cond} runs"))
            continue
        humans = pct.pseudo_sample()
        b = bootstrap([model, humans], wasserstein, rng=gen, n_resamples=n_resamples, vectorized=True)
        components.append({"variant": variant, "response": response, "n_model": int(model.size), "n_runs": n_cond,
                           "n_human": int(humans.size), "estimate": b.estimate, "mean": b.mean, "sd": b.sd,
                           "model_median": float(np.median(model)), "human_median": pct.median})
        reps.append(b.replicates)
    if not components:
        return missing_metric(key, label, unit, 0, "no model response times in any condition", skipped=skipped)
    replicates = np.mean(reps, axis=0)
    return MetricResult(
        key=key, label=label, unit=unit, mean=float(np.mean(replicates)), sd=float(np.std(replicates, ddof=1)),
        n=sum(c["n_model"] for c in components), samples=replicates,
        detail={"estimate": float(np.mean([c["estimate"] for c in components])), "components": components, "skipped": skipped},
    )
