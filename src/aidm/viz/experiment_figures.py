"""Figures of an experiment, styled after the paper's Figs. 3-8.

Inputs are per-run summary rows (dicts with the columns of the results store's summary table:
``scenario``, ``scenario_variant``, ``speed``, ``gap``, ``variant``, ``param_set``, ``status``,
``outcome``, ``brake_rt``, ``steer_rt``, ``brake_rt_fit``, ``min_acceleration``,
``decel_slope``, ``inverse_ttc_at_brake``, ...) already narrowed by the caller to the variant and
parameter set to draw, or tables of ``aidm.analysis.statistics.MetricResult`` for the ablation
grid and the sensitivity box plots. Every function returns a ``matplotlib.figure.Figure`` on
an Agg canvas (no pyplot, no global backend switch); ``png_bytes`` renders one and
``save_png`` writes one atomically.

- ``p_brake_only_vs_gap``: front-to-rear P(brake only) vs time gap, one line per speed (Fig. 3c),
  optionally with the deposit's shares dashed.
- ``brake_rt_vs_gap`` / ``decel_vs_inverse_ttc``: the model points with the human line on its
  support and the model's MAP residual line (Figs. 3d, 3e, 6 rows 2-3).
- ``outcome_bars``: lateral-incursion / intersection outcome shares per scenario variant, the
  model beside the human shares where they exist (intersection) or, for the lateral incursion,
  the inferred envelope drawn and labelled as not data; optional deposit shares.
- ``rt_boxplots``: model brake / steer RT box plots beside the human percentile boxes (whiskers
  at the 0th / 100th percentiles for both, as the human data give min and max).
- ``ablation_grid``: every variant x every metric, mean +- SD (Fig. 6 in one panel per metric).
- ``sensitivity_boxplots``: per parameter and metric, box plots of the metric's sampling
  distribution with whiskers at its 5th and 95th percentiles over the parameter's values, the
  published value marked and |SNR| > 3 differences from it highlighted (Figs. 7-8).
- ``front_to_rear_figures`` / ``lateral_incursion_figures`` / ``intersection_figures``: the
  figures the report shows of each kind (the kinds name them as ``ScenarioKind.figures``):
  ``(rows, metrics, variant) -> [(figure, alt text, caption)]``.

``SCENARIO_VARIANTS`` (kind -> its scenario variants, the order of the bars and boxes) is the
registry's (``aidm.scenario_kinds.scenario_variants()``), current on every access.
"""

from __future__ import annotations

import io
import os
import uuid
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from aidm import scenario_kinds as K
from aidm.analysis import human
from aidm.analysis.source_data import deposit_targets
from aidm.analysis.statistics import SNR_THRESHOLD, MetricResult, RegressionMAE
from aidm.analysis.statistics import finite_or_none as _num

VARIANT_ORDER = (
    "full", "no-evidence-accumulation", "no-prediction-noise", "no-pedal-constraints", "no-looming",
    "no-looming-threshold", "no-norms", "no-epistemic", "policies-x10",
)
"""The paper's panel order (Fig. 6 a-h), then the 10x-policies run; other names follow sorted."""
FULL = "full"
"""The full model: the variant whose runs the deposit's targets describe."""


def __getattr__(name: str):
    # kind -> scenario variants of the registered kinds (aidm.scenario_kinds), on every access
    if name == "SCENARIO_VARIANTS":
        return K.scenario_variants()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
# SCENARIO_VARIANTS (kind -> its scenario variants) comes from the registry: see __getattr__ below
OUTCOME_CLASSES = {
    "lateral-incursion": ("passed_left", "passed_right", "collision"),
    "intersection": ("avoided_by_steering", "avoided_by_braking", "collision"),
}
OUTCOME_COLOURS = {"passed_left": "tab:blue", "passed_right": "tab:green", "collision": "tab:red",
                   "avoided_by_steering": "tab:blue", "avoided_by_braking": "tab:green", "avoided": "tab:olive"}
