"""Global sensitivity analysis with SALib: Morris elementary effects (default) or Sobol indices
over parameters varied jointly (docs/sensitivity.md).

A spec gains a ``[global_sensitivity]`` table::

    [global_sensitivity]
    method = "morris"            # or "sobol"
    parameters = "tuned"         # the 13 tuned parameters (aidm.experiments.ranges.TUNED), or a list:
    # [[global_sensitivity.parameters]]
    # param = "preferences.g_collision"
    # low = -30000.0
    # high = -3000.0
    # log = true
    trajectories = 10            # Morris: r trajectories of k + 1 points
    levels = 4                   # Morris: grid levels p
    samples = 64                 # Sobol: N base samples, N (k + 2) points (N (2k + 2) with second_order)
    seed = 0                     # of the sample; the design is the same on every load
    metrics = ["W_lateral"]      # optional; default: every metric the blocks' scenarios give
    common_random_numbers = true # every point runs with the unchanged configuration's seeds

``apply_design`` (called by ``aidm.experiments.spec.parse_spec``) turns the design into the
spec's ``param_sets``, one per distinct point, labelled ``morris-0000``, ``sobol-0000``, ... and
each an ordinary parameter set (``set`` values, and ``scale`` factors for ``scale_with``), so
``expand``, the executors, the store and resuming work as for any spec. Points are sampled in
the unit hypercube and mapped onto each range (``ParamRange.value``: linear or log-uniform,
integers rounded); a point that two Morris trajectories share is run once.

``analyse`` computes, per design point, the paper's fit metrics from the stored summary rows
(``aidm.analysis.statistics.all_metrics``, the mean of each metric's sampling distribution) and
then per metric and parameter:

- Morris: mu, mu* (mean |elementary effect|) with SALib's bootstrap confidence half-width, and
  sigma (SD of the elementary effects) with a bootstrap percentile interval over trajectories
  (the same resamples). Elementary effects are per unit of the *normalised* range (u in [0, 1]):
  mu* is the metric change when the parameter moves across its whole range, comparable across
  parameters. Trajectories with a non-computable metric at any point are left out (counted).
- Sobol: S1 and ST with SALib's confidence half-widths (and S2 with ``second_order``).

``write_outputs`` stores ``global_sensitivity.json`` / ``.csv`` / ``.png`` in the results folder;
the HTML report embeds them (``report_section``).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from aidm import scenario_kinds
from aidm.analysis import statistics as S
from aidm.experiments.ranges import TUNED, ParamRange, range_problems
from aidm.experiments.spec import ParamSet, Spec, SpecError, format_errors

METHODS = ("morris", "sobol")
LABEL_RE = re.compile(r"^(morris|sobol|trial)-\d{4,}$")
OUTPUT_JSON = "global_sensitivity.json"
OUTPUT_CSV = "global_sensitivity.csv"
OUTPUT_PNG = "global_sensitivity.png"
METRIC_SCENARIO: Mapping[str, str] = S.RegistryView(
    lambda: {m.key: k.name for k, m in scenario_kinds.metrics() if m.computable},
    "metric key -> the scenario kind whose runs give it, for the computable metrics")
"""The computable fit metrics and the scenario kind whose runs give them, from the registry
(``aidm.scenario_kinds``; ``Metric.computable``): I_rt, I_decel, I_decel_slope (front-to-rear),
W_lateral (lateral-incursion), JSD_intersection, W_intersection (intersection), then those of
kinds registered later. D_JS of the lateral incursion has no human counts
(``statistics.NO_LATERAL_COUNTS``)."""
MAX_POINTS = 100_000


def is_design_label(label: str | None) -> bool:
    """Whether a param_set label is a point of a global design or a fit candidate (``trial-0003``),
    not a one-at-a-time setting."""
    return bool(label) and bool(LABEL_RE.match(label))


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class GlobalDesign(_Strict):
    """The ``[global_sensitivity]`` table (module doc)."""

    method: Literal["morris", "sobol"] = "morris"
    parameters: Union[Literal["tuned"], list[ParamRange]] = "tuned"
    trajectories: int = Field(10, ge=2, le=10_000, description="Morris: number of trajectories r")
    levels: int = Field(4, ge=2, le=100, description="Morris: grid levels p")
    samples: int = Field(64, ge=2, le=1 << 20, description="Sobol: base samples N")
    second_order: bool = Field(False, description="Sobol: also the second-order indices S2")
    seed: int = Field(0, ge=0)
    metrics: Optional[list[str]] = None
    common_random_numbers: bool = True
    resamples: int = Field(1000, ge=10, le=100_000, description="bootstrap resamples of the confidence intervals")
    confidence: float = Field(0.95, gt=0, lt=1)
    metric_samples: int = Field(1000, ge=10, le=S.N_SAMPLES, description="posterior/bootstrap samples of each point's metrics")

    @field_validator("metrics")
    @classmethod
    def _metrics(cls, v):
        if v is None:
            return v
        if not v:
            raise ValueError("give at least one metric (or leave metrics out for all)")
        for m in v:
            if m not in METRIC_SCENARIO:
                raise ValueError(f"unknown or non-computable metric {m!r}; choose from {', '.join(METRIC_SCENARIO)}")
        return v

    @property
    def ranges(self) -> list[ParamRange]:
        return list(TUNED) if self.parameters == "tuned" else list(self.parameters)

    def problem(self) -> dict[str, Any]:
        """The SALib problem, in the unit hypercube (every range mapped onto [0, 1])."""
        names = [r.param for r in self.ranges]
        return {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names)}


@dataclass
class Design:
    """A sampled design: ``unit`` (n, k) points in [0, 1]^k, ``values`` the parameter values,
    ``labels`` the param_set label of every row (shared by duplicate rows)."""

    spec: GlobalDesign
    unit: np.ndarray
    values: list[list[Any]]
    labels: list[str]
    sets: list[ParamSet] = field(default_factory=list)

    @property
    def ranges(self) -> list[ParamRange]:
        return self.spec.ranges


def parse_design(data: Any, where: str = "global_sensitivity", preset: str = "published") -> GlobalDesign:
    """Validate a ``[global_sensitivity]`` table; ``SpecError`` naming the field otherwise."""
    try:
        gd = GlobalDesign.model_validate(data)
    except ValidationError as e:
        raise SpecError(f"{where}.{format_errors(e)}") from None
    names = [r.param for r in gd.ranges]
    if not names:
        raise SpecError(f"{where}.parameters: give at least one parameter")
    for i, r in enumerate(gd.ranges):
        problems = range_problems(r, preset)
        if problems:
            f, msg = problems[0]
            raise SpecError(f"{where}.parameters[{i}].{f}: {msg}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SpecError(f"{where}.parameters: a parameter is given twice: {', '.join(dup)}")
    coupled = {p for r in gd.ranges for p in r.scale_with}
    both = sorted(coupled & set(names))
    if both:
        raise SpecError(f"{where}.parameters: {', '.join(both)} is both varied and scaled along with another")
    n = n_points(gd)
    if n > MAX_POINTS:
        raise SpecError(f"{where}: {n} design points is more than {MAX_POINTS}; fewer trajectories or samples")
    return gd


def n_points(gd: GlobalDesign) -> int:
    k = len(gd.ranges)
    if gd.method == "morris":
        return gd.trajectories * (k + 1)
    return gd.samples * (2 * k + 2 if gd.second_order else k + 2)


def sample(gd: GlobalDesign) -> np.ndarray:
    """The unit-cube sample of SALib (deterministic in ``seed``)."""
    problem = gd.problem()
    if gd.method == "morris":
        from SALib.sample import morris as morris_sample

        return np.asarray(morris_sample.sample(problem, gd.trajectories, num_levels=gd.levels, seed=gd.seed), dtype=float)
    import warnings

    from SALib.sample import sobol as sobol_sample

    with warnings.catch_warnings():  # SALib warns when N is not a power of 2; the doc says so
        warnings.simplefilter("ignore")
        return np.asarray(sobol_sample.sample(problem, gd.samples, calc_second_order=gd.second_order, seed=gd.seed), dtype=float)


def build_design(gd: GlobalDesign, preset: str = "published") -> Design:
    """Sample, map onto the ranges, label the distinct points, and build their parameter sets."""
    unit = sample(gd)
    ranges = gd.ranges
    labels: list[str] = []
    values: list[list[Any]] = []
    sets: list[ParamSet] = []
    seen: dict[tuple, str] = {}
    for row in unit:
        vals = [r.value(u) for r, u in zip(ranges, row)]
        key = tuple(vals)
        values.append(vals)
        if key in seen:
            labels.append(seen[key])
            continue
        label = f"{gd.method}-{len(seen):04d}"
        seen[key] = label
        labels.append(label)
        set_, scale = {}, {}
        for r, v in zip(ranges, vals):
            s, sc = r.changes(v, preset)
            set_.update(s)
            scale.update(sc)
        sets.append(ParamSet.model_validate({"label": label, "set": set_, "scale": scale}))
    return Design(spec=gd, unit=unit, values=values, labels=labels, sets=sets)


def apply_design(spec: Spec, source: str) -> Spec:
    """The spec with its ``global_sensitivity`` design as ``param_sets`` (module doc)."""
    gd = parse_design(spec.global_sensitivity, f"{source}: global_sensitivity", spec.preset)
    if spec.param_sets is not None or spec.sweeps is not None:
        raise SpecError(f"{source}: global_sensitivity: a spec with a global design takes no param_sets or sweeps")
    for i, b in enumerate(spec.blocks):
        if b.param_sets is not None or b.sweeps is not None:
            raise SpecError(f"{source}: blocks[{i}]: a spec with a global design takes no param_sets or sweeps")
    if gd.metrics is not None:
        scenarios = {b.scenario for b in spec.blocks}
        for m in gd.metrics:
            if METRIC_SCENARIO[m] not in scenarios:
                raise SpecError(f"{source}: global_sensitivity.metrics: {m} needs {METRIC_SCENARIO[m]} runs, and no block has them")
    try:
        design = build_design(gd, spec.preset)
    except ImportError as e:
        raise SpecError(f"{source}: global_sensitivity: SALib is needed for a global design "
                        f"(pip install 'aidm[calibration]'): {e}") from None
    return spec.model_copy(update={"param_sets": design.sets,
                                   "paired_seeds": spec.paired_seeds or gd.common_random_numbers})


def design_of(loaded) -> Design:
    """The design of a loaded spec (``LoadedSpec``) with a ``global_sensitivity`` table."""
    spec = loaded.spec
    if spec.global_sensitivity is None:
        raise SpecError(f"{loaded.source}: global_sensitivity: the spec has no global design")
    gd = parse_design(spec.global_sensitivity, f"{loaded.source}: global_sensitivity", spec.preset)
    return build_design(gd, spec.preset)


# ----------------------------------------------------------------------------- analysis


def morris_effects(unit: np.ndarray, y: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Elementary effects of Morris trajectories: ``unit`` (r (k+1), k), ``y`` (r (k+1),) ->
    (ee (r, k), ok (r,)) where ``ok`` marks trajectories whose outputs are all finite. The
    effect of the parameter that changes between consecutive points is dy / du."""
    r = unit.shape[0] // (k + 1)
    ee = np.full((r, k), np.nan)
    ok = np.ones(r, dtype=bool)
    for t in range(r):
        xs = unit[t * (k + 1):(t + 1) * (k + 1)]
        ys = y[t * (k + 1):(t + 1) * (k + 1)]
        if not np.all(np.isfinite(ys)):
            ok[t] = False
            continue
        for j in range(1, k + 1):
            d = xs[j] - xs[j - 1]
            i = int(np.argmax(np.abs(d)))
            ee[t, i] = (ys[j] - ys[j - 1]) / d[i]
    return ee, ok


