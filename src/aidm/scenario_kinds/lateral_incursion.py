"""Opposite-direction lateral incursion: the declaration of the kind and its fit metrics.

- **Scenarios**: names ``lateral-incursion-<variant>``; builder
  ``aidm.world.scenarios_lib.lateral_incursion(variant)``, variants ``steep`` / ``medium``
  (default) / ``shallow`` (``rel_target`` -0.8 / 0 / +0.9).
- **Measurements** (``aidm.analysis.lateral_incursion``, docs/model.md §7.5-7.6): outcome
  ``passed_left`` / ``passed_right`` / ``collision`` (the side on which the ego passed the
  OV), the threshold brake / steer RTs from the incursion trigger read off the trace, the
  collision and road-departure flags. No fields of its own.
- **Metrics** (``lateral_incursion_metrics``): W (``W_lateral``): per (scenario variant,
  response) the Wasserstein distance between the model RTs (runs without that response are
  excluded) and a pseudo-sample of the human trials rebuilt from the five published
  percentiles (``human.RTPercentiles.pseudo_sample``, n = the variant's participants), then the
  mean over the (variant, response) pairs that have model RTs; the bootstrap resamples the model
  runs and the human pseudo-trials of every pair. D_JS (``JSD_lateral``): not computable, no
  human outcome counts exist (``human.MISSING``; ``NO_LATERAL_COUNTS``).
- **Report**: outcome shares and median RTs per variant against the deposit's table
  (``aidm/data/targets/lateral_incursion_baseline.csv``) and the human percentiles; figures
  ``aidm.viz.experiment_figures.lateral_incursion_figures``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from aidm.analysis import human
from aidm.analysis import lateral_incursion as LI
from aidm.analysis import statistics as S
from aidm.analysis.source_data import deposit_targets
from aidm.scenario_kinds.registry import Descriptive, Metric, ScenarioKind, median_rt_rows, register, share_text
from aidm.world.scenarios_lib import INCURSION_VARIANTS
from aidm.world.scenarios_lib import lateral_incursion as build_lateral_incursion

NAME = "lateral-incursion"

NO_LATERAL_COUNTS = "no human outcome counts exist for this scenario (the shipped shares are an inferred envelope, not data)"

METRICS = (
    Metric("JSD_lateral", "D_JS lateral-incursion outcomes", "bits",
           human=lambda: "no human counts: " + human.MISSING["lateral_incursion_outcome_counts"], computable=False),
    Metric("W_lateral", "W lateral-incursion RTs", "s", human="RT percentiles, Johnson et al. 2025 (21–22 per variant)",
           paper=(0.46, None)),
)
_INFO = {m.key: m for m in METRICS}


def measure(trace: Any, scenario: Any) -> dict[str, Any]:
    """Outcome, RTs from the incursion trigger and the departure flag (module doc); the
    benign control uses the same."""
    m = LI.summary(trace)
    return {"outcome": m["outcome"], "brake_rt": m["brake_rt"], "steer_rt": m["steer_rt"], "departed": bool(m["departed"])}


def onset(trace: Any, scenario: Any) -> float:
    """The incursion trigger [s], read off the trace (``lateral_incursion.incursion_onset``)."""
    return LI.incursion_onset(trace)


def details(trace: Any, scenario: Any) -> dict[str, Any]:
    """Every measurement of ``aidm.analysis.lateral_incursion.summary`` (passing time and
    offset, minimum speed, lateral extent, ...), for ``aidm simulate``'s record."""
    return dict(LI.summary(trace))


def lateral_incursion_metrics(rows: Iterable[Mapping[str, Any]], *, rng: np.random.Generator | int,
                              n_resamples: int = S.N_SAMPLES) -> dict[str, S.MetricResult]:
    """JSD_lateral (not computable: no human outcome counts) and W_lateral (module doc)."""
    gen = S.as_generator(rng)
    rs = S.ok_rows(rows, NAME)
    jsd, w = _INFO["JSD_lateral"], _INFO["W_lateral"]
    return {
        "JSD_lateral": S.missing_metric(jsd.key, jsd.label, jsd.unit, len(rs), NO_LATERAL_COUNTS,
                                        missing=human.MISSING["lateral_incursion_outcome_counts"]),
        "W_lateral": S.wasserstein_metric(w.key, w.label, w.unit, rs, human.rt_percentiles(NAME), gen, n_resamples),
    }


def compute_metrics(rows, *, rng, n_samples: int = S.N_SAMPLES) -> dict[str, S.MetricResult]:
    return lateral_incursion_metrics(rows, rng=rng, n_resamples=n_samples)


def report_rows() -> list[Descriptive]:
    """Per variant: collision and passed-left shares (the deposit's table; the human envelope is
    not data) and the median brake / steer RTs (human medians)."""
    targets = deposit_targets("lateral_incursion_baseline.csv")
    bounds = human.lateral_incursion_outcome_bounds()
    pct = human.rt_percentiles(NAME)
    rows = []
    for v in INCURSION_VARIANTS:
        for cls in ("collision", "passed_left"):
            tv = {t["policies"]: float(t[cls]) for t in targets if t["variant"] == v}
            lo, hi = bounds[v].shares[cls]
            rows.append(Descriptive(f"{v}: {cls} share", "%", "share", "outcome", cls, where={"scenario_variant": v}, skip_missing=True,
                                    human=f"no counts (inferred envelope {share_text(lo)}–{share_text(hi)}, not data)",
                                    target=f"full {share_text(tv['100'])}; policies-x10 {share_text(tv['1000'])} (deposit, 64 runs)"))
        rows += median_rt_rows(v, v, {resp: pct[(v, resp)].median for resp in ("brake", "steer")},
                               "model medians close to human (Paper)")
    return rows


KIND = register(ScenarioKind(
    name=NAME,
    description="Opposite-direction lateral incursion: the oncoming vehicle steers into the ego lane at TTC 5.15 s "
                "(docs/scenarios.md, \"Lateral incursion\").",
    measure=measure,
    prefixes=(NAME + "-",),
    builder=build_lateral_incursion,
    variants={v: {"variant": v} for v in INCURSION_VARIANTS},
    default_variant="medium",
    outcomes=LI.OUTCOMES,
    metrics=METRICS,
    compute_metrics=compute_metrics,
    onset=onset,
    details=details,
    report_title="Lateral incursion",
    report_rows=report_rows,
    figures="aidm.viz.experiment_figures:lateral_incursion_figures",
    module=__name__,
))
