"""The reproduction report: one self-contained HTML file from a results store.

``build_report(results_dir, out)`` reads the per-run summary table
(``results_dir/summaries/*.parquet``, one row per run; through DuckDB when the ``duckdb``
module is importable, else pyarrow) and writes ``out`` atomically (temporary file in the same
folder, then rename). The page needs nothing else: figures are embedded as base64 PNG, the
style is inline, there are no scripts and no links to other resources.

Contents, in this order (the first screen answers "how well does this reproduce the paper?"):

- the header: the package version, the git commit of the checkout the report was built from
  (the short hash, with "+ local changes" for a dirty tree; "not a git checkout" for an
  installed package), the model fingerprint of this code (``aidm.fingerprint.model_fingerprint``) and those of
  the runs (any that is not this code's marked stale, with a warning box above the header), the runs, specs and versions of the store;
- "At a glance": the verdict panel (``aidm.experiments.validate.row_verdicts``: the
  ``aidm validate`` items that summary rows can judge, each met / missed / not enough runs,
  ours beside the reference) above the Fig. 6-style ablation figure of the fit statistics
  (every panel names the variants on its x axis);
- the reproduction table, in a pane of its own whose header row and first column (the
  measure) stay in view while the variants scroll, with the colour key right above it: for
  every fit metric of the paper (``aidm.scenario_kinds.METRICS``) and a set of descriptive measures
  (outcome shares, median response times), per variant our value +- SD (posterior SD for I,
  bootstrap SD otherwise), the human reference, and the
  replication target (the deposit tables shipped in ``aidm/data/targets``; the paper's
  statements where it gives no number). A cell of an ablation whose difference from the full
  model has |SNR| > 3 (docs/model.md §8.5) is marked. Where a human number is missing the row
  says so (``human.MISSING``) instead of showing one;
- the figures of ``aidm.viz.experiment_figures`` (full model; ablation grid; when the store has
  one-at-a-time parameter sets, the paper's Figs. 7-8 views: box plots per parameter value with
  the published value marked and |SNR| > 3 differences highlighted, docs/sensitivity.md);
- the global sensitivity indices (Morris or Sobol) when ``aidm gsa`` wrote them
  (``aidm.experiments.gsa.report_section``);
- the sections the kinds declare (``ScenarioKind.report_sections``): the front-to-rear
  conditions of the full model beside the deposit's
  (``aidm/data/targets/front_to_rear_baseline.csv``); the occluded-crossing measurements per
  model and scenario variant, measured again from the stored traces, with the speed / lateral
  offset figure (``aidm.viz.occluded_crossing``);
- run counts per scenario, variant and parameter set, and every failed run with its error;
- the package version(s) and the resolved configuration(s) that produced the runs;
- the provenance of the human data and the definitions used.

Only runs whose ``param_set`` is ``default`` (or null) enter the table and the ablation grid;
the others are sensitivity settings of their variant (points of a global design and fit
candidates, ``gsa.is_design_label``, are left out of those).
"""

from __future__ import annotations

import base64
import datetime as _dt
import functools
import html
import inspect
import json
import math
import os
import subprocess
import tempfile
import zlib
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import aidm
from aidm import scenario_kinds as K
from aidm.analysis import human
from aidm.analysis import statistics as S
from aidm.analysis.source_data import deposit_targets
from aidm.experiments.gsa import is_design_label
from aidm.experiments.store import Store
from aidm.experiments.gsa import report_section as gsa_report_section
from aidm.fingerprint import model_fingerprint
from aidm.experiments.validate import row_verdicts
from aidm.viz import experiment_figures as F

DEFAULT_PARAM_SET = "default"
BASE_VARIANT = "full"
DEPOSIT_AGGREGATES = K.front_to_rear.DEPOSIT_AGGREGATES
"""s: medians over the 896 deposited front-to-rear baseline runs (declared by the front-to-rear kind)."""
NO_SPREAD_NOTE = "no spread: too few runs for an SNR"
"""Shown beside a value that differs from its reference while neither has a sampling spread
(``statistics.snr`` is then undefined, not infinite)."""
MAX_FAILURES_SHOWN = 200
MAX_CONFIGS_SHOWN = 30


# --- reading the store ------------------------------------------------------------------------


def summary_files(results_dir: str | os.PathLike) -> list[Path]:
    """The finished summary files (hidden temporary files of writers in progress are skipped,
    and so are damaged files, ``aidm.experiments.store.Store.scan``: never read as data)."""
    folder = Path(results_dir) / "summaries"
    damaged = Store(results_dir).scan().unreadable
    return sorted(p for p in folder.glob("*.parquet") if not p.name.startswith(".") and p not in damaged)


