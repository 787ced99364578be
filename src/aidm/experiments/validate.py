"""``aidm validate``: the fidelity comparisons with the deposit and the human data, as one sweep.

``validation_spec(seeds, sections)`` is an ordinary experiment specification (its runs are the
``paper`` spec's runs of the full model and ``policies-x10``: same blocks, seeds and run keys,
so a ``paper`` results folder serves it), run with ``run_sweep`` into a resumable store;
``evaluate(results, spec)`` reads the stored summaries and traces and returns ``Verdict`` rows
(section, item, ours, reference, tolerance, verdict). Sections:

- ``evidence``: the per-step evidence increments (lambda x surprise of the plan being followed)
  of the two deposited front-to-rear runs (15 m/s / 3.0 s and 25 m/s / 1.0 s,
  ``aidm.analysis.source_data.deposit_rewards``), per phase: before the lead's onset, at
  detection, from detection to the first re-plan (judged for 15 m/s / 3.0 s: median within
  +-10 %), after the re-plan; the first re-plan after onset (judged: equal to the deposit's);
  our median over the seeds of each run's median over the phase's steps;
- ``front-to-rear``: per condition of the 28, against ``aidm/data/targets``: the perception
  delay equals the threshold prediction in every run (28/28 needed); the median first re-plan
  after onset equals the deposit's (>= 22/28); the total variation distance between our and
  the deposit's outcome-class shares is <= 0.25 (>= 20/28); the median brake onset is shown
  beside the deposit's (the retired timing criterion, decision D3: information only);
- ``lateral-incursion``: the collision share of each incursion variant, full model and
  ``policies-x10``, inside the central 95 % interval of a binomial with the deposit's share
  and our number of runs (``scipy.stats.binom.interval``);
- ``intersection``: RS and RNS collision shares against the human first exposures (Fisher's
  exact test, p >= 0.05: not distinguishable), the median brake and steer RTs within 0.2 s of
  the human medians (the paper: "median reaction times generally not being apart more than
  0.2 s"), RNS faster than RS;
- ``benign``: every full-model run keeps its speed within 1 m/s of the initial speed and its
  centre within the lane's normal band (w - d)/2;
- ``statistics``: the paper's Fig. 6 fit statistics of the full model on these runs
  (``aidm.analysis.statistics``) against the paper's values with the issue's bounds (I_Delta
  <= 0.05 s, I_a <= 0.6 m/s^2, lateral W <= 0.55 s, intersection D_JS <= 0.05 and W <= 0.45 s).

``row_verdicts(rows, metrics)`` judges the items that summary rows alone can (front-to-rear,
lateral incursion, intersection, statistics; not the evidence or the benign control, which need
the traces) on any run set: the report's verdict panel. Each verdict carries ``n`` (the runs
it rests on) and ``min_runs`` (``MIN_RUNS``); ``enough_runs`` says whether the report may call
it met or missed, else "not enough runs".

Repetitions per condition: ``seeds`` for front-to-rear and intersection, ``2 x seeds`` for the
lateral incursion (the paper's 32 and 64), ``max(4, seeds // 4)`` for the benign control.
A verdict is True (met), False (missed) or None (information only).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from aidm.analysis import front_to_rear as f2r
from aidm import scenario_kinds
from aidm.analysis import human, source_data
from aidm.experiments.expand import Run, expand
from aidm.experiments.loading import parse_spec
from aidm.experiments.spec import LoadedSpec
from aidm.experiments.store import Store
from aidm.analysis.statistics import MetricResult
from aidm.analysis.summaries import summarise
from aidm.sim.trace import from_columns, read_parquet

SECTIONS = ("evidence", "front-to-rear", "lateral-incursion", "intersection", "benign", "statistics")
"""What ``--only`` can name (``statistics`` uses the runs of the three conflict sections)."""
DEFAULT_SEEDS = 32
MAX_SEEDS = 1024
"""Upper bound of ``seeds``: 1 024 seeds are 2.9 million driver steps (days on a laptop)."""
SPEEDS = (25.0, 20.0, 15.0, 10.0)
GAPS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
EVIDENCE_CONDITIONS = {22: (15.0, 3.0), 4: (25.0, 1.0)}
"""Deposited runs with per-step components: experiment -> (speed, gap)."""
JUDGED_EVIDENCE_EXP = 22
"""The issue's judged condition (15 m/s / 3.0 s); experiment 4 is shown for information."""
INCREMENT_TOLERANCE = 0.10
"""Relative tolerance of the median increment between detection and re-plan."""
TVD_BOUND = 0.25
RT_FIT_WINDOW = (-0.1, 0.45)
"""s: brake_rt_fit - brake_onset of a brake-only or brake-and-steer run should lie in this range
(the deposit's fitted RTs lie 0-0.4 s after its first a <= -1 m/s^2 step)."""
RT_FIT_SHARE = 0.95
COUNTS_NEEDED = {"perception": 28, "replan": 22, "outcome": 20}
OUTCOME_CLASSES = ("leave_road", "collision", "braking_pre", "lane_change", "brake_steer", "brake_only")
"""Front-to-rear outcome classes of the deposit table (ours may also be ``none``)."""
RT_MEDIAN_TOLERANCE = 0.2
"""s: the paper's "median reaction times generally not being apart more than 0.2 s"."""
FIG6_BOUNDS = {"I_rt": 0.05, "I_decel": 0.6, "W_lateral": 0.55, "JSD_intersection": 0.05, "W_intersection": 0.45}
"""Upper bounds of the full model's Fig. 6 statistics on paper-sized runs (issue 14)."""
FIG6_PAPER = {k: m for k, (m, _sd) in scenario_kinds.PAPER_FULL_MODEL.items()}
"""The paper's Fig. 6 full-model values (shown as the reference)."""
BENIGN_SPEED_TOLERANCE = 1.0
"""m/s: the benign control keeps its speed within this of the initial speed."""
MIN_RUNS = {"per-run": 1, "median": 3, "share": 8, "statistic": 6}
"""Fewest runs (per condition or group) an item needs before the report calls it met or missed
(our choice; ``Verdict.enough_runs``): a property of every run needs one; a median three; a
share or distribution compared with a reference (TVD, binomial, Fisher) eight, below which one
run moves the share by more than the tolerances; a Fig. 6 statistic six (the fewest of the
``quick`` spec's full-model lateral-incursion runs). ``aidm validate`` itself judges every item
whatever its count (its seeds are the user's choice)."""