def morris_indices(gd: GlobalDesign, unit: np.ndarray, y: np.ndarray, names: list[str]) -> dict[str, Any]:
    """mu, mu*, sigma with intervals for one output (module doc); raises ValueError when fewer
    than two trajectories have finite outputs."""
    from SALib.analyze import morris as morris_analyze

    k = len(names)
    ee, ok = morris_effects(unit, y, k)
    if ok.sum() < 2:
        raise ValueError(f"only {int(ok.sum())} of {len(ok)} trajectories have the metric at every point")
    keep = np.repeat(ok, k + 1)
    problem = {"num_vars": k, "names": names, "bounds": [[0.0, 1.0]] * k}
    res = morris_analyze.analyze(problem, unit[keep], y[keep], num_resamples=gd.resamples, conf_level=gd.confidence,
                                 num_levels=gd.levels, seed=gd.seed)
    ee = ee[ok]
    rng = np.random.default_rng(gd.seed)
    idx = rng.integers(0, ee.shape[0], size=(gd.resamples, ee.shape[0]))
    boot = ee[idx]  # (B, r, k)
    sig_b = np.std(boot, axis=1, ddof=1)
    mus_b = np.mean(np.abs(boot), axis=1)
    a = 100 * (1 - gd.confidence) / 2
    out = []
    for i, n in enumerate(names):
        out.append({
            "param": n, "mu": float(res["mu"][i]), "mu_star": float(res["mu_star"][i]),
            "mu_star_conf": float(res["mu_star_conf"][i]), "sigma": float(res["sigma"][i]),
            "mu_star_low": float(np.percentile(mus_b[:, i], a)), "mu_star_high": float(np.percentile(mus_b[:, i], 100 - a)),
            "sigma_low": float(np.percentile(sig_b[:, i], a)), "sigma_high": float(np.percentile(sig_b[:, i], 100 - a)),
        })
    return {"indices": out, "trajectories_used": int(ok.sum()), "trajectories": int(len(ok))}


