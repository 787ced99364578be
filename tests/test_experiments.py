"""Experiments: spec validation, expansion into seeded runs, the store, the executors, resume.

Most tests only expand specs (milliseconds). The few that simulate use the tiny driver of
tests/conftest.py (same shapes, so the in-process test shares the session's compilation;
the subprocess tests share JAX's persistent compilation cache after the first) and short
front-to-rear runs (``n_steps``).
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import aidm
from conftest import tiny_overrides_toml
from aidm.analysis.summaries import MEASUREMENT_FIELDS, describe_scenario, scenario_kind
from aidm.cli import app
from aidm.experiments import SUMMARY_COLUMNS, SpecError, Store, expand, load_spec, parse_spec, run_sweep
from aidm.experiments import worker
from aidm.experiments.expand import count_by, param_sets, resolve_params, run_id, run_key
from aidm.fingerprint import model_fingerprint
from aidm.experiments.query import query
from aidm.experiments.store import StoreLocked
from aidm.seeding import run_seed
from aidm.world.scenarios_lib import build

runner = CliRunner()

TINY = tiny_overrides_toml()


def tiny_spec(tmp_path: Path, name: str = "tiny", *, n_steps: int = 8, speeds=(15.0, 25.0), repetitions: int = 2,
              variants=("full", "no-prediction-noise"), extra: str = "") -> Path:
    """A spec file: front-to-rear, gap 1.5 s x ``speeds`` x ``variants`` x ``repetitions``."""
    text = f'name = "{name}"\nn_steps = {n_steps}\nrepetitions = {repetitions}\n{TINY}\n{extra}\n'
    text += (f'[[blocks]]\nscenario = "front-to-rear"\nvariants = {json.dumps(list(variants))}\n'
             f'[blocks.grid]\nspeed = {json.dumps(list(speeds))}\ngap = [1.5]\n')
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def spec_from(text: str, tmp_path: Path | None = None):
    import tomllib

    return parse_spec(tomllib.loads(text), source="test.toml", default_name="test", base=tmp_path)


# ----------------------------------------------------------------------------- shipped specs


def test_paper_spec_is_the_published_evaluation():
    runs = expand(load_spec("paper"))
    assert len(runs) == 10_432  # the paper's runs (docs/experiments.md, shipped specifications)
    blocks = count_by(runs, "block")
    assert blocks == {("front-to-rear",): 7168, ("lateral-incursion",): 1728, ("intersection",): 1536}
    ablations = {"full", "no-evidence-accumulation", "no-prediction-noise", "no-pedal-constraints", "no-looming",
                 "no-looming-threshold", "no-norms", "no-epistemic"}
    per = count_by(runs, "block", "variant")
    assert {v for (b, v) in per if b == "front-to-rear"} == ablations
    assert {v for (b, v) in per if b == "lateral-incursion"} == ablations | {"policies-x10"}
    assert all(n == 896 for (b, _), n in per.items() if b == "front-to-rear")
    assert all(n == 192 for (b, _), n in per.items() if b != "front-to-rear")
    conds = count_by([r for r in runs if r.variant == "full"], "scenario", "scenario_variant", "speed", "gap")
    assert len([c for c in conds if c[0] == "front-to-rear"]) == 28
    assert {c[1] for c in conds if c[0] == "lateral-incursion"} == {"steep", "medium", "shallow"}
    assert {(c[1], c[2]) for c in conds if c[0] == "intersection"} == {
        (v, s) for v in ("rs", "rns") for s in (14.66, 15.50, 16.33)}
    assert len({r.run_key for r in runs}) == len(runs) and len({r.seed for r in runs}) == len(runs)
    # runs of one static configuration (compiled driver) are contiguous
    groups = [r.group for r in runs]
    assert groups == sorted(groups)
    assert {r.variant for r in runs if r.group == runs[0].group} >= {"full", "no-prediction-noise", "no-epistemic"}


def test_quick_is_a_small_subset_of_paper():
    paper = {r.run_key: r for r in expand(load_spec("paper"))}
    quick = expand(load_spec("quick"))
    assert len(quick) == 326 and len(quick) < len(paper) / 30
    assert all(r.run_key in paper for r in quick)  # repetition r of quick is repetition r of paper
    assert count_by(quick, "block") == {("front-to-rear",): 224, ("lateral-incursion",): 54, ("intersection",): 48}
    assert {r.variant for r in quick} == {r.variant for r in paper.values()}


def test_sensitivity_spec_settings_and_couplings():
    loaded = load_spec("sensitivity")
    spec = loaded.spec
    sets = param_sets(loaded, spec.blocks[0])
    assert sets[0].label == "default" and len(sets) == 55  # default + 6 lambda values + 12 x 4
    swept = {s.label.split("=")[0] for s in sets[1:]}
    assert len(swept) == 13 and "accumulator.log10_rate" in swept
    assert sum(s.label.startswith("accumulator.log10_rate=") for s in sets) == 6
    assert "accumulator.log10_rate=-5.35" in {s.label for s in sets}
    # one setting re-runs all three scenarios: 896 + 192 + 192 runs
    per_setting = sum((b.repetitions or 1) * len(b.variants) * _grid_size(b) for b in spec.blocks)
    assert per_setting == 1280
    # sigma_a,0 scales sigma_omega,0 by the same factor, from each scenario's own value
    a_sd = next(s for s in sets if s.label == "prediction.a_sd_model=0.9")
    f2r, lat = build("front-to-rear", speed=15.0, gap=1.5), build("lateral-incursion", variant="medium")
    p = resolve_params(loaded, "full", a_sd, f2r)
    assert p.prediction.a_sd_model == 0.9 and p.prediction.w_sd_model == pytest.approx(0.0045 * 0.3)
    p = resolve_params(loaded, "full", a_sd, lat)
    assert p.prediction.w_sd_model == pytest.approx(0.4575 * 0.3)


def _grid_size(block) -> int:
    n = 1
    for values in block.grid.values():
        n *= len(values)
    return n


def _one_block() -> str:
    return """
