"""``aidm identify``: the spec checks and the pre-registered loss terms (docs/identification.md),
on synthetic per-run figures (no simulation)."""

from __future__ import annotations

import math

import numpy as np

import pytest

from aidm.experiments import identify as I
from aidm.experiments import validate as V


def test_shipped_specs_parse():
    for name in ("stage1", "train", "validation"):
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


# ----------------------------------------------------------------------------- the validation stage


def _validation_figs_at_the_references(n_lat: int = 64):
    """Synthetic runs whose validation figures equal the references: the even-numbered grid at
    the deposit's first re-plan and outcome shares, the lateral incursion at the deposit's
    collision counts of 64, the intersection at the humans' counts and median brake RTs, the
    benign control inside its bands."""
    from aidm.analysis import human

    targets = V._targets()
    figs = []
    for gap in V.GAPS:
        for speed in I.VALIDATION_SPEEDS:
            tg = targets[(speed, gap)]
            lo, _hi = V._target_range(tg["replan_after_onset_s"])
            outcomes = [c for c in V.OUTCOME_CLASSES for _ in range(round(float(tg[c]) * 32))]
            outcomes += ["brake_only"] * (32 - len(outcomes))
            figs += [I.RunFigures(speed, gap, r, replan_after_onset=lo, outcome=o) for r, o in enumerate(outcomes)]
    lat = V._lateral_targets()
    for variant, policies in I.LATERAL_CASES:
        for inc in I.INCURSIONS:
            k = round(float(lat[(inc, policies)]["collision"]) * n_lat)
            figs += [I.RunFigures(None, None, r, outcome="collision" if r < k else "passed_left", scenario="lateral-incursion",
                                  variant=variant, scenario_variant=inc) for r in range(n_lat)]
    outcomes, pct = human.intersection_outcomes(), human.rt_percentiles("intersection")
    for v in I.INTERSECTION_VARIANTS:
        hk, hn = int(outcomes[v].counts["collision"]), int(outcomes[v].n)
        figs += [I.RunFigures(15.5, None, r, outcome="collision" if r < hk else "stopped", scenario="intersection",
                              scenario_variant=v, brake_rt=pct[(v, "brake")].median) for r in range(hn)]
    figs += [I.RunFigures(None, None, r, scenario="benign", left_band=False) for r in range(4)]
    return figs


class _Metric:
    def __init__(self, mean):
        self.mean = mean


def _paper_metrics(monkeypatch, shift: dict[str, float] | None = None):
    from aidm import scenario_kinds

    shift = shift or {}
    monkeypatch.setattr(scenario_kinds, "all_metrics",
                        lambda rows, rng, n_samples: {k: _Metric(p + shift.get(k, 0.0)) for k, p in V.FIG6_PAPER.items()})


def test_validation_terms_are_44_and_zero_at_the_references(monkeypatch):
    _paper_metrics(monkeypatch)
    by = I._by_condition(_validation_figs_at_the_references())
    idx = I.ValidationIndex(tuple(range(32)), tuple(range(64)), tuple(range(4)))
    terms = I.validation_terms(by, idx)
    assert len(terms) == 44  # 28 grid + 6 lateral + 4 intersection + 1 benign + 5 Fig. 6
    assert max(terms.values()) < 0.2  # the grid's shares rounded to 1/32, the lateral's to 1/64
    assert all(terms[k] == pytest.approx(0.0, abs=1e-12) for k in terms if k.startswith(("intersection", "benign", "fig6")))
    assert I.losses(by, idx, "validation", None)["L_val"] == pytest.approx(float(sum(terms.values()) / 44))


def test_validation_terms_scale_as_registered(monkeypatch):
    _paper_metrics(monkeypatch, {"I_rt": 0.05, "W_intersection": -0.9})  # one bound off, two bounds off
    figs = _validation_figs_at_the_references()
    for f in figs:
        if f.scenario == "intersection" and f.scenario_variant == "rs":
            f.brake_rt += 0.2  # 0.2 s off costs 1
        if f.scenario == "benign" and f.repetition == 0:
            f.left_band = True  # 1 of 4 runs out of band: 0.25 / 0.10
        if f.scenario == "lateral-incursion" and f.variant == "full" and f.scenario_variant == "steep" and f.repetition < 32:
            f.outcome = "collision"  # 32 / 64 against the deposit's 0: 5
    idx = I.ValidationIndex(tuple(range(32)), tuple(range(64)), tuple(range(4)))
    terms = I.validation_terms(I._by_condition(figs), idx)
    assert terms["intersection.rs.brake_rt"] == pytest.approx(1.0)
    assert terms["intersection.rns.brake_rt"] == pytest.approx(0.0, abs=1e-12)
    assert terms["benign.left_band"] == pytest.approx(2.5)
    assert terms["lateral.full.steep"] == pytest.approx(5.0)
    assert terms["fig6.I_rt"] == pytest.approx(1.0)
    assert terms["fig6.W_intersection"] == pytest.approx(2.0)


def test_validation_terms_missing_runs_cost_the_maximum():
    idx = I.ValidationIndex.full(2)
    terms = I.validation_terms({}, idx)
    assert len(terms) == 44
    assert all(terms[k] == I.MISSING_TERM for k in terms if not k.startswith("exp"))


def test_validation_index_sizes_and_common_draws():
    a = I.ValidationIndex.draw(np.random.default_rng(0), 16)
    b = I.ValidationIndex.draw(np.random.default_rng(0), 16)
    assert a == b  # the same draws for every candidate
    assert (len(a.n), len(a.lateral), len(a.benign)) == (16, 32, 4)
    assert max(a.lateral) < 32 and max(a.n) < 16
    assert I.ValidationIndex.full(16).benign == (0, 1, 2, 3)


def test_validation_stage_blocks_are_aidm_validates():
    spec = I.parse_identify({"stage": "validation", "seeds": 4, "candidates": [{"name": "base"}]})
    blocks = I.blocks_of(spec.stage, spec.seeds)
    assert blocks == V.validation_blocks(4, I.VALIDATION_SECTIONS)
    assert [b["scenario"] for b in blocks] == ["front-to-rear", "lateral-incursion", "intersection", "benign"]
    assert [b["repetitions"] for b in blocks] == [4, 8, 4, 4]
