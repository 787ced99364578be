"""The ``aidm`` command line: input validation, configuration round trips, one tiny real run.

Only ``test_simulate_tiny_run_writes_trace_figure_and_record`` simulates (8 steps of a shrunken
driver); everything else is validation and runs in milliseconds.
"""

from __future__ import annotations

import json
import os
import stat
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import aidm
from conftest import tiny_driver_toml
from aidm.agent.presets import resolve
from aidm.cli import app
from aidm.config import ConfigInput, load_config, parse_set, resolve_config
from aidm.io import to_toml
from aidm.seeding import run_identity, run_seed
from aidm.sim.trace import read_parquet
from aidm.world.scenarios_lib import front_to_rear

runner = CliRunner()

# Same shapes as the mechanism tests' tiny driver (tests/conftest.py), so that a test session
# can share one compilation between them.
TINY_TOML = tiny_driver_toml()

SUMMARY_FIELDS = {
    "lead_onset_time", "perception_delay", "detection_prediction", "replan_times", "first_replan_after_onset",
    "brake_onset", "min_acceleration", "outcome", "collided", "departed",
}


def _write(tmp_path, text: str, name: str = "c.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


# --------------------------------------------------------------------------- seeding


def test_run_seed_is_stable_and_identity_based():
    cond = {"speed": 15.0, "gap": 1.5}
    seed = run_seed("front-to-rear", cond, "full", 0)
    assert seed == run_seed("front-to-rear", {"gap": 1.5, "speed": 15}, "full", 0)  # key order, int vs float
    assert 0 <= seed < 2**63
    others = {
        run_seed("front-to-rear", cond, "full", 1),
        run_seed("front-to-rear", cond, "no-norms", 0),
        run_seed("front-to-rear", {"speed": 20.0, "gap": 1.5}, "full", 0),
        run_seed("lateral-incursion", cond, "full", 0),
    }
    assert seed not in others and len(others) == 4
    # pinned: a change of the derivation would silently change every published run
    assert run_identity("front-to-rear", cond, "full", 0) == (
        '{"condition":{"gap":1.5,"speed":15.0},"repetition":0,"scenario":"front-to-rear","variant":"full"}'
    )
    assert seed == 1264415530519640427
    with pytest.raises(ValueError):
        run_seed("front-to-rear", cond, "full", -1)


# --------------------------------------------------------------------------- bad input

BAD_INPUTS = {
    "negative speed": (["--speed", "-1"], None, "speed"),
    "zero gap": (["--gap", "0"], None, "gap"),
    "nan speed": (["--speed", "nan"], None, "speed"),
    "speed not a number": (["--speed", "fast"], None, "speed"),
    "unknown option": (["--sped", "15"], None, "--sped"),
    "unknown variant": (["--variant", "no-such-variant"], None, "variant"),
    "unknown preset": (["--preset", "paper"], None, "preset"),
    "malformed toml": ([], "[driver.belief\nn_particles = 8\n", "config"),
    "unknown parameter key": ([], "[driver.belief]\nn_particle = 8\n", "belief.n_particle"),
    "unknown section": ([], "[driver.beliefs]\nn_particles = 8\n", "beliefs"),
    "unknown top-level key": ([], "[drivers.belief]\nn_particles = 8\n", "config.drivers"),
    "zero particles": ([], "[driver.belief]\nn_particles = 0\n", "belief.n_particles"),
    "wrong type": ([], '[driver.belief]\nn_particles = "many"\n', "belief.n_particles"),
    "section not a table": ([], "[driver]\nbelief = 3\n", "belief"),
    "bad user variant": (["--variant", "fast"], "[variants.fast.planner]\nn_policies = 0\n", "variants.fast.planner.n_policies"),
    "user variant shadows built-in": ([], "[variants.full.planner]\nn_policies = 5\n", "variants.full"),
    "missing config file": (["--config", "no/such/file.toml"], None, "config"),
    "variant name unusable in a file name": ([], '[variants."a/b".planner]\nn_policies = 5\n', "variants.a/b"),
    "--set without '='": (["--set", "belief.n_particles"], None, "set"),
    "--set without a section": (["--set", "n_particles=8"], None, "set"),
    "--set without a value": (["--set", "belief.n_particles="], None, "set belief.n_particles"),
    "--set of an unknown parameter": (["--set", "belief.n_particle=8"], None, "belief.n_particle"),
    "--set of a wrong type": (["--set", "prediction.n_norm=true"], None, "prediction.n_norm"),
    "--set of a wrong type as a string": (["--set", 'belief.n_particles="75"'], None, "belief.n_particles"),
    "--set out of range": (["--set", "belief.n_particles=0"], None, "belief.n_particles"),
    "--set of a section": (["--set", "driver.prediction=3"], None, "set"),
    "--set through a value": (["--set", "belief.n_particles.x=3"], None, "belief.n_particles"),
    "--set over a file's value": (["--set", "belief.n_particles.x=3"], "[driver.belief]\nn_particles = 8\n",
                                  "set belief.n_particles.x"),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_simulate_bad_input_exits_2_with_one_line_and_writes_nothing(case, tmp_path):
    args, toml_text, field = BAD_INPUTS[case]
    out = tmp_path / "out"
    argv = ["simulate", "front-to-rear", "--out", str(out), *args]
    if toml_text is not None:
        argv += ["--config", _write(tmp_path, toml_text)]
    result = runner.invoke(app, argv)
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"error: {field}: "), lines[0]
    assert result.stdout == ""
    assert not out.exists()


def test_simulate_rejects_an_output_path_that_is_a_file(tmp_path):
    out = tmp_path / "out"
    out.write_text("keep me")
    result = runner.invoke(app, ["simulate", "front-to-rear", "--out", str(out)])
    assert result.exit_code == 2 and result.stderr.startswith("error: out: ")
    assert out.read_text() == "keep me" and sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_bench_and_config_show_reject_bad_input(tmp_path):
    out = tmp_path / "bench.json"
    result = runner.invoke(app, ["bench", "--gap", "0", "--out", str(out)])
    assert result.exit_code == 2 and result.stderr.startswith("error: gap: ")
    assert not out.exists()
    result = runner.invoke(app, ["bench", "--scenario", "nowhere", "--out", str(out)])
    assert result.exit_code == 2 and result.stderr.startswith("error: scenario: ")
    result = runner.invoke(app, ["bench", "--scenario", "lateral-incursion", "--scenario-variant", "vertical", "--out", str(out)])
    assert result.exit_code == 2 and result.stderr.startswith("error: variant: ")
    # options another scenario does not have are refused, not silently ignored
    result = runner.invoke(app, ["bench", "--scenario", "lateral-incursion", "--gap", "2.0", "--out", str(out)])
    assert result.exit_code == 2 and result.stderr.startswith("error: gap: ")
    result = runner.invoke(app, ["bench", "--scenario", "lateral-incursion", "--speed", "12", "--out", str(out)])
    assert result.exit_code == 2 and result.stderr.startswith("error: speed: ")
    result = runner.invoke(app, ["bench", "--scenario", "intersection", "--speed", "-1", "--out", str(out)])
    assert result.exit_code == 2 and result.stderr.startswith("error: speed: ")
    assert not out.exists()
    result = runner.invoke(app, ["config", "show", "--variant", "nope"])
    assert result.exit_code == 2 and result.stderr.startswith("error: variant: ")
    result = runner.invoke(app, ["config", "show", "--format", "yaml"])
    assert result.exit_code == 2 and result.stderr.startswith("error: format: ")


def test_bench_times_the_scenario_it_is_given(tmp_path):
    """aidm bench --scenario lateral-incursion times that scenario's steps (the record names it)."""
    out = tmp_path / "bench.json"
    result = runner.invoke(app, ["bench", "--scenario", "lateral-incursion", "--scenario-variant", "steep", "--steps", "4",
                                 "--config", _write(tmp_path, TINY_TOML), "--out", str(out)])
    assert result.exit_code == 0, result.output + str(result.exception)
    record = json.loads(out.read_text())
    assert record["scenario"]["name"] == "lateral-incursion-steep" and record["scenario"]["n_steps"] == 4
    assert record["sizes"]["n_particles"] == 8
    assert record["extend"]["count"] + record["replan"]["count"] == 4


# --------------------------------------------------------------------------- configuration


@pytest.mark.parametrize("preset,variant", [("published", "full"), ("documented", "no-norms"), ("published", "no-pedal-constraints")])
def test_config_show_round_trips(preset, variant, tmp_path):
    result = runner.invoke(app, ["config", "show", "--preset", preset, "--variant", variant])
    assert result.exit_code == 0, result.output
    shown = tmp_path / "shown.toml"
    shown.write_text(result.stdout)
    sc = front_to_rear(15.0, 1.5)
    expected = resolve(preset, variant, None, sc.driver_overrides)
    # the file alone (preset and variant inside it) gives the same parameters ...
    assert resolve_config(None, None, load_config(shown), sc)[2] == expected
    # ... and so does its driver table under the default preset and variant
    driver_only = tmp_path / "driver.toml"
    driver_only.write_text(to_toml({"driver": tomllib.loads(result.stdout)["driver"]}))
    assert resolve_config(None, None, load_config(driver_only), sc)[2] == expected
    # printing the shown file again is a fixed point
    again = runner.invoke(app, ["config", "show", "--config", str(shown)])
    assert again.stdout == result.stdout


def test_config_show_json_and_user_variants(tmp_path):
    cfg = _write(tmp_path, "variant = 'patient'\n[variants.patient.preferences]\nt_react = 1.5\n")
    result = runner.invoke(app, ["config", "show", "--config", cfg, "--format", "json"])
    assert result.exit_code == 0, result.output
    rec = json.loads(result.stdout)
    assert rec["variant"] == "patient" and rec["variants"] == {"patient": {"preferences": {"t_react": 1.5}}}
    assert rec["driver"]["preferences"]["t_react"] == 1.5
    assert rec["driver"]["planner"]["pedals"]["brake_apply_step"] == "inf"  # valid JSON, read back by pydantic
    assert rec["driver"]["prediction"]["w_sd_model"] == 0.0045  # the front-to-rear override of the published preset
    json_cfg = tmp_path / "cfg.json"
    json_cfg.write_text(result.stdout)
    sc = front_to_rear(15.0, 1.5)
    assert resolve_config(None, None, load_config(json_cfg), sc)[2].preferences.t_react == 1.5
    # the command line wins over the file
    assert resolve_config(None, "full", load_config(json_cfg), sc)[1] == "full"


def test_parse_set_reads_toml_values_and_bare_strings():
    assert parse_set("belief.n_particles=75") == (("belief", "n_particles"), 75)
    assert parse_set("perception.looming_threshold = 2e-3") == (("perception", "looming_threshold"), 0.002)
    assert parse_set("planner.pedals.enabled=false") == (("planner", "pedals", "enabled"), False)
    assert parse_set("planner.pedals.brake_apply_step=inf") == (("planner", "pedals", "brake_apply_step"), float("inf"))
    assert parse_set("driver.prediction.norm_projection=held-steering-angle") == (
        ("prediction", "norm_projection"), "held-steering-angle")
    assert parse_set('planner.elite_statistics="raw"') == (("planner", "elite_statistics"), "raw")
    assert parse_set("accumulator.log10_rate=-5.8") == (("accumulator", "log10_rate"), -5.8)


def test_set_overrides_the_file_in_order_and_is_recorded(tmp_path):
    cfg = _write(tmp_path, "[driver.belief]\nn_particles = 8\n[driver.planner]\nn_policies = 10\n")
    argv = ["config", "show", "--format", "json", "--config", cfg, "--set", "belief.n_particles=12",
            "--set", "prediction.norm_projection=held-steering-angle", "--set", "belief.n_particles=16",
            "--set", "planner.pedals.enabled=false"]
    result = runner.invoke(app, argv)
    assert result.exit_code == 0, result.output
    driver = json.loads(result.stdout)["driver"]
    assert driver["belief"]["n_particles"] == 16  # the last --set wins, and --set wins over the file
    assert driver["planner"]["n_policies"] == 10  # the file's other values stay
    assert driver["prediction"]["norm_projection"] == "held-steering-angle"
    assert driver["planner"]["pedals"]["enabled"] is False
    assert driver["planner"]["pedals"]["hold_steps"] == 1  # a nested --set keeps the section's other fields
    # the same through the Python entry points, without mutating what the file gave
    source = ConfigInput(Path(cfg), ("belief.n_particles=12",))
    assert load_config(source)["driver"]["belief"] == {"n_particles": 12}
    assert load_config(Path(cfg))["driver"]["belief"] == {"n_particles": 8}
    # --set alone, without a file
    params = resolve_config(None, None, load_config(ConfigInput(None, ("prediction.n_norm=4",))), None)[2]
    assert params.prediction.n_norm == 4


# --------------------------------------------------------------------------- one real run


@pytest.mark.timeout(900)
def test_simulate_tiny_run_writes_trace_figure_and_record(tmp_path):
    out = tmp_path / "out"
    argv = ["simulate", "front-to-rear", "--speed", "15", "--gap", "1.5", "--seed", "3", "--steps", "8",
            "--config", _write(tmp_path, TINY_TOML), "--out", str(out)]
    result = runner.invoke(app, argv)
    assert result.exit_code == 0, result.output
    files = sorted(p.name for p in out.iterdir())
    assert len(files) == 3, files  # no temporary files left behind
    stem = files[0].rsplit(".", 1)[0]
    assert files == [f"{stem}.json", f"{stem}.parquet", f"{stem}.png"]
    assert stem.startswith("front-to-rear_v15_g1.5_full_r3_")
    for line in ("outcome", "perception delay", "brake onset", "wall time / step, extension", "wall time / step, re-plan"):
        assert line in result.stdout

    rec = json.loads((out / f"{stem}.json").read_text())
    assert SUMMARY_FIELDS <= set(rec["summary"])
    assert rec["summary"]["lead_onset_time"] == pytest.approx(0.8)
    assert rec["aidm_version"] == aidm.__version__
    assert rec["repetition"] == 3
    assert rec["seed"] == run_seed("front-to-rear", {"speed": 15.0, "gap": 1.5}, "full", 3)
    assert rec["config"]["preset"] == "published" and rec["config"]["variant"] == "full"
    assert rec["config"]["driver"]["belief"]["n_particles"] == 8
    assert rec["timing"]["extend"]["count"] + rec["timing"]["replan"]["count"] == 8
    assert rec["scenario"]["n_steps"] == 8

    cols, meta = read_parquet(out / f"{stem}.parquet")
    assert len(cols["t"]) == 8 and meta["seed"] == rec["seed"]
    assert (out / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    umask = os.umask(0)
    os.umask(umask)
    for name in files:
        assert stat.S_IMODE((out / name).stat().st_mode) == 0o666 & ~umask, name

    # the record is a configuration: re-running it gives the same run (same name, same trace);
    # in-process the driver is already compiled, so this costs about a second
    again = runner.invoke(app, ["simulate", "front-to-rear", "--seed", "3", "--steps", "8",
                                "--config", str(out / f"{stem}.json"), "--out", str(tmp_path / "again")])
    assert again.exit_code == 0, again.output
    cols2, _ = read_parquet(tmp_path / "again" / f"{stem}.parquet")
    for key in ("ego_x", "ego_a", "belief_mean_other_a", "evidence"):
        np.testing.assert_array_equal(cols2[key], cols[key])


def test_plot_run_snapshot_defaults_to_first_replan_after_onset(tmp_path):
    from test_analysis import make_trace

    from aidm.viz import plot_run, snapshot_step

    tr = make_trace(replanned=[([2, 6, 9], True)])
    assert snapshot_step(tr) == 6
    assert snapshot_step(make_trace()) == 4  # no re-plan after onset: the onset
    assert snapshot_step(make_trace(onset=None)) == 0
    tr.components_executed[:, :7] = -np.arange(1, 8) * 1e3
    path = plot_run(tr, tmp_path / "fig" / "run.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
    assert [p.name for p in path.parent.iterdir()] == ["run.png"]
    with pytest.raises(ValueError, match="step"):
        plot_run(tr, tmp_path / "bad.png", step=99)