[[sweeps]]
param = "accumulator.log10_rate"
values = [-6.25]
[[blocks]]
scenario = "front-to-rear"
kwargs = {speed = 15.0, gap = 1.5}
"""


def test_default_param_set_seeds_are_run_seed_and_others_differ():
    runs = expand(spec_from(_one_block()))
    assert [r.param_set for r in runs] == ["default", "accumulator.log10_rate=-6.25"]
    default, lam = runs
    assert default.seed == run_seed("front-to-rear", {"speed": 15.0, "gap": 1.5}, "full", 0)
    assert lam.seed != default.seed
    assert lam.params.accumulator.log10_rate == -6.25 and default.params.accumulator.log10_rate == -5.95


# ----------------------------------------------------------------------------- validation

BAD_SPECS = {
    "unknown top-level key": ('blockz = 1\n[[blocks]]\nscenario = "front-to-rear"\n', "blockz: unknown key"),
    "unknown block key": ('[[blocks]]\nscenari = "front-to-rear"\n', "blocks[0].scenari: unknown key"),
    "missing scenario": ('[[blocks]]\nvariants = ["full"]\n', "blocks[0].scenario: missing"),
    "no blocks": ('name = "x"\n', "blocks: missing"),
    "unknown parameter": ('[overrides]\n"belief.n_particle" = 8\n[[blocks]]\nscenario = "front-to-rear"\n', "'belief.n_particle'"),
    "unknown section": ('[overrides.beliefs]\nn_particles = 8\n[[blocks]]\nscenario = "front-to-rear"\n', "'beliefs'"),
    "section as parameter": ('[overrides]\nplanner = 3\n[[blocks]]\nscenario = "front-to-rear"\n', "'planner' is a parameter section"),
    "unknown sweep parameter": ('[[sweeps]]\nparam = "planner.n_polices"\nvalues = [1]\n[[blocks]]\nscenario = "front-to-rear"\n', "'planner.n_polices'"),
    "unknown sweep key": ('[[sweeps]]\nparam = "planner.n_policies"\nvalue = [1]\n[[blocks]]\nscenario = "front-to-rear"\n', "sweeps[0].value: unknown key"),
    "unknown variant": ('[[blocks]]\nscenario = "front-to-rear"\nvariants = ["no-such"]\n', "unknown variant 'no-such'"),
    "variant shadows built-in": ('[variants.full]\n"planner.n_policies" = 5\n[[blocks]]\nscenario = "front-to-rear"\n', "full: is a built-in variant"),
    "bad variant parameter": ('[variants.mine]\n"planner.n_polices" = 5\n[[blocks]]\nscenario = "front-to-rear"\nvariants = ["mine"]\n', "mine.unknown parameter 'planner.n_polices'"),
    "unknown preset": ('preset = "paper"\n[[blocks]]\nscenario = "front-to-rear"\n', "preset: unknown preset"),
    "unknown builder argument": ('[[blocks]]\nscenario = "front-to-rear"\n[blocks.grid]\nsped = [15.0]\n', "takes no argument 'sped'"),
    "bad builder value": ('[[blocks]]\nscenario = "lateral-incursion"\nkwargs = {variant = "diagonal"}\n', "variant must be one of"),
    "unknown scenario file": ('[[blocks]]\nscenario = "no/such/scenario.toml"\n', "no scenario file"),
    "n_steps as builder argument": ('[[blocks]]\nscenario = "front-to-rear"\nkwargs = {n_steps = 5}\n', "n_steps: use the block's"),
    "out-of-range value": ('[overrides]\n"belief.n_particles" = 0\n[[blocks]]\nscenario = "front-to-rear"\nkwargs = {speed = 15.0, gap = 1.5}\n', "belief.n_particles"),
    "duplicate labels": ('[[param_sets]]\nlabel = "a"\nset = {"planner.n_policies" = 5}\n[[param_sets]]\nlabel = "a"\nset = {"planner.n_policies" = 6}\n'
                         '[[blocks]]\nscenario = "front-to-rear"\nkwargs = {speed = 15.0, gap = 1.5}\n', "same label: a"),
    "same run twice": ('[[param_sets]]\nlabel = "a"\nset = {"planner.n_policies" = 5}\n[[param_sets]]\nlabel = "b"\nset = {"planner.n_policies" = 5}\n'
                       '[[blocks]]\nscenario = "front-to-rear"\nkwargs = {speed = 15.0, gap = 1.5}\n', "two runs are the same run"),
    "zero repetitions": ('repetitions = 0\n[[blocks]]\nscenario = "front-to-rear"\n', "repetitions"),
    "empty grid axis": ('[[blocks]]\nscenario = "front-to-rear"\n[blocks.grid]\nspeed = []\n', "speed: a grid axis needs"),
    "repetitions as a string": ('repetitions = "8"\n[[blocks]]\nscenario = "front-to-rear"\n', "repetitions"),
    "particles as a number": ('particles = 1\n[[blocks]]\nscenario = "front-to-rear"\n', "particles"),
}


@pytest.mark.parametrize("case", list(BAD_SPECS))
def test_bad_specs_are_rejected_naming_the_key(case, tmp_path):
    text, needle = BAD_SPECS[case]
    with pytest.raises(SpecError) as err:
        expand(spec_from(text, tmp_path))
    assert needle in str(err.value), str(err.value)
    assert "\n" not in str(err.value)


def test_bad_spec_on_the_command_line_exits_2_with_one_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[[blocks]]\nscenari = "front-to-rear"\n')
    result = runner.invoke(app, ["run", str(path), "--results", str(tmp_path / "r")])
    assert result.exit_code == 2
    assert result.stderr.count("\n") == 1 and "blocks[0].scenari: unknown key" in result.stderr
    assert not (tmp_path / "r").exists()
    result = runner.invoke(app, ["run", "no-such-spec"])
    assert result.exit_code == 2 and "shipped specs: paper, paper-full, quick, sensitivity" in result.stderr
    path.write_text("[[blocks]\n")
    result = runner.invoke(app, ["run", str(path)])
    assert result.exit_code == 2 and "malformed TOML" in result.stderr


def test_dry_run_prints_the_expansion(tmp_path):
    result = runner.invoke(app, ["run", "paper", "--dry-run", "--results", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    assert "10432 runs" in result.stdout and not (tmp_path / "r").exists()


def test_set_on_run_overrides_every_run_and_renames_the_spec(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('name = "s"\n[overrides]\n"planner.n_policies" = 50\n'
                    '[[blocks]]\nscenario = "front-to-rear"\nvariants = ["full", "no-norms"]\n'
                    '[blocks.grid]\nspeed = [15.0]\ngap = [1.0, 2.0]\n')
    plain = load_spec(spec)
    changed = load_spec(spec, {"prediction.norm_projection": "held-steering-angle", "planner.n_policies": 40})
    again = load_spec(spec, {"planner.n_policies": 40, "prediction.norm_projection": "held-steering-angle"})
    assert plain.name == "s" and changed.name.startswith("s+") and len(changed.name) == 2 + 8
    assert again.name == changed.name  # the order of the --set items does not matter
    nested = load_spec(spec, {"planner": {"n_policies": 40}, "prediction": {"norm_projection": "held-steering-angle"}})
    assert nested.name == changed.name  # nor whether they come nested or dotted
    assert "held-steering-angle" in changed.spec.description
    runs, base = expand(changed), expand(plain)
    assert {r.params.prediction.norm_projection for r in runs} == {"held-steering-angle"}
    assert {r.params.planner.n_policies for r in runs} == {40}  # --set over the spec's own override
    assert {r.params.planner.n_policies for r in base} == {50}
    # the same seeds (paired with the unchanged spec), other run keys
    assert [r.seed for r in runs] == [r.seed for r in base]
    assert not {r.run_key for r in runs} & {r.run_key for r in base}
    with pytest.raises(SpecError, match="unknown parameter 'predictio'"):
        load_spec(spec, {"predictio.norm_projection": "x"})

    result = runner.invoke(app, ["run", str(spec), "--dry-run", "--set", "belief.n_particles=50"])
    assert result.exit_code == 0, result.output
    assert "s+" in result.stdout and "4 runs" in result.stdout
    for bad, needle in (("belief.n_particles=true", "belief.n_particles"), ("belief=3", "set"),
                        ("prediction.norm_projection=held", "prediction.norm_projection")):
        result = runner.invoke(app, ["run", str(spec), "--dry-run", "--set", bad, "--results", str(tmp_path / "r")])
        assert result.exit_code == 2 and result.stderr.count("\n") == 1 and needle in result.stderr, result.stderr
        assert not (tmp_path / "r").exists()


def test_a_scenario_file_block_and_a_custom_variant(tmp_path):
    from aidm.world.loader import scenario_path

    text = scenario_path("cut_in").read_text()
    (tmp_path / "my_cut_in.toml").write_text(text)
    spec = spec_from('n_steps = 7\n[variants.cautious]\n"preferences.g_collision" = -20000.0\n'
                     '[[blocks]]\nscenario = "my_cut_in.toml"\nvariants = ["full", "cautious"]\nrepetitions = 3\n', tmp_path)
    runs = expand(spec)
    assert len(runs) == 6 and {r.scenario.n_steps for r in runs} == {7}
    assert {r.identity_row()["scenario"] for r in runs} == {"custom"}
    cautious = [r for r in runs if r.variant == "cautious"]
    assert all(r.params.preferences.g_collision == -20000.0 for r in cautious)
    assert "cautious" in json.loads(cautious[0].config_json)["variants"]


# ----------------------------------------------------------------------------- identity, seeds, keys


def test_seeds_and_keys_do_not_depend_on_order_or_spec_name(tmp_path):
    a = """
