"""The occluded-crossing kind's report section (issue 25; ``ScenarioKind.report_sections``).

The kind's measurements (``aidm.scenario_kinds.occluded_crossing.FIELDS``) are not summary
columns (the store's schema stays as it is), so the section measures the stored traces again:
for every finished occluded-crossing run with the default parameter set it reads
``<results>/runs/<run_key>.parquet`` (``aidm.sim.trace.read_parquet``; the other road users'
``other<k>_*`` columns give ``Trace.others``), rebuilds the scenario from the row's scenario
variant (``occluded_crossing(variant)``: the bus, the hidden region and the pedestrian do not
depend on the builder's other arguments) and applies the kind's ``details``. Runs whose trace
was deleted are counted and left out.

The section: per model variant and scenario variant, mean ± SD (n) of the minimum speed before
the occluder, the lateral offset at its rear end, the largest lateral offset before it, the time
of first sight of the hidden region, the speed then and ``RECOVERY_DELAY`` s later, the
pedestrian's outcome shares (``present``), the runs that never saw the region, and the
epistemic share / gains; below it the figure of the ego's speed and lateral offset against the
distance past the occluder's rear end (mean ± SD over the runs, one line per model variant, one
column per scenario variant).
"""

from __future__ import annotations

import html
import os
from collections import defaultdict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

KIND = "occluded-crossing"
TITLE = "Occluded crossing: the kind's measurements per model and scenario variant"
GRID = np.arange(-75.0, 25.01, 1.0)
"""m: distances of the ego centre past the occluder's rear end at which the figure's means are taken."""
MEASURES = (
    ("min_speed_before", "min. speed before the occluder", "m/s"),
    ("lateral_offset_at_occluder", "lateral offset at the occluder's rear end", "m"),
    ("max_lateral_offset_before", "max. lateral offset before the occluder", "m"),
    ("first_visible_time", "first sight of the hidden region", "s"),
    ("speed_at_sight", "speed at first sight", "m/s"),
    ("speed_after_sight", "speed 2 s after first sight", "m/s"),
    ("min_pedestrian_distance", "min. distance to the pedestrian", "m"),
    ("epistemic_share", "epistemic share of the value gain", "-"),
    ("epistemic_gain", "epistemic gain per re-plan", "nats"),
    ("pragmatic_gain", "pragmatic gain per re-plan", "nats"),
    ("n_replans", "re-plans", "-"),
)


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def load_trace(path: str | os.PathLike):
    """The stored trace at ``path`` as a ``Trace`` with ``others`` (every other road user)."""
    from aidm.sim.trace import STATE_NAMES, from_columns, read_parquet

    cols, meta = read_parquet(path)
    tr = from_columns(cols, meta)
    names = STATE_NAMES + ("a", "omega")
    slots = [tr.other]
    k = 1
    while all(f"other{k}_{n}" in cols for n in names):
        slots.append(np.stack([np.asarray(cols[f"other{k}_{n}"], dtype=float) for n in names], axis=1))
        k += 1
    tr.others = np.stack(slots, axis=1)
    return tr


def measure_runs(rows: list[Mapping[str, Any]], results_dir: str | os.PathLike) -> tuple[list[dict[str, Any]], int]:
    """(one record per run with a stored trace: ``details`` plus ``x``, ``y``, ``v`` and the row's
    ``scenario_variant``; the number of runs without a trace)."""
    from aidm.scenario_kinds import occluded_crossing as OC
    from aidm.world.occluded_crossing import VARIANTS, occluded_crossing

    scenarios = {v: occluded_crossing(v) for v in VARIANTS}
    out, missing = [], 0
    for r in rows:
        sv = r.get("scenario_variant")
        path = Path(results_dir) / "runs" / f"{r.get('run_key')}.parquet"
        if sv not in scenarios or not path.exists():
            missing += 1
            continue
        tr = load_trace(path)
        rec = dict(OC.details(tr, scenarios[sv]))
        rec.update(scenario_variant=sv, x=tr.ego[:, 0], y=tr.ego[:, 1], v=tr.ego[:, 4])
        out.append(rec)
    return out, missing


def _mean_sd(values) -> str:
    vals = np.array([float(v) for v in values if v is not None and np.isfinite(float(v))])
    if vals.size == 0:
        return '<span class="na">—</span>'
    sd = f" ± {float(vals.std(ddof=1)):.2g}" if vals.size > 1 else ""  # one run: no SD
    return f"{vals.mean():.3g}{sd} <span class=\"small\">(n {vals.size})</span>"


def _share(k: int, n: int) -> str:
    return f"{100 * k / n:.1f} % <span class=\"small\">({k}/{n})</span>" if n else '<span class="na">—</span>'


def table(records: Mapping[tuple[str, str], list[dict[str, Any]]]) -> str:
    """The section's table: one column per (model variant, scenario variant), one row per measure."""
    from aidm.scenario_kinds.occluded_crossing import PEDESTRIAN_OUTCOMES

    keys = list(records)
    header = ["measure", "unit"] + [f"{_e(m)}<br>{_e(sv)}" for m, sv in keys]
    body = [["runs", "-"] + [str(len(records[k])) for k in keys]]
    for field, label, unit in MEASURES:
        body.append([_e(label), _e(unit)] + [_mean_sd(r.get(field) for r in records[k]) for k in keys])
    body.append(["never saw the hidden region", "share"]
                + [_share(sum(r.get("first_visible_time") is None for r in records[k]), len(records[k])) for k in keys])
    for o in PEDESTRIAN_OUTCOMES:
        cells = []
        for k in keys:
            rs = [r for r in records[k] if r.get("pedestrian_outcome") is not None]
            cells.append(_share(sum(r["pedestrian_outcome"] == o for r in rs), len(rs)))
        body.append([f"pedestrian: {_e(o)}", "share"] + cells)
    head = "".join(f"<th>{h}</th>" for h in header)
    rows = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in body)
    return f'<div class="scroll"><table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table></div>'


