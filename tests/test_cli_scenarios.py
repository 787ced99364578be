"""``aidm simulate lateral-incursion | intersection | benign | FILE.toml`` and ``aidm animate``
with the scenario options: input validation (no runs, milliseconds) and three tiny real runs
(one lateral incursion, one intersection, one user-written TOML scenario; each distinct
scenario compiles the driver again, ~20-40 s, so there are only these three)."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import aidm
from aidm.analysis.summaries import MEASUREMENT_FIELDS
from aidm.cli import app
from aidm.seeding import run_seed
from aidm.sim.trace import read_parquet
from aidm.viz import animation as A
from aidm.world.loader import scenario_path

runner = CliRunner()

TINY_TOML = """
[driver.belief]
n_particles = 6

[driver.planner]
n_policies = 8
iterations_extend = 2
iterations_replan = 2

[driver.prediction]
n_norm = 3
horizon = 6
norm_horizon = 3
"""
STEPS = 5
TABLE_LINES = ("outcome", "brake response time", "steer response time", "re-plan times", "collision", "road departure",
               "wall time / step, extension", "wall time / step, re-plan")


def _write(tmp_path: Path, text: str, name: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _cut_in(tmp_path: Path, name: str = "my-cut-in") -> str:
    """The shipped cut-in scenario as a user's file, renamed."""
    text = scenario_path("cut_in").read_text().replace('name = "cut-in"', f'name = "{name}"')
    return _write(tmp_path, text, "my_cut_in.toml")


# --------------------------------------------------------------------------- bad input (no runs)

_CUT_IN = scenario_path("cut_in").read_text()
BAD_FILES = {
    "overlapping lanes": (_CUT_IN.replace("{ centre_y = 3.65, direction = 1 }", "{ centre_y = 2.0, direction = 1 }"), "lanes overlap"),
    "stop line off the road": ('name = "s"\n[road]\nstop_lines = [{ name = "s1", start = [0.0, -30.0], end = [3.0, -30.0], heading = 1.5708 }]\n',
                               "stop line 's1' lies off the road"),
    "script starts before t = 0": (_CUT_IN.replace('kind = "time"\nt = 1.0', 'kind = "time"\nt = -1.0'), "other_script.trigger.t"),
    "missing field": (_CUT_IN.replace("omega = [-0.0519, 0.0519, 0.0519, -0.0519, 0.0]\n", ""), "other_script.omega: missing"),
    "unknown field": (_CUT_IN.replace("n_steps = 50", "n_steps = 50\ncolour = 'red'"), "colour"),
    "malformed TOML": (_CUT_IN.replace("[road]", "[road"), "malformed TOML"),
}

BAD_INPUTS = {
    "unknown incursion variant": (["lateral-incursion", "--variant", "wide"], "variant", "steep, medium or shallow"),
    "unknown intersection variant": (["intersection", "--variant", "rx"], "variant", "rs or rns"),
    "zero speed": (["intersection", "--variant", "rns", "--speed", "0"], "speed", "> 0"),
    "negative speed": (["intersection", "--speed", "-15.5"], "speed", "> 0"),
    "nan speed": (["intersection", "--speed", "nan"], "speed", "> 0"),
    "speed above v_max": (["intersection", "--speed", "100"], "speed", "v_max"),
    "speed not a number": (["intersection", "--speed", "fast"], "speed", ""),
    "unknown ablation": (["benign", "--ablation", "no-such-variant"], "ablation", "unknown variant"),
    "driver variant given as --variant": (["benign", "--variant", "full"], "--variant", ""),
    "zero steps": (["lateral-incursion", "--steps", "0"], "steps", ">= 1"),
    "unknown preset": (["intersection", "--preset", "paper"], "preset", ""),
    "missing config": (["benign", "--config", "no/such.toml"], "config", "no such file"),
    "--set of an unknown parameter": (["lateral-incursion", "--set", "prediction.norm_projektion=held-steering-angle"],
                                      "prediction.norm_projektion", "unknown parameter"),
    "--set of a value out of range": (["intersection", "--set", "belief.n_particles=0"], "belief.n_particles",
                                      "greater than or equal to 1"),
    "--set of a wrong type": (["benign", "--set", "planner.pedals.enabled=1"], "planner.pedals.enabled", "boolean"),
    "--set without a value": (["no/such/scenario.toml", "--set", "belief.n_particles"], "set", "section.field=value"),
    "missing scenario file": (["no/such/scenario.toml"], "scenario", "no scenario file"),
    "unknown command": (["lateral"], "usage", "No such command"),
}