name = "a"
[[blocks]]
scenario = "front-to-rear"
variants = ["full", "no-norms"]
repetitions = 2
[blocks.grid]
speed = [10.0, 20.0]
gap = [1.0, 2.0]
[[blocks]]
scenario = "lateral-incursion"
[blocks.grid]
variant = ["steep", "shallow"]
"""
    b = """
name = "b"
[[blocks]]
scenario = "lateral-incursion"
[blocks.grid]
variant = ["shallow", "steep"]
[[blocks]]
scenario = "front-to-rear"
variants = ["no-norms", "full"]
repetitions = 2
[blocks.grid]
gap = [2.0, 1.0]
speed = [20.0, 10.0]
"""

    def ident(runs):
        return {(r.scenario.name, json.dumps(r.scenario.condition, sort_keys=True), r.variant, r.repetition): (r.seed, r.run_key)
                for r in runs}

    ra, rb = expand(spec_from(a)), expand(spec_from(b))
    assert [r.run_key for r in ra] != [r.run_key for r in rb]  # a different order ...
    assert ident(ra) == ident(rb) and len(ident(ra)) == 18  # ... of the same runs
    for r in ra:
        assert r.seed == run_seed(r.scenario.name, r.scenario.condition, r.variant, r.repetition)


def test_run_key_is_the_hash_of_the_canonical_record():
    r = expand(spec_from('[[blocks]]\nscenario = "front-to-rear"\nkwargs = {speed = 15.0, gap = 1.5}\n'))[0]
    from aidm.experiments.expand import canonical_json

    scenario = r.scenario.model_dump(exclude={"description"})  # free text, not part of the run
    record = {"config": json.loads(r.config_json), "scenario": json.loads(canonical_json(scenario)),
              "seed": r.seed, "aidm_version": aidm.__version__}
    text = json.dumps(record, sort_keys=True, separators=(",", ":"))
    # the run id is what the run is (the key of stores made before model fingerprints) ...
    assert r.run_id == hashlib.sha256(text.encode()).hexdigest()
    assert run_id(r.config_json, canonical_json(scenario), r.seed, "9.9") != r.run_id
    # ... and the key is that run as computed by this model code
    keyed = json.dumps({"model_fingerprint": model_fingerprint(), "run_id": r.run_id}, sort_keys=True, separators=(",", ":"))
    assert r.model_fingerprint == model_fingerprint()
    assert r.run_key == hashlib.sha256(keyed.encode()).hexdigest() == run_key(r.run_id)
    assert run_key(r.run_id, "0" * 16) != r.run_key
    # the configuration round-trips: it is what `aidm simulate --config` reads
    cfg = json.loads(r.config_json)
    assert set(cfg) == {"preset", "variant", "driver"} and cfg["driver"]["planner"]["pedals"]["brake_apply_step"] == "inf"


def test_rewording_a_scenario_description_keeps_the_run_keys(tmp_path):
    from aidm.world.loader import scenario_path

    text = scenario_path("front_to_rear").read_text()
    assert 'description = "' in text
    reworded = tmp_path / "reworded.toml"
    reworded.write_text(text.replace('description = "', 'description = "Reworded. ', 1))
    moved = tmp_path / "moved.toml"
    moved.write_text(text.replace("n_steps = ", "n_steps = 1", 1) if "n_steps = " in text else text + "\nn_steps = 15\n")

    def keys(path):
        spec = spec_from(f'[[blocks]]\nscenario = "{path}"\nrepetitions = 2\n')
        return [r.run_key for r in expand(spec)]

    original = keys(scenario_path("front_to_rear"))
    assert keys(reworded) == original
    assert keys(moved) != original  # any other field is part of the run


def test_scenario_descriptions():
    assert describe_scenario(build("front-to-rear", speed=15.0, gap=1.5)) == {
        "scenario": "front-to-rear", "scenario_variant": None, "speed": 15.0, "gap": 1.5}
    assert describe_scenario(build("lateral-incursion", variant="steep"))["scenario_variant"] == "steep"
    d = describe_scenario(build("intersection", variant="rns", speed=16.33))
    assert d == {"scenario": "intersection", "scenario_variant": "rns", "speed": 16.33, "gap": None}
    assert scenario_kind(build("benign")) == "benign"
    assert set(MEASUREMENT_FIELDS) < set(SUMMARY_COLUMNS)


# ----------------------------------------------------------------------------- store and query


def test_store_lock_temp_cleanup_and_empty_query(tmp_path):
    store = Store(tmp_path / "res")
    with store:
        (store.runs_dir / ".tmp-abc.parquet").write_bytes(b"partial")
        with pytest.raises(StoreLocked):
            Store(tmp_path / "res").open()
    with Store(tmp_path / "res") as s:  # a later sweep removes what a killed one left
        assert s.temporary_files() == []
    cols, rows = query(tmp_path / "res", "SELECT count(*) FROM summaries")
    assert rows == [(0,)]
    cols, rows = query(tmp_path / "res", "SELECT * FROM summaries")
    assert tuple(cols) == SUMMARY_COLUMNS and rows == []
    assert query(tmp_path / "res", "SELECT count(*) FROM runs")[1] == [(0,)]


# ----------------------------------------------------------------------------- running


def _summaries(results: Path) -> dict[str, dict]:
    out = {}
    for p in sorted((results / "summaries").iterdir()):
        row = pq.read_table(p).to_pylist()[0]
        assert p.name == f"{row['run_key']}.parquet"
        out[row["run_key"]] = row
    return out


def _no_partial_files(results: Path) -> None:
    for folder in ("runs", "summaries"):
        names = [p.name for p in (results / folder).iterdir()]
        assert all(len(n) == 64 + len(".parquet") and n.endswith(".parquet") for n in names), names
        for n in names:
            pq.read_table(results / folder / n)  # every file is whole


def test_inprocess_sweep_records_an_erroring_run_and_continues(tmp_path, monkeypatch, tiny_driver):
    """(``tiny_driver`` compiles the conftest driver this spec shares.)"""
    real = worker.simulate

    def flaky(run):
        if run.repetition == 1 and run.scenario.condition["speed"] == 25.0:
            raise RuntimeError("injected failure")
        return real(run)

    monkeypatch.setattr(worker, "simulate", flaky)
    spec = tiny_spec(tmp_path, variants=("full",))
    results = tmp_path / "res"
    report = run_sweep(spec, results, jobs=0, progress=False)
    assert (report.planned, report.computed, report.ok, report.errors) == (4, 4, 3, 1)
    rows = _summaries(results)
    assert len(rows) == 4 and set(rows[next(iter(rows))]) == set(SUMMARY_COLUMNS)
    bad = [r for r in rows.values() if r["status"] == "error"]
    assert len(bad) == 1 and bad[0]["error"] == "RuntimeError: injected failure" and bad[0]["outcome"] is None
    assert not (results / "runs" / f"{bad[0]['run_key']}.parquet").exists()
    good = [r for r in rows.values() if r["status"] == "ok"]
    for r in good:
        assert r["scenario"] == "front-to-rear" and r["gap"] == 1.5 and r["error"] is None
        assert r["outcome"] is not None and isinstance(r["collided"], bool) and r["wall_s"] > 0
        assert r["version"] == aidm.__version__ and json.loads(r["config_json"])["driver"]["belief"]["n_particles"] == 8
        assert (results / "runs" / f"{r['run_key']}.parquet").exists()
    _no_partial_files(results)
    # resume: nothing is recomputed; --retry-errors recomputes only the failed run
    assert run_sweep(spec, results, jobs=0, progress=False).computed == 0
    monkeypatch.setattr(worker, "simulate", real)
    again = run_sweep(spec, results, jobs=0, progress=False, retry_errors=True)
    assert (again.computed, again.ok) == (1, 1)
    assert all(r["status"] == "ok" for r in _summaries(results).values())
    # the query layer
    cols, out = query(results, "SELECT s.variant, count(DISTINCT r.run_key), count(*) FROM summaries s JOIN runs r USING (run_key) GROUP BY 1")
    assert out == [("full", 4, 4 * 8)]
    result = runner.invoke(app, ["query", "SELECT speed, count(*) AS n FROM summaries GROUP BY speed ORDER BY speed",
                                 "--results", str(results), "--format", "csv"])
    assert result.exit_code == 0 and result.stdout.splitlines() == ["speed,n", "15.0,2", "25.0,2"]
    result = runner.invoke(app, ["query", "SELECT * FROM nowhere", "--results", str(results)])
    assert result.exit_code == 2 and result.stderr.startswith("error: sql: ")


def _cli(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "aidm.cli", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, **kw)


def _run_cli(*args: str, timeout: float = 600) -> str:
    proc = _cli(*args)
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err[-3000:]
    return out


def _tables_equal(a: Path, b: Path) -> bool:
    return pq.read_table(a).equals(pq.read_table(b))


@pytest.mark.timeout(900)
def test_jobs_1_jobs_2_and_dask_give_identical_runs(tmp_path):
    spec = tiny_spec(tmp_path, n_steps=8)
    stores = {}
    for label, args in (("jobs1", ["--jobs", "1"]), ("jobs2", ["--jobs", "2"]), ("dask", ["--jobs", "2", "--executor", "dask"])):
        results = tmp_path / label
        _run_cli("run", str(spec), "--results", str(results), *args)
        rows = _summaries(results)
        assert len(rows) == 8 and all(r["status"] == "ok" for r in rows.values()), rows
        _no_partial_files(results)
        stores[label] = (results, rows)
    base_dir, base = stores["jobs1"]
    for label in ("jobs2", "dask"):
        results, rows = stores[label]
        assert rows.keys() == base.keys()
        for key in base:
            a = {k: v for k, v in base[key].items() if k != "wall_s"}
            b = {k: v for k, v in rows[key].items() if k != "wall_s"}
            assert a == b, (label, key)
            assert _tables_equal(base_dir / "runs" / f"{key}.parquet", results / "runs" / f"{key}.parquet"), (label, key)


@pytest.mark.timeout(900)
def test_sigkill_part_way_then_resume_recomputes_nothing_finished(tmp_path):
    spec = tiny_spec(tmp_path, n_steps=40, speeds=(10.0, 15.0, 20.0, 25.0), repetitions=6, variants=("full",))
    results = tmp_path / "res"
    proc = _cli("run", str(spec), "--jobs", "1", "--results", str(results))
    deadline = time.monotonic() + 600
    summaries = results / "summaries"
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if summaries.is_dir() and sum(not p.name.startswith(".") for p in summaries.iterdir()) >= 3:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep finished before it could be killed: " + proc.stderr.read()[-2000:]
        os.killpg(proc.pid, signal.SIGKILL)  # the coordinator and its workers, like a killed machine
    finally:
        proc.wait(timeout=60)
        proc.stdout.close()
        proc.stderr.close()
    before = {p.name: p.stat().st_mtime_ns for p in summaries.iterdir() if not p.name.startswith(".")}
    assert 3 <= len(before) < 24
    for name in before:  # what is there under a final name is whole
        pq.read_table(summaries / name)
    out = _run_cli("run", str(spec), "--jobs", "1", "--results", str(results))
    after = {p.name: p.stat().st_mtime_ns for p in summaries.iterdir()}
    assert len(after) == 24
    assert all(after[n] == t for n, t in before.items())  # no finished run was recomputed
    total = next(line for line in out.splitlines() if "total" in line)
    numbers = [int(x) for x in total.replace("│", " ").split() if x.isdigit()]
    assert numbers[:3] == [24, len(before), 24 - len(before)], total  # runs, stored before, computed
    print(f"killed after {len(before)} of 24 runs; the rerun computed {24 - len(before)}")
    _no_partial_files(results)
    assert len(list((results / "runs").iterdir())) == 24
    rows = _summaries(results)
    assert all(r["status"] == "ok" for r in rows.values())


@pytest.mark.timeout(900)
def test_a_killed_worker_is_replaced_and_its_run_recomputed(tmp_path):
    from aidm.experiments.executors import run_local

    runs = expand(load_spec(tiny_spec(tmp_path, n_steps=8, variants=("full",))))
    done: dict[str, dict] = {}
    pids: list[int] = []

    def on_result(run, row, trace, who):
        done[run.run_key] = row
        pids.append(who[0])
        if len(done) == 1:
            os.kill(who[0], signal.SIGKILL)

    run_local(runs, 1, on_result)
    assert sorted(done) == sorted(r.run_key for r in runs)
    assert all(row["status"] == "ok" for row in done.values())
    assert len(set(pids)) == 2 and pids[0] != pids[-1]