class ValidationError(ValueError):
    """Bad arguments to the validation (one-line message naming the argument)."""


@dataclass
class Verdict:
    """One row of the verdict table. ``passed``: True met, False missed, None information."""

    section: str
    item: str
    ours: str
    reference: str
    tolerance: str
    passed: bool | None
    detail: dict[str, Any] = field(default_factory=dict)
    n: int | None = None
    """Runs the item rests on (the smallest group of its comparison); None where not counted."""
    min_runs: int | None = None
    """Fewest runs for the item to be judged on a small run set (``MIN_RUNS``); None: any."""

    @property
    def verdict(self) -> str:
        return "info" if self.passed is None else ("met" if self.passed else "MISSED")

    @property
    def enough_runs(self) -> bool:
        """Whether ``n`` reaches ``min_runs`` (True where either is unknown)."""
        return self.n is None or self.min_runs is None or self.n >= self.min_runs

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["verdict"] = self.verdict
        return d


# ----------------------------------------------------------------------------- the spec


def check_arguments(seeds: int, sections: Sequence[str] | None) -> tuple[str, ...]:
    if not isinstance(seeds, int) or isinstance(seeds, bool) or not 1 <= seeds <= MAX_SEEDS:
        raise ValidationError(f"seeds: must be an integer in 1..{MAX_SEEDS} (got {seeds!r}); "
                              f"{MAX_SEEDS} seeds are already millions of driver steps")
    chosen = tuple(sections) if sections else SECTIONS
    for s in chosen:
        if s not in SECTIONS:
            raise ValidationError(f"only: unknown section {s!r}; choose from {', '.join(SECTIONS)}")
    return chosen