def load_summaries(results_dir: str | os.PathLike, engine: str = "auto") -> list[dict[str, Any]]:
    """Every summary row of the store as a dict (files with differing columns are unioned by
    name; a missing column reads as None). ``engine``: 'duckdb', 'pyarrow' or 'auto' (DuckDB
    when importable). Raises FileNotFoundError when the store has no summary file."""
    files = summary_files(results_dir)
    if not files:
        raise FileNotFoundError(f"no summary files under {Path(results_dir) / 'summaries'}")
    if engine == "auto":
        try:
            import duckdb  # noqa: F401

            engine = "duckdb"
        except ImportError:
            engine = "pyarrow"
    if engine == "duckdb":
        import duckdb

        paths = ", ".join("'" + str(f).replace("'", "''") + "'" for f in files)
        con = duckdb.connect()
        try:
            rel = con.sql(f"SELECT * FROM read_parquet([{paths}], union_by_name = true)")
            for name in ("to_arrow_table", "fetch_arrow_table", "arrow"):  # across duckdb versions
                if hasattr(rel, name):
                    table = getattr(rel, name)()
                    break
            else:  # pragma: no cover
                raise RuntimeError("this duckdb has no Arrow export")
        finally:
            con.close()
    elif engine == "pyarrow":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.concat_tables([pq.read_table(f) for f in files], promote_options="default")
    else:
        raise ValueError(f"engine must be 'auto', 'duckdb' or 'pyarrow', not {engine!r}")
    return table.to_pylist()


def _targets(name: str) -> list[dict[str, str]]:
    return deposit_targets(name)


# --- cells of the table -------------------------------------------------------------------------


@dataclass(frozen=True)
class Cell:
    """One table value: ``mean`` +- ``sd`` over ``n`` runs, or ``note`` when there is none."""

    mean: float | None
    sd: float | None
    n: int
    note: str | None = None
    percent: bool = False

    def text(self) -> str:
        if self.mean is None:
            return self.note or "—"
        sd = self.sd or 0.0
        if abs(sd) <= 1e-9 * max(1.0, abs(self.mean)):  # rounding noise of a constant sample
            sd = 0.0
        if self.percent:
            return f"{100 * self.mean:.1f} ± {100 * sd:.1f} %"
        return f"{self.mean:.3g} ± {sd:.2g}"


def _metric_cell(m: S.MetricResult | None) -> Cell:
    if m is None:
        return Cell(None, None, 0, "—")
    if not m.available:
        return Cell(None, None, m.n, "n/a: " + (m.reason or ""))
    return Cell(m.mean, m.sd, m.n)


def _share_cell(flags: Sequence[bool], rng: np.random.Generator, n_resamples: int) -> Cell:
    """Share of True with its bootstrap SD (resampling n 0/1 values with replacement gives a
    Binomial(n, k/n) count, drawn directly)."""
    n = len(flags)
    if n == 0:
        return Cell(None, None, 0, "no runs", percent=True)
    p = sum(bool(f) for f in flags) / n
    reps = rng.binomial(n, p, size=n_resamples) / n
    return Cell(p, float(np.std(reps, ddof=1)), n, percent=True)


def _median_cell(values: Sequence[float | None], rng: np.random.Generator, n_resamples: int, what: str = "runs") -> Cell:
    vals = np.array([v for v in (S.finite_or_none(x) for x in values) if v is not None])
    if vals.size == 0:
        return Cell(None, None, 0, f"no {what}")
    b = S.bootstrap([vals], lambda x: np.median(x, axis=-1), rng=rng, n_resamples=n_resamples, vectorized=True)
    return Cell(b.estimate, b.sd, int(vals.size))


@dataclass(frozen=True)
class RowSpec:
    """One line of the reproduction table."""

    section: str
    label: str
    unit: str
    human: str
    target: str
    compute: Callable[[list[Mapping[str, Any]], np.random.Generator, int, dict[str, S.MetricResult]], Cell]
    lower_is_better: bool = False


def _of(rows, scenario, variant=None):
    rs = S.ok_rows(rows, scenario)
    return rs if variant is None else [r for r in rs if r.get("scenario_variant") == variant]


def _fmt_share(x: float) -> str:
    return K.share_text(x)


def _matches(value: Any, want: Any) -> bool:
    """A column value against a ``Descriptive.where`` value (numbers as finite floats)."""
    if isinstance(want, (int, float)) and not isinstance(want, bool):
        return S.finite_or_none(value) == want
    return value == want


def _descriptive_spec(kind: K.ScenarioKind, section: str, d: K.Descriptive) -> RowSpec:
    """The report row of a kind's ``Descriptive`` declaration."""

    def select(rows):
        return [r for r in S.ok_rows(rows, kind.name) if all(_matches(r.get(k), v) for k, v in d.where.items())]

    if d.statistic == "share":
        def compute(rows, rng, n, m):
            return _share_cell([r.get(d.field) == d.value for r in select(rows) if not (d.skip_missing and r.get(d.field) is None)], rng, n)
    else:
        def compute(rows, rng, n, m):
            return _median_cell([r.get(d.field) for r in select(rows)], rng, n, d.what)
    return RowSpec(section, d.label, d.unit, d.human, d.target, compute)


