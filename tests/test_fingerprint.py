"""Runs keyed by the model code (issue 23, item 1): ``aidm.fingerprint`` and stale runs.

- every module of the package is classified as model code or not (a new module must be put
  on one side, so the fingerprint cannot silently miss it);
- the fingerprint ignores docstrings, comments and formatting, and changes with the code and
  with the numerical libraries' versions;
- end to end, in a temporary copy of the package run in a subprocess: a changed model source
  file makes a sweep recompute the stored runs (they are set aside into ``stale/``, not reused);
  a docs-only change keeps them; ``keep_stale`` keeps them and the report marks them;
- a results folder made before fingerprints (files named by the run id, no fingerprint
  columns) is reported as stale on first use and recomputed.

The sweeps here replace ``aidm.experiments.worker.simulate`` with a stub that fails at once:
an error row is a stored run like any other (a sweep skips it unless ``--retry-errors``), so
the reuse logic is exercised without compiling the driver.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

import aidm
from aidm import fingerprint as FP
from aidm.experiments.store import Store

PKG = Path(aidm.__file__).resolve().parent

NOT_MODEL = ("cli/", "experiments/", "analysis/", "viz/", "integrations/", "gym/", "scenario_kinds/", "__init__.py",
             "_gym_registration.py", "config.py", "io.py", "fingerprint.py", "agent/profiling.py", "sim/benchmark.py")
"""What does not decide a run's outcome (the fingerprint's module doc says why)."""


def test_every_module_is_classified():
    model = {p.as_posix() for p in FP.model_files()}
    assert "agent/preferences.py" in model and "world/collision.py" in model and "sim/run.py" in model
    assert "api.py" in model and "agent/profiling.py" not in model and "sim/benchmark.py" not in model
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG).as_posix()
        is_model = rel in model
        is_other = rel in NOT_MODEL or any(rel.startswith(d) for d in NOT_MODEL if d.endswith("/"))
        assert is_model != is_other, f"{rel}: classify it as model code (aidm.fingerprint.MODEL_SOURCES) or not (NOT_MODEL)"


def test_fingerprint_ignores_docstrings_comments_and_layout_but_not_code():
    code = 'def f(x):\n    """Doc."""\n    return 3 * x  # why\n'
    same = 'def f(x):\n    """Another doc, longer."""\n\n    # a comment\n    return (3 *\n            x)\n'
    other = 'def f(x):\n    """Doc."""\n    return 2 * x\n'
    assert FP.source_digest(code) == FP.source_digest(same)
    assert FP.source_digest(code) != FP.source_digest(other)
    assert FP.source_digest('"""Module doc."""\nA = 1\n') == FP.source_digest("A = 1\n")
    assert FP.source_digest('A = "text"\n') != FP.source_digest('A = "other"\n')  # string values are code


def test_fingerprint_is_cached_and_covers_the_numeric_libraries():
    assert FP.model_fingerprint() is FP.model_fingerprint()
    assert FP.model_fingerprint() == FP.compute_fingerprint()
    assert len(FP.model_fingerprint()) == FP.LENGTH and int(FP.model_fingerprint(), 16) >= 0
    libs = FP.library_versions()
    assert set(libs) == {"jax", "jaxlib", "numpy"}
    assert FP.compute_fingerprint(libraries={**libs, "jax": "0.0.1"}) != FP.compute_fingerprint(libraries=libs)


# ----------------------------------------------------------------------------- end to end

SPEC = """name = "fp-test"
[[blocks]]
scenario = "front-to-rear"
repetitions = 2
grid = {speed = [15.0], gap = [1.5, 2.0]}
"""

SWEEP = r"""
import json, sys
import aidm.experiments.worker as W
from aidm.experiments.sweep import run_sweep
from aidm.fingerprint import model_fingerprint

def stub(run):
    raise RuntimeError("stub: not simulated")

