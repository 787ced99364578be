"""aidm validate (aidm.experiments.validate): its spec, the verdict logic on constructed stores,
the deposit's phases, and the command's input checks."""

import numpy as np
import pytest
from typer.testing import CliRunner

from aidm.cli import app
from aidm.experiments import validate as V
from aidm.experiments.expand import expand
from aidm.experiments.loading import load_spec
from aidm.experiments.store import Store

runner = CliRunner()


def test_spec_blocks_and_run_keys_are_the_papers():
    spec = V.validation_spec(2)
    runs = expand(spec)
    by = {}
    for r in runs:
        by[(r.block, r.variant)] = by.get((r.block, r.variant), 0) + 1
    assert by == {("front-to-rear", "full"): 56, ("lateral-incursion", "full"): 12, ("lateral-incursion", "policies-x10"): 12,
                  ("intersection", "full"): 12, ("benign", "full"): 4}
    paper = {r.run_key for r in expand(load_spec("quick"))}
    conflict = {r.run_key for r in runs if r.block != "benign" and r.repetition == 0}
    assert conflict <= paper  # repetition 0 of the conflict blocks is the quick/paper run itself
    ev = expand(V.validation_spec(3, ["evidence"]))
    assert {(r.scenario_kwargs["speed"], r.scenario_kwargs["gap"]) for r in ev} == {(15.0, 3.0), (25.0, 1.0)}
    assert {r.run_key for r in ev} <= {r.run_key for r in expand(V.validation_spec(3, ["front-to-rear"]))}


@pytest.mark.parametrize("seeds, only, match", [(0, None, "seeds"), (2000, None, "seeds"), (True, None, "seeds"),
                                                (4, ["nope"], "only")])
def test_bad_arguments_are_refused(seeds, only, match):
    with pytest.raises(V.ValidationError, match=match):
        V.validation_spec(seeds, only)


@pytest.mark.parametrize("args, field", [(["--seeds", "0"], "seeds"), (["--only", "front"], "only"),
                                         (["--set", "planner.n_policy=3"], "set"), (["--jobs", "-1"], "jobs")])
def test_command_refuses_bad_input_with_one_line(args, field, tmp_path):
    res = runner.invoke(app, ["validate", "--results", str(tmp_path / "v"), *args])
    assert res.exit_code == 2, res.output
    lines = [l for l in res.output.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"error: {field}"), res.output
    assert not (tmp_path / "v").exists()


def test_helpers():
    assert V.total_variation({"a": 0.5, "b": 0.5}, {"a": 1.0}) == pytest.approx(0.5)
    assert V.total_variation({"a": 1.0}, {"a": 1.0, "b": 0.0}) == 0.0
    shares = V.outcome_shares(["brake_only", "brake_only", "none", "collision"])
    assert shares["brake_only"] == 0.5 and shares["none"] == 0.25 and shares["leave_road"] == 0.0
    assert V.binomial_interval(64, 0.0) == (0, 0)
    lo, hi = V.binomial_interval(64, 0.828)
    assert lo < 53 < hi and 0 <= lo and hi <= 64
    assert V._target_range("1.2") == (1.2, 1.2)
    assert V._target_range("1.4–1.6") == (1.4, 1.6)
    assert V._target_range("1.2 (6 seeds 0.0)") == (1.2, 1.2)
    assert V._target_range("0.0–1.6 (belief drifts)") == (0.0, 1.6)


def test_deposit_phases():
    d = V.deposit_increments(22)
    np.testing.assert_allclose(d["to_replan"], [0.2013755, 0.2157675, 0.2354708, 0.2504064], rtol=1e-6)
    assert d["replan_after_onset"] == pytest.approx(1.2) and len(d["pre"]) == 4
    assert d["detection"] == pytest.approx(0.2013755, rel=1e-6)
    d4 = V.deposit_increments(4)
    assert d4["replan_after_onset"] == pytest.approx(0.6) and len(d4["to_replan"]) == 3


def test_run_increments_on_constructed_columns():
    t = np.round(np.arange(12) * 0.2, 6)
    surprise = np.array([1, 1, 1, 1, 1, 1, 10, 11, 12, 2, 2, 2], dtype=float)
    replanned = np.zeros(12, bool)
    replanned[8] = True  # re-plan at 1.6 s
    ph = V.run_increments({"t": t, "surprise": surprise, "replanned": replanned}, 0.5, 0.8, 0.4)
    assert ph["replan_after_onset"] == pytest.approx(0.8)
    np.testing.assert_allclose(ph["pre"], [0.5] * 4)
    assert ph["detection"] == pytest.approx(5.0)  # the step at 0.8 + 0.4 = 1.2 s
    np.testing.assert_allclose(ph["to_replan"], [5.0, 5.5, 6.0])
    np.testing.assert_allclose(ph["after_replan"], [1.0, 1.0, 1.0])