SPEED_COLOURS = {10.0: "tab:blue", 15.0: "tab:orange", 20.0: "tab:green", 25.0: "tab:red"}
HUMAN_COLOUR = "0.25"
MODEL_COLOUR = "tab:blue"


def order_variants(names: Iterable[str]) -> list[str]:
    """``names`` (deduplicated) in ``VARIANT_ORDER``, unknown names after, sorted."""
    names = set(names)
    known = [v for v in VARIANT_ORDER if v in names]
    return known + sorted(names - set(known))


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig: Figure, dpi: int = 100) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def save_png(fig: Figure, path: str | os.PathLike, dpi: int = 100) -> Path:
    """Write the figure as PNG atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".tmp-{uuid.uuid4().hex}.png")
    try:
        tmp.write_bytes(png_bytes(fig, dpi))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _ok(rows: Iterable[Mapping[str, Any]], scenario: str) -> list[Mapping[str, Any]]:
    return [r for r in rows if r.get("scenario") == scenario and r.get("status", "ok") == "ok"]


def _empty(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=9, wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def _speed_colour(speed: float) -> str:
    return SPEED_COLOURS.get(speed, "0.5")


# --- front-to-rear ----------------------------------------------------------------------------


def p_brake_only_vs_gap(rows: Iterable[Mapping[str, Any]], targets: Sequence[Mapping[str, Any]] | None = None,
                        title: str = "Front-to-rear: P(brake only)") -> Figure:
    """Share of runs with outcome ``brake_only`` per (speed, gap), one line per speed; the
    denominator is every finished run of the condition (steering-only runs included, Fig. 3c).
    ``targets``: rows with ``speed_mps``, ``gap_s``, ``brake_only`` (the deposit), dashed."""
    fig = _figure(5.5, 3.6)
    ax = fig.add_subplot()
    counts: dict[float, dict[float, list[int]]] = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    for r in _ok(rows, "front-to-rear"):
        s, g = _num(r.get("speed")), _num(r.get("gap"))
        if s is None or g is None:
            continue
        c = counts[s][g]
        c[0] += r.get("outcome") == "brake_only"
        c[1] += 1
    if not counts:
        _empty(ax, "no front-to-rear runs")
        return fig
    for s in sorted(counts):
        gaps = sorted(counts[s])
        ax.plot(gaps, [counts[s][g][0] / counts[s][g][1] for g in gaps], "o-", color=_speed_colour(s), label=f"{s:g} m/s")
    if targets:
        by_speed = defaultdict(list)
        for t in targets:
            by_speed[float(t["speed_mps"])].append((float(t["gap_s"]), float(t["brake_only"])))
        for s, pts in sorted(by_speed.items()):
            if s in counts:
                pts.sort()
                ax.plot(*zip(*pts), ls="--", lw=1.0, color=_speed_colour(s), alpha=0.7)
        ax.plot([], [], ls="--", color="0.4", label="deposit (dashed)")
    ax.set_xlabel("initial time gap [s]")
    ax.set_ylabel("P(brake only)")
    ax.set_ylim(-0.03, 1.03)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    return fig


def _regression_panel(ax, pts: list[tuple[float, float, float | None]], line: human.HumanLine,
                      result: RegressionMAE | None, label: str, jitter: float) -> None:
    if not pts:
        _empty(ax, "no run with a fitted brake response")
        return
    rng = np.random.default_rng(0)  # jitter only: a fixed generator keeps the figure reproducible
    for s in sorted({p[2] for p in pts}, key=lambda v: (v is None, v)):
        xs = np.array([p[0] for p in pts if p[2] == s])
        ys = np.array([p[1] for p in pts if p[2] == s])
        ax.scatter(xs + rng.uniform(-jitter, jitter, xs.size), ys, s=10, alpha=0.6,
                   color=_speed_colour(s) if s is not None else "0.5", label=f"{s:g} m/s" if s is not None else "model")
    xx = np.linspace(*line.support, 50)
    ax.plot(xx, line(xx), color=HUMAN_COLOUR, lw=2, label=f"human ({line.source_study})")
    if result is not None:
        ax.plot(xx, result.map_line(xx), color="0.5", ls="--", lw=1.5, label="model MAP regression")
        label = f"{label}: I = {result.mean:.3g} ± {result.sd:.2g} {line.y_unit}"
    ax.axvspan(*line.support, color="0.9", zorder=-1)
    ax.set_title(label, fontsize=10)
    ax.legend(fontsize=7)


def brake_rt_vs_gap(rows: Iterable[Mapping[str, Any]], result: RegressionMAE | None = None,
                    rt_key: str = "brake_rt_fit") -> Figure:
    """Brake RT (``rt_key``) vs initial time gap, per speed, with the human line (Engström
    2010) on its support and, given ``result`` (I_Delta), the model's MAP line."""
    fig = _figure(5.5, 3.6)
    ax = fig.add_subplot()
    pts = [(_num(r.get("gap")), _num(r.get(rt_key)), _num(r.get("speed"))) for r in _ok(rows, "front-to-rear")]
    pts = [p for p in pts if p[0] is not None and p[1] is not None]
    _regression_panel(ax, pts, human.rt_vs_gap_line(), result, "Brake RT vs gap", jitter=0.06)
    ax.set_xlabel("initial bumper-to-bumper time gap [s]")
    ax.set_ylabel(f"brake RT ({rt_key}) [s]")
    return fig


