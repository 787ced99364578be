"""``aidm identify``: the spec checks and the pre-registered loss terms (docs/identification.md),
on synthetic per-run figures (no simulation)."""

from __future__ import annotations

import math

import pytest

from aidm.experiments import identify as I
from aidm.experiments import validate as V


def test_shipped_specs_parse():
    for name in ("stage1", "train"):
        spec = I.load_identify(name)
        assert spec.candidates[0].name == "base"
        assert len({c.name for c in spec.candidates}) == len(spec.candidates)


@pytest.mark.parametrize("data,field", [
    ({"stage": "grid", "candidates": [{"name": "base"}]}, "stage"),
    ({"candidates": [{"name": "base"}, {"name": "base"}]}, "candidates"),
    ({"candidates": [{"name": "x", "overrides": {"preferences.nope": 1}}]}, "candidates.x.overrides"),
    ({"candidates": [{"name": "x", "overrides": {"preferences.collision_gate": "ahead"}}]}, "collision_gate"),
    ({"seeds": 0, "candidates": [{"name": "base"}]}, "seeds"),
    ({"candidates": []}, "candidates"),
    ({"candidates": [{"name": "base"}], "extra": 1}, "extra"),
])
def test_bad_specs_are_refused_naming_the_field(data, field):
    with pytest.raises(I.IdentifyError, match=field):
        I.parse_identify(data)


def _figs_like_the_deposit(n: int = 3):
    dep = I.deposit_phases()
    figs = []
    for exp, (speed, gap) in V.EVIDENCE_CONDITIONS.items():
        for r in range(n):
            f = I.RunFigures(speed, gap, r, replan_after_onset=dep[exp]["replan_after_onset"])
            f.increments = {q: float(sorted(dep[exp][q])[len(dep[exp][q]) // 2]) if len(dep[exp][q]) % 2 else
                            float((sorted(dep[exp][q])[len(dep[exp][q]) // 2 - 1] + sorted(dep[exp][q])[len(dep[exp][q]) // 2]) / 2)
                            for q in I.PHASES}
            figs.append(f)
    return figs, dep


def test_s1_is_zero_for_runs_that_equal_the_deposit():
    figs, dep = _figs_like_the_deposit()
    terms = I.s1_terms(I._by_condition(figs), range(3), dep)
    assert len(terms) == 8
    assert all(v == pytest.approx(0.0, abs=1e-12) for v in terms.values())


def test_s1_terms_scale_as_registered():
    figs, dep = _figs_like_the_deposit()
    for f in figs:
        if (f.speed, f.gap) == V.EVIDENCE_CONDITIONS[22]:
            f.increments = {q: v * math.e for q, v in f.increments.items()}  # a factor e off costs 1
            f.replan_after_onset = f.replan_after_onset - 0.2  # one step early costs 1
    terms = I.s1_terms(I._by_condition(figs), range(3), dep)
    for q in I.PHASES:
        assert terms[f"e22.{q}"] == pytest.approx(1.0)
        assert terms[f"e4.{q}"] == pytest.approx(0.0, abs=1e-12)
    assert terms["e22.replan"] == pytest.approx(1.0)
    assert I.losses(I._by_condition(figs), range(3), "s1", dep)["S1"] == pytest.approx(4 / 8)


def test_missing_runs_cost_the_registered_maximum():
    dep = I.deposit_phases()
    terms = I.s1_terms({}, range(3), dep)
    assert terms["e22.pre"] == pytest.approx(math.log(10))
    assert terms["e4.replan"] == pytest.approx(5.0)


def test_grid_terms_are_zero_inside_the_deposit_range_and_scaled_outside():
    targets = V._targets()
    figs = []
    for gap in V.GAPS:
        for speed in I.TRAIN_SPEEDS:
            tg = targets[(speed, gap)]
            lo, _hi = V._target_range(tg["replan_after_onset_s"])
            shares = {c: float(tg[c]) for c in V.OUTCOME_CLASSES}
            # 32 runs whose outcome shares are the deposit's (its shares are multiples of 1/32)
            outcomes = [c for c, p in shares.items() for _ in range(round(p * 32))]
            outcomes += ["brake_only"] * (32 - len(outcomes))
            for r, o in enumerate(outcomes):
                figs.append(I.RunFigures(speed, gap, r, replan_after_onset=lo, outcome=o))
    terms = I.grid_terms(I._by_condition(figs), range(32), I.TRAIN_SPEEDS)
    assert len(terms) == 28
    assert max(terms.values()) < 0.2  # rounding of shares to 1/32 only
    for f in figs:
        f.replan_after_onset -= 0.4
    late = I.grid_terms(I._by_condition(figs), range(32), I.TRAIN_SPEEDS)
    assert all(late[k] == pytest.approx(2.0) for k in late if k.endswith(".replan"))


def test_identify_on_an_empty_store_reports_n_zero(tmp_path):
    spec = I.parse_identify({"seeds": 2, "bootstrap": 5, "candidates": [{"name": "base"}, {"name": "C2", "overrides": {"preferences.severity_form": "handbook"}}]})
    res = I.identify(spec, tmp_path, run=False)
    assert [r.name for r in res] == ["base", "C2"]
    assert all(sum(r.n.values()) == 0 for r in res)
    paths = I.write_outputs(spec, res, tmp_path)
    assert paths["csv"].read_text().splitlines()[0].startswith("candidate,")


def test_cli_bad_input_is_one_line_exit_2(tmp_path):
    from typer.testing import CliRunner

    from aidm.cli.main import app

    r = CliRunner().invoke(app, ["identify", str(tmp_path / "nosuch.toml")])
    assert r.exit_code == 2
    r = CliRunner().invoke(app, ["identify", "stage1", "--only", "C99", "--results", str(tmp_path / "x")])
    assert r.exit_code == 2


def test_reference_candidate(tmp_path):
    spec = I.parse_identify({"seeds": 2, "bootstrap": 3, "candidates": [
        {"name": "base"}, {"name": "C3", "overrides": {"preferences.safety_after_collision": False}},
        {"name": "C3+C9c", "overrides": {"preferences.safety_after_collision": False, "planner.extension_sampling": "acceleration-only"}}]})
    res = I.identify(spec, tmp_path, run=False, only=["C3+C9c"], reference="C3")
    assert [r.name for r in res] == ["C3", "C3+C9c"]  # the reference is scored with the chosen ones
    assert res[0].diff["S1"] == 0.0
    with pytest.raises(I.IdentifyError, match="reference"):
        I.identify(spec, tmp_path, run=False, reference="C9")
