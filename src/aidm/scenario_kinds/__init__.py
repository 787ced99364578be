"""Scenario kinds: one module per conflict kind, and the registry that everything loops over.

A kind declares, in one module, how its scenarios are recognised (``Scenario.name``), its builder
and scenario variants, its measurements ``measure(trace, scenario) -> dict`` with declared
fields (name, type, unit, meaning), its fit metrics, and what the report shows of it
(``aidm.scenario_kinds.registry`` documents the declaration). Importing this package registers
the built-in kinds, in this order (the order of the summary table's columns and of the
report's rows):

- ``front_to_rear``: lead vehicle braking (``front-to-rear``; 8 fields of its own; I_rt,
  I_decel, I_decel_slope);
- ``lateral_incursion``: ``lateral-incursion-{steep,medium,shallow}`` (JSD_lateral, W_lateral);
- ``intersection``: ``intersection-{rs,rns}`` (JSD_intersection, W_intersection);
- ``benign``: the benign control (the lateral incursion's measurements, no metrics);
- ``blocked_escape``: ``blocked-escape-{none,alongside,approaching}``, front-to-rear with the
  adjacent lane occupied (two other vehicles; its measurements in the run record, no metrics);
- ``cut_in_with_lead``: ``cut-in-with-lead``, a cut-in between the ego and a lead (two other
  vehicles; its measurements in the run record, no metrics);
- ``custom``: the fallback for every other scenario file (generic RTs and outcome).

A new kind is one module (plus its scenario files)::

    from aidm.scenario_kinds import Field, Metric, ScenarioKind, register

    register(ScenarioKind(name="cut-in", description="...", names=("cut-in",), builder=cut_in,
                          measure=measure, fields=(Field("min_gap", float, "m", "..."),), ...))

Readers of the registry: ``aidm.analysis.summaries`` (the summary row), the results store's
schema (``aidm.experiments.store``), ``all_metrics`` / ``METRICS`` / ``PAPER_FULL_MODEL``
(``aidm.scenario_kinds.fit_metrics``),
the spec's scenario names (``aidm.experiments.expand``), the report and its figures
(``aidm.viz``), the gym environments' response times. Layer: above ``aidm.analysis`` (the kinds
use its measurement and statistics modules), below ``aidm.experiments`` and ``aidm.viz``.
"""

from aidm.scenario_kinds.registry import (
    COMMON_FIELDS,
    COMMON_HEAD,
    COMMON_TAIL,
    DESCRIPTION_FIELDS,
    RESERVED,
    Descriptive,
    Field,
    Metric,
    RegistryError,
    RegistryView,
    ScenarioKind,
    build_from_name,
    builders,
    get,
    kind_of,
    kinds,
    measurement_fields,
    metric,
    metrics,
    names,
    register,
    resolve,
    scenario_variants,
    share_text,
    summary_fields,
    unregister,
)

# the built-in kinds, registered on import in this order
from aidm.scenario_kinds import front_to_rear, lateral_incursion, intersection, benign, blocked_escape, cut_in_with_lead, custom  # noqa: E402,I001
from aidm.scenario_kinds import occluded_crossing  # noqa: E402,I001  (issue 25; after custom: it matches by prefix)

# the fit metrics over every registered kind (after the built-ins are registered)
from aidm.scenario_kinds.fit_metrics import METRICS, PAPER_FULL_MODEL, all_metrics  # noqa: E402

__all__ = [
    "COMMON_FIELDS", "COMMON_HEAD", "COMMON_TAIL", "DESCRIPTION_FIELDS", "RESERVED", "Descriptive", "Field", "Metric",
    "METRICS", "PAPER_FULL_MODEL", "RegistryError", "RegistryView", "ScenarioKind", "all_metrics", "benign", "blocked_escape",
    "build_from_name", "builders", "custom", "cut_in_with_lead", "front_to_rear", "get", "intersection", "kind_of",
    "kinds", "lateral_incursion", "measurement_fields", "metric", "metrics", "names", "register", "resolve",
    "scenario_variants", "share_text", "summary_fields", "unregister",
]
