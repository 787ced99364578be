"""The results store: one trace and one summary row per run, each an atomic Parquet file.

Layout of a results folder::

    runs/<run_key>.parquet        the per-step trace (``Trace.to_parquet``)
    summaries/<run_key>.parquet   one row, ``SUMMARY_SCHEMA``
    .aidm-sweep.lock              held (flock) by the one sweep writing to the folder
    stale/<fingerprint>/          runs set aside because other model code computed them
                                  (``runs/`` and ``summaries/`` as above; a store of its own)
    damaged/                      files that did not read as whole Parquet files, set aside

**Stale runs.** Every summary row records the ``model_fingerprint`` of the code that computed
it (``aidm.fingerprint``) and the ``run_id`` (what the run is, without the code); the run key
hashes both (``aidm.experiments.expand``). A row of another fingerprint, or of none (a store
made before fingerprints: its files are named by the run id and lack both columns), is
*stale*. ``Store.stale()`` finds them; a sweep sets them aside (``set_aside``: moved, never
deleted, into ``stale/<fingerprint>/``, trace first, so a kill in between leaves a summary
that the next sweep moves) and recomputes them, or, with ``keep_stale``, counts a stale run
whose run id matches as done (``resolve``); readers then mark it. ``stale_notice`` is the
one line every command prints about them.

**Damaged files.** ``scan()`` reads every summary file whole and the footer of every trace
(a Parquet file ends in its metadata, so a truncated or overwritten file fails there): a file
that does not read, or a summary whose ``run_key`` is not its file name, is *damaged* (with
the other file of its run; a missing trace is not: traces may be deleted to save space). A sweep moves such a run's files into ``damaged/`` (never deletes them,
never reads them as data), names them in one line and recomputes the run.

**Write failures.** A full disk, an exceeded quota or a read-only folder while a run is stored
raises ``StoreWriteError`` naming the file: the temporary file is removed, so no partial file
is left under a final name, every run stored before stays, and rerunning the command on free
space completes the sweep.

A run is *done* when its summary exists; the trace is written first, so a done run of status
``ok`` always has its trace. Every file is written under a temporary name (``.tmp-*``) in its
final folder and renamed into place (``os.replace``), so no reader ever sees a partial file
under a final name; a sweep that is killed can leave ``.tmp-*`` files behind, and the next
sweep on the folder removes them before it starts (it holds the lock, so they cannot belong
to a live writer). Only the sweep's coordinating process writes; workers return their results
to it.

The summary columns (``SUMMARY_SCHEMA``, ``SUMMARY_COLUMNS``, ``UNITS``; or ``summary_schema()``,
``summary_columns()``, ``units()``) are generated from the store's own columns
(``BOOKKEEPING_FIELDS``) and the fields the scenario kinds declare (``aidm.scenario_kinds``), on
every access: a kind registered later adds its columns. Times [s], accelerations [m/s^2], inverse
TTC [1/s]; rows of status ``error`` hold null measurements (``collided``/``departed`` included)
and the error message. With the built-in kinds the schema is the one the store has always had
(tests/test_scenario_registry.py checks it column by column), so existing stores stay readable;
readers union files by column name (a column a file lacks reads as null).
"""

from __future__ import annotations

import fcntl
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import pyarrow as pa
import pyarrow.parquet as pq

from aidm import scenario_kinds as K
from aidm.scenario_kinds import Field

TMP_PREFIX = ".tmp-"
LOCK_NAME = ".aidm-sweep.lock"
STALE_DIR = "stale"
NO_FINGERPRINT = "none"
"""The ``stale/`` subfolder name of runs made before model fingerprints."""

BOOKKEEPING_HEAD: tuple[Field, ...] = (
    Field("run_key", str, None, "SHA-256 of the run id and the model fingerprint (aidm.experiments.expand): the file name"),
    Field("spec", str, None, "the spec's name"),
)
BOOKKEEPING_MID: tuple[Field, ...] = (
    Field("variant", str, None, "the driver (ablation) variant"),
    Field("param_set", str, None, "the parameter set's label (default: the unchanged configuration)"),
    Field("repetition", int, None, "the repetition number within its condition"),
    Field("seed", int, None, "the run's seed (aidm.seeding)"),
    Field("status", str, None, "ok or error"),
    Field("error", str, None, "the exception's type and message of a failed run, else null"),
)
BOOKKEEPING_TAIL: tuple[Field, ...] = (
    Field("wall_s", float, "s", "wall time of the run in its worker"),
    Field("version", str, None, "the aidm version that computed the run"),
    Field("run_id", str, None, "SHA-256 of the run's version, configuration, scenario and seed: the run without the code (aidm.experiments.expand)"),
    Field("model_fingerprint", str, None, "hash of the model code that computed the run (aidm.fingerprint); null: made before fingerprints"),
    Field("config_json", str, None, "the resolved configuration as canonical JSON (what aidm simulate --config reads)"),
)
BOOKKEEPING_FIELDS = BOOKKEEPING_HEAD + BOOKKEEPING_MID + BOOKKEEPING_TAIL
"""The store's own columns (``aidm.scenario_kinds.RESERVED``: no scenario kind may declare them)."""