def validation_spec(seeds: int = DEFAULT_SEEDS, sections: Sequence[str] | None = None, *,
                    overrides: dict[str, Any] | None = None) -> LoadedSpec:
    """The experiment specification of the chosen ``sections`` (default all) with ``seeds``
    repetitions per condition (module doc). Block names, grids and variants are those of the
    shipped ``paper`` spec, so the runs (seeds and run keys) are the paper's."""
    chosen = check_arguments(seeds, sections)
    data: dict[str, Any] = {"name": "validate", "preset": "published",
                            "description": f"aidm validate: {', '.join(chosen)} at {seeds} seeds",
                            "blocks": validation_blocks(seeds, chosen)}
    if overrides:
        data["overrides"] = dict(overrides)
    return parse_spec(data, source="aidm validate", default_name="validate")


def validation_blocks(seeds: int, sections: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """The sweep blocks of ``validation_spec`` (the ``paper`` spec's block names, grids and
    variants, so its run keys); ``aidm identify``'s validation stage runs the same blocks."""
    chosen = check_arguments(seeds, sections)
    need = set(chosen)
    if "statistics" in need:
        need |= {"front-to-rear", "lateral-incursion", "intersection"}
    blocks: list[dict[str, Any]] = []
    if "front-to-rear" in need:
        blocks.append({"name": "front-to-rear", "scenario": "front-to-rear", "repetitions": seeds, "variants": ["full"],
                       "grid": {"gap": list(GAPS), "speed": list(SPEEDS)}})
    elif "evidence" in need:
        for exp, (speed, gap) in sorted(EVIDENCE_CONDITIONS.items()):
            blocks.append({"name": "front-to-rear", "scenario": "front-to-rear", "repetitions": seeds, "variants": ["full"],
                           "kwargs": {"speed": speed, "gap": gap}, "label": f"evidence-{exp}"})
    if "lateral-incursion" in need:
        blocks.append({"name": "lateral-incursion", "scenario": "lateral-incursion", "repetitions": 2 * seeds,
                       "variants": ["full", "policies-x10"], "grid": {"variant": ["steep", "medium", "shallow"]}})
    if "intersection" in need:
        blocks.append({"name": "intersection", "scenario": "intersection", "repetitions": seeds, "variants": ["full"],
                       "grid": {"variant": ["rs", "rns"], "speed": [14.66, 15.50, 16.33]}})
    if "benign" in need:
        blocks.append({"name": "benign", "scenario": "benign", "repetitions": max(4, seeds // 4), "variants": ["full"]})
    for b in blocks:
        b.pop("label", None)
    return blocks


# ----------------------------------------------------------------------------- reading runs


@dataclass
class _Stored:
    run: Run
    row: dict[str, Any]
    store: Store
    key: str
    """The stored key (the run's own, or a stale run's with ``keep_stale``)."""

    def columns(self) -> dict[str, np.ndarray]:
        cols, _ = read_parquet(self.store.trace_path(self.key))
        return cols


def _stored(store: Store, runs: Iterable[Run], remeasure: bool = True, keep_stale: bool = False) -> list[_Stored]:
    """The finished runs of ``runs`` with their summary rows. With ``remeasure`` the
    measurements are recomputed from the stored trace with the current analysis code (a store
    keeps the row its run wrote; the measurement definitions may have changed since). With
    ``keep_stale`` a run that other model code computed stands for the run of the same id
    (``Store.resolve``)."""
    runs = list(runs)
    stored = store.resolve(runs, keep_stale=keep_stale)
    out = []
    for r in runs:
        if r.run_key in stored:
            key = stored[r.run_key]
            row = store.read_summary(key)
            if row.get("status") == "ok":
                item = _Stored(r, row, store, key)
                if remeasure and store.trace_path(key).exists():
                    cols, meta = read_parquet(store.trace_path(key))
                    item.row = {**row, **summarise(from_columns(cols, meta), r.scenario)}
                out.append(item)
    return out


def _med(values) -> float | None:
    v = [float(x) for x in values if x is not None and np.isfinite(x)]
    return float(np.median(v)) if v else None


def _fmt(x: float | None, nd: int = 2, unit: str = "") -> str:
    return "none" if x is None else f"{x:.{nd}f}{unit}"


def _targets() -> dict[tuple[float, float], dict[str, str]]:
    text = resources.files("aidm").joinpath("data", "targets", "front_to_rear_baseline.csv").read_text()
    rows = csv.DictReader(io.StringIO("".join(line for line in text.splitlines(True) if not line.startswith("#"))))
    return {(float(r["speed_mps"]), float(r["gap_s"])): r for r in rows}


def _target_range(text: str) -> tuple[float, float]:
    """'1.2', '1.4–1.6', '1.2 (6 seeds 0.0)', '0.0–1.6 (belief drifts)' -> (low, high) [s]."""
    head = text.split("(")[0].strip().replace("–", "-")
    parts = [float(p) for p in head.split("-") if p.strip()]
    return (parts[0], parts[-1])


# ----------------------------------------------------------------------------- evidence


def run_increments(cols: dict[str, np.ndarray], rate: float, onset: float, delay: float | None) -> dict[str, Any]:
    """Per-phase evidence increments of one of our runs (lambda-scaled): ``pre`` (steps before
    the onset), ``detection`` (the step at which the lead's braking is perceived),
    ``to_replan`` (that step to the first re-plan at or after the onset, both included: the
    re-plan step's increment is the extended plan's), ``after_replan`` (the 5 steps after it),
    and the re-plan time after onset. Times [s]."""
    t = np.round(cols["t"].astype(float), 6)
    inc = rate * cols["surprise"].astype(float)
    replanned = cols["replanned"].astype(bool)
    pre = inc[t < onset - 1e-9]
    k_rp = next((k for k in range(t.size) if replanned[k] and t[k] >= onset - 1e-9), None)
    k_det = None if delay is None else int(np.argmin(np.abs(t - (onset + delay))))
    out = {"pre": pre, "detection": None, "to_replan": np.array([]), "after_replan": np.array([]),
           "replan_after_onset": None if k_rp is None else round(float(t[k_rp] - onset), 6)}
    if k_det is not None:
        out["detection"] = float(inc[k_det])
        if k_rp is not None and k_rp >= k_det:
            out["to_replan"] = inc[k_det:k_rp + 1]
    if k_rp is not None:
        out["after_replan"] = inc[k_rp + 1:k_rp + 6]
    return out


def deposit_increments(exp: int, onset: float = 0.8) -> dict[str, Any]:
    """The same phases for the deposited run ``exp`` (its perception delay from the targets)."""
    r = source_data.deposit_rewards(exp)
    speed, gap = EVIDENCE_CONDITIONS[exp]
    delay = _target_range(_targets()[(speed, gap)]["perception_delay_s"])[0]
    t, inc = r.step_times(), r.increments()
    rp = [x for x in r.replan_times if x >= onset - 1e-9]
    k_rp = int(np.argmin(np.abs(t - rp[0]))) if rp else None
    k_det = int(np.argmin(np.abs(t - (onset + delay))))
    return {"pre": inc[t < onset - 1e-9], "detection": float(inc[k_det]),
            "to_replan": inc[k_det:k_rp + 1] if k_rp is not None else np.array([]),
            "after_replan": inc[k_rp + 1:k_rp + 6] if k_rp is not None else np.array([]),
            "replan_after_onset": None if not rp else round(float(rp[0] - onset), 6)}


def _evidence(stored: list[_Stored]) -> list[Verdict]:
    out = []
    for exp, (speed, gap) in sorted(EVIDENCE_CONDITIONS.items(), key=lambda kv: kv[0] != JUDGED_EVIDENCE_EXP):
        runs = [s for s in stored if s.row["scenario"] == "front-to-rear" and s.row["speed"] == speed and s.row["gap"] == gap]
        label = f"{speed:g} m/s / {gap:g} s"
        if not runs:
            out.append(Verdict("evidence", f"{label}: per-step evidence", "no runs", "deposit", "", None))
            continue
        dep = deposit_increments(exp)
        phases = {k: [] for k in ("pre", "detection", "to_replan", "after_replan")}
        replans = []
        for s in runs:
            rate = 10.0 ** s.run.params.accumulator.log10_rate
            cols = s.columns()
            k_onset = int(np.argmax(cols["other_a"].astype(float) < f2r.ONSET_ACCEL))  # the lead's onset (0.8 s)
            ph = run_increments(cols, rate, float(cols["t"][k_onset]), s.row.get("perception_delay"))
            for k in ("pre", "to_replan", "after_replan"):
                if len(ph[k]):
                    phases[k].append(float(np.median(ph[k])))
            if ph["detection"] is not None:
                phases["detection"].append(ph["detection"])
            replans.append(ph["replan_after_onset"])
        judged = exp == JUDGED_EVIDENCE_EXP
        names = {"pre": "median increment before the onset", "detection": "increment at detection",
                 "to_replan": "median increment from detection to the first re-plan",
                 "after_replan": "median increment over the 5 steps after the re-plan"}
        for k, name in names.items():
            ours = _med(phases[k])
            ref = dep[k] if k == "detection" else (float(np.median(dep[k])) if len(dep[k]) else None)
            ratio = None if ours is None or not ref else ours / ref
            passed = None
            tol = ""
            if judged and k == "to_replan":
                tol = f"±{INCREMENT_TOLERANCE:.0%}"
                passed = ratio is not None and abs(ratio - 1) <= INCREMENT_TOLERANCE
            out.append(Verdict("evidence", f"{label}: {name}", f"{_fmt(ours, 4)} (x{_fmt(ratio, 2)})", _fmt(ref, 4), tol, passed,
                               {"ours_per_run": phases[k], "deposit": None if ref is None else ref, "n_runs": len(runs)}))
        ours_rp = _med(replans)
        ref_rp = dep["replan_after_onset"]
        out.append(Verdict("evidence", f"{label}: median first re-plan after onset", _fmt(ours_rp, 1, " s"), _fmt(ref_rp, 1, " s"),
                           "equal" if judged else "", (ours_rp is not None and ref_rp is not None and abs(ours_rp - ref_rp) < 0.1)
                           if judged else None, {"ours_per_run": replans}))
    return out


# ----------------------------------------------------------------------------- front-to-rear grid


def outcome_shares(outcomes: Sequence[str]) -> dict[str, float]:
    n = len(outcomes)
    classes = OUTCOME_CLASSES + tuple(sorted(set(outcomes) - set(OUTCOME_CLASSES)))
    return {c: (sum(o == c for o in outcomes) / n if n else 0.0) for c in classes}


def total_variation(p: dict[str, float], q: dict[str, float]) -> float:
    keys = set(p) | set(q)
    return 0.5 * sum(abs(p.get(k, 0.0) - q.get(k, 0.0)) for k in keys)


def _front_to_rear(stored: list[_Stored]) -> list[Verdict]:
    targets = _targets()
    out, counts, n_cond, fewest = [], {"perception": 0, "replan": 0, "outcome": 0}, 0, None
    for gap in GAPS:
        for speed in SPEEDS:
            runs = [s.row for s in stored if s.row["scenario"] == "front-to-rear" and s.row["speed"] == speed and s.row["gap"] == gap]
            if not runs:
                continue
            n_cond += 1
            fewest = len(runs) if fewest is None else min(fewest, len(runs))
            tg = targets[(speed, gap)]
            exact = all(r.get("perception_delay") is not None and r.get("detection_prediction") is not None
                        and abs(r["perception_delay"] - r["detection_prediction"]) < 1e-6 for r in runs)
            counts["perception"] += exact
            rp = _med(r.get("first_replan_after_onset") for r in runs)
            lo, hi = _target_range(tg["replan_after_onset_s"])
            rp_ok = rp is not None and lo - 0.1 < rp < hi + 0.1
            counts["replan"] += rp_ok
            ours = outcome_shares([r.get("outcome") or "none" for r in runs])
            dep = {c: float(tg[c]) for c in OUTCOME_CLASSES}
            tvd = total_variation(ours, dep)
            counts["outcome"] += tvd <= TVD_BOUND
            bo = _med(r.get("brake_onset") for r in runs)
            shares = ", ".join(f"{c} {ours[c]:.2f}/{dep.get(c, 0):.2f}" for c in ours if ours[c] or dep.get(c, 0))
            out.append(Verdict(
                "front-to-rear", f"{speed:g} m/s, {gap:g} s (n={len(runs)})",
                f"delay=pred {'all' if exact else 'not all'}; re-plan {_fmt(rp, 1)}; TVD {tvd:.2f}; brake {_fmt(bo, 1)}",
                f"re-plan {tg['replan_after_onset_s']}; brake {tg['brake_onset_median_s']}",
                f"re-plan equal; TVD <= {TVD_BOUND}", None,
                {"perception_exact": exact, "replan_ok": rp_ok, "replan": rp, "tvd": tvd, "shares_ours_deposit": shares,
                 "brake_onset": bo, "n": len(runs)}))
    fits = [r for s in stored for r in [s.row] if r["scenario"] == "front-to-rear" and r.get("outcome") in f2r.FIT_OUTCOMES
            and r.get("brake_rt_fit") is not None and r.get("brake_onset") is not None]
    if fits:
        d = np.array([r["brake_rt_fit"] - r["brake_onset"] for r in fits])
        inside = float(np.mean((d >= RT_FIT_WINDOW[0] - 1e-9) & (d <= RT_FIT_WINDOW[1] + 1e-9)))
        out.insert(0, Verdict("front-to-rear", "brake_rt_fit - brake_onset in [-0.1, +0.45] s (brake-only and brake-and-steer runs)",
                              f"{inside:.1%} of {len(d)} (median {np.median(d):+.2f} s, range {d.min():+.2f}..{d.max():+.2f})",
                              "deposit: fitted RT 0-0.4 s after its brake onset", f">= {RT_FIT_SHARE:.0%}", inside >= RT_FIT_SHARE,
                              n=len(d), min_runs=MIN_RUNS["per-run"]))
    if n_cond:
        out.insert(0, Verdict("front-to-rear", "perception delay = threshold prediction in every run", f"{counts['perception']}/{n_cond}",
                              "28/28", "all", counts["perception"] >= COUNTS_NEEDED["perception"] * n_cond / 28,
                              n=fewest, min_runs=MIN_RUNS["per-run"]))
        out.insert(1, Verdict("front-to-rear", "median first re-plan after onset = deposit's", f"{counts['replan']}/{n_cond}",
                              "deposit (aidm/data/targets)", f">= {COUNTS_NEEDED['replan']}/28",
                              counts["replan"] >= math.ceil(COUNTS_NEEDED["replan"] * n_cond / 28),
                              n=fewest, min_runs=MIN_RUNS["median"]))
        out.insert(2, Verdict("front-to-rear", f"outcome-class TVD <= {TVD_BOUND}", f"{counts['outcome']}/{n_cond}",
                              "deposit shares", f">= {COUNTS_NEEDED['outcome']}/28",
                              counts["outcome"] >= math.ceil(COUNTS_NEEDED["outcome"] * n_cond / 28),
                              n=fewest, min_runs=MIN_RUNS["share"]))
    return out


# ----------------------------------------------------------------------------- lateral incursion


def _lateral_targets() -> dict[tuple[str, int], dict[str, str]]:
    text = resources.files("aidm").joinpath("data", "targets", "lateral_incursion_baseline.csv").read_text()
    rows = csv.DictReader(io.StringIO("".join(line for line in text.splitlines(True) if not line.startswith("#"))))
    return {(r["variant"], int(r["policies"])): r for r in rows}


def binomial_interval(n: int, p: float, level: float = 0.95) -> tuple[int, int]:
    """Central ``level`` interval of the counts of Binomial(n, p) (``scipy.stats.binom``)."""
    from scipy.stats import binom

    lo, hi = binom.interval(level, n, p)
    return int(lo), int(hi)


def _lateral(stored: list[_Stored]) -> list[Verdict]:
    targets = _lateral_targets()
    out = []
    for variant, policies in (("full", 100), ("policies-x10", 1000)):
        for inc in ("steep", "medium", "shallow"):
            rows = [s.row for s in stored if s.row["scenario"] == "lateral-incursion" and s.row["variant"] == variant
                    and s.row["scenario_variant"] == inc]
            if not rows:
                continue
            n = len(rows)
            k = sum(r.get("outcome") == "collision" for r in rows)
            p = float(targets[(inc, policies)]["collision"])
            lo, hi = binomial_interval(n, p)
            others = {o: sum(r.get("outcome") == o for r in rows) / n for o in ("passed_left", "passed_right")}
            out.append(Verdict("lateral-incursion", f"{variant}, {inc}: collision share (n={n})", f"{k / n:.2f} ({k}/{n})",
                               f"{p:.3f}", f"binomial 95 %: {lo}-{hi} of {n}", lo <= k <= hi,
                               {"passed_left": others["passed_left"], "passed_right": others["passed_right"],
                                "brake_rt_median": _med(r.get("brake_rt") for r in rows),
                                "steer_rt_median": _med(r.get("steer_rt") for r in rows)}, n=n, min_runs=MIN_RUNS["share"]))
    return out


# ----------------------------------------------------------------------------- intersection


def _intersection(stored: list[_Stored]) -> list[Verdict]:
    from scipy.stats import fisher_exact

    rows = [s.row for s in stored if s.row["scenario"] == "intersection" and s.row["variant"] == "full"]
    if not rows:
        return []
    outcomes = human.intersection_outcomes()
    pct = human.rt_percentiles("intersection")
    out = []
    med = {}
    sizes = {v: sum(r["scenario_variant"] == v for r in rows) for v in ("rs", "rns")}
    for v in ("rs", "rns"):
        rs = [r for r in rows if r["scenario_variant"] == v]
        if not rs:  # a run set with one of the two variants only (the report's)
            continue
        h = outcomes[v]
        k, n = sum(r.get("outcome") == "collision" for r in rs), len(rs)
        hk, hn = int(h.counts["collision"]), int(h.n)
        p = float(fisher_exact([[k, n - k], [hk, hn - hk]])[1])
        out.append(Verdict("intersection", f"{v.upper()}: collision share (n={n})", f"{k / n:.2f} ({k}/{n})",
                           f"humans {hk / hn:.2f} ({hk}/{hn})", "Fisher exact p >= 0.05", p >= 0.05, {"p_value": p}, n=n, min_runs=MIN_RUNS["share"]))
        for resp in ("brake", "steer"):
            m = _med(r.get(f"{resp}_rt") for r in rs)
            med[(v, resp)] = m
            hm = pct[(v, resp)].median
            out.append(Verdict("intersection", f"{v.upper()}: median {resp} RT", _fmt(m, 2, " s"), f"humans {hm:.2f} s",
                               f"±{RT_MEDIAN_TOLERANCE} s", m is not None and abs(m - hm) <= RT_MEDIAN_TOLERANCE + 1e-9,
                               n=n, min_runs=MIN_RUNS["median"]))
    for resp in ("brake", "steer"):
        if not all(sizes.values()):
            break
        a, b = med[("rns", resp)], med[("rs", resp)]
        out.append(Verdict("intersection", f"RNS {resp} RT below RS", f"{_fmt(a)} vs {_fmt(b)} s", "humans: RNS faster", "",
                           a is not None and b is not None and a < b, n=min(sizes.values()), min_runs=MIN_RUNS["median"]))
    return out


# ----------------------------------------------------------------------------- benign


def _benign(stored: list[_Stored]) -> list[Verdict]:
    from aidm.world.vehicle import VehicleParams

    runs = [s for s in stored if s.row["scenario"] == "benign" and s.row["variant"] == "full"]
    if not runs:
        return []
    band = (runs[0].run.scenario.road.lane_width - VehicleParams().width) / 2
    y_lane = runs[0].run.scenario.ego.y
    dv, dy, replans = [], [], []
    for s in runs:
        cols = s.columns()
        v = cols["ego_v"].astype(float)
        dv.append(float(np.max(np.abs(v - v[0]))))
        dy.append(float(np.max(np.abs(cols["ego_y"].astype(float) - y_lane))))
        replans.append(int(np.sum(cols["replanned"].astype(bool))))
    ok = max(dv) <= BENIGN_SPEED_TOLERANCE and max(dy) <= band
    return [Verdict("benign", f"speed within {BENIGN_SPEED_TOLERANCE:g} m/s and in lane, every run (n={len(runs)})",
                    f"max |dv| {max(dv):.2f} m/s, max |dy| {max(dy):.3f} m, re-plans {sum(replans)}",
                    "the paper's SI (no reaction to a passing car)", f"|dv| <= {BENIGN_SPEED_TOLERANCE:g}, |dy| <= {band:.3f} m", ok,
                    {"dv": dv, "dy": dy, "replans": replans})]


# ----------------------------------------------------------------------------- statistics


def _statistics(stored: list[_Stored], seed: int = 0) -> list[Verdict]:
    rows = [s.row for s in stored if s.row["variant"] == "full" and s.row["scenario"] in ("front-to-rear", "lateral-incursion", "intersection")]
    if not rows:
        return []
    return statistics_verdicts(scenario_kinds.all_metrics(rows, rng=seed))


def statistics_verdicts(metrics: dict[str, "MetricResult"]) -> list[Verdict]:
    """The ``statistics`` items of already computed full-model metrics (``all_metrics``): each
    of ``FIG6_BOUNDS`` against its bound, beside the paper's value."""
    out = []
    for key, bound in FIG6_BOUNDS.items():
        m = metrics.get(key)
        if m is None:
            continue
        ours = "n/a" if m.mean is None else f"{m.mean:.3f} ± {m.sd:.3f}"
        out.append(Verdict("statistics", f"{m.label} (full model, n={m.n})", ours, f"paper {FIG6_PAPER[key]}", f"<= {bound}",
                           None if m.mean is None else m.mean <= bound, {"reason": m.reason}, n=m.n,
                           min_runs=MIN_RUNS["statistic"]))
    return out


class _Row:
    """A summary row where the builders expect a stored run (they read ``.row`` only)."""

    def __init__(self, row: dict[str, Any]):
        self.row = row


def row_verdicts(rows: Iterable[dict[str, Any]], metrics: dict[str, "MetricResult"] | None = None) -> list[Verdict]:
    """The items that summary rows alone can judge (no traces: not ``evidence`` or ``benign``):
    ``front-to-rear`` (its aggregate items, not the per-condition information rows),
    ``lateral-incursion``, ``intersection`` and, given the full model's ``metrics``,
    ``statistics``. ``rows``: finished (status ok) summary rows of any variants; the items use
    those of ``full`` (and ``policies-x10`` for the lateral incursion), as ``aidm validate``
    does. Each verdict carries ``n`` and ``min_runs`` (``enough_runs``)."""
    wrapped = [_Row(r) for r in rows if (r.get("status") or "ok") == "ok" and r.get("variant") in ("full", "policies-x10")]
    full = [w for w in wrapped if w.row.get("variant") == "full"]
    out = [v for v in _front_to_rear(full) if v.passed is not None]
    out += _lateral(wrapped)
    out += _intersection(full)
    if metrics is not None:
        out += statistics_verdicts(metrics)
    return out


# ----------------------------------------------------------------------------- evaluate


def evaluate(results: str | Path, spec: LoadedSpec, sections: Sequence[str] | None = None,
             keep_stale: bool = False) -> list[Verdict]:
    """Verdicts of the chosen ``sections`` from the runs of ``spec`` stored in ``results``
    (with ``keep_stale``, runs of other model code stand for this code's: ``Store.resolve``)."""
    chosen = tuple(sections) if sections else SECTIONS
    store = Store(results)
    stored = _stored(store, expand(spec), keep_stale=keep_stale)
    out: list[Verdict] = []
    builders = {"evidence": _evidence, "front-to-rear": _front_to_rear, "lateral-incursion": _lateral,
                "intersection": _intersection, "benign": _benign, "statistics": _statistics}
    for s in chosen:
        out.extend(builders[s](stored))
    return out


def summary_counts(verdicts: Iterable[Verdict]) -> dict[str, int]:
    vs = list(verdicts)
    return {"met": sum(v.passed is True for v in vs), "missed": sum(v.passed is False for v in vs),
            "info": sum(v.passed is None for v in vs)}
