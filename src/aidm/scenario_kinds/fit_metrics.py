"""The paper's fit metrics over every registered scenario kind.

- ``all_metrics(rows, rng=...)``: every registered kind's metrics (``ScenarioKind.metrics``,
  computed by its ``compute_metrics``), in registration order, one child generator per kind
  with metrics (so adding a kind does not change the others' draws);
- ``METRICS`` (key -> (label, unit)) and ``PAPER_FULL_MODEL`` (key -> the paper's Fig. 6 value):
  read-only mappings over the registry, current on every access (a kind registered later shows
  in them).

They live with the registry, above the kinds' modules (importing this module registers the
built-in kinds first, through the package) and above ``aidm.analysis.statistics``, whose
primitives the kinds use.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from aidm.analysis.statistics import N_SAMPLES, MetricResult
from aidm.scenario_kinds.registry import RegistryView, kinds, metrics

METRICS: Mapping[str, tuple[str, str]] = RegistryView(
    lambda: {m.key: (m.label, m.unit) for _k, m in metrics()},
    "key -> (label, unit) of every registered fit metric, in registration order (the paper's Fig. 6 rows first).")
"""key -> (label, unit) of every registered fit metric, in registration order: the paper's
Fig. 6 rows (I_rt, I_decel, I_decel_slope, JSD_lateral, W_lateral, JSD_intersection,
W_intersection), then those of kinds registered later."""

PAPER_FULL_MODEL: Mapping[str, tuple[float, float | None]] = RegistryView(
    lambda: {m.key: m.paper for _k, m in metrics() if m.paper is not None},
    "key -> (mean, SD or None) of the paper's full-model values (Fig. 6), from the metrics' declarations.")
"""The paper's Fig. 6 values of the full model, key -> (mean, SD or None where only the mean
is given), as the kinds declare them (``Metric.paper``): the values named in issue 14 (read from
the figure; the text states none), the SDs of I_Delta and I_a from the maintainers' decision D4.
Shown beside ours as the reference."""


def all_metrics(rows: Iterable[Mapping[str, Any]], *, rng: np.random.Generator | int,
                n_samples: int = N_SAMPLES) -> dict[str, MetricResult]:
    """Every metric of ``METRICS`` for one set of runs (one variant and parameter set): each
    registered kind with metrics computes its own (``ScenarioKind.compute_metrics``) from its
    own child generator (``rng.spawn``, in registration order), ordered as ``METRICS``."""
    rows = list(rows)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    with_metrics = [k for k in kinds() if k.metrics]
    out: dict[str, MetricResult] = {}
    for kind, child in zip(with_metrics, gen.spawn(len(with_metrics))):
        got = dict(kind.compute_metrics(rows, rng=child, n_samples=n_samples))
        missing = [m.key for m in kind.metrics if m.key not in got]
        if missing:
            raise ValueError(f"scenario kind {kind.name!r}: compute_metrics returned no {', '.join(missing)}")
        out.update({m.key: got[m.key] for m in kind.metrics})
    return out