def summary_fields() -> tuple[Field, ...]:
    """Every column of a summary row, in order: ``run_key``, ``spec``, the registry's
    description columns (``scenario``, ``scenario_variant``, ``speed``, ``gap``), ``variant``,
    ``param_set``, ``repetition``, ``seed``, ``status``, ``error``, the registry's measurement
    columns (``aidm.scenario_kinds.measurement_fields()``), ``wall_s``, ``version``, ``config_json``."""
    return BOOKKEEPING_HEAD + K.DESCRIPTION_FIELDS + BOOKKEEPING_MID + K.measurement_fields() + BOOKKEEPING_TAIL


def summary_schema() -> pa.Schema:
    """The Arrow schema of a summary row (``summary_fields()``; generated from the registry)."""
    return pa.schema([(f.name, f.arrow_type()) for f in summary_fields()])


def summary_columns() -> tuple[str, ...]:
    return tuple(f.name for f in summary_fields())


def units() -> dict[str, str]:
    """Column -> unit of the columns that have one (times [s], accelerations [m/s^2], inverse
    TTC [1/s], speed [m/s]), in column order; written into every summary file's metadata."""
    return {f.name: f.unit for f in summary_fields() if f.unit}


def __getattr__(name: str) -> Any:
    # SUMMARY_SCHEMA, SUMMARY_COLUMNS and UNITS are generated from the scenario-kind registry on
    # every access (a kind registered later adds its columns)
    if name == "SUMMARY_SCHEMA":
        return summary_schema()
    if name == "SUMMARY_COLUMNS":
        return summary_columns()
    if name == "UNITS":
        return units()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class StoreLocked(RuntimeError):
    """Another sweep holds the results folder."""


class StoreWriteError(RuntimeError):
    """Storing a run failed (disk full, quota, read-only): see the module doc."""


DAMAGED_DIR = "damaged"
MAX_NAMED = 5
"""Damaged files named in the one-line notice (the rest are counted)."""


def read_checked(path: Path, whole: bool = False) -> tuple[pa.Table | None, str | None]:
    """(the table or None, why ``path`` is not a readable Parquet file or None). Checks the
    ``PAR1`` magic at both ends and parses the footer; with ``whole``, also reads every column
    and returns the table (so a caller that needs the data reads the file once)."""
    try:
        size = path.stat().st_size
        if size < 12:
            return None, f"truncated ({size} bytes)"
        with open(path, "rb") as fh:
            head = fh.read(4)
            fh.seek(-4, os.SEEK_END)
            tail = fh.read(4)
        if head != b"PAR1" or tail != b"PAR1":
            return None, "not a whole Parquet file (truncated or overwritten)"
        if whole:
            return pq.read_table(path), None
        pq.read_metadata(path)
    except Exception as e:  # pyarrow raises ArrowInvalid, OSError and others for a damaged file
        return None, f"unreadable ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})"
    return None, None


def parquet_problem(path: Path, whole: bool = False) -> str | None:
    """Why ``path`` is not a readable Parquet file, or None (``read_checked``)."""
    return read_checked(path, whole)[1]


@dataclass
class StoreScan:
    """What ``Store.scan`` found: per done run its (fingerprint or None, run id, status), and the
    damaged files as (path, reason)."""

    rows: dict[str, tuple[str | None, str, str | None]] = field(default_factory=dict)
    damaged: list[tuple[Path, str]] = field(default_factory=list)
    unreadable: set[Path] = field(default_factory=set)
    """The damaged files that do not read at all (readers skip these; a sweep sets aside every
    damaged file, also a readable summary that is not one row named by its run key)."""

    def damaged_notice(self, root: str | os.PathLike) -> str:
        names = [f"{p.parent.name}/{p.name} ({why})" for p, why in self.damaged[:MAX_NAMED]]
        more = len(self.damaged) - len(names)
        listing = "; ".join(names) + (f"; and {more} more" if more > 0 else "")
        return (f"{root}: {len(self.damaged)} damaged file{'s' if len(self.damaged) != 1 else ''} moved to "
                f"{Path(root) / DAMAGED_DIR}/ and their runs recomputed: {listing}")


