"""One summary row per run: ``summarise(trace, scenario) -> dict``, over the scenario-kind registry.

The scenario's kind (``aidm.scenario_kinds``: the first registered kind that recognises
``Scenario.name``, else ``custom``) measures the trace (``ScenarioKind.measure``); this module
computes nothing itself beyond filling the row in the registry's column order and storing each
value as its declared field says (floats finite or None, flags as bools). Every definition lives,
and is tested, in the measurement modules (``aidm.analysis.front_to_rear``,
``lateral_incursion``, ``intersection``, ``responses``) that the kinds call.

The row fields (``MEASUREMENT_FIELDS``, generated from the registry on every access; all times
in seconds, accelerations in m/s^2, None where the quantity does not occur or is not defined
for the scenario):

- ``scenario``: the kind's name (``front-to-rear``, ``lateral-incursion``, ``intersection``,
  ``benign``, ``custom``, or a kind registered later; ``scenario_kind``);
- ``scenario_variant``: the variant of a prefixed name (``lateral-incursion-steep`` -> ``steep``,
  ``intersection-rns`` -> ``rns``), else None; ``speed`` [m/s] and ``gap`` [s]: the condition's
  values where it has them (front-to-rear: both; intersection: the ego speed), else None
  (``describe_scenario``: no trace needed, rows of failed runs carry these too);
- ``outcome``: the kind's outcome class (front-to-rear ``front_to_rear.OUTCOMES``, lateral
  incursion and benign ``lateral_incursion.OUTCOMES``, intersection ``intersection.OUTCOMES``;
  custom scenarios: ``collision``, ``leave_road`` or ``none``);
- ``brake_rt`` / ``steer_rt``: threshold response times (``responses``: a_long < -1 m/s^2,
  |delta| > 0.0077 rad, interpolated) from the kind's onset (front-to-rear: the lead's braking
  onset, first a_OV < -0.1 m/s^2; lateral incursion and benign: the incursion trigger;
  intersection and custom: ``onset_time``);
- each kind's own fields, in registration order: front-to-rear's ``brake_onset``,
  ``perception_delay``, ``detection_prediction`` (when the true looming rate crosses the
  threshold, the delay the threshold mechanism predicts), ``first_replan_after_onset``,
  ``min_acceleration`` (the deposit-style proxies, docs/model.md §7.1) and ``brake_rt_fit``,
  ``decel_slope``, ``inverse_ttc_at_brake`` (the paper's piecewise-linear speed fit,
  docs/model.md §7.2–7.3); None in the rows of other kinds;
- ``collided`` / ``departed``: the boxes overlapped / the ego left the road at some step.
"""

from __future__ import annotations

from typing import Any

from aidm import scenario_kinds as K
from aidm.analysis import responses as R
from aidm.sim.trace import Trace

FIT_FIELDS = K.front_to_rear.FIT_FIELDS
"""The front-to-rear fields of the paper's speed fit (``brake_rt_fit``, ``decel_slope``, ``inverse_ttc_at_brake``)."""


def __getattr__(name: str) -> Any:
    # generated from the registry on every access, so kinds registered later are included
    if name == "MEASUREMENT_FIELDS":
        return tuple(f.name for f in K.summary_fields())
    if name == "SCENARIO_KINDS":
        return K.names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def scenario_kind(scenario: Any) -> str:
    """The kind's name of a scenario, from its ``name`` (``aidm.scenario_kinds.kind_of``: the
    builders' names ``front-to-rear``, ``lateral-incursion-<variant>``,
    ``intersection-<variant>``, ``benign``, those of kinds registered later; anything else is
    ``custom``)."""
    return K.kind_of(scenario).name


def describe_scenario(scenario: Any) -> dict[str, Any]:
    """``scenario``, ``scenario_variant``, ``speed``, ``gap`` of a scenario (no trace needed;
    rows of runs that failed carry these too)."""
    kind = K.kind_of(scenario)
    condition = dict(getattr(scenario, "condition", {}) or {})
    values = {"scenario": kind.name, "scenario_variant": kind.variant_of(str(getattr(scenario, "name", ""))),
              "speed": condition.get("speed"), "gap": condition.get("gap")}
    return {f.name: f.coerce(values[f.name]) for f in K.DESCRIPTION_FIELDS}


def summarise(trace: Trace, scenario: Any) -> dict[str, Any]:
    """The measurement fields of one run's summary row (``MEASUREMENT_FIELDS``; see module
    doc). ``scenario`` is the ``aidm.world.scenario.Scenario`` the trace was simulated in.
    Raises ValueError when the kind's ``measure`` returns a field it does not declare."""
    kind = K.kind_of(scenario)
    fields = K.measurement_fields()
    row: dict[str, Any] = describe_scenario(scenario)
    row.update({f.name: None for f in fields})
    row["collided"] = R.collided(trace)
    row["departed"] = R.departed(trace)
    values = dict(kind.measure(trace, scenario))
    allowed = {f.name for f in K.COMMON_FIELDS} | set(kind.own_field_names())
    extra = sorted(set(values) - allowed)
    if extra:
        raise ValueError(f"scenario kind {kind.name!r}: measure() returned undeclared field(s) {', '.join(extra)}; "
                         f"declare them in its fields (declared: {', '.join(sorted(allowed))})")
    row.update(values)
    for f in fields:
        row[f.name] = f.coerce(row[f.name])
    return row