def _kind_rows(kind: K.ScenarioKind) -> list[K.Descriptive]:
    """A kind's descriptive rows: its ``report_rows()``, else the median of each of its own
    numeric fields (kinds without either have no section)."""
    if kind.report_rows is not None:
        return list(kind.report_rows())
    return [K.Descriptive(f"median {f.name}", f.unit or "-", "median", f.name, human="—", target="—", what=f"runs with {f.name}")
            for f in kind.fields if f.type in (float, int)]


def _row_specs() -> list[RowSpec]:
    """The reproduction table's rows: every registered fit metric, then each registered kind's
    section (``report_title``, default its name) of descriptive rows, in registration order."""
    specs: list[RowSpec] = []
    fig6 = "Fig. 6 only (no number in the text)"
    for _kind, metric in K.metrics():
        paper = metric.paper
        target = fig6 if paper is None else (f"full model {paper[0]:.2f}" + ("" if paper[1] is None else f" ± {paper[1]:.2f}")
                                             + " (Fig. 6)")
        specs.append(RowSpec("Fit to human data (lower is better)", metric.label, metric.unit, metric.human_text(), target,
                             lambda rows, rng, n, m, key=metric.key: _metric_cell(m.get(key)), lower_is_better=True))
    for kind in K.kinds():
        section = kind.report_title or kind.name
        specs.extend(_descriptive_spec(kind, section, d) for d in _kind_rows(kind))
    return specs


# --- the report -----------------------------------------------------------------------------------


def _rng_for(seed: int, name: str) -> np.random.Generator:
    """A generator per (seed, group name): independent of which other groups exist."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(name.encode())]))


def _is_default(r: Mapping[str, Any]) -> bool:
    return r.get("param_set") in (None, DEFAULT_PARAM_SET)


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _img(fig, alt: str, caption: str) -> str:
    data = base64.b64encode(F.png_bytes(fig)).decode("ascii")
    return (f'<figure><img alt="{_e(alt)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{_e(caption)}</figcaption></figure>")


def _table(header: Sequence[str], body: Iterable[Sequence[str]], cls: str = "") -> str:
    """Cells are HTML already (escape before)."""
    head = "".join(f"<th>{h}</th>" for h in header)
    rows = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in body)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>'


CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:1.5em;color:#222;max-width:1600px}
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;font-size:12px;margin:.5em 0}
th,td{border:1px solid #ccc;padding:3px 6px;vertical-align:top;text-align:left}
th{background:#f0f0f0;position:sticky;top:0}
td.num{white-space:nowrap}
tr.section td{background:#e8eef7;font-weight:bold}
.sig{background:#ffe9b3}
.na{color:#888;font-style:italic}
.scroll{overflow-x:auto}
.pane{max-height:85vh;overflow:auto;border:1px solid #ddd}
.repro td:first-child,.repro th:first-child{position:sticky;left:0;background:#fff;z-index:2;min-width:14em;max-width:22em}
.repro th:first-child{background:#f0f0f0;z-index:3}
.repro tr.section td{position:static}
.repro tr.section td:first-child{background:#e8eef7}
.glance .fig6 figure{display:block;margin:.3em 0}
.glance p{margin:.3em 0}
.met{background:#d9f2d9;padding:0 .3em}.missed{background:#f8d4d4;padding:0 .3em;font-weight:bold}
.thin{background:#eeeeee;color:#555;padding:0 .3em}
.verdicts table{font-size:11.5px;margin:.2em 0}
.verdicts td{padding:1px 6px}
.verdicts td:nth-child(2),.verdicts td:nth-child(4),.verdicts td:last-child{white-space:nowrap}
.verdicts tr.section td{padding:1px 6px}
.key{font-size:12px;margin:.3em 0;padding:.3em .5em;border:1px solid #ddd;background:#fafafa;display:inline-block}
.key span{padding:0 .4em;margin-right:.6em;border:1px solid #ccc}
.hdr{font-size:12px;color:#333;margin:.2em 0 .6em}
.hdr b{color:#000}
figure{display:inline-block;margin:.5em;vertical-align:top}
figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:12px;color:#555;max-width:800px}
pre{background:#f7f7f7;padding:.5em;font-size:11px;overflow-x:auto;max-height:30em}
.small{font-size:12px;color:#555}
.stale{color:#a00;font-weight:bold}
.stale-warning{background:#fde2e2;border:1px solid #a00;padding:.5em}
"""