def _assert_one_line_error(result, field: str, needle: str = "") -> None:
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"error: {field}: "), lines[0]
    assert needle in lines[0], lines[0]
    assert result.stdout == ""


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_simulate_scenario_bad_input_exits_2_and_writes_nothing(case, tmp_path):
    args, field, needle = BAD_INPUTS[case]
    out = tmp_path / "out"
    result = runner.invoke(app, ["simulate", *args, "--out", str(out)])
    _assert_one_line_error(result, field, needle)
    assert not out.exists()


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_simulate_rejects_bad_scenario_files_naming_the_problem(case, tmp_path):
    text, needle = BAD_FILES[case]
    path = _write(tmp_path, text, "bad.toml")
    out = tmp_path / "out"
    result = runner.invoke(app, ["simulate", path, "--out", str(out)])
    _assert_one_line_error(result, "scenario", needle)
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_simulate_scenario_rejects_an_output_path_that_is_a_file(tmp_path):
    out = tmp_path / "out"
    out.write_text("keep me")
    result = runner.invoke(app, ["simulate", "lateral-incursion", "--out", str(out)])
    _assert_one_line_error(result, "out")
    assert out.read_text() == "keep me"


ANIMATE_BAD = {
    "unknown variant": (["lateral-incursion", "--variant", "wide"], "variant"),
    "speed for lateral": (["lateral-incursion", "--speed", "15"], "speed"),
    "gap outside front-to-rear": (["intersection", "--gap", "1.5"], "gap"),
    "variant of benign": (["benign", "--variant", "steep"], "variant"),
    "bad intersection speed": (["intersection", "--speed", "0"], "speed"),
    "bad front-to-rear gap": (["front-to-rear", "--gap", "0"], "gap"),
    "bad suffix": (["benign", "--out", "run.avi"], "out"),
    "bad scenario file": (["no/such.toml"], "scenario"),
    "bad --set": (["benign", "--set", "prediction.norm_projection=held"], "prediction.norm_projection"),
    "--set for a recorded trace": (["run.parquet", "--set", "belief.n_particles=8"], "set"),
}


