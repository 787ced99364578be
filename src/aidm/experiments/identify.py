"""``aidm identify``: score candidate readings of the open model choices with the loss that
``docs/identification.md`` pre-registered (issue 28).

An identification spec (TOML)::

    name = "stage1"
    stage = "s1"          # "s1": the two deposited per-step runs; "train": s1 + the 14 odd-numbered
                          # front-to-rear conditions (20 and 10 m/s); "validation": L_val (the 14
                          # even-numbered conditions, the lateral incursion, the intersection, the
                          # benign control and the Fig. 6 statistics; never used to choose)
    seeds = 8             # repetitions 0 .. seeds-1 per condition, the same for every candidate
    bootstrap = 200       # paired bootstrap replicates over the repetition index

    [[candidates]]        # the first candidate named "base" is the paired reference
    name = "base"

    [[candidates]]
    name = "C2"
    reading = "severity max(dv / 10, 0.2)"
    overrides = { "preferences.severity_form" = "handbook" }

How it works:

- every candidate is an ordinary experiment spec (the ``paper`` spec's front-to-rear block name,
  variant ``full``, preset ``published``, the candidate's overrides on top), run by ``run_sweep``
  into one results folder: runs already stored are reused (resumable), and a run's seed depends
  only on (scenario, condition, variant, repetition), so every candidate runs on the **same
  seeds** (common random numbers);
- per run: the stage-1 quantities of ``validate.run_increments`` (median lambda-scaled surprise
  before the onset, from detection to the first re-plan, over the 5 steps after it; the first
  re-plan after onset) and, for grid conditions, the first re-plan after onset and the outcome
  class; for the validation stage also the lateral-incursion and intersection outcomes and brake
  RTs, the benign control's departure from its speed and lane bands, and the summary rows that
  the Fig. 6 statistics pool (``aidm.scenario_kinds.all_metrics``);
- the loss terms of the pre-registration (``s1_terms``, ``grid_terms``, ``validation_terms``),
  each candidate's loss
  on the original runs, its bootstrap SD, and the bootstrap SD of the paired difference to
  ``base`` (one index draw per replicate, applied to every condition and every candidate);
- outputs in the results folder: ``identification.json`` (everything, per-term values and
  per-run figures included) and ``identification.csv`` (one row per candidate), written
  atomically.

Units: increments are lambda x surprise (dimensionless, the deposit's ``Pragmatic`` column);
times in s after the lead's onset; loss terms dimensionless (module ``TERM_SCALES``).
"""

from __future__ import annotations

import csv
import io
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from aidm.analysis import front_to_rear as f2r
from aidm.experiments import validate as V
from aidm.experiments.expand import expand
from aidm.experiments.loading import parse_spec
from aidm.experiments.spec import LoadedSpec, SpecError
from aidm.experiments.store import Store
from aidm.io import json_safe

STAGES = ("s1", "train", "validation")
REPLAN_STEP = 0.2
"""s: one step; a re-plan term of 1 is one step off."""
MISSING_LOG_RATIO = math.log(10.0)
"""Cost of a missing increment phase (e.g. no re-plan after the onset)."""
MISSING_REPLAN_STEPS = 5.0
"""Cost of a missing re-plan (5 steps, 1 s)."""
TVD_SCALE = V.TVD_BOUND
PHASES = ("pre", "to_replan", "after_replan")
TRAIN_SPEEDS = (20.0, 10.0)
"""The odd-numbered conditions of aidm/data/targets (exp 1, 3, ..., 27) are 20 and 10 m/s."""
VALIDATION_SPEEDS = (25.0, 15.0)
SHARE_SCALE = 0.10
"""A share (collision share, benign departures) 0.10 off costs 1 (docs/identification.md, L_val)."""
RT_SCALE = 0.2
"""s: an intersection median brake RT 0.2 s off costs 1 (the paper's 'not more than 0.2 s')."""
MISSING_TERM = 5.0
"""Cost of a validation term that cannot be computed (no brake RT at all, a Fig. 6 statistic
not computable): the same 5 as a missing re-plan (appended to Part 1's corrections)."""
VALIDATION_SECTIONS = ("front-to-rear", "lateral-incursion", "intersection", "benign")
"""The sweeps of the validation stage: ``aidm validate``'s blocks (all 28 front-to-rear
conditions, because the Fig. 6 statistics I_Delta and I_a pool them), so its run keys."""
LATERAL_CASES = (("full", 100), ("policies-x10", 1000))
INCURSIONS = ("steep", "medium", "shallow")
INTERSECTION_VARIANTS = ("rs", "rns")
METRIC_SAMPLES_BOOTSTRAP = 200
"""Posterior samples / bootstrap resamples of each Fig. 6 statistic inside one replicate of the
loss's bootstrap (the point estimate on the original runs uses the statistic's own default,
``aidm.analysis.statistics.N_SAMPLES``): 200 keeps 200 replicates x candidates affordable and
only adds its own small Monte Carlo noise to the reported SD."""
MAX_SEEDS = 256
MAX_BOOTSTRAP = 10000