@dataclass
class StaleRuns:
    """The stored runs that other model code computed (see module doc).

    ``keys``: stored key -> (fingerprint or None, run id) of each stale run."""

    current: str
    keys: dict[str, tuple[str | None, str]] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.keys)

    def by_fingerprint(self) -> dict[str | None, int]:
        out: dict[str | None, int] = {}
        for fp, _ in self.keys.values():
            out[fp] = out.get(fp, 0) + 1
        return dict(sorted(out.items(), key=lambda kv: -kv[1]))

    def describe(self) -> str:
        """'326 runs of fingerprint 3fb2860024a9774b, 12 made before fingerprints'."""
        parts = []
        for fp, n in self.by_fingerprint().items():
            runs = f"{n} run{'s' if n != 1 else ''}"
            parts.append(f"{runs} made before model fingerprints" if fp is None else f"{runs} of fingerprint {fp}")
        return ", ".join(parts)

    def run_ids(self) -> dict[str, str]:
        """Run id -> stored key of the stale runs."""
        return {rid: key for key, (_, rid) in self.keys.items()}


def stale_notice(root: str | os.PathLike, stale: StaleRuns, action: str) -> str:
    """The one line a command prints about stale runs: where, how many, which fingerprints,
    the current one, and what the command does with them (``action``)."""
    return (f"{root}: {len(stale)} stored run{'s' if len(stale) != 1 else ''} computed by other model code "
            f"({stale.describe()}; this code is {stale.current}): {action}")


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def summary_table(row: dict[str, Any]) -> pa.Table:
    """A one-row table of ``SUMMARY_SCHEMA`` (missing keys are null; unknown keys refused)."""
    columns = summary_columns()
    extra = set(row) - set(columns)
    if extra:
        raise ValueError(f"summary row has unknown columns: {', '.join(sorted(extra))}")
    table = pa.Table.from_pylist([{k: row.get(k) for k in columns}], schema=summary_schema())
    meta = {b"aidm.units": json.dumps(units()).encode()}
    return table.replace_schema_metadata(meta)