def sobol_indices(gd: GlobalDesign, y: np.ndarray, names: list[str]) -> dict[str, Any]:
    """S1, ST (and S2) with SALib's confidence half-widths for one output."""
    if not np.all(np.isfinite(y)):
        raise ValueError(f"{int((~np.isfinite(y)).sum())} of {y.size} points have no value of the metric (Sobol needs all)")
    from SALib.analyze import sobol as sobol_analyze

    k = len(names)
    problem = {"num_vars": k, "names": names, "bounds": [[0.0, 1.0]] * k}
    res = sobol_analyze.analyze(problem, y, calc_second_order=gd.second_order, num_resamples=gd.resamples,
                                conf_level=gd.confidence, seed=gd.seed)
    out = []
    for i, n in enumerate(names):
        out.append({"param": n, "S1": float(res["S1"][i]), "S1_conf": float(res["S1_conf"][i]),
                    "ST": float(res["ST"][i]), "ST_conf": float(res["ST_conf"][i])})
    extra: dict[str, Any] = {"indices": out}
    if gd.second_order:
        extra["S2"] = [[None if not np.isfinite(v) else float(v) for v in row] for row in np.asarray(res["S2"])]
    return extra


def analyse_outputs(gd: GlobalDesign, unit: np.ndarray, outputs: dict[str, np.ndarray]) -> dict[str, Any]:
    """Indices per output (metric name -> y over the design rows)."""
    names = [r.param for r in gd.ranges]
    per: dict[str, Any] = {}
    for metric, y in outputs.items():
        y = np.asarray(y, dtype=float)
        try:
            per[metric] = morris_indices(gd, unit, y, names) if gd.method == "morris" else sobol_indices(gd, y, names)
        except ValueError as e:
            per[metric] = {"indices": [], "reason": str(e)}
    return per


