"""Sensitivity analysis and fitting (docs/sensitivity.md, docs/fitting.md): the one-at-a-time
profiles and their Figs. 7-8 views, the SALib wiring on analytic functions with known indices,
global designs as ordinary sweeps, and ``aidm fit`` on a cheap synthetic objective (known
optimum, resume after SIGKILL). Nothing here simulates the driver except the one ``slow`` test.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

pytest.importorskip("SALib")
pytest.importorskip("optuna")

from aidm.analysis import human  # noqa: E402
from aidm.analysis import statistics as S  # noqa: E402
from aidm import scenario_kinds as K
from aidm.cli import app  # noqa: E402
from aidm.experiments import SpecError, Store, expand, load_spec, parse_spec  # noqa: E402
from aidm.experiments import gsa  # noqa: E402
from aidm.experiments.expand import resolve_params  # noqa: E402
from aidm.experiments.fit import FitError, load_fit, parse_fit, run_fit  # noqa: E402
from aidm.experiments.ranges import TUNED, ParamRange, range_problems  # noqa: E402
from aidm.seeding import run_seed  # noqa: E402
from aidm.viz import experiment_figures as F  # noqa: E402

runner = CliRunner()


# ----------------------------------------------------------------------------- one-at-a-time profiles


def test_sensitivity_quick_is_the_full_grid_with_fewer_runs():
    full = load_spec("sensitivity")
    quick = load_spec("sensitivity-quick")
    assert [s.model_dump() for s in quick.spec.sweeps] == [s.model_dump() for s in full.spec.sweeps]  # the same 54 settings
    runs = expand(quick)
    assert len(runs) == 385 and len({r.param_set for r in runs}) == 55
    # the full spec's runs at quick's conditions and first repetition are quick's runs (the
    # 70 400-run expansion itself is checked through the CLI's --dry-run below)
    import tomllib

    data = tomllib.loads(Path(full.source).read_text())
    for block, qb in zip(data["blocks"], quick.spec.blocks):
        block["grid"], block["repetitions"] = qb.grid, 1
    same = parse_spec(data, source="sensitivity at quick's conditions", default_name="sensitivity")
    assert {r.run_key for r in expand(same)} == {r.run_key for r in runs}  # a sensitivity sweep reuses them


def test_sensitivity_dry_run_lists_70400_runs_and_profiles_exist():
    result = runner.invoke(app, ["run", "sensitivity", "--dry-run"])
    assert result.exit_code == 0, result.output
    assert "70400 runs" in result.stdout
    from aidm.cli.sweep import PROFILES

    assert {"sensitivity", "sensitivity-quick"} <= set(PROFILES)


def _metric(key, samples):
    samples = np.asarray(samples, dtype=float)
    return S.MetricResult(key=key, label=K.METRICS[key][0], unit="s", mean=float(samples.mean()), sd=float(samples.std(ddof=1)),
                          n=10, samples=samples)


def test_sensitivity_boxplots_mark_published_and_highlight_snr():
    rng = np.random.default_rng(0)
    default = {"W_lateral": _metric("W_lateral", rng.normal(0.5, 0.05, 500))}
    table = {
        "preferences.g_collision=-3000": {"W_lateral": _metric("W_lateral", rng.normal(1.5, 0.05, 500))},  # SNR ~ 14
        "preferences.g_collision=-20000": {"W_lateral": _metric("W_lateral", rng.normal(0.52, 0.05, 500))},  # SNR ~ 0.3
    }
    fig = F.sensitivity_boxplots(table, default, published={"preferences.g_collision": -10000.0})
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels == ["-20000", "-10000", "-3000"]  # the published value in its place among the tested ones
    faces = [tuple(round(c, 2) for c in p.get_facecolor()[:3]) for p in ax.patches]
    import matplotlib.colors as mc

    orange, grey, blue = (tuple(round(c, 2) for c in mc.to_rgb(x)) for x in ("tab:orange", "0.6", F.MODEL_COLOUR))
    assert faces == [blue, grey, orange]
    assert any(t.get_text().startswith("*+") for t in ax.texts)  # the SNR of the meaningful difference
    assert any(line.get_linestyle() == "--" for line in ax.get_lines())  # the dashed line at the published value
    assert F.png_bytes(fig).startswith(b"\x89PNG")


def test_report_shows_fig7_and_fig8_views_and_skips_design_points(tmp_path):
    import base64
    import re

    import pyarrow as pa
    import pyarrow.parquet as pq

    from aidm.experiments.store import SUMMARY_SCHEMA
    from aidm.viz import report as R

    rng = np.random.default_rng(1)
    pct = human.rt_percentiles("lateral-incursion")
    rows = []
    cfg = json.dumps({"preset": "published", "variant": "full", "driver": {"accumulator": {"log10_rate": -5.95},
                                                                          "preferences": {"g_collision": -10000.0}}})
    sets = {"default": 0.0, "accumulator.log10_rate=-6.55": 1.5, "accumulator.log10_rate=-5.35": -0.3,
            "preferences.g_collision=-3000": 0.05, "morris-0001": 3.0}
    for label, shift in sets.items():
        for sv in ("steep", "medium", "shallow"):
            for rep in range(6):
                rows.append({"run_key": f"{label}-{sv}-{rep}", "spec": "t", "scenario": "lateral-incursion", "scenario_variant": sv,
                             "variant": "full", "param_set": label, "repetition": rep, "seed": rep, "status": "ok",
                             "outcome": "passed_left", "brake_rt": float(pct[(sv, "brake")].median + shift + rng.normal(0, 0.1)),
                             "steer_rt": float(pct[(sv, "steer")].median + shift + rng.normal(0, 0.1)), "collided": False,
                             "departed": False, "wall_s": 1.0, "version": "0", "config_json": cfg})
    store = tmp_path / "res"
    (store / "summaries").mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(rows, schema=SUMMARY_SCHEMA), store / "summaries" / "all.parquet")
    out = R.build_report(store, tmp_path / "r.html", n_samples=200, seed=0)
    text = out.read_text()
    alts = re.findall(r'<img alt="([^"]+)" src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    names = [a for a, _ in alts]
    assert "sensitivity full" in names and "sensitivity full (preferences)" in names
    sens = text[text.index("<h2>Sensitivity analysis</h2>"):]
    sens = sens[:sens.index("<h2>", 5)]
    assert "morris-0001" not in sens and "accumulator.log10_rate=-6.55" in sens  # a design point is no one-at-a-time setting
    assert "accumulator.log10_rate=-6.55" in text and "SNR" in text
    png = dict(alts)["sensitivity full"]
    assert base64.b64decode(png).startswith(b"\x89PNG")


# ----------------------------------------------------------------------------- SALib wiring


def _design(method: str, k: int, **kw) -> gsa.GlobalDesign:
    params = [p.model_dump() for p in TUNED[:k]]
    return gsa.parse_design({"method": method, "parameters": params, **kw})


def test_morris_on_a_linear_function_gives_its_coefficients():
    gd = _design("morris", 4, trajectories=12, levels=4, seed=3)
    unit = gsa.sample(gd)
    coef = np.array([2.0, -1.0, 0.5, 0.0])
    y = unit @ coef
    per = gsa.analyse_outputs(gd, unit, {"y": y})["y"]
    got = {r["param"]: r for r in per["indices"]}
    for name, c in zip([p.param for p in TUNED[:4]], coef):
        r = got[name]
        assert r["mu_star"] == pytest.approx(abs(c), abs=1e-9) and r["mu"] == pytest.approx(c, abs=1e-9)
        assert r["sigma"] == pytest.approx(0.0, abs=1e-9) and r["sigma_high"] == pytest.approx(0.0, abs=1e-9)
        assert r["mu_star_low"] <= r["mu_star"] <= r["mu_star_high"]
    assert per["trajectories_used"] == 12


def test_morris_sigma_shows_an_interaction_and_skips_incomplete_trajectories():
    gd = _design("morris", 3, trajectories=20, levels=4, seed=1)
    unit = gsa.sample(gd)
    y = unit[:, 0] * unit[:, 1]  # no main effect of its own for either without the other: interaction
    y[5] = np.nan  # one trajectory has a missing output at one point
    per = gsa.analyse_outputs(gd, unit, {"y": y})["y"]
    r = {x["param"]: x for x in per["indices"]}
    a, b, c = (p.param for p in TUNED[:3])
    assert r[a]["sigma"] > 0.1 and r[b]["sigma"] > 0.1 and r[c]["mu_star"] == pytest.approx(0.0)
    assert per["trajectories_used"] == 19


def test_sobol_on_ishigami_recovers_the_known_indices():
    gd = _design("sobol", 3, samples=1024, seed=0, resamples=200)
    unit = gsa.sample(gd)
    x = -np.pi + 2 * np.pi * unit
    y = np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])
    per = gsa.analyse_outputs(gd, unit, {"y": y})["y"]
    s1 = [r["S1"] for r in per["indices"]]
    st = [r["ST"] for r in per["indices"]]
    assert s1 == pytest.approx([0.314, 0.442, 0.0], abs=0.05)
    assert st == pytest.approx([0.558, 0.442, 0.244], abs=0.05)
    assert all(r["ST_conf"] > 0 for r in per["indices"])


# ----------------------------------------------------------------------------- designs as sweeps


def test_morris_spec_expands_into_ordinary_paired_runs():
    loaded = load_spec("sensitivity-morris")
    runs = expand(loaded)
    assert len(runs) == 141 and len(loaded.spec.param_sets) == 140
    labels = {r.param_set for r in runs}
    assert "default" in labels and all(gsa.is_design_label(x) for x in labels - {"default"})
    by_cond = {}
    for r in runs:  # common random numbers: every point of a condition has the unchanged configuration's seed
        by_cond.setdefault(r.scenario.name, set()).add(r.seed)
    assert all(len(s) == 1 for s in by_cond.values())
    medium = next(r for r in runs if r.param_set == "default" and r.scenario_kwargs["variant"] == "medium")
    assert medium.seed == run_seed(medium.scenario.name, medium.scenario.condition, "full", 0)
    for r in runs:
        p = r.params
        assert -6.55 <= p.accumulator.log10_rate <= -5.35 and 30 <= p.planner.n_policies <= 300
        assert isinstance(p.planner.n_policies, int) and -30000 <= p.preferences.g_collision <= -3000
        assert p.prediction.w_sd_model == pytest.approx(0.4575 * p.prediction.a_sd_model / 3.0)  # sigma_omega,0 along
    design = gsa.design_of(loaded)
    assert design.unit.shape == (140, 13) and len(design.labels) == 140


def _gsa_spec(extra: str, tmp_path: Path, name="g") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'name = "{name}"\n{extra}\n[[blocks]]\nscenario = "lateral-incursion"\n[blocks.grid]\nvariant = ["medium"]\n')
    return path


@pytest.mark.parametrize("extra, needle", [
    ('[global_sensitivity]\n[[global_sensitivity.parameters]]\nparam = "planner.n_polices"\nlow = 10\nhigh = 20\n',
     "global_sensitivity.parameters[0].param: unknown parameter 'planner.n_polices'"),
    ('[global_sensitivity]\n[[global_sensitivity.parameters]]\nparam = "planner.n_policies"\nlow = 0\nhigh = 20\n',
     "global_sensitivity.parameters[0].low: 0 is outside the valid range of planner.n_policies (>= 1)"),
    ('[global_sensitivity]\n[[global_sensitivity.parameters]]\nparam = "preferences.g_collision"\nlow = -100.0\nhigh = 100.0\n',
     "global_sensitivity.parameters[0].high: 100 is outside the valid range of preferences.g_collision (< 0)"),
    ('[global_sensitivity]\nparameters = []\n', "global_sensitivity.parameters: give at least one parameter"),
    ('[global_sensitivity]\nmetrics = []\n', "global_sensitivity.metrics: give at least one metric"),
    ('[global_sensitivity]\nmetrics = ["I_rt"]\n', "global_sensitivity.metrics: I_rt needs front-to-rear runs"),
    ('[global_sensitivity]\nmethod = "fast"\n', "global_sensitivity.method:"),
    ('[global_sensitivity]\ntrajectory = 4\n', "global_sensitivity.trajectory: unknown key"),
    ('[global_sensitivity]\n[[sweeps]]\nparam = "planner.n_policies"\nvalues = [30]\n', "takes no param_sets or sweeps"),
])
def test_bad_global_specs_are_refused_with_one_line(tmp_path, extra, needle):
    path = _gsa_spec(extra, tmp_path)
    with pytest.raises(SpecError) as err:
        load_spec(path)
    assert needle in str(err.value) and "\n" not in str(err.value), str(err.value)
    result = runner.invoke(app, ["gsa", str(path), "--results", str(tmp_path / "r")])
    assert result.exit_code == 2 and result.stderr.count("\n") == 1 and needle in result.stderr, result.stderr
    assert not (tmp_path / "r").exists()


def test_range_problems():
    assert range_problems(ParamRange(param="planner.n_policies", low=10, high=20.5))[0][0] == "high"
    assert range_problems(ParamRange(param="planner.pedals.enabled", low=0, high=1))[0][0] == "param"
    assert range_problems(ParamRange(param="preferences.g_collision", low=-3.0, high=-30.0))[0][0] == "high"
    assert range_problems(ParamRange(param="accumulator.log10_rate", low=-7.0, high=1.0, log=True))[0][0] == "log"
    r = ParamRange(param="preferences.g_collision", low=-30000.0, high=-3000.0, log=True)
    assert range_problems(r) == [] and r.value(0.0) == -30000.0 and r.value(1.0) == -3000.0
    assert r.value(0.5) == pytest.approx(-np.sqrt(30000 * 3000)) and r.unit(r.value(0.3)) == pytest.approx(0.3)


def test_gsa_analysis_of_stored_runs_and_the_report_section(tmp_path):
    """A 2-parameter Morris design on the lateral incursion whose stored RTs depend on lambda
    only: mu* of lambda is large, of g_LC zero; outputs written; the report embeds them."""
    spec = _gsa_spec('[global_sensitivity]\ntrajectories = 6\nmetrics = ["W_lateral"]\nmetric_samples = 50\nresamples = 100\n'
                     '[[global_sensitivity.parameters]]\nparam = "accumulator.log10_rate"\nlow = -6.55\nhigh = -5.35\n'
                     '[[global_sensitivity.parameters]]\nparam = "preferences.g_lane_change"\nlow = -3000.0\nhigh = -300.0\nlog = true\n'
                     '[[blocks]]\nscenario = "lateral-incursion"\nrepetitions = 3\n[blocks.grid]\nvariant = ["steep", "shallow"]\n',
                     tmp_path)
    loaded = load_spec(spec)
    runs = expand(loaded)
    pct = human.rt_percentiles("lateral-incursion")
    with Store(tmp_path / "res") as store:
        for r in runs[2:]:  # two runs (of the unchanged configuration) not stored yet
            row = r.identity_row()
            sv = r.scenario_kwargs["variant"]
            shift = 2.0 * (r.params.accumulator.log10_rate + 5.95)  # earlier responses for a faster drift rate
            row.update(status="ok", outcome="passed_left", collided=False, departed=False, wall_s=0.1,
                       brake_rt=float(pct[(sv, "brake")].median - shift + 0.01 * r.repetition),
                       steer_rt=float(pct[(sv, "steer")].median - shift))
            store.write(row)
    result = gsa.analyse(loaded, tmp_path / "res")
    assert result["runs_missing"] == 2 and result["metrics"] == ["W_lateral"]
    ind = {r["param"]: r for r in result["results"]["W_lateral"]["indices"]}
    assert ind["accumulator.log10_rate"]["mu_star"] > 0.3
    assert ind["preferences.g_lane_change"]["mu_star"] == pytest.approx(0.0, abs=1e-9)
    paths = gsa.write_outputs(result, tmp_path / "res")
    assert json.loads(paths["json"].read_text())["method"] == "morris"
    assert paths["csv"].read_text().startswith("metric,label,param,mu,mu_star")
    assert paths["png"].read_bytes().startswith(b"\x89PNG")
    html = gsa.report_section(tmp_path / "res")
    assert "μ*" in html and "accumulator.log10_rate" in html and 'alt="global sensitivity"' in html


# ----------------------------------------------------------------------------- fit specs


SYNTHETIC = """
name = "syn"
objective = "synthetic"
evaluations = {evaluations}
repetitions = 4
seed = {seed}
synthetic_seconds = {seconds}
[[parameters]]
param = "accumulator.log10_rate"
low = -6.55
high = -5.35
[[parameters]]
param = "preferences.g_collision"
low = -30000.0
high = -3000.0
log = true
[[loss]]
metric = "synthetic"
[synthetic_optimum]
"accumulator.log10_rate" = -6.2
"preferences.g_collision" = -6000.0
"""


def _syn(tmp_path: Path, evaluations=40, seed=0, seconds=0.0) -> Path:
    path = tmp_path / "syn.toml"
    path.write_text(SYNTHETIC.format(evaluations=evaluations, seed=seed, seconds=seconds))
    return path


def test_fit_recovers_the_known_optimum_of_a_synthetic_objective(tmp_path):
    spec, name, base = load_fit(_syn(tmp_path))
    out = run_fit(spec, name, base, tmp_path / "res", log=lambda s: None)
    assert out.completed == 40 and out.evaluated == 40
    best = out.best["values"]
    r0, r1 = spec.parameters
    assert abs(r0.unit(best["accumulator.log10_rate"]) - r0.unit(-6.2)) < 0.1
    assert abs(r1.unit(best["preferences.g_collision"]) - r1.unit(-6000.0)) < 0.1
    # the best beats the published preset on training and on held-out validation draws
    fin = out.final
    assert fin["training"]["best"]["synthetic"]["mean"] < fin["training"]["published"]["synthetic"]["mean"]
    assert fin["validation"]["best"]["synthetic"]["mean"] < fin["validation"]["published"]["synthetic"]["mean"]
    for f in ("best", "history", "search", "json", "markdown"):
        assert out.files[f].is_file()
    assert (tmp_path / "res" / "history.csv").read_text().count("\n") == 41
    # best.toml is a --config file
    result = runner.invoke(app, ["config", "show", "--config", str(out.files["best"]), "--format", "json"])
    assert result.exit_code == 0, result.output
    driver = json.loads(result.stdout)["driver"]
    assert driver["accumulator"]["log10_rate"] == pytest.approx(best["accumulator.log10_rate"])
    assert driver["preferences"]["g_collision"] == pytest.approx(best["preferences.g_collision"])
    # a finished fit reruns nothing; more evaluations extend the same study
    again = run_fit(spec, name, base, tmp_path / "res", log=lambda s: None)
    assert again.evaluated == 0 and again.completed == 40
    more, _, _ = load_fit(_syn(tmp_path, evaluations=45))
    assert run_fit(more, name, base, tmp_path / "res", log=lambda s: None).evaluated == 5


def test_a_fit_folder_refuses_another_fit(tmp_path):
    spec, name, base = load_fit(_syn(tmp_path, evaluations=3))
    run_fit(spec, name, base, tmp_path / "res", log=lambda s: None)
    other, _, _ = load_fit(_syn(tmp_path, evaluations=3, seed=7))
    with pytest.raises(FitError, match="holds the study of another fit"):
        run_fit(other, name, base, tmp_path / "res", log=lambda s: None)


def _completed_in_storage(path: Path) -> list[dict]:
    con = sqlite3.connect(path)
    try:
        ids = [r[0] for r in con.execute("SELECT trial_id FROM trials WHERE state = 'COMPLETE'")]
        out = []
        for tid in ids:
            attrs = dict(con.execute("SELECT key, value_json FROM trial_user_attributes WHERE trial_id = ?", (tid,)).fetchall())
            out.append(json.loads(attrs["values"]))
        return out
    finally:
        con.close()


def test_a_sigkilled_fit_resumes_without_repeating_finished_evaluations(tmp_path):
    spec_path = _syn(tmp_path, evaluations=14, seconds=0.4)
    res = tmp_path / "res"
    log = res / "evaluations.jsonl"
    cmd = [sys.executable, "-m", "aidm.cli", "fit", str(spec_path), "--results", str(res)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if log.exists() and log.read_text().count("\n") >= 5:
                break
            time.sleep(0.1)
        else:
            pytest.fail("the fit did not get going")
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
        proc.stdout.close()
        proc.stderr.close()
    before = _completed_in_storage(res / "study.sqlite3")
    lines_before = log.read_text().count("\n")
    assert 4 <= len(before) <= lines_before < 14  # (an evaluation may be logged but not yet told to the study)
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    records = [json.loads(line) for line in log.read_text().splitlines()]
    keys = [r["key"] for r in records]
    assert len(keys) == len(set(keys))  # no candidate was evaluated twice
    assert len(records) == 14  # one evaluation per trial: the logged-but-untold one was finished from the log
    after = _completed_in_storage(res / "study.sqlite3")
    assert len(after) == 14
    evaluated_after = [r["values"] for r in records[lines_before:]]
    assert not any(v in before for v in evaluated_after)  # finished evaluations were not repeated
    assert "best of 14 evaluations" in result.stdout


FIT_DRIVER = """
name = "f"
{top}
repetitions = 1
evaluations = 2
{params}
{loss}
[[training]]
scenario = "lateral-incursion"
[training.grid]
variant = ["medium"]
[[validation]]
scenario = "intersection"
[validation.grid]
variant = ["rs"]
speed = [15.5]
"""
PARAM_OK = '[[parameters]]\nparam = "accumulator.log10_rate"\nlow = -6.55\nhigh = -5.35\n'
LOSS_OK = '[[loss]]\nmetric = "W_lateral"\n'


@pytest.mark.parametrize("params, loss, needle", [
    (PARAM_OK, LOSS_OK + '[[training]]\nscenario = "front-to-rear"\nvariants = ["no-norms"]\n', "training[0].variants:"),
    ('[[parameters]]\nparam = "accumulator.log10_rat"\nlow = -6.5\nhigh = -5.0\n', LOSS_OK,
     "parameters[0].param: unknown parameter 'accumulator.log10_rat'"),
    ('[[parameters]]\nparam = "accumulator.log10_rate"\nlow = -25.0\nhigh = -5.0\n', LOSS_OK,
     "parameters[0].low: -25 is outside the valid range of accumulator.log10_rate (>= -20, <= 5)"),
    ('[[parameters]]\nparam = "planner.n_policies"\nlow = 0\nhigh = 50\n', LOSS_OK,
     "parameters[0].low: 0 is outside the valid range of planner.n_policies (>= 1)"),
    (PARAM_OK, "", "loss: the loss is empty"),
    (PARAM_OK, '[[loss]]\nmetric = "W_lateral"\nweight = 0.0\n', "loss[0].weight:"),
    (PARAM_OK, '[[loss]]\nmetric = "JSD_lateral"\n', "loss[0].metric: unknown or non-computable metric 'JSD_lateral'"),
    (PARAM_OK, '[[loss]]\nmetric = "W_intersection"\n', "loss[0].metric: W_intersection needs intersection runs"),
    ("", LOSS_OK, "parameters: give at least one parameter"),
    ('sampler = "bayes"', LOSS_OK, "sampler:"),
])
def test_bad_fit_specs_are_refused_with_one_line(tmp_path, params, loss, needle):
    path = tmp_path / "f.toml"
    top = params if not params.startswith("[[") and params else ""
    path.write_text(FIT_DRIVER.format(top=top, params=PARAM_OK if top else params, loss=loss))
    with pytest.raises(FitError) as err:
        load_fit(path)
    assert needle in str(err.value) and "\n" not in str(err.value), str(err.value)
    result = runner.invoke(app, ["fit", str(path), "--results", str(tmp_path / "r")])
    assert result.exit_code == 2 and result.stderr.count("\n") == 1 and needle in result.stderr, result.stderr
    assert not (tmp_path / "r").exists()


def test_fit_candidates_share_the_published_seeds(tmp_path):
    """Common random numbers: every candidate's run of a condition and repetition has the seed
    of the unchanged configuration (and so of `aidm simulate`), and a distinct run key."""
    from aidm.experiments.fit import DriverObjective

    path = tmp_path / "f.toml"
    path.write_text(FIT_DRIVER.format(top="", params=PARAM_OK, loss=LOSS_OK).replace("repetitions = 1", "repetitions = 3"))
    spec, name, base = load_fit(path)
    obj = DriverObjective(spec, name, base, tmp_path / "res")
    cands = [("trial-0000", {"accumulator.log10_rate": -6.4}), ("trial-0001", {"accumulator.log10_rate": -5.5})]
    runs = expand(obj.sweep_spec(spec.training, cands, spec.repetitions, True, "training"))
    assert len(runs) == 9
    seeds = {}
    for r in runs:
        seeds.setdefault(r.repetition, set()).add(r.seed)
        assert r.seed == run_seed(r.scenario.name, r.scenario.condition, "full", r.repetition)
    assert all(len(s) == 1 for s in seeds.values()) and len({r.run_key for r in runs}) == 9
    assert {r.params.accumulator.log10_rate for r in runs} == {-6.4, -5.5, -5.95}


def test_shipped_fit_plan(tmp_path):
    result = runner.invoke(app, ["fit", "lateral-incursion", "--dry-run"])
    assert result.exit_code == 0, result.output
    assert "runs per evaluation (training)" in result.stdout and "180" in result.stdout


@pytest.mark.slow
def test_a_tiny_driver_fit_end_to_end(tmp_path):
    """The driver objective through the in-process executor with the tiny driver (one compile)."""
    path = tmp_path / "f.toml"
    text = FIT_DRIVER.format(top="", params=PARAM_OK, loss=LOSS_OK).replace('name = "f"', 'name = "f"\nn_steps = 25\n' + (
        'overrides = {"belief.n_particles" = 8, "planner.n_policies" = 10, "planner.iterations_extend" = 2, '
        '"planner.iterations_replan" = 3, "prediction.horizon" = 8, "prediction.n_norm" = 4, "prediction.norm_horizon" = 4}'))
    path.write_text(text)
    spec, name, base = load_fit(path)
    out = run_fit(spec, name, base, tmp_path / "res", jobs=0, log=lambda s: None)
    assert out.completed == 2
    assert set(out.final) == {"training", "validation"}
    assert "W_lateral" in out.final["training"]["best"] and "JSD_intersection" in out.final["validation"]["published"]
    rows = [Store(tmp_path / "res").read_summary(k) for k in Store(tmp_path / "res").done_keys()]
    assert {r["param_set"] for r in rows} >= {"default", "trial-0000"}