def write_table_atomic(table: pa.Table, path: Path) -> Path:
    """Write ``table`` to ``path`` through a temporary file in the same folder + rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=TMP_PREFIX, suffix=".parquet")
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


class Store:
    """A results folder (see module doc). Use as a context manager to hold the lock."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.runs_dir = self.root / "runs"
        self.summaries_dir = self.root / "summaries"
        self._lock_fd: int | None = None

    # -- lifecycle
    def open(self) -> "Store":
        """Create the folders, take the lock (``StoreLocked`` if another sweep holds it) and
        remove temporary files that a killed sweep left."""
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        self.summaries_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.root / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise StoreLocked(f"{self.root}: another aidm command is writing to this results folder (it holds the lock "
                              f"{self.root / LOCK_NAME}); wait for it to finish, or give another --results") from None
        self._lock_fd = fd
        self.remove_temporary()
        return self

    def close(self) -> None:
        if self._lock_fd is not None:
            self.remove_temporary()
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> "Store":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def temporary_files(self) -> list[Path]:
        out: list[Path] = []
        for folder in (self.runs_dir, self.summaries_dir):
            if folder.is_dir():
                out += [p for p in folder.iterdir() if p.name.startswith(TMP_PREFIX)]
        return out

    def remove_temporary(self) -> int:
        files = self.temporary_files()
        for p in files:
            p.unlink(missing_ok=True)
        return len(files)

    # -- contents
    def summary_path(self, key: str) -> Path:
        return self.summaries_dir / f"{key}.parquet"

    def trace_path(self, key: str) -> Path:
        return self.runs_dir / f"{key}.parquet"

    def done_keys(self) -> set[str]:
        """Keys of the runs whose summary exists."""
        if not self.summaries_dir.is_dir():
            return set()
        return {p.name[: -len(".parquet")] for p in self.summaries_dir.iterdir()
                if p.name.endswith(".parquet") and not p.name.startswith(TMP_PREFIX)}

    def error_keys(self, keys: Iterable[str] | None = None) -> set[str]:
        """Keys (among ``keys``, default all done) whose summary has status ``error``."""
        keys = self.done_keys() if keys is None else set(keys) & self.done_keys()
        out = set()
        for k in keys:
            status = pq.read_table(self.summary_path(k), columns=["status"]).column("status")[0].as_py()
            if status != "ok":
                out.add(k)
        return out

    def read_summary(self, key: str) -> dict[str, Any]:
        return pq.read_table(self.summary_path(key)).to_pylist()[0]

    # -- model fingerprints
    def fingerprints(self, scan: StoreScan | None = None) -> dict[str, tuple[str | None, str]]:
        """Stored key -> (model fingerprint or None, run id) of every done run that reads (a
        file without the columns was made before fingerprints, and its key is its run id)."""
        scan = self.scan() if scan is None else scan
        return {key: (fp, rid) for key, (fp, rid, _status) in scan.rows.items()}

    def stale(self, current: str | None = None, scan: StoreScan | None = None) -> StaleRuns:
        """The done runs whose model fingerprint is not ``current`` (default: this code's)."""
        from aidm.fingerprint import model_fingerprint

        current = model_fingerprint() if current is None else current
        return StaleRuns(current, {k: v for k, v in self.fingerprints(scan).items() if v[0] != current})

    def set_aside(self, stale: StaleRuns) -> Path:
        """Move the stale runs into ``stale/<fingerprint>/`` (trace, then summary: each an atomic
        rename; a run already there is replaced). Returns the ``stale`` folder."""
        base = self.root / STALE_DIR
        for key, (fp, _) in stale.keys.items():
            dest = Store(base / (fp or NO_FINGERPRINT))
            dest.runs_dir.mkdir(parents=True, exist_ok=True)
            dest.summaries_dir.mkdir(parents=True, exist_ok=True)
            if self.trace_path(key).exists():
                os.replace(self.trace_path(key), dest.trace_path(key))
            if self.summary_path(key).exists():
                os.replace(self.summary_path(key), dest.summary_path(key))
        return base

    def resolve(self, runs: Iterable[Any], keep_stale: bool = False, stale: StaleRuns | None = None) -> dict[str, str]:
        """Run key -> stored key of the done runs among ``runs`` (``aidm.experiments.expand.Run``):
        the run's own key, or, with ``keep_stale``, a stale run of the same run id."""
        done = self.done_keys()
        by_id = {}
        if keep_stale:
            by_id = (self.stale() if stale is None else stale).run_ids()
        out = {}
        for r in runs:
            if r.run_key in done:
                out[r.run_key] = r.run_key
            elif r.run_id in by_id:
                out[r.run_key] = by_id[r.run_id]
        return out

    # -- writing (the sweep's coordinator only)
    def write(self, row: dict[str, Any], trace: Any | None = None, particles: bool = False) -> None:
        """Store one run: its trace (if any) first, then its summary row. ``StoreWriteError``
        (naming the file) when the file system refuses (disk full, quota, read-only)."""
        key = row["run_key"]
        path = self.trace_path(key)
        try:
            if trace is not None:
                trace.to_parquet(path, particles=particles)
            path = self.summary_path(key)
            write_table_atomic(summary_table(row), path)
        except OSError as e:  # pyarrow's IO errors are OSErrors too
            why = e.strerror or str(e).splitlines()[0]
            raise StoreWriteError(f"{path}: cannot be written ({why})") from None

    # -- damage
    def scan(self) -> StoreScan:
        """Read every done run's summary (whole) and its trace's footer (module doc)."""
        out = StoreScan()
        for key in sorted(self.done_keys()):
            spath, tpath = self.summary_path(key), self.trace_path(key)
            table, problem = read_checked(spath, whole=True)  # one read: checked and used
            row: dict[str, Any] = {}
            if problem is not None:
                out.unreadable.add(spath)
            else:
                row = table.slice(0, 1).to_pylist()[0] if table.num_rows == 1 else {}
                if table.num_rows != 1:
                    problem = f"{table.num_rows} rows instead of one"
                elif row.get("run_key") != key:
                    problem = f"its run_key is {row.get('run_key')!r}, not its file name"
            if problem is not None:
                out.damaged.append((spath, problem))
                if tpath.exists():
                    out.damaged.append((tpath, "trace of a damaged summary"))
                continue
            if tpath.exists():  # a missing trace is no damage (a user may delete traces to save space)
                tproblem = parquet_problem(tpath)
                if tproblem is not None:
                    out.damaged.append((tpath, tproblem))
                    out.unreadable.add(tpath)
                    out.damaged.append((spath, "summary of a damaged trace"))
                    continue
            out.rows[key] = (row.get("model_fingerprint"), row.get("run_id") or key, row.get("status"))
        return out

    def set_aside_damaged(self, scan: StoreScan) -> Path:
        """Move the damaged files of ``scan`` into ``damaged/runs`` and ``damaged/summaries``."""
        base = self.root / DAMAGED_DIR
        for path, _ in scan.damaged:
            if path.exists():
                dest = base / path.parent.name / path.name
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(path, dest)
        return base