W.simulate = stub
notes = []
report = run_sweep(sys.argv[1], sys.argv[2], jobs=0, progress=False, keep_stale=sys.argv[3] == "keep", notice=notes.append)
print(json.dumps({"fingerprint": model_fingerprint(), "computed": report.computed, "skipped": report.skipped,
                  "set_aside": report.stale_set_aside, "kept": report.stale_kept, "notes": notes}))
"""


def _copy_package(tmp_path: Path) -> Path:
    root = tmp_path / "pkg"
    shutil.copytree(PKG, root / "aidm", ignore=shutil.ignore_patterns("__pycache__"))
    return root


def _sweep(root: Path, spec: Path, results: Path, keep: bool = False) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root), "JAX_PLATFORMS": "cpu"}
    out = subprocess.run([sys.executable, "-c", SWEEP, str(spec), str(results), "keep" if keep else "recompute"],
                         env=env, capture_output=True, text=True, timeout=300, cwd=root)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, f"{path}: {old!r} not found"
    path.write_text(text.replace(old, new, 1))


@pytest.fixture()
def copy_with_runs(tmp_path):
    root = _copy_package(tmp_path)
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    results = tmp_path / "results"
    first = _sweep(root, spec, results)
    assert first["computed"] == 4 and first["skipped"] == 0 and first["notes"] == []
    return root, spec, results, first


def test_a_changed_model_file_makes_stored_runs_stale(copy_with_runs):
    root, spec, results, first = copy_with_runs
    # the probe: the collision term's code multiplied by 3
    pref = root / "aidm" / "agent" / "preferences.py"
    text = pref.read_text()
    assert "def " in text
    pref.write_text(text + "\n\nCOLLISION_SCALE_PROBE = 3.0  # a code change, however small\n")
    again = _sweep(root, spec, results)
    assert again["fingerprint"] != first["fingerprint"]
    assert again["computed"] == 4 and again["skipped"] == 0 and again["set_aside"] == 4
    assert len(again["notes"]) == 1 and "\n" not in again["notes"][0]
    assert f"4 stored runs computed by other model code (4 runs of fingerprint {first['fingerprint']}" in again["notes"][0]
    # the old runs are set aside, not deleted; the live folder holds only this code's runs
    stale = Store(results / "stale" / first["fingerprint"])
    assert len(stale.done_keys()) == 4
    live = Store(results).fingerprints()
    assert len(live) == 4 and {fp for fp, _ in live.values()} == {again["fingerprint"]}
    assert {rid for _, rid in live.values()} == {rid for _, rid in stale.fingerprints().values()}


def test_a_docs_only_change_keeps_stored_runs(copy_with_runs):
    root, spec, results, first = copy_with_runs
    # documentation, the command line, the report and a model docstring: none decides a run
    _edit(root / "aidm" / "cli" / "main.py", '"""', '"""Reworded. ')
    _edit(root / "aidm" / "viz" / "report.py", "def ", "# a comment\ndef ")
    _edit(root / "aidm" / "agent" / "preferences.py", '"""', '"""A docstring reworded. ')
    again = _sweep(root, spec, results)
    assert again["fingerprint"] == first["fingerprint"]
    assert again["computed"] == 0 and again["skipped"] == 4 and again["notes"] == [] and again["set_aside"] == 0


def test_keep_stale_reuses_and_the_report_marks_them(copy_with_runs, tmp_path):
    root, spec, results, first = copy_with_runs
    _edit(root / "aidm" / "world" / "collision.py", "def ", "PROBE = 1\n\n\ndef ")
    kept = _sweep(root, spec, results, keep=True)
    assert kept["computed"] == 0 and kept["skipped"] == 4 and kept["kept"] == 4 and kept["set_aside"] == 0
    assert "kept (--keep-stale)" in kept["notes"][0]
    # this (unchanged) code sees the same folder as holding runs of another fingerprint
    stale = Store(results).stale(kept["fingerprint"])
    assert len(stale) == 4 and stale.by_fingerprint() == {first["fingerprint"]: 4}
    # the copy was this code before the edit: this process's runs are the stored ones ...
    import dataclasses

    from aidm.experiments import expand, load_spec
    from aidm.experiments.expand import run_key

    assert first["fingerprint"] == FP.model_fingerprint()
    runs = expand(load_spec(spec))
    assert Store(results).resolve(runs) == {r.run_key: r.run_key for r in runs}
    # ... and for the edited code's runs they stand in only with keep_stale
    fp = kept["fingerprint"]
    edited = [dataclasses.replace(r, run_key=run_key(r.run_id, fp), model_fingerprint=fp) for r in runs]
    assert Store(results).resolve(edited) == {}
    stand_in = Store(results).resolve(edited, keep_stale=True, stale=stale)
    assert stand_in == {e.run_key: r.run_key for e, r in zip(edited, runs)}
    # the report of the folder, built by the edited code, marks them
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run([sys.executable, "-m", "aidm.cli", "report", "--results", str(results)], env=env,
                         capture_output=True, text=True, timeout=300, cwd=root)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "4 stored runs computed by other model code" in out.stderr and out.stderr.count("note:") == 1
    html = (results / "report.html").read_text()
    assert "4 of 4 runs were computed by other model code" in html and "stale: other model code" in html


def test_a_store_made_before_fingerprints_is_reported_stale(tmp_path):
    """Old stores: files named by the run id, rows without run_id / model_fingerprint."""
    from aidm.experiments import expand, load_spec
    from aidm.experiments.store import summary_table
    from aidm.experiments.sweep import run_sweep
    from aidm.experiments import worker

    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    runs = expand(load_spec(spec))
    results = tmp_path / "old"
    store = Store(results)
    store.summaries_dir.mkdir(parents=True)
    for r in runs:
        row = {**r.identity_row(), "status": "ok", "run_key": r.run_id}
        table = summary_table(row).drop_columns(["run_id", "model_fingerprint"])
        pq.write_table(table, store.summary_path(r.run_id))
    assert Store(results).fingerprints() == {r.run_id: (None, r.run_id) for r in runs}
    notes: list[str] = []
    real = worker.simulate

    def stub(run):
        raise RuntimeError("stub")

    worker.simulate = stub
    try:
        report = run_sweep(spec, results, jobs=0, progress=False, notice=notes.append)
    finally:
        worker.simulate = real
    assert report.computed == 4 and report.skipped == 0 and report.stale_set_aside == 4
    assert len(notes) == 1 and "4 runs made before model fingerprints" in notes[0]
    assert len(Store(results / "stale" / "none").done_keys()) == 4
    assert Store(results).done_keys() == {r.run_key for r in runs}


def test_query_and_report_say_so(tmp_path):
    """`aidm query` and `aidm report` print one line about runs of other model code, and the
    query shows the model_fingerprint column."""
    from typer.testing import CliRunner

    from aidm.cli import app
    from aidm.experiments import expand, load_spec
    from aidm.experiments.store import summary_table, write_table_atomic

    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    runs = expand(load_spec(spec))
    results = tmp_path / "r"
    for r in runs[:2]:
        row = {**r.identity_row(), "status": "error", "error": "stub", "model_fingerprint": "0123456789abcdef"}
        write_table_atomic(summary_table(row), Store(results).summary_path(r.run_key))
    res = CliRunner().invoke(app, ["query", "SELECT model_fingerprint, count(*) AS n FROM summaries GROUP BY 1",
                                   "--results", str(results), "--format", "json"])
    assert res.exit_code == 0, res.output
    assert "2 stored runs computed by other model code (2 runs of fingerprint 0123456789abcdef" in res.stderr
    assert json.loads(res.stdout) == [{"model_fingerprint": "0123456789abcdef", "n": 2}]