def default_metrics(gd: GlobalDesign, scenarios: set[str]) -> list[str]:
    if gd.metrics is not None:
        return list(gd.metrics)
    return [m for m in S.METRICS if m in METRIC_SCENARIO and METRIC_SCENARIO[m] in scenarios]


def analyse(loaded, results: str | Path, *, seed: int = 0) -> dict[str, Any]:
    """The indices of a spec's design from the runs stored under ``results`` (module doc)."""
    from aidm.experiments.expand import expand
    from aidm.experiments.store import Store

    design = design_of(loaded)
    gd = design.spec
    runs = expand(loaded)
    store = Store(results)
    stored = store.resolve(runs)
    by_label: dict[str, list[dict]] = {}
    missing = 0
    for r in runs:
        if r.run_key not in stored:
            missing += 1
            continue
        by_label.setdefault(r.param_set, []).append(store.read_summary(stored[r.run_key]))
    scenarios = {r.scenario.name for r in runs}
    metrics = default_metrics(gd, scenarios)
    point_metrics: dict[str, dict[str, float]] = {}
    for label in sorted(set(design.labels) | ({"default"} & set(by_label))):
        rows = by_label.get(label, [])
        if not rows:
            point_metrics[label] = {m: float("nan") for m in metrics}
            continue
        # the same draws for every point (common random numbers in the bootstrap, too): with paired
        # runs in the same order, a point whose runs did not change has exactly the same metric
        res = S.all_metrics(rows, rng=np.random.default_rng(seed), n_samples=gd.metric_samples)
        point_metrics[label] = {m: (res[m].mean if res[m].available else float("nan")) for m in metrics}
    outputs = {m: np.array([point_metrics[lab][m] for lab in design.labels], dtype=float) for m in metrics}
    per = analyse_outputs(gd, design.unit, outputs)
    return {
        "spec": loaded.name, "method": gd.method, "design": gd.model_dump(mode="json"),
        "parameters": [{"param": r.param, "label": r.name, "low": r.low, "high": r.high, "log": r.log,
                        "scale_with": list(r.scale_with)} for r in gd.ranges],
        "points": int(design.unit.shape[0]), "distinct_points": len(design.sets), "runs": len(runs),
        "runs_missing": missing, "metrics": metrics, "results": per,
        "default": point_metrics.get("default"),
        "units": "elementary effects per unit of the normalised range (u in [0, 1])" if gd.method == "morris" else "variance shares",
    }