@pytest.mark.parametrize("case", list(ANIMATE_BAD))
def test_animate_bad_scenario_options_exit_2_before_simulating(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args, field = ANIMATE_BAD[case]
    result = runner.invoke(app, ["animate", *args])
    _assert_one_line_error(result, field)
    assert list(tmp_path.iterdir()) == []


def test_simulate_group_sends_toml_paths_to_the_file_command():
    from aidm.cli.scenarios import looks_like_scenario_file
    from aidm.cli.simulate import ScenarioFileGroup

    assert looks_like_scenario_file("a/b/c.TOML") and not looks_like_scenario_file("lateral-incursion")
    result = runner.invoke(app, ["simulate", "--help"])
    assert result.exit_code == 0
    for name in ("front-to-rear", "lateral-incursion", "intersection", "benign", "TOML"):
        assert name in result.stdout
    assert issubclass(ScenarioFileGroup, __import__("typer").core.TyperGroup)


# --------------------------------------------------------------------------- tiny real runs


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Three tiny runs through the CLI (5 steps of a shrunken driver): lateral incursion
    (steep, with --particles), intersection RNS at 15.5 m/s, a user's TOML file (ablation
    no-epistemic, repetition 2)."""
    base = tmp_path_factory.mktemp("scenario_runs")
    cfg = _write(base, TINY_TOML, "tiny.toml")
    cases = {
        "lateral": ["lateral-incursion", "--variant", "steep", "--particles"],
        "intersection": ["intersection", "--variant", "rns", "--speed", "15.5"],
        "file": [_cut_in(base), "--ablation", "no-epistemic", "--seed", "2"],
    }
    out = {}
    for key, args in cases.items():
        folder = base / key
        result = runner.invoke(app, ["simulate", *args, "--steps", str(STEPS), "--config", cfg, "--out", str(folder)])
        out[key] = (result, folder)
    out["config"] = cfg
    out["base"] = base
    return out


def _files(folder: Path) -> tuple[str, dict]:
    files = sorted(p.name for p in folder.iterdir())
    assert len(files) == 3, files  # no temporary files left behind
    stem = files[0].rsplit(".", 1)[0]
    assert files == [f"{stem}.json", f"{stem}.parquet", f"{stem}.png"]
    umask = os.umask(0)
    os.umask(umask)
    for name in files:
        assert stat.S_IMODE((folder / name).stat().st_mode) == 0o666 & ~umask, name
    return stem, json.loads((folder / f"{stem}.json").read_text())


def _check_common(result, folder: Path, scenario_name: str, ablation: str, repetition: int, condition: dict) -> tuple[str, dict]:
    assert result.exit_code == 0, result.output
    for line in TABLE_LINES:
        assert line in result.stdout, line
    stem, rec = _files(folder)
    assert set(rec["summary"]) == set(MEASUREMENT_FIELDS)
    assert rec["aidm_version"] == aidm.__version__
    assert rec["repetition"] == repetition
    assert rec["seed"] == run_seed(scenario_name, condition, ablation, repetition)
    assert rec["config"]["variant"] == ablation and rec["config"]["preset"] == "published"
    assert rec["config"]["driver"]["belief"]["n_particles"] == 6
    assert rec["scenario"]["name"] == scenario_name and rec["scenario"]["n_steps"] == STEPS
    assert rec["scenario"]["definition"]["name"] == scenario_name
    assert rec["timing"]["extend"]["count"] + rec["timing"]["replan"]["count"] == STEPS
    assert "replan_times" in rec["details"]
    cols, meta = read_parquet(folder / f"{stem}.parquet")
    assert len(cols["t"]) == STEPS and meta["seed"] == rec["seed"] and meta["scenario"] == scenario_name
    assert meta["evidence_threshold"] == rec["config"]["driver"]["accumulator"]["threshold"]
    assert (folder / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return stem, rec


@pytest.mark.timeout(900)
def test_simulate_lateral_incursion_writes_trace_figure_record(runs):
    result, folder = runs["lateral"]
    stem, rec = _check_common(result, folder, "lateral-incursion-steep", "full", 0, {"rel_target": -0.8})
    assert stem.startswith("lateral-incursion-steep_full_r0_")
    s = rec["summary"]
    assert s["scenario"] == "lateral-incursion" and s["scenario_variant"] == "steep"
    assert s["outcome"] in ("passed_left", "passed_right", "collision")
    assert rec["scenario"]["source"] == {"builder": "lateral-incursion", "kwargs": {"variant": "steep"}}
    assert rec["details"]["onset_time"] == pytest.approx(0.4)
    d = rec["details"]
    assert f"{d['min_y']:.2f} … {d['max_y']:.2f} m" in result.stdout  # the lane-keeping row
    trace = A.load_trace(folder / f"{stem}.parquet")  # --particles: the arrays are back
    assert A.has_particles(trace) and trace.predicted_ov_xy.shape[1:] == (6, 6, 2) and trace.planned_ego.shape[1:] == (6, 5)


@pytest.mark.timeout(900)
def test_simulate_intersection_writes_trace_figure_record(runs):
    result, folder = runs["intersection"]
    stem, rec = _check_common(result, folder, "intersection-rns", "full", 0, {"speed": 15.5})
    assert stem.startswith("intersection-rns_v15.5_full_r0_")
    s = rec["summary"]
    assert s["scenario"] == "intersection" and s["scenario_variant"] == "rns" and s["speed"] == 15.5
    assert s["outcome"] in ("collision", "avoided_by_steering", "avoided_by_braking")
    assert rec["scenario"]["definition"]["road"]["stop_lines"][0]["name"] == "ov_stop"
    _, meta = read_parquet(folder / f"{stem}.parquet")
    assert meta["road"]["stop_lines"][0]["name"] == "ov_stop"  # the animation draws it from here


@pytest.mark.timeout(900)
def test_simulate_a_toml_file_runs_a_user_scenario(runs):
    result, folder = runs["file"]
    stem, rec = _check_common(result, folder, "my-cut-in", "no-epistemic", 2, {})
    assert stem.startswith("my-cut-in_no-epistemic_r2_")
    assert rec["summary"]["scenario"] == "custom" and rec["summary"]["outcome"] in ("collision", "leave_road", "none")
    assert rec["scenario"]["source"]["file"].endswith("my_cut_in.toml")
    assert rec["details"]["onset_time"] == pytest.approx(1.0)


@pytest.mark.timeout(900)
def test_the_record_reruns_the_same_run(runs, tmp_path):
    """The JSON record is a configuration; in-process the driver is compiled already."""
    _, folder = runs["intersection"]
    stem, rec = _files(folder)
    again = runner.invoke(app, ["simulate", "intersection", "--variant", "rns", "--steps", str(STEPS),
                                "--config", str(folder / f"{stem}.json"), "--out", str(tmp_path)])
    assert again.exit_code == 0, again.output
    a, _ = read_parquet(folder / f"{stem}.parquet")
    b, _ = read_parquet(tmp_path / f"{stem}.parquet")
    for key in ("ego_x", "ego_a", "evidence", "other_y"):
        np.testing.assert_array_equal(a[key], b[key])


@pytest.mark.timeout(900)
def test_animate_the_recorded_trace_and_simulate_and_animate_in_one_go(runs, tmp_path):
    _, folder = runs["lateral"]
    stem = sorted(p.name for p in folder.iterdir())[0].rsplit(".", 1)[0]
    video = tmp_path / "run.mp4" if A.ffmpeg_exe() is not None else tmp_path / "run.gif"
    result = runner.invoke(app, ["animate", str(folder / f"{stem}.parquet"), "--out", str(video), "--dpi", "40"])
    assert result.exit_code == 0, result.output
    assert video.stat().st_size > 0 and A.count_frames(video) == STEPS
    # the same scenario options as simulate: the driver is compiled already in this process
    gif = tmp_path / "again.gif"
    result = runner.invoke(app, ["animate", "lateral-incursion", "--variant", "steep", "--steps", str(STEPS),
                                 "--config", runs["config"], "--out", str(gif), "--dpi", "40"])
    assert result.exit_code == 0, result.output
    assert "outcome" in result.stdout and A.count_frames(gif) == STEPS
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([video.name, gif.name])