def decel_vs_inverse_ttc(rows: Iterable[Mapping[str, Any]], result: RegressionMAE | None = None,
                         y_key: str = "min_acceleration") -> Figure:
    """Deceleration (``y_key``: minimum acceleration, or ``decel_slope``) vs inverse TTC at brake
    onset for the runs with a fitted brake response, with the human line (Markkula et al. 2016)
    and, given ``result`` (I_a), the model's MAP line."""
    fig = _figure(5.5, 3.6)
    ax = fig.add_subplot()
    pts = [(_num(r.get("inverse_ttc_at_brake")), _num(r.get(y_key)), _num(r.get("speed")))
           for r in _ok(rows, "front-to-rear") if _num(r.get("brake_rt_fit")) is not None]
    pts = [p for p in pts if p[0] is not None and p[1] is not None]
    _regression_panel(ax, pts, human.decel_vs_inverse_ttc_line(), result, "Deceleration vs inverse TTC", jitter=0.0)
    ax.set_xlabel("inverse TTC at brake onset [1/s]")
    ax.set_ylabel(f"{y_key} [m/s²]")
    return fig


# --- lateral incursion and intersection --------------------------------------------------------


def _variants_of(rows, scenario) -> list[str]:
    present = {r.get("scenario_variant") for r in rows if r.get("scenario_variant") is not None}
    known = [v for v in K.scenario_variants().get(scenario, ()) if v in present]
    return known + sorted(present - set(known))


