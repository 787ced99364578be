"""aidm query cannot write or read outside the store; sizes on the command line and in specs
are bounded."""

import hashlib

import pytest
from typer.testing import CliRunner

from aidm.cli import app
from aidm.experiments.query import QueryRefused, query
from aidm.experiments.loading import parse_spec
from aidm.fingerprint import model_fingerprint
from aidm.experiments.spec import SpecError
from aidm.experiments.store import Store

runner = CliRunner()


def _store(tmp_path):
    root = tmp_path / "res"
    with Store(root) as store:
        for i in range(3):
            key = hashlib.sha256(str(i).encode()).hexdigest()
            store.write({"run_key": key, "spec": "t", "scenario": "benign", "status": "ok", "repetition": i,
                         "model_fingerprint": model_fingerprint()})  # runs of this code: no stale note
    return root


def _snapshot(root):
    return sorted((p.relative_to(root), p.stat().st_size) for p in root.rglob("*"))


def test_query_reads(tmp_path):
    root = _store(tmp_path)
    assert query(root, "SELECT count(*) FROM summaries")[1] == [(3,)]
    assert query(root, "DESCRIBE summaries")[0]
    assert query(root, "EXPLAIN SELECT * FROM summaries")[1]


@pytest.mark.parametrize("sql", [
    "COPY (SELECT 1) TO '{out}'",
    "COPY summaries TO '{root}/summaries/extra.parquet'",
    "DROP VIEW summaries",
    "CREATE TABLE t AS SELECT 1",
    "ATTACH '{out}.db'",
    "SELECT * FROM read_parquet('{outside}')",
    "SELECT * FROM read_csv('{outside}')",
    "SET enable_external_access = true",
    "SELECT 1; DROP VIEW summaries",
    "INSTALL httpfs",
])
def test_query_refuses_writes_and_outside_paths(tmp_path, sql):
    root = _store(tmp_path)
    outside = tmp_path / "secret.csv"
    outside.write_text("a,b\n1,2\n")
    out = tmp_path / "written.csv"
    before = _snapshot(root)
    text = sql.format(out=out, root=root, outside=outside)
    with pytest.raises(Exception):
        query(root, text)
    res = runner.invoke(app, ["query", text, "--results", str(root)])
    assert res.exit_code == 2
    lines = [l for l in res.output.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: sql:"), res.output
    assert _snapshot(root) == before and not out.exists() and not (tmp_path / "written.csv.db").exists()


def test_refusal_names_the_statement(tmp_path):
    root = _store(tmp_path)
    with pytest.raises(QueryRefused, match="DROP statements are not run"):
        query(root, "DROP VIEW summaries")


@pytest.mark.parametrize("args", [["front-to-rear", "--steps", "100000000"], ["lateral-incursion", "--steps", "3001"],
                                  ["benign", "--steps", "5000"]])
def test_simulate_steps_are_bounded(tmp_path, args):
    res = runner.invoke(app, ["simulate", *args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert res.output.strip().startswith("error: steps: at most 3000"), res.output
    assert not (tmp_path / "o").exists()


def test_spec_sizes_are_bounded():
    with pytest.raises(SpecError, match="repetitions"):
        parse_spec({"blocks": [{"scenario": "benign", "repetitions": 100_000}]})
    with pytest.raises(SpecError, match="n_steps"):
        parse_spec({"n_steps": 5000, "blocks": [{"scenario": "benign"}]})
    res = runner.invoke(app, ["validate", "--seeds", "100000"])
    assert res.exit_code == 2 and "seeds" in res.output