def build_report(results_dir: str | os.PathLike, out: str | os.PathLike, *, n_samples: int = S.N_SAMPLES,
                 seed: int = 0, engine: str = "auto", title: str = "aidm reproduction report") -> Path:
    """Write the report of the store at ``results_dir`` to ``out`` (HTML) and return its path.
    ``n_samples``: posterior samples and bootstrap resamples per metric (10 000, Paper); ``seed``
    makes every draw reproducible."""
    results_dir, out = Path(results_dir), Path(out)
    rows = load_summaries(results_dir, engine=engine)
    default_rows: dict[str, list[dict]] = defaultdict(list)
    sens_rows: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        v = r.get("variant") or BASE_VARIANT
        if not _is_default(r) and is_design_label(r.get("param_set")):
            continue  # points of a global design or fit candidates: not one-at-a-time settings (global section below)
        (default_rows[v] if _is_default(r) else sens_rows[v][r["param_set"]]).append(r)
    variants = F.order_variants(default_rows)
    metrics = {v: K.all_metrics(default_rows[v], rng=_rng_for(seed, f"metrics/{v}"), n_samples=n_samples) for v in variants}
    sens_metrics = {v: {p: K.all_metrics(rs, rng=_rng_for(seed, f"metrics/{v}/{p}"), n_samples=n_samples)
                        for p, rs in sorted(sets.items())} for v, sets in sens_rows.items()}

    parts = [f"<h1>{_e(title)}</h1>", _header(results_dir, rows)]
    parts.append('<h2 id="glance">At a glance: the paper\'s results against these runs</h2>')
    parts.append(_glance(default_rows, variants, metrics))
    parts.append('<h2 id="table">Reproduction table</h2>')
    parts.append(_reproduction_table(default_rows, variants, metrics, seed, n_samples))
    parts.append("<h2>Figures</h2>")
    parts.append(_figures(default_rows, variants, metrics, sens_metrics))
    if sens_metrics:
        parts.append("<h2>Sensitivity analysis</h2>")
        parts.append(_sensitivity_table(sens_metrics, metrics))
    global_html = gsa_report_section(results_dir)
    if global_html:
        parts.append("<h2>Global sensitivity analysis</h2>")
        parts.append(global_html)
    for kind in K.kinds():  # sections of their own that kinds declare (front-to-rear: its conditions vs the deposit)
        hook = K.resolve(kind.report_sections)
        for section_title, section_html in (_call_section(hook, default_rows, results_dir) if hook is not None else ()):
            parts.append(f"<h2>{_e(section_title)}</h2>")
            parts.append(section_html)
    parts.append("<h2>Runs</h2>")
    parts.append(_run_counts(rows))
    parts.append("<h2>Configuration</h2>")
    parts.append(_configurations(rows))
    parts.append("<h2>Human reference data</h2>")
    parts.append(_human_section())
    parts.append("<h2>Definitions</h2>")
    parts.append(_definitions(n_samples))
    doc = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
           f"<title>{_e(title)}</title><style>{CSS}</style></head><body>{''.join(parts)}</body></html>\n")
    return _write_atomic(out, doc)


def _call_section(hook: Callable[..., Any], default_rows: Mapping[str, list[dict]], results_dir: Path):
    """A kind's ``report_sections`` hook: ``hook(default_rows)``, with ``results_dir=`` too where
    it takes that keyword (a section that measures the stored traces again)."""
    try:
        takes = "results_dir" in inspect.signature(hook).parameters
    except (TypeError, ValueError):  # pragma: no cover - builtins without a signature
        takes = False
    return hook(default_rows, results_dir=results_dir) if takes else hook(default_rows)