def outcome_bars(rows: Iterable[Mapping[str, Any]], scenario: str,
                 targets: Mapping[str, Mapping[str, float]] | None = None) -> Figure:
    """Stacked outcome shares per scenario variant: the model (``outcome`` of the finished
    runs), then the human reference: intersection collided / avoided counts; for the lateral
    incursion no counts exist, so the inferred envelope (``human.lateral_incursion_outcome_bounds``)
    is drawn as ranges labelled "not data". ``targets``: {variant: {class: share}} (the
    deposit), drawn as black ticks on the model bars."""
    rs = _ok(rows, scenario)
    fig = _figure(6.5, 3.6)
    ax = fig.add_subplot()
    variants = _variants_of(rs, scenario)
    if not variants:
        _empty(ax, f"no {scenario} runs")
        return fig
    classes = list(OUTCOME_CLASSES.get(scenario, ()))
    if not classes and scenario in K.names():
        classes = list(K.get(scenario).outcomes)
    for r in rs:
        if r.get("outcome") is not None and r["outcome"] not in classes:
            classes.append(r["outcome"])
    width, ticks, labels = 0.38, [], []
    bounds = human.lateral_incursion_outcome_bounds() if scenario == "lateral-incursion" else {}
    humans = human.intersection_outcomes() if scenario == "intersection" else {}
    drawn = set()
    for i, v in enumerate(variants):
        outs = [r.get("outcome") for r in rs if r.get("scenario_variant") == v and r.get("outcome") is not None]
        bottom, target_level = 0.0, 0.0
        for c in classes:
            share = outs.count(c) / len(outs) if outs else 0.0
            ax.bar(i - width / 2, share, width, bottom=bottom, color=OUTCOME_COLOURS.get(c, "0.6"),
                   label=c if c not in drawn else None, edgecolor="white")
            drawn.add(c)
            bottom += share
            if targets and v in targets and c in targets[v]:
                target_level += targets[v][c]  # tick at the deposit's cumulative share of this class
                ax.hlines(target_level, i - width, i, color="k", lw=1.5,
                          label="deposit (cumulative)" if "deposit" not in drawn else None)
                drawn.add("deposit")
        ax.text(i - width / 2, 1.02, f"n={len(outs)}", ha="center", fontsize=7)
        if v in humans:
            sh = humans[v].shares()
            ax.bar(i + width / 2, sh["collision"], width, color="tab:red", hatch="//", edgecolor="white",
                   label="human collided" if "hc" not in drawn else None)
            ax.bar(i + width / 2, sh["avoided"], width, bottom=sh["collision"], color=OUTCOME_COLOURS["avoided"],
                   hatch="//", edgecolor="white", label="human avoided" if "ha" not in drawn else None)
            drawn |= {"hc", "ha"}
            ax.text(i + width / 2, 1.02, f"n={humans[v].n}", ha="center", fontsize=7)
        elif v in bounds:
            for j, c in enumerate(("passed_left", "passed_right", "collision")):
                lo, hi = bounds[v].shares[c]
                x = i + width / 2 + (j - 1) * width / 3.5
                ax.vlines(x, lo, hi, color=OUTCOME_COLOURS[c], lw=3, alpha=0.6)
        ticks.append(i)
        labels.append(v)
    if bounds:
        ax.plot([], [], color="0.5", lw=3, alpha=0.6, label="human: no counts; inferred\nenvelope per class (NOT data)")
    ax.set_xticks(ticks, labels)
    ax.set_ylim(0, 1.12)
    ax.set_ylabel("share of runs")
    ax.set_title(f"{scenario}: outcomes (left bar model, right human)", fontsize=10)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    return fig


def rt_boxplots(rows: Iterable[Mapping[str, Any]], scenario: str) -> Figure:
    """Brake and steer RT [s from the scenario onset] per scenario variant: the model's box
    (runs with that response; whiskers at min / max) beside the human percentile box
    (0/25/50/75/100th percentiles)."""
    rs = _ok(rows, scenario)
    pct = human.rt_percentiles(scenario)
    fig = _figure(7.5, 3.4)
    variants = _variants_of(rs, scenario) or list(K.scenario_variants().get(scenario, ()))
    for j, response in enumerate(("brake", "steer")):
        ax = fig.add_subplot(1, 2, j + 1)
        model_stats, human_stats, pos_m, pos_h, ticks = [], [], [], [], []
        for i, v in enumerate(variants):
            vals = np.array([x for r in rs if r.get("scenario_variant") == v
                             for x in [_num(r.get(f"{response}_rt"))] if x is not None])
            if vals.size:
                q = np.percentile(vals, [0, 25, 50, 75, 100])
                model_stats.append({"label": "", "whislo": q[0], "q1": q[1], "med": q[2], "q3": q[3], "whishi": q[4], "fliers": []})
                pos_m.append(3 * i)
            else:
                ax.text(3 * i, 0.5, "no model\nresponses", ha="center", fontsize=6, transform=ax.get_xaxis_transform())
            if (v, response) in pct:
                human_stats.append(pct[(v, response)].box_stats(""))
                pos_h.append(3 * i + 1)
            ticks.append(3 * i + 0.5)
        if model_stats:
            ax.bxp(model_stats, positions=pos_m, widths=0.8, patch_artist=True, showfliers=False,
                   boxprops={"facecolor": MODEL_COLOUR, "alpha": 0.6}, medianprops={"color": "k"})
        if human_stats:
            ax.bxp(human_stats, positions=pos_h, widths=0.8, patch_artist=True, showfliers=False,
                   boxprops={"facecolor": "0.8", "hatch": "//"}, medianprops={"color": "k"})
        ax.set_xticks(ticks, variants)
        ax.set_xlim(-1, 3 * len(variants) - 0.5)
        ax.set_title(f"{response} RT (blue model, grey human)", fontsize=9)
        ax.set_ylabel("s from onset")
    fig.suptitle(f"{scenario}: response times", fontsize=10)
    return fig


