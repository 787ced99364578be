"""Faults of a sweep (issue 23, item 2) that the default suite can afford: the lock of a second
command, a full disk, damaged Parquet files. Each runs the real ``aidm run`` command in this
process (``--jobs 0``) with ``aidm.experiments.worker.simulate`` replaced by a stub that fails
at once (an error row is a stored run like any other), so no driver is compiled.

The faults on a real Dask cluster (a killed worker, a killed command, the same three on Dask)
are measured by ``benchmarks/faults.py`` (figures in docs/experiments.md); the slow test at the
end runs it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from aidm.cli import app
from aidm.experiments import worker
from aidm.experiments.store import LOCK_NAME, Store, parquet_problem

ROOT = Path(__file__).resolve().parents[1]
SPEC = """name = "faults-test"
[[blocks]]
scenario = "front-to-rear"
repetitions = 4
grid = {speed = [10.0, 15.0], gap = [1.0, 2.0]}
"""
runner = CliRunner()


@pytest.fixture()
def stub(monkeypatch):
    calls = []

    def fail_at_once(run):
        calls.append(run.run_key)
        raise RuntimeError("stub: not simulated")

    monkeypatch.setattr(worker, "simulate", fail_at_once)
    return calls


@pytest.fixture()
def spec(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text(SPEC)
    return path


def aidm_run(spec: Path, results: Path):
    return runner.invoke(app, ["run", str(spec), "--jobs", "0", "--results", str(results)])


def lines(text: str) -> list[str]:
    return [l for l in text.splitlines() if l.strip()]


def test_a_second_command_refuses_naming_the_lock(tmp_path, spec, stub):
    results = tmp_path / "r"
    with Store(results):  # another command holds the folder
        res = aidm_run(spec, results)
    assert res.exit_code == 2
    err = lines(res.stderr)
    assert len(err) == 1 and err[0].startswith("error: results:") and str(results / LOCK_NAME) in err[0]
    assert stub == []
    assert Store(results).done_keys() == set()
    # once the other command is done, the sweep runs
    assert aidm_run(spec, results).exit_code == 0 and len(Store(results).done_keys()) == 16


def test_damaged_files_are_named_set_aside_and_recomputed(tmp_path, spec, stub):
    results = tmp_path / "r"
    assert aidm_run(spec, results).exit_code == 0
    keys = sorted(Store(results).done_keys())
    victim = Store(results).summary_path(keys[3])
    victim.write_bytes(victim.read_bytes()[:100])  # truncated
    other = Store(results).summary_path(keys[7])
    other.write_bytes(b"PAR1 not really a parquet file PAR1")  # garbage with the magic at both ends
    assert parquet_problem(victim) and parquet_problem(other, whole=True)
    stub.clear()
    res = aidm_run(spec, results)
    assert res.exit_code == 0, res.output
    notes = [l for l in lines(res.stderr) if l.startswith("note:")]
    assert len(notes) == 1 and "2 damaged files moved to" in notes[0]
    assert victim.name in notes[0] and other.name in notes[0]
    assert sorted(stub) == sorted([keys[3], keys[7]])  # exactly those two recomputed
    assert sorted(p.name for p in (results / "damaged" / "summaries").iterdir()) == sorted([victim.name, other.name])
    assert Store(results).scan().damaged == [] and len(Store(results).done_keys()) == 16


def test_query_and_report_skip_damaged_files_by_name(tmp_path, spec, stub):
    results = tmp_path / "r"
    assert aidm_run(spec, results).exit_code == 0
    key = sorted(Store(results).done_keys())[0]
    Store(results).summary_path(key).write_bytes(b"\0" * 50)
    res = runner.invoke(app, ["query", "SELECT count(*) AS n FROM summaries", "--results", str(results), "--format", "json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout) == [{"n": 15}]
    assert key in res.stderr and "damaged" in res.stderr and len(lines(res.stderr)) == 1


def _mount_tmpfs(path: Path, size: str) -> str | None:
    path.mkdir(parents=True, exist_ok=True)
    got = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True, text=True)
    return None if got.returncode == 0 else (got.stderr.strip() or f"mount exited {got.returncode}")


def test_a_full_disk_ends_with_one_line_and_no_partial_file(tmp_path, spec, stub):
    mount = tmp_path / "small"
    why = _mount_tmpfs(mount, "64k")
    if why is not None:
        pytest.skip(f"cannot mount a tmpfs for the full-disk fault: {why}")
    try:
        results = mount / "r"
        res = aidm_run(spec, results)
        assert res.exit_code == 1, res.output
        err = [l for l in lines(res.stderr) if l.startswith("error:")]  # (the progress bar may print too)
        assert len(err) == 1 and err[0].startswith("error: results:") and "No space left on device" in err[0], err
        assert "Traceback" not in res.stderr
        live = [p for d in ("runs", "summaries") for p in (results / d).iterdir()]
        assert not [p for p in live if p.name.startswith(".tmp-")]
        assert all(parquet_problem(p, whole=True) is None for p in live)  # no partial file under a final name
        stored = len(Store(results).done_keys())
        assert 0 < stored < 16
        subprocess.run(["mount", "-o", "remount,size=4m", str(mount)], check=True)
        stub.clear()
        again = aidm_run(spec, results)
        assert again.exit_code == 0, again.output
        assert len(stub) == 16 - stored and len(Store(results).done_keys()) == 16
    finally:
        subprocess.run(["umount", str(mount)], capture_output=True)


@pytest.mark.slow
def test_the_dask_fault_script(tmp_path):
    out = tmp_path / "faults.json"
    got = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "faults.py"), "--work", str(tmp_path / "w"),
                          "--out", str(out)], capture_output=True, text=True, timeout=3600)
    assert got.returncode == 0, got.stderr[-3000:]
    record = json.loads(out.read_text())
    for name in ("kill-worker", "kill-command", "two-commands", "damaged-files"):
        r = record[name]
        assert r["lost"] == 0 and r["unexpected"] == 0 and r["identical_to_uninterrupted"], (name, r)
        assert r["temporary_files"] == 0 and r["unreadable_files"] == 0
    assert record["kill-command"]["kept_from_before"] == record["kill-command"]["runs_stored_when_killed"]
    assert record["two-commands"]["second_command"]["exit_code"] == 2
