"""Front-to-rear (lead vehicle braking): the declaration of the kind and its fit metrics.

- **Scenarios**: ``Scenario.name == "front-to-rear"``; builder
  ``aidm.world.scenarios_lib.front_to_rear(speed, gap)`` (no scenario variants; the condition is
  the speed [m/s] and the bumper-to-bumper time gap [s], the ``speed`` / ``gap`` columns).
- **Measurements** (``measure``; definitions in ``aidm.analysis.front_to_rear``, docs/model.md
  §7.1-7.4): the outcome class (``front_to_rear.OUTCOMES``), the threshold brake / steer RTs
  from the lead's braking onset (first a_OV < -0.1 m/s^2; none without an onset), the collision
  and departure flags, and the kind's own fields ``FIELDS``: the deposit-style proxies
  (``brake_onset``, ``perception_delay``, ``detection_prediction``,
  ``first_replan_after_onset``, ``min_acceleration``) and the paper's piecewise-linear speed fit
  (``brake_rt_fit``, ``decel_slope``, ``inverse_ttc_at_brake``). Times in s, accelerations in
  m/s^2, inverse TTC in 1/s; None where the quantity does not occur.
- **Metrics** (``front_to_rear_metrics``; Paper, Methods: Metrics; our choices where the paper
  leaves them open, docs/model.md §8.6): I_Delta (``I_rt``): x = the condition's time gap, y =
  ``brake_rt_fit``; only the runs of outcome ``brake_only`` or ``brake_steer``
  (``front_to_rear.FIT_OUTCOMES``) with a fitted brake response enter: collisions, lane
  changes, road departures and steering-only runs are left out, as in the paper's Fig. 6
  (decision D4: on the deposit's own points this reproduces the paper's I values,
  tests/test_source_data.py); support 0.9-3.6 s. I_a (``I_decel``): x =
  ``inverse_ttc_at_brake``, y = ``min_acceleration`` (the Source Data and the human line use the
  minimum acceleration); ``I_decel_slope`` uses the fitted slope ``decel_slope`` instead (the
  Methods text); support 0-1 1/s. Each metric draws from its own child generator.
- **Report**: the deposit-style rows (collision rate, P(brake only) per speed, medians) against
  ``aidm/data/targets/front_to_rear_baseline.csv``, the figures
  ``aidm.viz.experiment_figures.front_to_rear_figures`` and the per-condition section
  ``aidm.viz.report.front_to_rear_sections``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from aidm.analysis import front_to_rear as F2R
from aidm.analysis import human
from aidm.analysis import responses as R
from aidm.analysis import statistics as S
from aidm.analysis.source_data import deposit_targets
from aidm.scenario_kinds.registry import Descriptive, Field, Metric, ScenarioKind, register, share_text
from aidm.world.scenarios_lib import front_to_rear as build_front_to_rear

NAME = "front-to-rear"

FIELDS = (
    Field("brake_onset", float, "s", "lead onset to the first executed a_long <= -1 m/s^2 (deposit proxy)"),
    Field("perception_delay", float, "s", "lead onset to the first step with the belief mean of a_OV < -0.5 m/s^2"),
    Field("detection_prediction", float, "s", "lead onset to the true looming rate crossing the detection threshold (the delay the threshold predicts)"),
    Field("first_replan_after_onset", float, "s", "lead onset to the first full re-plan at or after it (deposit's re-plan onset)"),
    Field("min_acceleration", float, "m/s^2", "minimum executed a_long at or after the lead onset"),
    Field("brake_rt_fit", float, "s", "brake RT of the paper's piecewise-linear speed fit (breakpoint - lead onset)"),
    Field("decel_slope", float, "m/s^2", "slope of the fitted falling speed segment"),
    Field("inverse_ttc_at_brake", float, "1/s", "max(0, v_ego - v_lead) / bumper-to-bumper distance at the fitted brake onset"),
)
FIT_FIELDS = ("brake_rt_fit", "decel_slope", "inverse_ttc_at_brake")
"""The fields of the paper's speed fit."""

DEPOSIT_AGGREGATES = {"brake_onset_median": 1.20, "replan_median": 0.80}
"""s: medians over the 896 deposited front-to-rear baseline runs (the review's aggregates
of the deposit); not derivable from the per-condition table."""


def measure(trace: Any, scenario: Any) -> dict[str, Any]:
    """The front-to-rear row values (module doc)."""
    m = F2R.summary(trace)
    onset = F2R.lead_onset_time(trace)
    out = {k: m[k] for k in ("outcome",) + tuple(f.name for f in FIELDS)}
    if onset is not None:
        out["brake_rt"] = R.brake_response_time(trace, onset)
        out["steer_rt"] = R.steer_response_time(trace, onset)
    out["collided"], out["departed"] = bool(m["collided"]), bool(m["departed"])
    return out


def onset(trace: Any, scenario: Any) -> float | None:
    """The lead's braking onset [s] (first a_OV < -0.1 m/s^2); None if it never brakes."""
    return F2R.lead_onset_time(trace)