# --- metric tables ------------------------------------------------------------------------------


def ablation_grid(table: Mapping[str, Mapping[str, MetricResult]], metrics: Sequence[str] | None = None,
                  reference: Mapping[str, tuple[float, float | None]] | None = None) -> Figure:
    """Every variant (x) x every metric (one panel each): mean +- SD, as the paper's Fig. 6; a
    panel whose metric is not computable for any variant says why. ``reference`` (metric ->
    (mean, SD or None)): the paper's full-model values, drawn as a red diamond beside ``full``."""
    metrics = list(metrics or K.METRICS)
    variants = order_variants(table)
    ncol = 4
    nrow = int(np.ceil(len(metrics) / ncol))
    fig = _figure(3.2 * ncol, 2.9 * nrow)
    for k, m in enumerate(metrics):
        ax = fig.add_subplot(nrow, ncol, k + 1)
        res = [table[v].get(m) for v in variants]
        xs = [i for i, r in enumerate(res) if r is not None and r.available]
        if not xs:
            reason = next((r.reason for r in res if r is not None and r.reason), "no data")
            _empty(ax, "not computable:\n" + _wrap(reason, 38))
        else:
            ax.errorbar(xs, [res[i].mean for i in xs], yerr=[res[i].sd for i in xs], fmt="o", color=MODEL_COLOUR,
                        ecolor="k", capsize=3)
            if res[0] is not None and res[0].available and variants[0] == "full":
                ax.axhline(res[0].mean, color="0.6", lw=0.8, ls=":")
        ref = (reference or {}).get(m)
        if ref is not None and "full" in variants:
            i = variants.index("full")
            ax.errorbar([i + 0.25], [ref[0]], yerr=None if ref[1] is None else [ref[1]], fmt="D", color="tab:red", ms=5,
                        capsize=3, label="paper (full)")
            ax.legend(fontsize=6, loc="best")
            ax.set_xticks(range(len(variants)), variants, rotation=60, ha="right", fontsize=7)
            ax.set_xlim(-0.5, len(variants) - 0.5)
        label, unit = K.METRICS.get(m, (m, ""))
        ax.set_title(f"{label} [{unit}]", fontsize=8)
    fig.suptitle("Ablations: mean ± SD (posterior for I, bootstrap for D_JS and W)", fontsize=10)
    return fig


def _wrap(text: str, width: int) -> str:
    words, lines, cur = text.split(), [], ""
    for w in words:
        if len(cur) + len(w) + 1 > width and cur:
            lines.append(cur)
            cur = w
        else:
            cur = f"{cur} {w}".strip()
    lines.append(cur)
    return "\n".join(lines[:6]) + ("…" if len(lines) > 6 else "")


def split_param_set(label: str) -> tuple[str, str]:
    """'log10_rate=-5.75' -> ('log10_rate', '-5.75'); a label without '=' is its own name."""
    name, sep, value = label.partition("=")
    return (name.strip(), value.strip()) if sep else (label, "")


def _value_key(v: str):
    try:
        return (0, float(v), v)
    except ValueError:
        return (1, 0.0, v)