def _write_atomic(out: Path, text: str) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=".tmp-", suffix=".html")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """The commit of the git checkout the running package was imported from: the short hash,
    with " + local changes" where tracked files differ from it; "not a git checkout" for an
    installed package (or without git)."""
    where = Path(aidm.__file__).resolve().parent

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(where), *args], capture_output=True, text=True, timeout=10,
                              check=True).stdout.strip()

    try:
        if Path(git("rev-parse", "--show-toplevel")).resolve() not in where.parents:
            return "not a git checkout"
        commit = git("rev-parse", "--short=12", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "not a git checkout"
    return commit + (" + local changes" if dirty else "")


def _header(results_dir: Path, rows: list[dict]) -> str:
    status = Counter(r.get("status") or "ok" for r in rows)
    versions = sorted({str(r.get("version")) for r in rows if r.get("version") is not None})
    specs = sorted({str(r.get("spec")) for r in rows if r.get("spec") is not None})
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    n_failed = sum(v for k, v in status.items() if k != "ok")
    # one compact line: the first screen is for the verdicts and the figure, not for metadata
    items = [
        ("aidm", _e(aidm.__version__)),
        ("commit", _e(git_commit())),
        ("model fingerprint", _e(model_fingerprint())),
        ("built", now),
        ("runs", f"{len(rows)} ({status.get('ok', 0)} ok, {n_failed} failed)"),
        ("specification(s)", _e(", ".join(specs) or "—")),
        ("package version(s) of the runs", _e(", ".join(versions) or "—")),
        ("model fingerprint(s) of the runs", _fingerprints_cell(rows)),
        ("results", _e(results_dir.resolve())),
    ]
    return _stale_warning(rows) + '<p class="hdr">' + " · ".join(f"{k} <b>{v}</b>" for k, v in items) + "</p>"


def _fingerprint_counts(rows: list[dict]) -> Counter:
    return Counter(r.get("model_fingerprint") for r in rows)


def _fingerprints_cell(rows: list[dict]) -> str:
    """Each model fingerprint of the runs with its count; the ones that are not this code's
    marked stale (``aidm.experiments.store``: kept with --keep-stale, or never re-swept)."""
    current = model_fingerprint()
    out = []
    for fp, n in _fingerprint_counts(rows).most_common():
        name = "none (made before model fingerprints)" if fp is None else fp
        mark = "this code" if fp == current else '<span class="stale">stale: other model code</span>'
        out.append(f"{_e(name)}: {n} runs ({mark})")
    return "; ".join(out) or "—"


def _stale_warning(rows: list[dict]) -> str:
    """A warning box at the top when some runs were computed by other model code."""
    current = model_fingerprint()
    n = sum(1 for r in rows if r.get("model_fingerprint") != current)
    if not n:
        return ""
    return (f'<p class="stale-warning"><b>{n} of {len(rows)} runs were computed by other model code</b> (another model '
            f'fingerprint; this code is {_e(current)}): their numbers below may not be what this code gives. '
            "Re-run the sweep without <code>--keep-stale</code> to recompute them.</p>")


VERDICT_CLASSES = {"met": ("met", "met"), "MISSED": ("missed", "missed"), "thin": ("thin", "not enough runs"),
                   "info": ("thin", "not computable")}
"""verdict -> (CSS class, word) of the panel; "info" is a statistic without a value (its reason in the table)."""


def _glance(default_rows, variants, metrics) -> str:
    """The first screen: the verdict panel (one line per item) above the Fig. 6-style figure."""
    if not variants:
        return '<p class="na">No runs with the default parameter set.</p>'
    rows = [r for v in ("full", "policies-x10") for r in default_rows.get(v, [])]
    verdicts = row_verdicts(rows, metrics.get(BASE_VARIANT))
    body, section = [], None
    for v in verdicts:
        if v.section != section:  # one group row per section keeps every item on one line
            section = v.section
            body.append(f'<tr class="section"><td colspan="5">{_e(section)}</td></tr>')
        state = v.verdict if v.enough_runs else "thin"
        cls, word = VERDICT_CLASSES.get(state, ("", v.verdict))
        if state == "thin":
            word += f" ({v.n} of {v.min_runs})"
        cells = [_e(v.item), _e(v.ours), _e(v.reference), _e(v.tolerance), f'<span class="{cls}">{_e(word)}</span>']
        body.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    counts = Counter("thin" if not v.enough_runs else v.verdict for v in verdicts)
    if verdicts:
        info = f', {counts["info"]} not computable' if counts.get("info") else ""
        summary = (f'<p><b>{counts.get("met", 0)} met, {counts.get("MISSED", 0)} missed, {counts.get("thin", 0)} not enough runs{info}</b> '
                   f'of the {len(verdicts)} <code>aidm validate</code> items these runs can judge (full model; '
                   '<code>policies-x10</code> for its lateral-incursion items).</p>')
        head = "".join(f"<th>{h}</th>" for h in ("item", "ours", "reference", "tolerance", "verdict"))
        panel = summary + f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
    else:
        panel = '<p class="na">No full-model runs of the paper\'s scenarios: nothing to judge.</p>'
    panel += ('<p class="small">The per-step evidence and the benign control need the traces: <code>aidm validate '
              '--results DIR</code> judges them. "Not enough runs (k of m)": k runs where the item needs m to be judged '
              '(a median 3, a share 8, a Fig. 6 statistic 6; <code>aidm.experiments.validate.MIN_RUNS</code>).</p>')
    fig = _img(F.ablation_grid(metrics, reference=K.PAPER_FULL_MODEL), "Fig. 6-style ablation grid",
               "Fig. 6 style: every variant (x axis) × every fit metric, mean ± SD (posterior for I, bootstrap for D_JS and "
               "W); lower is better; red diamond: the paper's full-model value (Fig. 6); dotted: our full model.")
    return f'<div class="glance"><div class="verdicts">{panel}</div><div class="fig6">{fig}</div></div>'


COLOUR_KEY = ('<div class="key"><span class="sig">highlighted</span>differs from <b>full</b> with |SNR| &gt; 3 '
              '<span class="na">grey italics</span>not computable (the reason is given) · SNR = difference / '
              '√(SD₁² + SD₂²) · the table scrolls inside its pane: its header row and first column stay in view</div>')


def _reproduction_table(default_rows, variants, metrics, seed, n_samples) -> str:
    if not variants:
        return '<p class="na">No runs with the default parameter set.</p>'
    header = ["measure", "unit", "human reference", "target (§10)"] + [_e(v) for v in variants]
    section, ncols = None, len(header)
    out_rows = []
    for i, spec in enumerate(_row_specs()):
        if spec.section != section:
            section = spec.section
            out_rows.append(f'<tr class="section"><td colspan="{ncols}">{_e(section)}</td></tr>')
        cells = {v: spec.compute(default_rows[v], _rng_for(seed, f"row{i}/{v}"), n_samples, metrics[v]) for v in variants}
        base = cells.get(BASE_VARIANT)
        tds = [f"<td>{_e(spec.label)}</td>", f"<td>{_e(spec.unit)}</td>", f"<td>{_e(spec.human)}</td>", f"<td>{_e(spec.target)}</td>"]
        for v in variants:
            c = cells[v]
            cls, extra = "num", ""
            if c.mean is None:
                cls = "na"
            elif v != BASE_VARIANT and base is not None and base.mean is not None:
                snr = S.snr(c.mean, c.sd or 0.0, base.mean, base.sd or 0.0)
                if abs(snr) > S.SNR_THRESHOLD:
                    cls += " sig"
                    extra = f" <span class=\"small\">(SNR {snr:+.1f})</span>"
                elif math.isnan(snr) and c.mean != base.mean:
                    extra = f" <span class=\"small\">({NO_SPREAD_NOTE})</span>"
            n = f' <span class="small">n={c.n}</span>' if c.mean is not None else ""
            tds.append(f'<td class="{cls}">{_e(c.text())}{n}{extra}</td>')
        out_rows.append("<tr>" + "".join(tds) + "</tr>")
    body = "".join(out_rows)
    head = "".join(f"<th>{h}</th>" for h in header)
    note = ('<p class="small">Values: mean ± SD; I: posterior mean ± SD over '
            f'{n_samples} samples; D_JS, W: bootstrap mean ± SD over {n_samples} resamples; shares and medians: the '
            'estimate ± bootstrap SD. A highlighted cell differs from the full model with |SNR| &gt; 3 '
            '(SNR = difference / √(SD₁² + SD₂²), §7.5). n: runs (or responses) used.</p>')
    return f'{COLOUR_KEY}<div class="scroll pane"><table class="repro"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>{note}'


def _figures(default_rows, variants, metrics, sens_metrics) -> str:
    if not variants:
        return '<p class="na">No figures: no runs with the default parameter set.</p>'
    v = BASE_VARIANT if BASE_VARIANT in variants else variants[0]
    rows = default_rows[v]
    m = metrics[v]
    out = [f'<p class="small">Scenario figures show the variant <b>{_e(v)}</b>.</p>']
    for kind in K.kinds():  # each kind's figures (ScenarioKind.figures), where it has finished runs
        hook = K.resolve(kind.figures)
        if hook is not None and S.ok_rows(rows, kind.name):
            out.extend(_img(fig, alt, caption) for fig, alt, caption in hook(rows, m, v))
    out.append('<p class="small">The Fig. 6-style ablation grid is at the top ("At a glance").</p>')
    for var, table in sens_metrics.items():
        out.extend(_sensitivity_figures(var, table, metrics.get(var), default_rows.get(var, [])))
    return "".join(out)


SENSITIVITY_GROUPS = (
    ("", "Fig. 7 view: state transition and policy selection"),
    (" (preferences)", "Fig. 8 view: preference function"),
)


def _published_values(rows: Sequence[Mapping[str, Any]], names: Iterable[str]) -> dict[str, Any]:
    """The value of each parameter path in the unchanged configuration (from a default run's
    recorded configuration; the first run of a scenario that does not override it)."""
    out: dict[str, Any] = {}
    for name in names:
        for r in rows:
            try:
                node: Any = json.loads(r.get("config_json") or "{}")["driver"]
                for part in name.split("."):
                    node = node[part]
            except (KeyError, TypeError, ValueError):
                continue
            if isinstance(node, (int, float)) and not isinstance(node, bool):
                out[name] = node
                break
    return out


def _sensitivity_figures(var, table, default, default_rows) -> list[str]:
    """The paper's Figs. 7-8: one figure for the preference parameters, one for the rest."""
    names = sorted({F.split_param_set(label)[0] for label in table})
    published = _published_values(default_rows, names)
    groups = [[n for n in names if not n.startswith("preferences.")], [n for n in names if n.startswith("preferences.")]]
    out = []
    for (suffix, what), params in zip(SENSITIVITY_GROUPS, groups):
        if not params:
            continue
        fig = F.sensitivity_boxplots(table, default, published=published, params=params,
                                     title=f"{what} ({var} model)\nboxes 25th–75th, whiskers 5th–95th percentile; "
                                           "grey/dashed: published value; orange *: |SNR| > 3 vs published")
        out.append(_img(fig, f"sensitivity {var}{suffix}",
                        f"{what} of the {var} model: per parameter (rows) and metric (columns), box plots of the metric's "
                        "sampling distribution (posterior samples of I, bootstrap replicates of W and D_JS) at every tested "
                        "value, whiskers at the 5th and 95th percentiles; the published value in grey on the dashed line; "
                        "orange with * and the SNR: a meaningful difference from it (|SNR| > 3)."))
    return out


def _sensitivity_table(sens_metrics, metrics) -> str:
    out = []
    for var, table in sens_metrics.items():
        base = metrics.get(var, {})
        header = ["parameter set"] + [_e(K.METRICS[k][0]) for k in K.METRICS]
        body = []
        for label, res in [("default", base)] + sorted(table.items()):
            cells = [_e(label)]
            for k in K.METRICS:
                c = _metric_cell(res.get(k))
                txt = _e(c.text())
                if label != "default" and c.mean is not None and k in base and base[k].available:
                    s = S.snr_of(res[k], base[k])
                    if abs(s) > S.SNR_THRESHOLD:
                        txt = f'<span class="sig">{txt} (SNR {s:+.1f})</span>'
                    elif math.isnan(s) and res[k].mean != base[k].mean:
                        txt = f'{txt} <span class="small">({NO_SPREAD_NOTE})</span>'
                cells.append(txt)
            body.append(cells)
        out.append(f"<h3>{_e(var)}</h3><div class=\"scroll\">{_table(header, body)}</div>")
    return "".join(out)


OUTCOME_TARGET_COLUMNS = ("leave_road", "collision", "lane_change", "brake_steer", "brake_only", "braking_pre")


def front_to_rear_sections(default_rows: Mapping[str, list[dict]]) -> list[tuple[str, str]]:
    """The front-to-rear kind's own report section (``ScenarioKind.report_sections``): its
    conditions of the full model beside the deposit's."""
    return [("Front-to-rear conditions: full model vs deposit (§10.2)", _f2r_conditions(default_rows.get(BASE_VARIANT, [])))]


def _f2r_conditions(rows: list[dict]) -> str:
    rs = S.ok_rows(rows, "front-to-rear")
    if not rs:
        return '<p class="na">No front-to-rear runs of the full model.</p>'
    by = defaultdict(list)
    for r in rs:
        by[(S.finite_or_none(r.get("speed")), S.finite_or_none(r.get("gap")))].append(r)
    header = ["v₀ [m/s]", "gap [s]", "runs"] + [f"{c} ours / deposit" for c in OUTCOME_TARGET_COLUMNS] + [
        "brake onset med. [s] ours / deposit", "re-plan med. [s] ours / deposit", "perception delay med. [s] ours / deposit",
        "brake RT fit med. [s]"]
    body = []
    targets = {(float(t["speed_mps"]), float(t["gap_s"])): t for t in _targets("front_to_rear_baseline.csv")}

    def med(vals):
        v = [x for x in (S.finite_or_none(y) for y in vals) if x is not None]
        return f"{np.median(v):.2f}" if v else "—"

    for (speed, gap), group in sorted(by.items(), key=lambda kv: (kv[0][0] or 0, kv[0][1] or 0)):
        t = targets.get((speed, gap), {})
        outs = Counter(r.get("outcome") for r in group)
        row = [_e(speed), _e(gap), str(len(group))]
        for c in OUTCOME_TARGET_COLUMNS:
            row.append(f"{outs.get(c, 0) / len(group):.3f} / {_e(t.get(c, '—'))}")
        row.append(f"{med(r.get('brake_onset') for r in group)} / {_e(t.get('brake_onset_median_s', '—'))}")
        row.append(f"{med(r.get('first_replan_after_onset') for r in group)} / {_e(t.get('replan_after_onset_s', '—'))}")
        row.append(f"{med(r.get('perception_delay') for r in group)} / {_e(t.get('perception_delay_s', '—'))}")
        row.append(med(r.get("brake_rt_fit") for r in group))
        body.append(row)
    return f"<details><summary>{len(body)} conditions</summary><div class=\"scroll\">{_table(header, body)}</div></details>"


def _run_counts(rows: list[dict]) -> str:
    groups = defaultdict(list)
    for r in rows:
        groups[(str(r.get("scenario")), str(r.get("variant")), str(r.get("param_set") or DEFAULT_PARAM_SET))].append(r)
    header = ["scenario", "variant", "parameter set", "runs", "ok", "failed", "seeds", "wall time [s] (sum)"]
    body = []
    for (scen, var, ps), g in sorted(groups.items()):
        ok = sum(1 for r in g if (r.get("status") or "ok") == "ok")
        wall = sum(x for x in (S.finite_or_none(r.get("wall_s")) for r in g) if x is not None)
        body.append([_e(scen), _e(var), _e(ps), str(len(g)), str(ok), str(len(g) - ok),
                     str(len({r.get("seed") for r in g})), f"{wall:.1f}"])
    out = [_table(header, body)]
    failed = [r for r in rows if (r.get("status") or "ok") != "ok"]
    if failed:
        fh = ["run key", "scenario", "variant", "parameter set", "condition", "seed", "error"]
        fb = []
        for r in failed[:MAX_FAILURES_SHOWN]:
            cond = " ".join(f"{k}={r[k]}" for k in ("scenario_variant", "speed", "gap") if r.get(k) is not None)
            fb.append([_e(r.get("run_key")), _e(r.get("scenario")), _e(r.get("variant")), _e(r.get("param_set")), _e(cond),
                       _e(r.get("seed")), f"<pre>{_e(str(r.get('error') or '')[:2000])}</pre>"])
        more = f"<p class=\"small\">… and {len(failed) - MAX_FAILURES_SHOWN} more.</p>" if len(failed) > MAX_FAILURES_SHOWN else ""
        out.append(f"<h3>Failed runs ({len(failed)})</h3>{_table(fh, fb)}{more}")
    else:
        out.append('<p class="small">No failed runs.</p>')
    return "".join(out)


def _configurations(rows: list[dict]) -> str:
    by_config = defaultdict(set)
    for r in rows:
        by_config[r.get("config_json") or ""].add((str(r.get("scenario")), str(r.get("variant")), str(r.get("param_set") or DEFAULT_PARAM_SET)))
    out = [f'<p class="small">{len(by_config)} distinct resolved configuration(s) across {len(rows)} runs.</p>']
    for i, (cfg, users) in enumerate(sorted(by_config.items(), key=lambda kv: sorted(kv[1]))):
        if i >= MAX_CONFIGS_SHOWN:
            out.append(f'<p class="small">… and {len(by_config) - MAX_CONFIGS_SHOWN} more (query the store for them).</p>')
            break
        try:
            text = json.dumps(json.loads(cfg), indent=1, sort_keys=True) if cfg else "(no configuration recorded)"
        except (TypeError, ValueError):
            text = cfg
        who = "; ".join(" / ".join(u) for u in sorted(users)[:6]) + (" …" if len(users) > 6 else "")
        out.append(f"<details><summary>configuration {i + 1}: {_e(who)}</summary><pre>{_e(text)}</pre></details>")
    return "".join(out)


def _human_section() -> str:
    items = "".join(f"<li><b>{_e(k)}</b>: {_e(v)}</li>" for k, v in human.MISSING.items())
    prov = []
    for name in human.files():
        tab = human.load_table(name)
        prov.append(f"<li><code>{_e(name)}</code>: {_e(' '.join(tab.provenance))}</li>")
    return (f"<p>Missing human numbers (not substituted):</p><ul>{items}</ul>"
            f"<p>Shipped files and their provenance:</p><ul>{''.join(prov)}</ul>"
            f"<details><summary>README of the human data</summary><pre>{_e(human.readme())}</pre></details>")


def _definitions(n_samples: int) -> str:
    items = [
        "Front-to-rear brake RT: breakpoint of a continuous two-segment least-squares fit of the ego speed over [lead onset, "
        "first standstill or minimum speed], breakpoint grid ≤ 0.01 s, minus the lead onset (first a_OV < −0.1 m/s²); runs "
        "that never brake (a ≤ −1 m/s²) have none. Deceleration: minimum executed acceleration after onset (I_a) or the fitted "
        "slope (I_a fitted slope). Inverse TTC at brake onset: max(0, v_ego − v_lead) / bumper-to-bumper distance at the breakpoint.",
        f"I: Bayesian linear regression of the residuals from the human line (σ_E, σ_X empirical SDs with ddof 0; priors "
        f"N(0, σ_E/(2σ_X)), N(0, σ_E/2)), {n_samples} posterior samples of the mean absolute residual line over the support "
        "(closed form, including a sign change inside the support). x = bumper-to-bumper time gap (0.9–3.6 s) or inverse TTC (0–1 1/s).",
        "D_JS: Jensen–Shannon divergence in bits (log base 2, bounded by 1; the square of SciPy's Jensen–Shannon distance), per "
        "scenario variant, averaged. Intersection categories: collision / avoided (the human data have no steer/brake split).",
        "W: 1-D Wasserstein distance in seconds between the model RTs and a pseudo-sample of the human trials rebuilt from the "
        "five published percentiles (n = participants of the variant), per (variant, response), averaged; runs without the "
        "response are excluded.",
        f"Bootstrap: {n_samples} resamples with replacement of the model runs and of the human trials of every condition, "
        "independently; SNR = (mean_A − mean_B)/√(SD_A² + SD_B²), |SNR| > 3 meaningful.",
    ]
    return "<ul>" + "".join(f"<li>{_e(i)}</li>" for i in items) + "</ul>"
