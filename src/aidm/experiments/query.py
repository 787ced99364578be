"""DuckDB over a results folder: views ``summaries`` and ``runs``.

``connect(results)`` returns an in-memory DuckDB connection with

- ``summaries``: every summary row (``aidm.experiments.store.SUMMARY_SCHEMA``), read from
  ``summaries/*.parquet``;
- ``runs``: every trace row (one per step; the trace columns of ``aidm.sim.trace``) with its
  ``run_key``, read from ``runs/*.parquet``; join with ``summaries`` on ``run_key``.

Temporary files (``.tmp-*``) are never read. An empty folder gives empty views.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from aidm.experiments.store import SUMMARY_SCHEMA

_KEY_GLOB = "[0-9a-f]*.parquet"  # run keys are hex digests; temporary files start with '.'


def _has_files(folder: Path) -> bool:
    return folder.is_dir() and any(p.name.endswith(".parquet") and not p.name.startswith(".") for p in folder.iterdir())


def _sql_string(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def connect(results: str | Path):
    """In-memory DuckDB connection with the ``summaries`` and ``runs`` views."""
    import duckdb

    root = Path(results)
    con = duckdb.connect(":memory:")
    summaries = root / "summaries"
    if _has_files(summaries):
        glob = _sql_string(str(summaries / _KEY_GLOB))
        con.execute(f"CREATE VIEW summaries AS SELECT * FROM read_parquet({glob}, union_by_name = true)")
    else:
        con.register("_empty_summaries", SUMMARY_SCHEMA.empty_table())
        con.execute("CREATE VIEW summaries AS SELECT * FROM _empty_summaries")
    runs = root / "runs"
    if _has_files(runs):
        glob = _sql_string(str(runs / _KEY_GLOB))
        con.execute(
            "CREATE VIEW runs AS SELECT regexp_extract(filename, '([0-9a-f]{64})\\.parquet$', 1) AS run_key, "
            f"* EXCLUDE (filename) FROM read_parquet({glob}, union_by_name = true, filename = true)"
        )
    else:
        con.execute("CREATE VIEW runs AS SELECT CAST(NULL AS VARCHAR) AS run_key WHERE false")
    return con


def query(results: str | Path, sql: str) -> tuple[list[str], list[tuple[Any, ...]]]:
    """(column names, rows) of ``sql`` over the results folder's views."""
    con = connect(results)
    try:
        cur = con.execute(sql)
        if cur.description is None:
            return [], []
        return [d[0] for d in cur.description], cur.fetchall()
    finally:
        con.close()