def sensitivity_boxplots(table: Mapping[str, Mapping[str, MetricResult]], default: Mapping[str, MetricResult] | None = None,
                         metrics: Sequence[str] | None = None, *, published: Mapping[str, Any] | None = None,
                         params: Sequence[str] | None = None, snr_threshold: float = SNR_THRESHOLD,
                         title: str | None = None) -> Figure:
    """One row per varied parameter, one column per metric: box plots over the parameter's
    values (and ``default``, the final value) of each metric's sampling distribution (posterior
    samples of I, bootstrap replicates of D_JS and W): box 25th-75th, whiskers 5th-95th
    percentile (Paper, Figs. 7-8). ``table``: {param_set label 'name=value': metrics}.

    ``published`` ({parameter name: its value in the unchanged configuration}): the ``default``
    box then stands at that value among the tested ones, labelled with it, grey, on a dashed
    vertical line (the paper's "final values used in the full model"); without it the default
    box comes first, labelled ``default``. A box whose metric differs from the default with
    |SNR| > ``snr_threshold`` (3; ``statistics.snr_of``) is drawn in orange with a ``*`` and
    the SNR above it. ``params``: the parameters to draw (in this order; default all, sorted)."""
    from aidm.analysis.statistics import snr_of

    metrics = [m for m in (metrics or K.METRICS)
               if any(t.get(m) is not None and t[m].samples is not None for t in [*table.values(), default or {}])]
    by_param: dict[str, list[tuple[str, Mapping[str, MetricResult]]]] = defaultdict(list)
    for label, res in table.items():
        name, value = split_param_set(label)
        by_param[name].append((value, res))
    names = [p for p in params if p in by_param] if params is not None else sorted(by_param)
    fig = _figure(2.6 * max(len(metrics), 1) + 0.5, 2.3 * max(len(names), 1) + 0.6)
    if not names or not metrics:
        _empty(fig.add_subplot(), "no sensitivity runs with computable metrics")
        return fig
    published = dict(published or {})
    for i, p in enumerate(names):
        entries = sorted(by_param[p], key=lambda e: _value_key(e[0]))
        marked = None
        if default is not None:
            if p in published and published[p] is not None:
                pv = published[p]
                text = f"{pv:g}" if isinstance(pv, float) else str(pv)
                entries = sorted(entries + [(text, default)], key=lambda e: _value_key(e[0]))
                marked = next(k for k, e in enumerate(entries) if e[1] is default)
            else:
                entries = [("default", default)] + entries
                marked = 0
        for j, m in enumerate(metrics):
            ax = fig.add_subplot(len(names), len(metrics), i * len(metrics) + j + 1)
            stats, colours, notes, positions = [], [], [], []
            base = default.get(m) if default is not None else None
            for k, (value, res) in enumerate(entries):
                r = res.get(m)
                if r is None or r.samples is None:
                    continue
                q = np.percentile(r.samples, [5, 25, 50, 75, 95])
                stats.append({"label": value, "whislo": q[0], "q1": q[1], "med": q[2], "q3": q[3], "whishi": q[4], "fliers": []})
                positions.append(k + 1)
                colour, note = MODEL_COLOUR, None
                if k == marked:
                    colour = "0.6"
                elif base is not None and base.available and r.available:
                    s = snr_of(r, base)
                    if abs(s) > snr_threshold:
                        colour, note = "tab:orange", (q[4], f"*{s:+.0f}")
                colours.append(colour)
                notes.append(note)
            if stats:
                boxes = ax.bxp(stats, positions=positions, showfliers=False, patch_artist=True,
                               boxprops={"alpha": 0.6}, medianprops={"color": "k"})
                for patch, colour in zip(boxes["boxes"], colours):
                    patch.set_facecolor(colour)
                for pos, note in zip(positions, notes):
                    if note is not None:
                        ax.annotate(note[1], (pos, note[0]), ha="center", va="bottom", fontsize=6, color="tab:red")
                # every value of the parameter on the axis, also those without a computable metric
                ax.set_xticks(range(1, len(entries) + 1), [e[0] for e in entries])
                ax.set_xlim(0.5, len(entries) + 0.5)
                for k in set(range(1, len(entries) + 1)) - set(positions):
                    ax.text(k, 0.5, "n/a", ha="center", va="center", fontsize=6, color="0.5", transform=ax.get_xaxis_transform())
                if marked is not None and published and p in published:
                    ax.axvline(marked + 1, color="0.3", ls="--", lw=0.8, zorder=0)
                ax.tick_params(axis="x", labelsize=7, rotation=45)
                ax.tick_params(axis="y", labelsize=7)
            else:
                _empty(ax, "n/a")
            if i == 0:
                ax.set_title(K.METRICS.get(m, (m,))[0], fontsize=8)
            if j == 0:
                ax.set_ylabel(p, fontsize=8)
    fig.suptitle(title or ("Sensitivity: boxes 25th-75th, whiskers 5th-95th percentile of each metric's sampling distribution"
                           + ("\ndashed/grey: published value; orange *: |SNR| > 3 vs published" if default is not None else "")),
                 fontsize=9)
    return fig


