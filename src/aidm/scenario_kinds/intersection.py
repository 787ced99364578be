"""Intersection, right turn into the ego's path: the declaration of the kind and its fit metrics.

- **Scenarios**: names ``intersection-<variant>``; builder
  ``aidm.world.scenarios_lib.intersection(variant, speed)``, variants ``rs`` (default; the OV
  waits at its stop line) and ``rns`` (it turns without stopping); the condition is the ego's
  initial speed [m/s] (the ``speed`` column; 14.66 / 15.50 / 16.33 in the paper).
- **Measurements** (``aidm.analysis.intersection``, docs/model.md §7.5, §7.7): outcome
  ``collision`` / ``avoided_by_steering`` / ``avoided_by_braking``, the threshold brake / steer
  RTs from the scenario's onset (the OV's front bumper crossing its stop line,
  ``Scenario.onset_time``; responses before it are negative), the collision and departure
  flags. No fields of its own.
- **Metrics** (``intersection_metrics``): D_JS (``JSD_intersection``): categories collision /
  avoided (the only split the human data have), per variant (rs, rns; speeds pooled), then the
  mean over variants; the bootstrap resamples the model runs and the 26 human trials of every
  variant. W (``W_intersection``): as the lateral incursion's, against the human RT percentiles
  of Ziraldo et al. 2020.
- **Report**: collision shares and median RTs per variant against the human counts and
  percentiles; figures ``aidm.viz.experiment_figures.intersection_figures``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from aidm.analysis import human
from aidm.analysis import intersection as IX
from aidm.analysis import statistics as S
from aidm.scenario_kinds.registry import Descriptive, Metric, ScenarioKind, median_rt_rows, register, share_text
from aidm.world.scenarios_lib import intersection as build_intersection

NAME = "intersection"
VARIANTS = ("rs", "rns")

METRICS = (
    Metric("JSD_intersection", "D_JS intersection outcomes", "bits", human="RS 0/26, RNS 15/26 collided (Ziraldo et al. 2020)",
           paper=(0.02, None)),
    Metric("W_intersection", "W intersection RTs", "s", human="RT percentiles, Ziraldo et al. 2020 (26 per variant)",
           paper=(0.38, None)),
)
_INFO = {m.key: m for m in METRICS}


def measure(trace: Any, scenario: Any) -> dict[str, Any]:
    """Outcome, RTs from ``scenario.onset_time`` and the departure flag (module doc)."""
    m = IX.summary(trace, onset=getattr(scenario, "onset_time", None))
    return {"outcome": m["outcome"], "brake_rt": m["brake_rt"], "steer_rt": m["steer_rt"], "departed": bool(m["departed"])}


def details(trace: Any, scenario: Any) -> dict[str, Any]:
    """Every measurement of ``aidm.analysis.intersection.summary`` (the braked / steered flags,
    collision and departure times, minimum speed, maximum y), for ``aidm simulate``'s record."""
    return dict(IX.summary(trace, onset=scenario.onset_time))


def intersection_metrics(rows: Iterable[Mapping[str, Any]], *, rng: np.random.Generator | int,
                         n_resamples: int = S.N_SAMPLES) -> dict[str, S.MetricResult]:
    """JSD_intersection (collision vs avoided, per variant, averaged) and W_intersection."""
    gen = S.as_generator(rng)
    children = gen.spawn(2)
    rs = S.ok_rows(rows, NAME)
    info = _INFO["JSD_intersection"]
    key, label, unit = info.key, info.label, info.unit
    components, reps = [], []
    for variant, h in sorted(human.intersection_outcomes().items()):
        model = np.array([1 if r.get("outcome") == "collision" else 0 for r in rs
                          if r.get("scenario_variant") == variant and r.get("outcome") is not None])
        if model.size == 0:
            continue
        humans = np.array([1] * h.counts["collision"] + [0] * h.counts["avoided"])

        def stat(m, hh):
            pm, ph = m.mean(axis=-1), hh.mean(axis=-1)
            return S.jensen_shannon(np.stack([pm, 1 - pm], -1), np.stack([ph, 1 - ph], -1))

        b = S.bootstrap([model, humans], stat, rng=children[0], n_resamples=n_resamples, vectorized=True)
        components.append({"variant": variant, "n_model": int(model.size), "n_human": int(humans.size),
                           "model_collision_share": float(model.mean()), "human_collision_share": float(humans.mean()),
                           "estimate": b.estimate, "mean": b.mean, "sd": b.sd})
        reps.append(b.replicates)
    if components:
        replicates = np.mean(reps, axis=0)
        jsd = S.MetricResult(key=key, label=label, unit=unit, mean=float(np.mean(replicates)),
                             sd=float(np.std(replicates, ddof=1)), n=sum(c["n_model"] for c in components), samples=replicates,
                             detail={"estimate": float(np.mean([c["estimate"] for c in components])), "components": components,
                                     "categories": human.INTERSECTION_CATEGORIES})
    else:
        jsd = S.missing_metric(key, label, unit, 0, "no intersection run with an outcome")
    w = _INFO["W_intersection"]
    return {key: jsd, w.key: S.wasserstein_metric(w.key, w.label, w.unit, rs, human.rt_percentiles(NAME), children[1], n_resamples)}


def compute_metrics(rows, *, rng, n_samples: int = S.N_SAMPLES) -> dict[str, S.MetricResult]:
    return intersection_metrics(rows, rng=rng, n_resamples=n_samples)


QUALITATIVE = {"rs": "most collisions avoided (Paper)", "rns": "frequent collisions, slightly fewer than humans (Paper)"}


def report_rows() -> list[Descriptive]:
    """Per variant: the collision share (human counts) and the median brake / steer RTs."""
    outcomes = human.intersection_outcomes()
    pct = human.rt_percentiles(NAME)
    rows = []
    for v in VARIANTS:
        h = outcomes[v]
        rows.append(Descriptive(f"{v.upper()}: collision share", "%", "share", "outcome", "collision", where={"scenario_variant": v},
                                skip_missing=True, human=f"{h.counts['collision']}/{h.n} = {share_text(h.shares()['collision'])}",
                                target=QUALITATIVE[v]))
        rows += median_rt_rows(v.upper(), v, {resp: pct[(v, resp)].median for resp in ("brake", "steer")},
                               "model and human medians within ≈0.2 s (Paper)")
    return rows


KIND = register(ScenarioKind(
    name=NAME,
    description="Right turn into the ego's path at a junction, RS (from rest) or RNS (rolling) "
                "(docs/scenarios.md, \"Intersection, right turn into path\").",
    measure=measure,
    prefixes=(NAME + "-",),
    builder=build_intersection,
    variants={v: {"variant": v} for v in VARIANTS},
    default_variant="rs",
    outcomes=IX.OUTCOMES,
    metrics=METRICS,
    compute_metrics=compute_metrics,
    details=details,
    report_title="Intersection",
    report_rows=report_rows,
    figures="aidm.viz.experiment_figures:intersection_figures",
    module=__name__,
))
