"""DuckDB over a results folder: views ``summaries`` and ``runs``.

``connect(results)`` returns an in-memory DuckDB connection with

- ``summaries``: every summary row (``aidm.experiments.store.SUMMARY_SCHEMA``), read from
  ``summaries/*.parquet``;
- ``runs``: every trace row (one per step; the trace columns of ``aidm.sim.trace``) with its
  ``run_key``, read from ``runs/*.parquet``; join with ``summaries`` on ``run_key``.

Temporary files (``.tmp-*``) and damaged files (``aidm.experiments.store.Store.scan``: a file
that is not a whole Parquet file, with the rest of its run) are never read. An empty folder
gives empty views.

``query`` is read-only: after the views are created the connection may read only the store's
own Parquet files (DuckDB's ``allowed_paths`` with ``enable_external_access = false``, then
``lock_configuration``), so ``COPY ... TO``, ``ATTACH``, ``read_csv('/elsewhere')`` and
extension loading fail, and only reading statements (``SELECT``, ``EXPLAIN``; ``DESCRIBE`` and
``SHOW`` are selects) are executed: ``DROP``, ``CREATE``, ``INSERT``, ``SET``, ``PRAGMA`` and
the like raise ``QueryRefused`` before anything runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from aidm.experiments.store import Store, summary_schema

READING_STATEMENTS = ("SELECT", "EXPLAIN")
"""DuckDB statement types ``query`` executes (``DESCRIBE``, ``SHOW``, ``SUMMARIZE`` parse as SELECT)."""


class QueryRefused(ValueError):
    """A statement ``query`` does not run (it would change the store or reach outside it)."""


def _data_files(folder: Path) -> list[str]:
    """The store's Parquet files of ``folder`` (run keys are hex digests; temporary files start
    with '.')."""
    if not folder.is_dir():
        return []
    return sorted(str(p) for p in folder.iterdir() if p.name.endswith(".parquet") and not p.name.startswith("."))


def _sql_list(items: list[str]) -> str:
    return "[" + ", ".join("'" + t.replace("'", "''") + "'" for t in items) + "]"


def connect(results: str | Path, *, read_only: bool = True):
    """In-memory DuckDB connection with the ``summaries`` and ``runs`` views. With
    ``read_only`` (default) the connection can afterwards read only those files (module doc)."""
    import duckdb

    root = Path(results)
    damaged = {str(p) for p, _ in Store(root).scan().damaged}
    con = duckdb.connect(":memory:")
    summaries = [f for f in _data_files(root / "summaries") if f not in damaged]
    runs = [f for f in _data_files(root / "runs") if f not in damaged]
    if summaries:
        con.execute(f"CREATE VIEW summaries AS SELECT * FROM read_parquet({_sql_list(summaries)}, union_by_name = true)")
    else:
        con.register("_empty_summaries", summary_schema().empty_table())
        con.execute("CREATE VIEW summaries AS SELECT * FROM _empty_summaries")
    if runs:
        con.execute(
            "CREATE VIEW runs AS SELECT regexp_extract(filename, '([0-9a-f]{64})\\.parquet$', 1) AS run_key, "
            f"* EXCLUDE (filename) FROM read_parquet({_sql_list(runs)}, union_by_name = true, filename = true)"
        )
    else:
        con.execute("CREATE VIEW runs AS SELECT CAST(NULL AS VARCHAR) AS run_key WHERE false")
    if read_only:
        if summaries or runs:
            con.execute(f"SET allowed_paths = {_sql_list(summaries + runs)}")
        con.execute("SET enable_external_access = false")
        con.execute("SET lock_configuration = true")
    return con


def check_reading(con, sql: str) -> None:
    """Raise ``QueryRefused`` unless every statement of ``sql`` only reads."""
    for st in con.extract_statements(sql):
        kind = str(st.type).rsplit(".", 1)[-1]
        if kind not in READING_STATEMENTS:
            raise QueryRefused(f"{kind} statements are not run: aidm query only reads the results (SELECT, EXPLAIN, "
                               "DESCRIBE, SHOW); the store is changed only by aidm run")


def query(results: str | Path, sql: str) -> tuple[list[str], list[tuple[Any, ...]]]:
    """(column names, rows) of ``sql`` over the results folder's views (read-only)."""
    con = connect(results)
    try:
        check_reading(con, sql)
        cur = con.execute(sql)
        if cur.description is None:
            return [], []
        return [d[0] for d in cur.description], cur.fetchall()
    finally:
        con.close()