def _along(x, values, x0: float) -> np.ndarray:
    """``values`` at the distances ``GRID`` past ``x0`` (NaN outside the run; where the ego stood
    still, the last value at that position: a stopped ego reads 0 m/s there)."""
    x, values = np.asarray(x, dtype=float), np.asarray(values, dtype=float)
    keep = np.append(np.diff(x) > 1e-9, True)  # the last sample at each position
    xs, vs = x[keep], values[keep]
    order = np.argsort(xs, kind="stable")
    return np.interp(GRID, xs[order] - x0, vs[order], left=np.nan, right=np.nan)


def figure(records: Mapping[tuple[str, str], list[dict[str, Any]]]):
    """Speed and lateral offset against the distance past the occluder's rear end (module doc)."""
    from aidm.viz.experiment_figures import _figure
    from aidm.world.occluded_crossing import bus

    occ = bus()
    svs = sorted({sv for _, sv in records})
    models = list(dict.fromkeys(m for m, _ in records))
    fig = _figure(5 * len(svs), 6)
    axes = fig.subplots(2, len(svs), sharex=True, squeeze=False)
    for j, sv in enumerate(svs):
        for c, m in enumerate(models):
            runs = records.get((m, sv), [])
            if not runs:
                continue
            for i, key in enumerate(("v", "y")):
                curves = np.array([_along(r["x"], r[key], occ.x_min) for r in runs])
                ok = np.isfinite(curves).any(axis=0)
                mean = np.full(GRID.shape, np.nan)
                sd = np.full(GRID.shape, np.nan)
                mean[ok] = np.nanmean(curves[:, ok], axis=0)
                sd[ok] = np.nanstd(curves[:, ok], axis=0)
                ax = axes[i, j]
                ax.plot(GRID, mean, color=f"C{c}", label=f"{m} (n = {len(runs)})")
                ax.fill_between(GRID, mean - sd, mean + sd, color=f"C{c}", alpha=0.25)
        for i in range(2):
            axes[i, j].axvspan(0, occ.x_max - occ.x_min, color="0.85", zorder=0)
        axes[0, j].set_title(f"{sv}: pedestrian {'steps out' if sv == 'present' else 'not there'}")
        axes[1, j].set_xlabel("ego centre past the bus's rear end [m] (grey: alongside)")
        axes[0, j].legend(loc="lower left", fontsize=8)
    axes[0, 0].set_ylabel("speed [m/s]")
    axes[1, 0].set_ylabel("lateral offset y [m] (left +)")
    fig.suptitle("Occluded crossing: mean ± SD over the runs")
    return fig


def report_sections(default_rows: Mapping[str, list[dict]], results_dir: str | os.PathLike | None = None) -> list[tuple[str, str]]:
    """The kind's section (module doc); none where the store has no occluded-crossing runs."""
    from aidm.analysis import statistics as S

    groups: dict[str, list[dict]] = {m: S.ok_rows(rows, KIND) for m, rows in default_rows.items()}
    groups = {m: rs for m, rs in groups.items() if rs}
    if not groups:
        return []
    if results_dir is None:
        return [(TITLE, '<p class="na">No results folder given: the measurements need the stored traces.</p>')]
    from aidm.viz.experiment_figures import order_variants

    records: dict[tuple[str, str], list[dict]] = defaultdict(list)
    n_missing = 0
    for m in order_variants(groups):
        recs, missing = measure_runs(groups[m], results_dir)
        n_missing += missing
        for sv in ("absent", "present"):
            if any(r.get("scenario_variant") == sv for r in groups[m]):
                records[(m, sv)] = [r for r in recs if r["scenario_variant"] == sv]
    parts = ['<p class="small">Measured again from the stored traces (<code>aidm.scenario_kinds.occluded_crossing.details</code>; '
             'docs/scenarios.md, "Occluded crossing"), runs with the default parameter set. Values: mean ± SD over the runs '
             "(n: runs with the value); shares: of the runs (pedestrian: of the runs with one).</p>"]
    if n_missing:
        parts.append(f'<p class="na">{n_missing} finished run(s) without a stored trace are left out.</p>')
    if not any(records.values()):
        parts.append('<p class="na">No stored traces of occluded-crossing runs.</p>')
        return [(TITLE, "".join(parts))]
    parts.append(table(records))
    from aidm.viz.report import _img

    parts.append(_img(figure({k: v for k, v in records.items() if v}), "occluded crossing speed and lateral offset",
                      "Ego speed (top) and lateral offset (bottom, left +) against the distance of its centre past the bus's "
                      "rear end (grey: alongside the bus), mean ± SD over the runs, per model variant (colours) and scenario "
                      "variant (columns)."))
    return [(TITLE, "".join(parts))]