class IdentifyError(ValueError):
    """Bad identification spec (one-line message naming the field)."""


class Candidate(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field(min_length=1, max_length=40, pattern=r"^[A-Za-z0-9_.+-]+$")
    reading: str = ""
    overrides: dict[str, Any] = Field(default_factory=dict)


class IdentifySpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field(default="identify", min_length=1, pattern=r"^[A-Za-z0-9_.+-]+$")
    description: str = ""
    stage: str = "s1"
    seeds: int = Field(default=8, ge=1, le=MAX_SEEDS)
    bootstrap: int = Field(default=200, ge=0, le=MAX_BOOTSTRAP)
    bootstrap_seed: int = Field(default=0, ge=0)
    candidates: list[Candidate] = Field(min_length=1)

    @field_validator("stage")
    @classmethod
    def _stage(cls, v: str) -> str:
        if v not in STAGES:
            raise ValueError(f"unknown stage {v!r}; choose from {', '.join(STAGES)}")
        return v

    @field_validator("candidates")
    @classmethod
    def _unique(cls, v: list[Candidate]) -> list[Candidate]:
        names = [c.name for c in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"candidate names must be unique: {', '.join(dup)}")
        return v


def parse_identify(data: dict[str, Any], where: str = "identify") -> IdentifySpec:
    """Validate a spec dict; every candidate's overrides are resolved once, so a wrong key or
    value is reported before anything runs."""
    try:
        spec = IdentifySpec.model_validate(data)
    except ValidationError as err:
        e = err.errors()[0]
        loc = ".".join(str(x) for x in e["loc"]) or "spec"
        msg = e["msg"].removeprefix("Value error, ")
        raise IdentifyError(f"{where}: {loc}: {msg}") from None
    from aidm.agent.presets import ConfigError, resolve
    from aidm.experiments.spec import nest

    for c in spec.candidates:
        try:
            candidate_spec(spec, c)
            resolve("published", "full", nest(dict(c.overrides)))
        except (SpecError, ConfigError) as e:
            raise IdentifyError(f"{where}: candidates.{c.name}.overrides: {e}") from None
    return spec


def load_identify(path: str | Path) -> IdentifySpec:
    """Read a spec file, or a shipped spec by name (``aidm/experiments/identifications``)."""
    p = Path(path)
    if not p.exists() and not p.suffix:
        from importlib import resources

        shipped = resources.files("aidm").joinpath("experiments", "identifications", f"{path}.toml")
        if shipped.is_file():
            return parse_identify(tomllib.loads(shipped.read_text()), where=str(path))
    if not p.is_file():
        raise IdentifyError(f"spec: no such file or shipped identification spec: {path}")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as e:
        raise IdentifyError(f"spec: {p}: not valid TOML ({e})") from None
    return parse_identify(data, where=str(p))


def blocks_of(stage: str, seeds: int) -> list[dict[str, Any]]:
    """The sweep blocks of a stage: the two per-step conditions, and for ``train`` the 14
    odd-numbered grid conditions (the ``paper`` spec's front-to-rear block, so its run keys); for
    ``validation`` the blocks of ``aidm validate`` (``VALIDATION_SECTIONS``: the 28 conditions,
    the lateral incursion at 2 x seeds, the intersection, the benign control at max(4, seeds // 4))."""
    if stage == "validation":
        return V.validation_blocks(seeds, VALIDATION_SECTIONS)
    blocks = []
    for _exp, (speed, gap) in sorted(V.EVIDENCE_CONDITIONS.items()):
        blocks.append({"name": "front-to-rear", "scenario": "front-to-rear", "repetitions": seeds, "variants": ["full"],
                       "kwargs": {"speed": speed, "gap": gap}})
    if stage == "train":
        blocks.append({"name": "front-to-rear", "scenario": "front-to-rear", "repetitions": seeds, "variants": ["full"],
                       "grid": {"gap": list(V.GAPS), "speed": list(TRAIN_SPEEDS)}})
    return blocks


def candidate_spec(spec: IdentifySpec, cand: Candidate) -> LoadedSpec:
    data: dict[str, Any] = {"name": f"identify-{cand.name}", "preset": "published",
                            "description": f"aidm identify {spec.name}: candidate {cand.name}",
                            "blocks": blocks_of(spec.stage, spec.seeds)}
    if cand.overrides:
        data["overrides"] = dict(cand.overrides)
    return parse_spec(data, source=f"candidate {cand.name}", default_name="identify")


# ----------------------------------------------------------------------------- per-run figures


@dataclass
class RunFigures:
    """What the loss reads from one stored run. ``speed``/``gap`` are None where the scenario
    has no such condition (benign, lateral incursion)."""

    speed: float | None
    gap: float | None
    repetition: int
    increments: dict[str, float | None] = field(default_factory=dict)  # phase -> median (lambda-scaled)
    replan_after_onset: float | None = None  # s
    outcome: str | None = None
    replan_times: list[float] = field(default_factory=list)  # every re-plan, s (diagnostic)
    scenario: str = "front-to-rear"
    variant: str = "full"  # the model variant (full, policies-x10)
    scenario_variant: str | None = None  # steep / medium / shallow, rs / rns
    brake_rt: float | None = None  # s
    left_band: bool | None = None  # benign: speed off by > 1 m/s or centre out of the lane's normal band
    row: dict[str, Any] = field(default_factory=dict, repr=False)  # the summary row (Fig. 6 statistics)


def _num(x) -> float | None:
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else float(x)


def run_figures(item: "V._Stored") -> RunFigures:
    row = item.row
    fig = RunFigures(_num(row.get("speed")), _num(row.get("gap")), int(item.run.repetition),
                     replan_after_onset=row.get("first_replan_after_onset"), outcome=row.get("outcome") or "none",
                     scenario=row["scenario"], variant=row.get("variant") or "full",
                     scenario_variant=row.get("scenario_variant"), brake_rt=_num(row.get("brake_rt")), row=dict(row))
    if fig.scenario == "benign":
        from aidm.world.vehicle import VehicleParams

        cols = item.columns()
        band = (item.run.scenario.road.lane_width - VehicleParams().width) / 2
        v = cols["ego_v"].astype(float)
        dy = np.abs(cols["ego_y"].astype(float) - item.run.scenario.ego.y)
        fig.left_band = bool(np.max(np.abs(v - v[0])) > V.BENIGN_SPEED_TOLERANCE or np.max(dy) > band)
    if fig.scenario == "front-to-rear" and (fig.speed, fig.gap) in V.EVIDENCE_CONDITIONS.values():
        cols = item.columns()
        rate = 10.0 ** item.run.params.accumulator.log10_rate
        k_onset = int(np.argmax(cols["other_a"].astype(float) < f2r.ONSET_ACCEL))
        ph = V.run_increments(cols, rate, float(cols["t"][k_onset]), row.get("perception_delay"))
        fig.increments = {k: (float(np.median(ph[k])) if len(ph[k]) else None) for k in PHASES}
        fig.replan_after_onset = ph["replan_after_onset"]
        t = np.round(cols["t"].astype(float), 6)
        fig.replan_times = [float(x) for x in t[cols["replanned"].astype(bool)]]
    return fig


# ----------------------------------------------------------------------------- loss terms


def _median(values) -> float | None:
    v = [float(x) for x in values if x is not None and np.isfinite(x)]
    return float(np.median(v)) if v else None


def _by_condition(figs: Sequence[RunFigures]) -> dict[tuple, dict[int, RunFigures]]:
    """Runs by condition: front-to-rear (speed, gap); other scenarios (scenario, model variant,
    scenario variant, speed); each {repetition: figures}."""
    out: dict[tuple, dict[int, RunFigures]] = {}
    for f in figs:
        key = ((f.speed, f.gap) if f.scenario == "front-to-rear"
               else (f.scenario, f.variant, f.scenario_variant, f.speed))
        out.setdefault(key, {})[f.repetition] = f
    return out


def _runs_of(by_cond, scenario: str, variant: str, scenario_variant: str | None, idx: Sequence[int]) -> list[RunFigures]:
    """The runs of one scenario / model variant / scenario variant (every speed pooled) at the
    repetitions ``idx`` (a repetition drawn twice counts twice)."""
    out: list[RunFigures] = []
    for key, runs in sorted(by_cond.items(), key=lambda kv: str(kv[0])):
        if len(key) == 4 and key[0] == scenario and key[1] == variant and (scenario_variant is None or key[2] == scenario_variant):
            out += _pick(runs, idx)
    return out


def _pick(runs: dict[int, RunFigures], idx: Sequence[int]) -> list[RunFigures]:
    return [runs[i] for i in idx if i in runs]


def s1_terms(by_cond, idx: Sequence[int], deposit: dict[int, dict[str, Any]]) -> dict[str, float]:
    """The 8 stage-1 terms (module doc of docs/identification.md) on the repetitions ``idx``."""
    terms: dict[str, float] = {}
    for exp, cond in sorted(V.EVIDENCE_CONDITIONS.items()):
        runs = _pick(by_cond.get(cond, {}), idx)
        dep = deposit[exp]
        for q in PHASES:
            ours = _median(r.increments.get(q) for r in runs)
            ref = float(np.median(dep[q])) if len(dep[q]) else None
            terms[f"e{exp}.{q}"] = (abs(math.log(ours / ref)) if ours and ref and ours > 0 and ref > 0 else MISSING_LOG_RATIO)
        ours_rp = _median(r.replan_after_onset for r in runs)
        ref_rp = dep["replan_after_onset"]
        terms[f"e{exp}.replan"] = (abs(ours_rp - ref_rp) / REPLAN_STEP if ours_rp is not None and ref_rp is not None
                                   else MISSING_REPLAN_STEPS)
    return terms


def grid_terms(by_cond, idx: Sequence[int], speeds: Sequence[float]) -> dict[str, float]:
    """``g_rp`` and ``g_out`` of the front-to-rear conditions at ``speeds`` (all gaps)."""
    targets = V._targets()
    terms: dict[str, float] = {}
    for speed in speeds:
        for gap in V.GAPS:
            runs = _pick(by_cond.get((speed, gap), {}), idx)
            tg = targets[(speed, gap)]
            name = f"exp{tg['exp']}"
            rp = _median(r.replan_after_onset for r in runs)
            lo, hi = V._target_range(tg["replan_after_onset_s"])
            terms[f"{name}.replan"] = (max(lo - rp, rp - hi, 0.0) / REPLAN_STEP if rp is not None else MISSING_REPLAN_STEPS)
            dep = {c: float(tg[c]) for c in V.OUTCOME_CLASSES}
            terms[f"{name}.outcome"] = (V.total_variation(V.outcome_shares([r.outcome or "none" for r in runs]), dep) / TVD_SCALE
                                        if runs else 1.0 / TVD_SCALE)
    return terms


@dataclass(frozen=True)
class ValidationIndex:
    """The repetitions one bootstrap replicate (or the original runs) uses, per block size: ``n``
    (front-to-rear, intersection), ``lateral`` (2 n) and ``benign`` (max(4, n // 4))."""

    n: tuple[int, ...]
    lateral: tuple[int, ...]
    benign: tuple[int, ...]

    @classmethod
    def full(cls, seeds: int) -> "ValidationIndex":
        return cls(tuple(range(seeds)), tuple(range(2 * seeds)), tuple(range(max(4, seeds // 4))))

    @classmethod
    def draw(cls, rng: np.random.Generator, seeds: int) -> "ValidationIndex":
        nb = max(4, seeds // 4)
        return cls(tuple(int(i) for i in rng.integers(0, seeds, seeds)),
                   tuple(int(i) for i in rng.integers(0, 2 * seeds, 2 * seeds)),
                   tuple(int(i) for i in rng.integers(0, nb, nb)))


def validation_figures(by_cond, idx: ValidationIndex, *, metric_rng: int = 0,
                       metric_samples: int | None = None) -> dict[str, Any]:
    """The validation targets' figures on the repetitions ``idx``: lateral-incursion collision
    shares, intersection collision shares and median brake RTs (speeds pooled, as ``aidm
    validate``), the benign departure share, and the Fig. 6 statistics of the full model
    (``scenario_kinds.all_metrics`` over its front-to-rear, lateral-incursion and intersection
    rows, ``metric_samples`` posterior samples / resamples; None: the statistics' default)."""
    from aidm import scenario_kinds
    from aidm.analysis.statistics import N_SAMPLES

    out: dict[str, Any] = {}
    for variant, _policies in LATERAL_CASES:
        for inc in INCURSIONS:
            runs = _runs_of(by_cond, "lateral-incursion", variant, inc, idx.lateral)
            out[f"lateral.{variant}.{inc}"] = (sum(r.outcome == "collision" for r in runs) / len(runs)) if runs else None
    for v in INTERSECTION_VARIANTS:
        runs = _runs_of(by_cond, "intersection", "full", v, idx.n)
        out[f"intersection.{v}.collision"] = (sum(r.outcome == "collision" for r in runs) / len(runs)) if runs else None
        out[f"intersection.{v}.brake_rt"] = _median(r.brake_rt for r in runs)
    runs = _runs_of(by_cond, "benign", "full", None, idx.benign)
    out["benign.left_band"] = (sum(bool(r.left_band) for r in runs) / len(runs)) if runs else None
    rows = [r.row for key, reps in by_cond.items() if len(key) == 2 for r in _pick(reps, idx.n)]
    rows += [r.row for r in _runs_of(by_cond, "lateral-incursion", "full", None, idx.lateral)]
    rows += [r.row for r in _runs_of(by_cond, "intersection", "full", None, idx.n)]
    metrics = scenario_kinds.all_metrics(rows, rng=metric_rng, n_samples=metric_samples or N_SAMPLES) if rows else {}
    for key in V.FIG6_BOUNDS:
        m = metrics.get(key)
        out[f"fig6.{key}"] = None if m is None or m.mean is None else float(m.mean)
    return out


def validation_terms(by_cond, idx: ValidationIndex, **metric_kw) -> dict[str, float]:
    """The 44 terms of L_val (docs/identification.md, Part 1) on the repetitions ``idx``: the
    14 even-numbered front-to-rear conditions (``g_rp``, ``g_out``), the 6 lateral-incursion
    collision shares against the deposit's (/ 0.10), RS and RNS collision shares against the
    humans' (/ 0.10) and median brake RTs (/ 0.2 s), the benign departure share (/ 0.10), and the
    5 Fig. 6 statistics against the paper's full-model values (/ ``validate.FIG6_BOUNDS``). A term
    that cannot be computed costs ``MISSING_TERM``."""
    from aidm.analysis import human

    terms = grid_terms(by_cond, idx.n, VALIDATION_SPEEDS)
    figs = validation_figures(by_cond, idx, **metric_kw)
    lat = V._lateral_targets()
    for variant, policies in LATERAL_CASES:
        for inc in INCURSIONS:
            ours = figs[f"lateral.{variant}.{inc}"]
            ref = float(lat[(inc, policies)]["collision"])
            terms[f"lateral.{variant}.{inc}"] = MISSING_TERM if ours is None else abs(ours - ref) / SHARE_SCALE
    outcomes = human.intersection_outcomes()
    pct = human.rt_percentiles("intersection")
    for v in INTERSECTION_VARIANTS:
        h = outcomes[v]
        ref = int(h.counts["collision"]) / int(h.n)
        ours = figs[f"intersection.{v}.collision"]
        terms[f"intersection.{v}.collision"] = MISSING_TERM if ours is None else abs(ours - ref) / SHARE_SCALE
        rt = figs[f"intersection.{v}.brake_rt"]
        terms[f"intersection.{v}.brake_rt"] = MISSING_TERM if rt is None else abs(rt - pct[(v, "brake")].median) / RT_SCALE
    b = figs["benign.left_band"]
    terms["benign.left_band"] = MISSING_TERM if b is None else b / SHARE_SCALE
    for key, bound in V.FIG6_BOUNDS.items():
        ours = figs[f"fig6.{key}"]
        terms[f"fig6.{key}"] = MISSING_TERM if ours is None else abs(ours - V.FIG6_PAPER[key]) / bound
    return terms


def losses(by_cond, idx, stage: str, deposit, **metric_kw) -> dict[str, float]:
    """S1 and (stage ``train``) L_train on the repetitions ``idx`` (a sequence of indices), or
    (stage ``validation``) L_val on ``idx`` (a ``ValidationIndex``)."""
    if stage == "validation":
        return {"L_val": float(np.mean(list(validation_terms(by_cond, idx, **metric_kw).values())))}
    s1 = s1_terms(by_cond, idx, deposit)
    out = {"S1": float(np.mean(list(s1.values())))}
    if stage == "train":
        g = grid_terms(by_cond, idx, TRAIN_SPEEDS)
        out["L_train"] = float(np.mean(list(s1.values()) + list(g.values())))
    return out


def deposit_phases() -> dict[int, dict[str, Any]]:
    return {exp: V.deposit_increments(exp) for exp in V.EVIDENCE_CONDITIONS}


# ----------------------------------------------------------------------------- the identification


@dataclass
class CandidateResult:
    name: str
    reading: str
    overrides: dict[str, Any]
    n: dict[str, int]  # condition label -> stored runs
    loss: dict[str, float]
    sd: dict[str, float]
    diff_sd: dict[str, float]  # SD of the paired difference to base
    diff: dict[str, float]  # loss - base loss on the original runs
    terms: dict[str, float]
    figures: dict[str, Any]


def identify(spec: IdentifySpec, results: str | Path, *, jobs: int | None = None, executor: str = "local",
             scheduler: str | None = None, progress: bool = True, only: Sequence[str] | None = None,
             run: bool = True, on_candidate: Callable[[str], None] | None = None,
             reference: str = "base") -> list[CandidateResult]:
    """Run (unless ``run`` is False) and score the candidates (``only``: a subset by name;
    the ``reference`` candidate, ``base`` by default, is always scored when present: the
    differences and their paired SDs are taken against it, e.g. the greedy selection's
    current set)."""
    from aidm.experiments.sweep import run_sweep

    names = [c.name for c in spec.candidates]
    if only:
        unknown = [o for o in only if o not in names]
        if unknown:
            raise IdentifyError(f"only: unknown candidate(s) {', '.join(unknown)}; the spec has {', '.join(names)}")
    if reference not in names and reference != "base":
        raise IdentifyError(f"reference: unknown candidate {reference!r}; the spec has {', '.join(names)}")
    chosen = [c for c in spec.candidates if not only or c.name in only or c.name == reference]
    loaded = {c.name: candidate_spec(spec, c) for c in chosen}
    if run:
        for c in chosen:
            if on_candidate:
                on_candidate(c.name)
            run_sweep(loaded[c.name], results, jobs=jobs, executor=executor, scheduler=scheduler, progress=progress)
    store = Store(results)
    deposit = deposit_phases()
    figs = {c.name: _by_condition([run_figures(s) for s in V._stored(store, expand(loaded[c.name]))]) for c in chosen}
    rng = np.random.default_rng(spec.bootstrap_seed)
    if spec.stage == "validation":
        # the same index draws for every candidate (common random numbers), one per block size
        full: Any = ValidationIndex.full(spec.seeds)
        draws: list[Any] = [ValidationIndex.draw(rng, spec.seeds) for _ in range(spec.bootstrap)]
        boot_kw = {"metric_samples": METRIC_SAMPLES_BOOTSTRAP}
    else:
        full = list(range(spec.seeds))
        draws = [rng.integers(0, spec.seeds, spec.seeds) for _ in range(spec.bootstrap)]
        boot_kw = {}
    boot = {c.name: [losses(figs[c.name], d, spec.stage, deposit, **boot_kw) for d in draws] for c in chosen}
    out = []
    base = reference if reference in figs else None
    base_loss = losses(figs[base], full, spec.stage, deposit) if base is not None else None
    for c in chosen:
        by = figs[c.name]
        loss = losses(by, full, spec.stage, deposit) if c.name != base else dict(base_loss)
        if spec.stage == "validation":
            terms = validation_terms(by, full)
        else:
            terms = s1_terms(by, full, deposit)
        if spec.stage == "train":
            terms.update(grid_terms(by, full, TRAIN_SPEEDS))
        sd = {k: (float(np.std([b[k] for b in boot[c.name]], ddof=1)) if len(draws) > 1 else float("nan")) for k in loss}
        diff, diff_sd = {}, {}
        if base_loss is not None:
            diff = {k: loss[k] - base_loss[k] for k in loss}
            diff_sd = {k: (float(np.std([b[k] - bb[k] for b, bb in zip(boot[c.name], boot[base])], ddof=1))
                           if len(draws) > 1 else float("nan")) for k in loss}
        figures: dict[str, Any] = {}
        if spec.stage == "validation":
            figures["validation"] = validation_figures(by, full)
            figures["counts"] = _grid_counts(terms)
        elif spec.stage == "train":
            figures["counts"] = _grid_counts(terms)
        for exp, cond in sorted(V.EVIDENCE_CONDITIONS.items()):
            runs = list(by.get(cond, {}).values())
            figures[f"e{exp}"] = {
                **{q: _median(r.increments.get(q) for r in runs) for q in PHASES},
                "replan_after_onset": _median(r.replan_after_onset for r in runs),
                "replans_median_count": _median(len(r.replan_times) for r in runs),
                "replan_times_rep0": by.get(cond, {}).get(0).replan_times if 0 in by.get(cond, {}) else None,
                "outcomes": V.outcome_shares([r.outcome or "none" for r in runs]) if runs else {},
            }
        n = {_label(k): len(r) for k, r in sorted(by.items(), key=lambda kv: str(kv[0]))}
        out.append(CandidateResult(c.name, c.reading, dict(c.overrides), n, loss, sd, diff_sd, diff, terms, figures))
    return out


def _label(key: tuple) -> str:
    if len(key) == 2:
        return f"{key[0]:g}/{key[1]:g}"
    return "/".join(str(x) if not isinstance(x, float) else f"{x:g}" for x in key if x is not None)


def _grid_counts(terms: dict[str, float]) -> dict[str, int]:
    """Among the front-to-rear terms present: conditions whose median first re-plan is inside the
    deposit's value or range (term 0) and whose outcome TVD is <= 0.25 (term <= 1)."""
    rp = [v for k, v in terms.items() if k.startswith("exp") and k.endswith(".replan")]
    out = [v for k, v in terms.items() if k.startswith("exp") and k.endswith(".outcome")]
    return {"conditions": len(rp), "replan_equal": sum(v == 0 for v in rp),
            "tvd_within": sum(v <= 1.0 + 1e-12 for v in out)}


def deposit_figures() -> dict[str, Any]:
    dep = deposit_phases()
    from aidm.analysis import source_data

    return {f"e{exp}": {**{q: (float(np.median(dep[exp][q])) if len(dep[exp][q]) else None) for q in PHASES},
                        "replan_after_onset": dep[exp]["replan_after_onset"],
                        "replan_times": [float(x) for x in source_data.deposit_rewards(exp).replan_times]}
            for exp in V.EVIDENCE_CONDITIONS}


def table_rows(spec: IdentifySpec, res: Sequence[CandidateResult]) -> list[dict[str, Any]]:
    rows = []
    for r in res:
        row: dict[str, Any] = {"candidate": r.name, "reading": r.reading,
                               "overrides": "; ".join(f"{k}={v}" for k, v in r.overrides.items()),
                               "n_min": min(r.n.values()) if r.n else 0}
        for k in r.loss:
            row[k] = r.loss[k]
            row[f"{k}_sd"] = r.sd[k]
            row[f"{k}_minus_base"] = r.diff.get(k)
            row[f"{k}_paired_sd"] = r.diff_sd.get(k)
        for k, v in r.figures.get("counts", {}).items():
            row[f"grid.{k}"] = v
        for k, v in r.figures.get("validation", {}).items():
            row[k] = v
        for k in sorted(r.terms):
            row[f"term.{k}"] = r.terms[k]
        for e, f in r.figures.items():
            if not e.startswith("e") or e == "counts":
                continue
            for q in (*PHASES, "replan_after_onset", "replans_median_count"):
                row[f"{e}.{q}"] = f[q]
            row[f"{e}.replans_rep0"] = " ".join(f"{t:g}" for t in (f["replan_times_rep0"] or []))
        rows.append(row)
    return rows


def write_outputs(spec: IdentifySpec, res: Sequence[CandidateResult], results: str | Path) -> dict[str, Path]:
    from aidm.io import write_text_atomic

    results = Path(results)
    rows = table_rows(spec, res)
    buf = io.StringIO()
    keys = list(dict.fromkeys(k for r in rows for k in r))
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})
    paths = {"csv": results / "identification.csv", "json": results / "identification.json"}
    write_text_atomic(paths["csv"], buf.getvalue())
    doc = {"spec": spec.model_dump(), "deposit": deposit_figures(),
           "candidates": [json_safe(r.__dict__) for r in res]}
    write_text_atomic(paths["json"], json.dumps(json_safe(doc), indent=2, default=str))
    return paths


# ----------------------------------------------------------------------------- item 5: the lateral path


def lateral_paths(spec: IdentifySpec, results: str | Path, candidates: Sequence[str], speed: float = 25.0,
                  gap: float = 1.0) -> dict[str, list[dict[str, Any]]]:
    """Per candidate, the stored runs' (t, y, re-plan times) at one condition: {name: [{rep, t (T,), y (T,),
    replans}]} (positions in m, times in s)."""
    by_name = {c.name: c for c in spec.candidates}
    store = Store(results)
    out: dict[str, list[dict[str, Any]]] = {}
    for name in candidates:
        if name not in by_name:
            raise IdentifyError(f"figure: unknown candidate {name!r}")
        runs = [s for s in V._stored(store, expand(candidate_spec(spec, by_name[name])), remeasure=False)
                if float(s.row["speed"]) == speed and float(s.row["gap"]) == gap]
        rows = []
        for s in sorted(runs, key=lambda s: s.run.repetition):
            cols = s.columns()
            t = cols["t"].astype(float)
            rows.append({"rep": int(s.run.repetition), "t": t, "y": cols["ego_y"].astype(float),
                         "replans": [float(x) for x in t[cols["replanned"].astype(bool)]]})
        out[name] = rows
    return out


def lateral_path_figure(spec: IdentifySpec, results: str | Path, candidates: Sequence[str], path: str | Path,
                        speed: float = 25.0, gap: float = 1.0) -> Path:
    """PNG: our ego lateral position of every stored repetition of each candidate at (speed, gap)
    beside the deposit's (``Exp_4-case=14-y.csv`` for 25 m/s / 1.0 s), with the road edges and the
    lane line; re-plans marked. Returns the path written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aidm.analysis import source_data

    paths = lateral_paths(spec, results, candidates, speed, gap)
    exp = next(e for e, c in V.EVIDENCE_CONDITIONS.items() if c == (speed, gap))
    fig, axes = plt.subplots(1, len(candidates), figsize=(5.2 * len(candidates), 4.2), sharey=True, squeeze=False)
    stem = source_data.DEPOSIT_RUNS[exp][0]
    rows = source_data._read("Figure_3-Source_data", "States", f"{stem}-y.csv")
    dep_t = np.array([float(r["t"]) for r in rows])
    dep_y = np.array([float(r["ego_world"]) for r in rows])
    dep_rp = source_data.deposit_rewards(exp).replan_times
    for ax, name in zip(axes[0], candidates):
        for r in paths[name]:
            ax.plot(r["t"], r["y"], color="tab:blue", lw=0.9, alpha=0.6)
            ax.plot(r["replans"], np.interp(r["replans"], r["t"], r["y"]), "o", color="tab:blue", ms=3, alpha=0.6)
        ax.plot(dep_t, dep_y, color="black", lw=2.0, label="deposit (Exp_4-case=14)")
        ax.plot(dep_rp, np.interp(dep_rp, dep_t, dep_y), "s", color="black", ms=5)
        for yy, style in ((4.615, "--"), (-0.965, "--"), (1.825, ":")):
            ax.axhline(yy, color="grey", ls=style, lw=0.8)
        ax.set_title(f"{name}: {len(paths[name])} repetitions (blue), re-plans dots")
        ax.set_xlabel("t [s]")
    axes[0][0].set_ylabel("ego centre y [m]")
    fig.text(0.01, 0.01, "dashed: the body leaves the road; dotted: the lane line; squares: the deposit's re-plans", fontsize=8)
    axes[0][0].legend(loc="lower right", fontsize=8)
    fig.suptitle(f"front-to-rear {speed:g} m/s, {gap:g} s gap: lateral path, ours vs the deposit")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