# ----------------------------------------------------------------------------- outputs


def table_rows(result: dict[str, Any]) -> list[dict[str, Any]]:
    """Flat rows (metric, parameter, indices) of an ``analyse`` result."""
    labels = {p["param"]: p["label"] for p in result["parameters"]}
    out = []
    for metric, per in result["results"].items():
        for row in per.get("indices", []):
            out.append({"metric": metric, "label": labels.get(row["param"], row["param"]), **row})
    return out


def to_csv(result: dict[str, Any]) -> str:
    rows = table_rows(result)
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return buf.getvalue()


def figure(result: dict[str, Any]):
    """Morris: mu* (x) vs sigma (y) per metric with the intervals; Sobol: S1 and ST bars."""
    from aidm.viz.experiment_figures import _empty, _figure

    metrics = list(result["results"])
    labels = {p["param"]: p["label"] for p in result["parameters"]}
    ncol = min(3, max(1, len(metrics)))
    nrow = int(math.ceil(max(1, len(metrics)) / ncol))
    fig = _figure(4.6 * ncol, 3.9 * nrow)
    for j, metric in enumerate(metrics or ["none"]):
        ax = fig.add_subplot(nrow, ncol, j + 1)
        per = result["results"].get(metric, {})
        rows = per.get("indices", [])
        title = f"{S.METRICS.get(metric, (metric,))[0]}" if metric in S.METRICS else metric
        if not rows:
            _empty(ax, "not computable: " + str(per.get("reason", "no data")))
            ax.set_title(title, fontsize=8)
            continue
        if result["method"] == "morris":
            mu = np.array([r["mu_star"] for r in rows])
            sg = np.array([r["sigma"] for r in rows])
            xerr = np.array([[r["mu_star"] - r["mu_star_low"], r["mu_star_high"] - r["mu_star"]] for r in rows]).T
            yerr = np.array([[r["sigma"] - r["sigma_low"], r["sigma_high"] - r["sigma"]] for r in rows]).T
            ax.errorbar(mu, sg, xerr=np.clip(xerr, 0, None), yerr=np.clip(yerr, 0, None), fmt="o", ms=4, color="tab:blue",
                        ecolor="0.6", capsize=2, lw=0.8)
            top = max(float(np.nanmax(mu)), float(np.nanmax(sg)), 1e-12) * 1.15
            ax.plot([0, top], [0, top], ls="--", color="0.5", lw=0.8, label="σ = μ*")
            for r, x, y in zip(rows, mu, sg):
                ax.annotate(labels.get(r["param"], r["param"]), (x, y), fontsize=6, xytext=(3, 2), textcoords="offset points")
            ax.set_xlim(left=0)
            ax.set_ylim(bottom=0)
            ax.set_xlabel("μ* (per normalised range)", fontsize=8)
            ax.set_ylabel("σ", fontsize=8)
            ax.legend(fontsize=6, loc="upper left")
            used = per.get("trajectories_used")
            if used is not None:
                title += f" ({used}/{per.get('trajectories')} trajectories)"
        else:
            x = np.arange(len(rows))
            ax.bar(x - 0.2, [r["S1"] for r in rows], 0.4, yerr=[r["S1_conf"] for r in rows], label="S1", color="tab:blue", capsize=2)
            ax.bar(x + 0.2, [r["ST"] for r in rows], 0.4, yerr=[r["ST_conf"] for r in rows], label="ST", color="tab:orange", capsize=2)
            ax.set_xticks(x, [labels.get(r["param"], r["param"]) for r in rows], rotation=60, ha="right", fontsize=6)
            ax.set_ylabel("index", fontsize=8)
            ax.axhline(0, color="0.5", lw=0.6)
            ax.legend(fontsize=6)
        ax.set_title(title, fontsize=8)
        ax.tick_params(labelsize=7)
    what = ("Morris: μ* (mean |elementary effect|) vs σ; bars: 95 % bootstrap intervals; above the dashed line: "
            "non-linear or interacting" if result["method"] == "morris" else "Sobol: first-order S1 and total ST indices, 95 % intervals")
    fig.suptitle(f"Global sensitivity ({result['spec']}): {what}", fontsize=9)
    return fig