def _store_rows(tmp_path, spec, outcome_of, **fields):
    store = Store(tmp_path)
    with store:
        for r in expand(spec):
            row = {**r.identity_row(), "status": "ok", "outcome": outcome_of(r), **{k: f(r) for k, f in fields.items()}}
            store.write(row)
    return tmp_path


def test_front_to_rear_verdicts_on_a_constructed_store(tmp_path):
    spec = V.validation_spec(2, ["front-to-rear"])
    targets = V._targets()

    def replan(r):
        lo, _ = V._target_range(targets[(r.scenario_kwargs["speed"], r.scenario_kwargs["gap"])]["replan_after_onset_s"])
        return lo if r.scenario_kwargs["gap"] != 0.5 else lo + 0.2  # one step late at the 0.5 s gap

    results = _store_rows(tmp_path, spec, lambda r: "brake_only", first_replan_after_onset=replan,
                          perception_delay=lambda r: 0.2, detection_prediction=lambda r: 0.2, brake_onset=lambda r: 1.0,
                          brake_rt_fit=lambda r: 1.1 if r.repetition == 0 else 1.6)
    vs = V.evaluate(results, spec, ["front-to-rear"])
    head = {v.item: v for v in vs[:4]}
    assert head["perception delay = threshold prediction in every run"].passed is True
    fit = head["brake_rt_fit - brake_onset in [-0.1, +0.45] s (brake-only and brake-and-steer runs)"]
    assert fit.ours.startswith("50.0% of 56") and fit.passed is False  # half the runs 0.6 s after the onset
    rp = head["median first re-plan after onset = deposit's"]
    assert rp.ours == "24/28" and rp.passed is True
    tvd = [v for v in vs[4:]]
    assert len(tvd) == 28
    # all brake_only: TVD = 1 - deposit's brake-only share, <= 0.25 only where the deposit brakes only (>= 0.75)
    expect = sum(float(t["brake_only"]) >= 0.75 for t in targets.values())
    assert head["outcome-class TVD <= 0.25"].ours == f"{expect}/28"


def test_lateral_verdicts_on_a_constructed_store(tmp_path):
    spec = V.validation_spec(1, ["lateral-incursion"])

    def outcome(r):  # every medium run collides, none else
        return "collision" if r.scenario_kwargs["variant"] == "medium" else "passed_left"

    results = _store_rows(tmp_path, spec, outcome)
    vs = {v.item: v for v in V.evaluate(results, spec, ["lateral-incursion"])}
    assert vs["full, medium: collision share (n=2)"].passed is True  # 2/2 inside Binomial(2, 0.828)
    assert vs["full, steep: collision share (n=2)"].passed is True  # 0/2, deposit 0
    assert vs["full, shallow: collision share (n=2)"].passed is True  # 0/2 inside Binomial(2, 0.0625)'s 0-1
    assert vs["policies-x10, medium: collision share (n=2)"].passed is True


def test_trace_round_trip_through_columns(tmp_path):
    from aidm.sim.trace import Trace, from_columns, read_parquet

    rng = np.random.default_rng(0)
    T = 7
    z = lambda *s: rng.normal(size=(T, *s))  # noqa: E731
    tr = Trace(t=np.arange(T) * 0.2, ego=z(5), other=z(7), action=z(2), surprise=z(), evidence=z(), replanned=rng.random(T) > 0.5,
               components_reference=z(8), components_executed=z(8), belief_mean=z(12), belief_sd=z(12),
               collided=rng.random(T) > 0.5, departed=rng.random(T) > 0.5, predicted_ov_xy=z(3, 4, 2), planned_ego=z(3, 5),
               meta={"scenario": "x"})
    cols, meta = read_parquet(tr.to_parquet(tmp_path / "t.parquet"))
    back = from_columns(cols, meta)
    for name in ("t", "ego", "other", "action", "surprise", "evidence", "replanned", "components_reference",
                 "components_executed", "belief_mean", "belief_sd", "collided", "departed"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name), err_msg=name)
    assert back.meta["scenario"] == "x"