def _line_text(line: human.HumanLine) -> str:
    return (f"{line.intercept:+.3g} {line.slope:+.3g}·x on [{line.x_min:g}, {line.x_max:g}] ({line.source_study}; "
            f"back-calculated, {line.confidence})")


METRICS = (
    Metric("I_rt", "I_Δ: brake RT vs time gap", "s", human=lambda: _line_text(human.rt_vs_gap_line()), paper=(0.02, 0.01)),
    Metric("I_decel", "I_a: min. acceleration vs inverse TTC", "m/s²",
           human=lambda: _line_text(human.decel_vs_inverse_ttc_line()), paper=(0.50, 0.06)),
    Metric("I_decel_slope", "I_a (fitted slope) vs inverse TTC", "m/s²", human=lambda: _line_text(human.decel_vs_inverse_ttc_line())),
)
_INFO = {m.key: m for m in METRICS}


def front_to_rear_metrics(rows: Iterable[Mapping[str, Any]], *, rng: np.random.Generator | int,
                          n_samples: int = S.N_SAMPLES) -> dict[str, S.MetricResult]:
    """I_rt, I_decel and I_decel_slope of the front-to-rear runs among ``rows`` (module doc).
    Each metric draws from its own child generator, so they do not depend on each other."""
    gen = S.as_generator(rng)
    fin = S.finite_or_none
    rs = S.ok_rows(rows, NAME)
    braked = [r for r in rs if fin(r.get("brake_rt_fit")) is not None and r.get("outcome") in F2R.FIT_OUTCOMES]
    rt = [(fin(r.get("gap")), fin(r.get("brake_rt_fit"))) for r in braked if fin(r.get("gap")) is not None]
    lines = human.front_to_rear_lines()

    def decel(col):
        return [(fin(r.get("inverse_ttc_at_brake")), fin(r.get(col))) for r in braked
                if fin(r.get("inverse_ttc_at_brake")) is not None and fin(r.get(col)) is not None]

    def metric(key, pairs, line, child):
        info = _INFO[key]
        return S.regression_metric(key, info.label, info.unit, pairs, line, child, n_samples)

    children = gen.spawn(3)
    return {
        "I_rt": metric("I_rt", rt, lines[human.RT_VS_GAP], children[0]),
        "I_decel": metric("I_decel", decel("min_acceleration"), lines[human.DECEL_VS_INVERSE_TTC], children[1]),
        "I_decel_slope": metric("I_decel_slope", decel("decel_slope"), lines[human.DECEL_VS_INVERSE_TTC], children[2]),
    }


def report_rows() -> list[Descriptive]:
    """The deposit-style rows of the report's table (targets: the deposit's baseline table)."""
    targets = deposit_targets("front_to_rear_baseline.csv")
    rt_line = human.rt_vs_gap_line()
    coll = np.mean([float(t["collision"]) for t in targets])
    rows = [Descriptive("collision rate", "%", "share", "outcome", "collision",
                        target=f"{share_text(coll)} (deposit, 896 runs; only at the 0.5 s gap)")]
    for speed in (10.0, 15.0, 20.0, 25.0):
        t = np.mean([float(x["brake_only"]) for x in targets if float(x["speed_mps"]) == speed])
        rows.append(Descriptive(f"P(brake only) at {speed:g} m/s", "%", "share", "outcome", "brake_only", where={"speed": speed},
                                target=f"{share_text(t)} (deposit, mean over gaps)"))
    rows += [
        Descriptive("median brake onset (a ≤ −1 m/s²) after lead onset", "s", "median", "brake_onset",
                    target=f"{DEPOSIT_AGGREGATES['brake_onset_median']:.2f} (deposit proxy)", what="braking runs"),
        Descriptive("median first re-plan after lead onset", "s", "median", "first_replan_after_onset",
                    target=f"{DEPOSIT_AGGREGATES['replan_median']:.2f} (deposit)", what="re-plans"),
        Descriptive("median brake RT, piecewise-linear fit", "s", "median", "brake_rt_fit",
                    human=f"line {rt_line(0.9):.2f}–{rt_line(3.6):.2f} s over gaps 0.9–3.6 s",
                    target="RT ≈ 1 s, flat for gaps 0.5–1.5 s, rising with the gap (Paper)", what="fitted brake responses"),
    ]
    return rows


KIND = register(ScenarioKind(
    name=NAME,
    description="Lead vehicle braking in the ego's lane (docs/scenarios.md, \"Front-to-rear\").",
    measure=measure,
    fields=FIELDS,
    names=(NAME,),
    builder=build_front_to_rear,
    outcomes=F2R.OUTCOMES,
    metrics=METRICS,
    compute_metrics=front_to_rear_metrics,
    onset=onset,
    report_title="Front-to-rear (deposit-style measures)",
    report_rows=report_rows,
    figures="aidm.viz.experiment_figures:front_to_rear_figures",
    report_sections="aidm.viz.report:front_to_rear_sections",
    module=__name__,
))