# --- the scenario kinds' figures for the report (ScenarioKind.figures) ---------------------------


def _result(metrics: Mapping[str, MetricResult], key: str) -> RegressionMAE | None:
    m = metrics.get(key)
    return m.detail.get("result") if m is not None and m.available else None


def front_to_rear_figures(rows: Sequence[Mapping[str, Any]], metrics: Mapping[str, MetricResult],
                          variant: str) -> list[tuple[Figure, str, str]]:
    """The report's front-to-rear figures of one variant's runs: P(brake only) vs gap (with the
    deposit's shares for the full model), brake RT vs gap and deceleration vs inverse TTC (with
    the model's I regressions)."""
    targets = deposit_targets("front_to_rear_baseline.csv") if variant == FULL else None
    return [
        (p_brake_only_vs_gap(rows, targets), "P(brake only) vs gap",
         "Front-to-rear: share of brake-only runs per condition (denominator: all finished runs); dashed: deposit."),
        (brake_rt_vs_gap(rows, _result(metrics, "I_rt")), "brake RT vs gap",
         "Brake RT (piecewise-linear fit) vs initial time gap, human line on its support (shaded), model MAP regression dashed."),
        (decel_vs_inverse_ttc(rows, _result(metrics, "I_decel")), "deceleration vs inverse TTC",
         "Minimum acceleration vs inverse TTC at brake onset with the human line and the model MAP regression."),
    ]


def _outcome_and_rt_figures(rows, scenario: str, targets) -> list[tuple[Figure, str, str]]:
    return [
        (outcome_bars(rows, scenario, targets), f"{scenario} outcomes", f"{scenario}: outcome shares, model (left) and human (right)."),
        (rt_boxplots(rows, scenario), f"{scenario} response times",
         f"{scenario}: brake and steer RTs, model box (min–max whiskers) beside the human percentiles (0/25/50/75/100)."),
    ]


def lateral_incursion_figures(rows: Sequence[Mapping[str, Any]], metrics: Mapping[str, MetricResult],
                              variant: str) -> list[tuple[Figure, str, str]]:
    """The report's lateral-incursion figures: outcome shares (the deposit's for the full model
    and the 10x-policies run) and RT box plots beside the human percentiles."""
    targets = None
    if variant in (FULL, "policies-x10"):
        pol = "100" if variant == FULL else "1000"
        targets = {t["variant"]: {"passed_left": float(t["passed_left"]), "passed_right": float(t["passed_right"]),
                                  "collision": float(t["collision"])}
                   for t in deposit_targets("lateral_incursion_baseline.csv") if t["policies"] == pol}
    return _outcome_and_rt_figures(rows, "lateral-incursion", targets)


def intersection_figures(rows: Sequence[Mapping[str, Any]], metrics: Mapping[str, MetricResult],
                         variant: str) -> list[tuple[Figure, str, str]]:
    """The report's intersection figures: outcome shares beside the human counts and RT box plots."""
    return _outcome_and_rt_figures(rows, "intersection", None)