def write_outputs(result: dict[str, Any], results: str | Path) -> dict[str, Path]:
    """``global_sensitivity.json``, ``.csv`` and ``.png`` in the results folder (atomically)."""
    from aidm._model import json_safe
    from aidm.viz.experiment_figures import save_png

    results = Path(results)
    paths = {"json": results / OUTPUT_JSON, "csv": results / OUTPUT_CSV, "png": results / OUTPUT_PNG}
    _write_text(paths["json"], json.dumps(json_safe(result), indent=1) + "\n")
    _write_text(paths["csv"], to_csv(result))
    save_png(figure(result), paths["png"], dpi=110)
    return paths


def _write_text(path: Path, text: str) -> None:
    import os
    import tempfile

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=path.suffix)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def report_section(results_dir: str | Path) -> str | None:
    """HTML of the global sensitivity outputs in a results folder (None when there are none)."""
    import base64
    import html

    results_dir = Path(results_dir)
    path = results_dir / OUTPUT_JSON
    if not path.is_file():
        return None
    try:
        result = json.loads(path.read_text())
    except (OSError, ValueError):
        return '<p class="na">global_sensitivity.json could not be read.</p>'
    e = lambda x: html.escape(str(x), quote=True)  # noqa: E731
    rows = table_rows(result)
    morris = result.get("method") == "morris"
    if morris:
        header = ["metric", "parameter", "μ*", "μ* 95 % interval", "σ", "σ 95 % interval", "μ"]
        body = [[e(r["metric"]), e(r["label"]), f"{r['mu_star']:.3g}", f"[{r['mu_star_low']:.3g}, {r['mu_star_high']:.3g}] "
                 f"(SALib ± {r['mu_star_conf']:.2g})", f"{r['sigma']:.3g}", f"[{r['sigma_low']:.3g}, {r['sigma_high']:.3g}]",
                 f"{r['mu']:+.3g}"] for r in rows]
    else:
        header = ["metric", "parameter", "S1", "± (95 %)", "ST", "± (95 %)"]
        body = [[e(r["metric"]), e(r["label"]), f"{r['S1']:.3g}", f"{r['S1_conf']:.2g}", f"{r['ST']:.3g}", f"{r['ST_conf']:.2g}"] for r in rows]
    head = "".join(f"<th>{h}</th>" for h in header)
    trs = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in body)
    notes = "".join(f"<li>{e(m)}: {e(p.get('reason'))}</li>" for m, p in result.get("results", {}).items() if p.get("reason"))
    img = ""
    png = results_dir / OUTPUT_PNG
    if png.is_file():
        data = base64.b64encode(png.read_bytes()).decode("ascii")
        img = (f'<figure><img alt="global sensitivity" src="data:image/png;base64,{data}">'
               f"<figcaption>{e(result.get('method'))} indices per metric (docs/sensitivity.md).</figcaption></figure>")
    intro = (f'<p class="small">{e(result.get("method"))} design of {len(result.get("parameters", []))} parameters: '
             f'{result.get("points")} points ({result.get("distinct_points")} distinct), {result.get("runs")} runs '
             f'({result.get("runs_missing")} not stored yet). {e(result.get("units"))}.</p>')
    return (intro + f'<div class="scroll"><table><thead><tr>{head}</tr></thead><tbody>{trs}</tbody></table></div>'
            + (f"<ul class=\"small\">{notes}</ul>" if notes else "") + img)
