"""``aidm fit``: calibrate chosen driver parameters to the human data (docs/fitting.md).

A fit spec (TOML)::

    name = "lateral-fit"
    preset = "published"
    variant = "full"
    repetitions = 2                 # per training condition and evaluation
    evaluations = 30                # optimiser trials
    batch = 2                       # candidates simulated together (one sweep)
    sampler = "tpe"                 # tpe (default), cmaes or random
    seed = 0

    [[parameters]]                  # aidm.experiments.ranges.ParamRange
    param = "accumulator.log10_rate"
    low = -6.55
    high = -5.35

    [[parameters]]
    param = "preferences.g_collision"
    low = -30000.0
    high = -3000.0
    log = true

    [[loss]]                        # loss = sum of weight x metric (the mean of its sampling distribution)
    metric = "W_lateral"
    weight = 1.0

    [[training]]                    # blocks, as in an experiment spec (no variants: the fit's variant)
    scenario = "lateral-incursion"
    grid = { variant = ["steep", "medium", "shallow"] }

    [[validation]]                  # held out: only evaluated for the best and the published set
    scenario = "intersection"
    grid = { variant = ["rs", "rns"], speed = [15.5] }

How it works:

- **Search**: optuna's ask-and-tell interface over the unit cube (each parameter's u in [0, 1],
  mapped by ``ParamRange.value``: linear or log-uniform, integers rounded), with a TPE sampler
  by default (multivariate, ``startup`` random trials first; the constant liar spreads the
  candidates of one batch). TPE suits the problem: few evaluations (tens), a noisy and partly
  discontinuous loss (outcome shares and response times jump when a manoeuvre changes), mixed
  integer and log-scaled parameters, and no gradients; it needs no population size. CMA-ES
  (``sampler = "cmaes"``) is the better choice with more parameters and a budget of hundreds of
  evaluations.
- **Common random numbers**: every candidate runs the same repetitions with the same seeds —
  those of the unchanged configuration (``Spec.paired_seeds``; the seed comes from scenario,
  condition, variant and repetition only), so two candidates are compared on the same draws and
  the published preset's runs are the paired baseline.
- **Evaluations** are ordinary sweeps (``run_sweep``: local processes or Dask) into the fit's
  results folder, one parameter set per candidate (labelled ``trial-0007``); their runs are
  stored and resumable like any other.
- **State**: the optuna study lives in ``<results>/study.sqlite3``; every finished evaluation is
  also appended to ``<results>/evaluations.jsonl`` before it is told to the study. A fit that is
  killed resumes: told trials are never repeated; a trial that was running is finished from the
  log (if its evaluation had completed) or asked again with the same parameters (its runs that
  were stored are reused).
- **Outputs** (``<results>/``): ``best.toml`` (the best set as a ``--config`` file: preset,
  variant and the fitted values), ``history.csv`` (every trial: parameters, loss, metrics),
  ``search.png`` (loss per evaluation with the running best; the parameters' values coloured by
  loss), ``fit.json`` and ``fit.md`` (training and held-out validation metrics of the best set
  beside the published preset's, mean +- SD of each metric's sampling distribution, SNR).

``objective = "synthetic"`` replaces the driver with a cheap noisy quadratic with a known
optimum (``synthetic_optimum``, default the published values; ``synthetic_seconds`` of sleep
per evaluation) to test the machinery.

The published parameters stay the default: a fitted set is used only where ``--config`` names it.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal, Optional

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from aidm.agent.presets import PRESETS, VARIANTS
from aidm.analysis import statistics as S
from aidm.experiments.gsa import METRIC_SCENARIO
from aidm.experiments.ranges import ParamRange, range_problems
from aidm.experiments.spec import MAX_REPETITIONS, Block, SpecError, _checked_overrides, format_errors

STUDY_FILE = "study.sqlite3"
EVALUATIONS_FILE = "evaluations.jsonl"
SAMPLERS = ("tpe", "cmaes", "random")
SYNTHETIC_METRIC = "synthetic"
MISSING_METRIC_VALUE = 10.0
"""Loss contribution (before its weight) of a metric that a candidate's runs cannot give (for
example W when no run responded): large against the metrics' usual 0.01-2."""


class FitError(ValueError):
    """An invalid fit spec or results folder; the message reads ``<where>: <field>: <problem>``."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class LossTerm(_Strict):
    metric: str
    weight: float = Field(1.0, gt=0)


class FitSpec(_Strict):
    """A fit (module doc)."""

    name: Optional[str] = None
    description: str = ""
    objective: Literal["driver", "synthetic"] = "driver"
    preset: str = "published"
    variant: str = "full"
    overrides: dict[str, Any] = Field(default_factory=dict, description="fixed parameter overrides of every evaluation")
    parameters: list[ParamRange] = Field(default_factory=list)
    loss: list[LossTerm] = Field(default_factory=list)
    training: list[Block] = Field(default_factory=list)
    validation: list[Block] = Field(default_factory=list)
    validation_metrics: Optional[list[str]] = None
    repetitions: int = Field(2, ge=1, le=MAX_REPETITIONS)
    validation_repetitions: Optional[int] = Field(None, ge=1, le=MAX_REPETITIONS)
    n_steps: Optional[int] = Field(None, ge=1)
    evaluations: int = Field(30, ge=1, le=100_000)
    batch: int = Field(1, ge=1, le=256)
    sampler: Literal["tpe", "cmaes", "random"] = "tpe"
    startup: Optional[int] = Field(None, ge=0, description="random trials before the TPE model (default min(10, evaluations // 3))")
    seed: int = Field(0, ge=0)
    n_samples: int = Field(1000, ge=10, le=S.N_SAMPLES, description="posterior/bootstrap samples of the loss metrics")
    report_samples: int = Field(S.N_SAMPLES, ge=10, le=100_000, description="samples of the final metric table")
    synthetic_optimum: dict[str, float] = Field(default_factory=dict)
    synthetic_noise: float = Field(0.05, ge=0)
    synthetic_seconds: float = Field(0.0, ge=0, le=60)

    @property
    def all_metrics(self) -> list[str]:
        return [t.metric for t in self.loss]


def _err(where: str, field_: str, problem: str) -> FitError:
    return FitError(f"{where}: {field_}: {problem}")


def parse_fit(data: dict[str, Any], where: str = "fit") -> FitSpec:
    """Validate a fit spec (a dict); ``FitError`` with one line naming the field otherwise."""
    try:
        spec = FitSpec.model_validate(data)
    except ValidationError as e:
        raise FitError(f"{where}: {format_errors(e)}") from None
    except SpecError as e:
        raise FitError(f"{where}: {e}") from None
    if spec.preset not in PRESETS:
        raise _err(where, "preset", f"unknown preset {spec.preset!r}; choose one of {', '.join(PRESETS)}")
    if spec.variant not in VARIANTS:
        raise _err(where, "variant", f"unknown variant {spec.variant!r}; choose one of {', '.join(VARIANTS)}")
    try:
        _checked_overrides(spec.overrides)
    except (ValueError, SpecError) as e:
        raise _err(where, "overrides", str(e)) from None
    if not spec.parameters:
        raise _err(where, "parameters", "give at least one parameter to fit")
    names = [p.param for p in spec.parameters]
    for i, p in enumerate(spec.parameters):
        problems = range_problems(p, spec.preset)
        if problems:
            f, msg = problems[0]
            raise _err(where, f"parameters[{i}].{f}", msg)
        if p.scale_with:
            raise _err(where, f"parameters[{i}].scale_with", "not supported in a fit (a --config file cannot scale a parameter "
                       "per scenario); fit the coupled parameter as a parameter of its own")
        if p.param in spec.overrides:
            raise _err(where, f"parameters[{i}].param", f"{p.param} is also fixed in overrides")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise _err(where, "parameters", f"a parameter is given twice: {', '.join(dup)}")
    if not spec.loss:
        raise _err(where, "loss", "the loss is empty; give at least one [[loss]] metric")
    known = (SYNTHETIC_METRIC,) if spec.objective == "synthetic" else tuple(METRIC_SCENARIO)
    train_scenarios = {b.scenario for b in spec.training}
    for i, t in enumerate(spec.loss):
        if t.metric not in known:
            raise _err(where, f"loss[{i}].metric", f"unknown or non-computable metric {t.metric!r}; choose from {', '.join(known)}")
        if spec.objective == "driver" and METRIC_SCENARIO[t.metric] not in train_scenarios:
            raise _err(where, f"loss[{i}].metric", f"{t.metric} needs {METRIC_SCENARIO[t.metric]} runs, and no [[training]] block has them")
    if spec.objective == "driver":
        if not spec.training:
            raise _err(where, "training", "give at least one [[training]] block (the scenarios of the loss)")
        for name, blocks in (("training", spec.training), ("validation", spec.validation)):
            for i, b in enumerate(blocks):
                if b.variants != ["full"] and b.variants != [spec.variant]:
                    raise _err(where, f"{name}[{i}].variants", f"a fit simulates one variant, the top-level variant ({spec.variant!r}); leave variants out")
                if b.param_sets is not None or b.sweeps is not None:
                    raise _err(where, f"{name}[{i}]", "a fit block takes no param_sets or sweeps (the candidates are the parameter sets)")
                if b.repetitions is not None:
                    raise _err(where, f"{name}[{i}].repetitions", "set repetitions (and validation_repetitions) at the top level")
        if spec.validation_metrics is not None:
            val_scenarios = {b.scenario for b in spec.validation}
            for i, m in enumerate(spec.validation_metrics):
                if m not in METRIC_SCENARIO:
                    raise _err(where, f"validation_metrics[{i}]", f"unknown or non-computable metric {m!r}; choose from {', '.join(METRIC_SCENARIO)}")
                if METRIC_SCENARIO[m] not in val_scenarios:
                    raise _err(where, f"validation_metrics[{i}]", f"{m} needs {METRIC_SCENARIO[m]} runs, and no [[validation]] block has them")
    else:
        for k in spec.synthetic_optimum:
            if k not in names:
                raise _err(where, f"synthetic_optimum.{k}", "not one of the fitted parameters")
    if spec.sampler == "cmaes" and len(spec.parameters) < 2:
        raise _err(where, "sampler", "CMA-ES needs at least two parameters; use tpe")
    return spec


def load_fit(path: str | Path) -> tuple[FitSpec, str, Path]:
    """(spec, name, folder of the file) of a fit spec file or a shipped fit (``aidm/experiments/fits``)."""
    from importlib import resources

    p = Path(path)
    if not p.is_file() and p.parent == Path(".") and not p.suffix:
        cand = resources.files("aidm.experiments").joinpath("fits", f"{p.name}.toml")
        if cand.is_file():
            p = Path(str(cand))
    if not p.is_file():
        shipped = sorted(x.name[:-5] for x in resources.files("aidm.experiments").joinpath("fits").iterdir() if x.name.endswith(".toml"))
        raise FitError(f"fit: no fit spec {str(path)!r} (not a file; shipped fits: {', '.join(shipped)})")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as e:
        raise FitError(f"{p}: malformed TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise FitError(f"{p}: cannot be read: {e}") from None
    spec = parse_fit(data, str(p))
    return spec, spec.name or p.stem, p.parent


# ----------------------------------------------------------------------------- evaluations


@dataclass
class Evaluation:
    """One candidate's result: ``loss`` and per metric (mean, sd, reason-or-None)."""

    loss: float
    metrics: dict[str, dict[str, Any]]
    runs: int = 0
    wall_s: float = 0.0


def candidate_key(values: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(values, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]


def loss_of(spec: FitSpec, metrics: dict[str, dict[str, Any]]) -> float:
    total = 0.0
    for t in spec.loss:
        m = metrics.get(t.metric) or {}
        v = m.get("mean")
        total += t.weight * (MISSING_METRIC_VALUE if v is None or not math.isfinite(v) else float(v))
    return float(total)


def _metric_record(m: S.MetricResult) -> dict[str, Any]:
    return {"mean": m.mean, "sd": m.sd, "n": m.n, "reason": m.reason}


class DriverObjective:
    """Candidates simulated by the driver (module doc)."""

    def __init__(self, spec: FitSpec, name: str, base: Path, results: Path, *, jobs: int | None = None,
                 executor: str = "local", scheduler: str | None = None, progress: bool = False):
        self.spec, self.name, self.base, self.results = spec, name, base, results
        self.jobs, self.executor, self.scheduler, self.progress = jobs, executor, scheduler, progress

    def sweep_spec(self, blocks: list[Block], candidates: list[tuple[str, dict[str, Any]]], repetitions: int,
                   include_default: bool, tag: str):
        """An experiment spec of ``blocks`` x the candidates (label, values), paired seeds."""
        from aidm.experiments.spec import parse_spec

        data: dict[str, Any] = {
            "name": f"{self.name}/{tag}", "preset": self.spec.preset, "repetitions": repetitions,
            "paired_seeds": True, "include_default": include_default, "overrides": dict(self.spec.overrides),
            "blocks": [], "description": f"aidm fit {self.name}: {tag}",
        }
        if self.spec.n_steps is not None:
            data["n_steps"] = self.spec.n_steps
        for b in blocks:
            d = b.model_dump(mode="python", by_alias=True, exclude_none=True)
            d["variants"] = [self.spec.variant]
            d.pop("param_sets", None)
            d.pop("sweeps", None)
            data["blocks"].append(d)
        if candidates:
            data["param_sets"] = [{"label": label, "set": dict(values)} for label, values in candidates]
        return parse_spec(data, source=f"fit {self.name} ({tag})", default_name=self.name, base=self.base)

    def _run(self, loaded) -> dict[str, list[dict[str, Any]]]:
        from aidm.experiments.expand import expand
        from aidm.experiments.store import Store
        from aidm.experiments.sweep import run_sweep

        run_sweep(loaded, self.results, jobs=self.jobs, executor=self.executor, scheduler=self.scheduler, progress=self.progress)
        store = Store(self.results)
        runs = expand(loaded)
        stored = store.resolve(runs)
        rows: dict[str, list[dict[str, Any]]] = {}
        for r in runs:
            if r.run_key in stored:
                rows.setdefault(r.param_set, []).append(store.read_summary(stored[r.run_key]))
        return rows

    def metrics(self, rows: list[dict[str, Any]], names: list[str], n_samples: int, seed: int) -> dict[str, dict[str, Any]]:
        res = S.all_metrics(rows, rng=np.random.default_rng(np.random.SeedSequence([self.spec.seed, seed])), n_samples=n_samples)
        return {m: _metric_record(res[m]) for m in names}

    def evaluate(self, candidates: list[tuple[str, dict[str, Any]]]) -> list[Evaluation]:
        t0 = time.perf_counter()
        loaded = self.sweep_spec(self.spec.training, candidates, self.spec.repetitions, False, "training")
        rows = self._run(loaded)
        out = []
        for label, _ in candidates:
            rs = rows.get(label, [])
            metrics = self.metrics(rs, self.spec.all_metrics, self.spec.n_samples, 1)
            out.append(Evaluation(loss_of(self.spec, metrics), metrics, runs=len(rs), wall_s=(time.perf_counter() - t0) / len(candidates)))
        return out

    def final(self, best: tuple[str, dict[str, Any]]) -> dict[str, Any]:
        """Training and validation metrics of the best candidate and the published preset."""
        spec = self.spec
        out: dict[str, Any] = {}
        train_metrics = sorted({*spec.all_metrics, *[m for m, s in METRIC_SCENARIO.items()
                                                      if s in {b.scenario for b in spec.training}]}, key=list(S.METRICS).index)
        loaded = self.sweep_spec(spec.training, [best], spec.repetitions, True, "training")
        rows = self._run(loaded)
        out["training"] = {"published": self.metrics(rows.get("default", []), train_metrics, spec.report_samples, 2),
                           "best": self.metrics(rows.get(best[0], []), train_metrics, spec.report_samples, 2),
                           "runs": {k: len(v) for k, v in rows.items()}}
        if spec.validation:
            scen = {b.scenario for b in spec.validation}
            val_metrics = spec.validation_metrics or [m for m, s in METRIC_SCENARIO.items() if s in scen]
            reps = spec.validation_repetitions or spec.repetitions
            loaded = self.sweep_spec(spec.validation, [best], reps, True, "validation")
            rows = self._run(loaded)
            out["validation"] = {"published": self.metrics(rows.get("default", []), val_metrics, spec.report_samples, 3),
                                 "best": self.metrics(rows.get(best[0], []), val_metrics, spec.report_samples, 3),
                                 "runs": {k: len(v) for k, v in rows.items()}}
        return out


class SyntheticObjective:
    """A noisy quadratic bowl in the unit cube with a known optimum (module doc): for repetition
    r, metric_r = d2 (1 + 0.5 noise z_r) + noise |z'_r| with d2 the squared distance to the optimum
    in unit coordinates and (z_r, z'_r) the same draws for every candidate (common random numbers)."""

    def __init__(self, spec: FitSpec):
        self.spec = spec
        self.ranges = spec.parameters
        from aidm.experiments.ranges import preset_value

        self.optimum = {r.param: r.unit(spec.synthetic_optimum.get(r.param, preset_value(r.param, spec.preset))) for r in self.ranges}

    def _metric(self, values: dict[str, Any], stream: int, n: int) -> dict[str, Any]:
        u = np.array([r.unit(values[r.param]) for r in self.ranges])
        target = np.array([self.optimum[r.param] for r in self.ranges])
        d2 = float(np.sum((u - target) ** 2))
        z = np.random.default_rng(np.random.SeedSequence([self.spec.seed, stream])).standard_normal((n, 2))
        per_rep = d2 * (1 + 0.5 * self.spec.synthetic_noise * z[:, 0]) + self.spec.synthetic_noise * np.abs(z[:, 1])
        sd = float(np.std(per_rep, ddof=1) / math.sqrt(n)) if n > 1 else 0.0
        return {"mean": float(np.mean(per_rep)), "sd": sd, "n": n, "reason": None}

    def evaluate(self, candidates: list[tuple[str, dict[str, Any]]]) -> list[Evaluation]:
        out = []
        for _, values in candidates:
            t0 = time.perf_counter()
            if self.spec.synthetic_seconds:
                time.sleep(self.spec.synthetic_seconds)
            metrics = {SYNTHETIC_METRIC: self._metric(values, 1, self.spec.repetitions)}
            out.append(Evaluation(loss_of(self.spec, metrics), metrics, runs=self.spec.repetitions, wall_s=time.perf_counter() - t0))
        return out

    def final(self, best: tuple[str, dict[str, Any]]) -> dict[str, Any]:
        from aidm.experiments.ranges import preset_value

        published = {r.param: preset_value(r.param, self.spec.preset) for r in self.ranges}
        reps = self.spec.validation_repetitions or self.spec.repetitions
        return {
            "training": {"published": {SYNTHETIC_METRIC: self._metric(published, 1, self.spec.repetitions)},
                         "best": {SYNTHETIC_METRIC: self._metric(best[1], 1, self.spec.repetitions)}},
            "validation": {"published": {SYNTHETIC_METRIC: self._metric(published, 2, reps)},
                           "best": {SYNTHETIC_METRIC: self._metric(best[1], 2, reps)}},
        }


# ----------------------------------------------------------------------------- the search


def _sampler(spec: FitSpec):
    import optuna

    startup = spec.startup if spec.startup is not None else min(10, max(1, spec.evaluations // 3))
    if spec.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=spec.seed, multivariate=True, n_startup_trials=startup, constant_liar=True)
    if spec.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=spec.seed, n_startup_trials=startup)
    return optuna.samplers.RandomSampler(seed=spec.seed)


def spec_digest(spec: FitSpec) -> str:
    """What identifies the search (the parameters, loss, training, sampler, seed, repetitions):
    a results folder holds the study of one fit only."""
    keep = spec.model_dump(mode="json", include={"objective", "preset", "variant", "overrides", "parameters", "loss", "training",
                                                 "repetitions", "n_steps", "sampler", "startup", "seed", "n_samples",
                                                 "synthetic_optimum", "synthetic_noise"})
    return hashlib.sha256(json.dumps(keep, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _read_log(path: Path) -> dict[str, dict[str, Any]]:
    """Finished evaluations by candidate key; a partial last line (a kill while writing) is cut."""
    if not path.exists():
        return {}
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        with open(path, "r+b") as fh:
            fh.truncate(cut)
        data = data[:cut]
    out = {}
    for line in data.decode("utf-8").splitlines():
        if line.strip():
            rec = json.loads(line)
            out[rec["key"]] = rec
    return out


def _append_log(path: Path, record: dict[str, Any]) -> None:
    from aidm._model import json_safe

    with open(path, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(json_safe(record), sort_keys=True) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


@dataclass
class FitResult:
    name: str
    results: Path
    evaluated: int = 0
    reused: int = 0
    completed: int = 0
    best: dict[str, Any] = field(default_factory=dict)
    final: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    files: dict[str, Path] = field(default_factory=dict)


def run_fit(spec: FitSpec, name: str, base: Path, results: str | Path, *, jobs: int | None = None, executor: str = "local",
            scheduler: str | None = None, progress: bool = False, log: Callable[[str], None] | None = None,
            objective: Any = None) -> FitResult:
    """Search, then the final metrics and the output files (module doc). Resumable."""
    import optuna
    from optuna.distributions import FloatDistribution
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    results = Path(results)
    results.mkdir(parents=True, exist_ok=True)
    say = log or (lambda s: print(s, file=sys.stderr))
    t0 = time.perf_counter()
    if objective is None:
        objective = SyntheticObjective(spec) if spec.objective == "synthetic" else DriverObjective(
            spec, name, base, results, jobs=jobs, executor=executor, scheduler=scheduler, progress=progress)
    storage = f"sqlite:///{(results / STUDY_FILE).resolve()}"
    study = optuna.create_study(storage=storage, study_name=name, sampler=_sampler(spec), direction="minimize", load_if_exists=True)
    digest = spec_digest(spec)
    have = study.user_attrs.get("spec_digest")
    if have is None:
        study.set_user_attr("spec_digest", digest)
    elif have != digest:
        raise FitError(f"{results}: results: holds the study of another fit (spec digest {have}, this spec {digest}); "
                       "choose another --results folder or delete that one")
    dists = {r.param: FloatDistribution(0.0, 1.0) for r in spec.parameters}
    log_path = results / EVALUATIONS_FILE
    cache = _read_log(log_path)
    out = FitResult(name=name, results=results)

    def values_of(params: dict[str, float]) -> dict[str, Any]:
        return {r.param: r.value(params[r.param]) for r in spec.parameters}

    def finish(trial_number: int, values: dict[str, Any], ev: dict[str, Any]) -> None:
        for k, v in (("values", values), ("metrics", ev["metrics"]), ("runs", ev.get("runs", 0))):
            study._storage.set_trial_user_attr(study._storage.get_trial_id_from_study_id_trial_number(study._study_id, trial_number), k, v)
        study.tell(trial_number, ev["loss"])

    # trials that were running when a previous fit was killed
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING, TrialState.WAITING)):
        if t.state == TrialState.WAITING:
            continue
        values = values_of(t.params) if set(t.params) == set(dists) else None
        rec = cache.get(candidate_key(values)) if values is not None else None
        if rec is not None:
            finish(t.number, values, rec)
            out.reused += 1
        else:
            study.tell(t.number, state=TrialState.FAIL)
            if values is not None:
                study.enqueue_trial(dict(t.params))
    complete = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    while complete < spec.evaluations:
        n = min(spec.batch, spec.evaluations - complete)
        trials = [study.ask(dists) for _ in range(n)]
        todo, cands, later = [], [], []
        for t in trials:
            values = values_of(t.params)
            key = candidate_key(values)
            if key in cache:  # the same candidate again (rounding of integer parameters, or a resumed trial)
                finish(t.number, values, cache[key])
                out.reused += 1
                continue
            if any(key == k for _, _, k in todo):  # twice in this batch: evaluate once
                later.append((t, values, key))
                continue
            todo.append((t, values, key))
            cands.append((f"trial-{t.number:04d}", values))
        if cands:
            evals = objective.evaluate(cands)
            for (t, values, key), ev in zip(todo, evals):
                rec = {"key": key, "trial": t.number, "values": values, "unit": dict(t.params), "loss": ev.loss,
                       "metrics": ev.metrics, "runs": ev.runs, "wall_s": ev.wall_s}
                _append_log(log_path, rec)
                cache[key] = rec
                finish(t.number, values, rec)
                out.evaluated += 1
                complete += 1
                say(f"fit {name}: evaluation {complete}/{spec.evaluations} (trial {t.number}): loss {ev.loss:.4g}  "
                    + " ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items()))
        for t, values, key in later:
            finish(t.number, values, cache[key])
            out.reused += 1
        complete = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    out.completed = complete
    best_trial = study.best_trial
    best_values = values_of(best_trial.params)
    out.best = {"trial": best_trial.number, "loss": best_trial.value, "values": best_values, "label": f"trial-{best_trial.number:04d}"}
    say(f"fit {name}: best of {complete} evaluations: trial {best_trial.number}, loss {best_trial.value:.4g}; final metrics ...")
    out.final = objective.final((out.best["label"], best_values))
    out.files = write_outputs(spec, name, study, out, results)
    out.wall_s = time.perf_counter() - t0
    return out


# ----------------------------------------------------------------------------- outputs


def best_toml(spec: FitSpec, name: str, best: dict[str, Any]) -> str:
    """The best set as a configuration file for ``--config`` (preset, variant, the fitted values)."""
    from aidm.io import to_toml
    from aidm.experiments.spec import nest

    driver = nest({**spec.overrides, **best["values"]})
    head = (f"# aidm fit {name}: the best of the search (trial {best['trial']}, loss {best['loss']:.6g}).\n"
            f"# Use it with --config, e.g. aidm simulate lateral-incursion --config best.toml; the published\n"
            f"# preset stays the default everywhere else. Fixed overrides of the fit are included.\n")
    return head + to_toml({"preset": spec.preset, "variant": spec.variant, "driver": driver})


def history_rows(spec: FitSpec, study) -> list[dict[str, Any]]:
    from optuna.trial import TrialState

    rows = []
    metrics = spec.all_metrics
    for t in study.get_trials(deepcopy=False):
        if t.state != TrialState.COMPLETE:
            continue
        values = t.user_attrs.get("values") or {r.param: r.value(t.params[r.param]) for r in spec.parameters}
        row: dict[str, Any] = {"trial": t.number, "loss": t.value}
        row.update(values)
        for m in metrics:
            rec = (t.user_attrs.get("metrics") or {}).get(m) or {}
            row[f"{m}_mean"], row[f"{m}_sd"] = rec.get("mean"), rec.get("sd")
        rows.append(row)
    return rows


def _fmt(m: dict[str, Any] | None) -> str:
    if not m or m.get("mean") is None:
        return "n/a" + (f" ({m.get('reason')})" if m and m.get("reason") else "")
    return f"{m['mean']:.3g} ± {(m.get('sd') or 0.0):.2g}"


def final_table(final: dict[str, Any]) -> list[list[str]]:
    """Rows: set (training/validation), metric, published, best, SNR (best vs published)."""
    out = []
    for part in ("training", "validation"):
        if part not in final:
            continue
        pub, best = final[part]["published"], final[part]["best"]
        for m in pub:
            p, b = pub.get(m), best.get(m)
            snr = ""
            if p and b and p.get("mean") is not None and b.get("mean") is not None:
                s = S.snr(b["mean"], b.get("sd") or 0.0, p["mean"], p.get("sd") or 0.0)
                snr = "n/a (no spread)" if np.isnan(s) else f"{s:+.1f}" + (" *" if abs(s) > S.SNR_THRESHOLD else "")
            out.append([part, m, _fmt(p), _fmt(b), snr])
    return out


def search_figure(spec: FitSpec, rows: list[dict[str, Any]], best: dict[str, Any]):
    from aidm.viz.experiment_figures import _empty, _figure

    fig = _figure(11.0, 4.0)
    ax = fig.add_subplot(1, 2, 1)
    if not rows:
        _empty(ax, "no evaluations")
        return fig
    rows = sorted(rows, key=lambda r: r["trial"])
    x = np.arange(1, len(rows) + 1)
    loss = np.array([r["loss"] for r in rows], dtype=float)
    ax.plot(x, loss, "o", ms=4, color="tab:blue", label="evaluation")
    ax.plot(x, np.minimum.accumulate(loss), "-", color="tab:red", label="best so far")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("loss")
    ax.set_title(f"aidm fit {spec.sampler.upper()}: loss = " + " + ".join(f"{t.weight:g}·{t.metric}" for t in spec.loss), fontsize=9)
    ax.legend(fontsize=7)
    ax2 = fig.add_subplot(1, 2, 2)
    ps = spec.parameters
    if len(ps) >= 2:
        from aidm.experiments.ranges import preset_value

        a, b = ps[0], ps[1]
        fa = -1.0 if a.log and a.low < 0 else 1.0  # a negative log range is drawn as |value| on a log axis
        fb = -1.0 if b.log and b.low < 0 else 1.0
        xs, ys = [fa * r[a.param] for r in rows], [fb * r[b.param] for r in rows]
        sc = ax2.scatter(xs, ys, c=loss, cmap="viridis_r", s=25)
        fig.colorbar(sc, ax=ax2, label="loss")
        ax2.plot([fa * best["values"][a.param]], [fb * best["values"][b.param]], "*", ms=14, color="tab:red", label="best")
        ax2.plot([fa * preset_value(a.param, spec.preset)], [fb * preset_value(b.param, spec.preset)], "D", ms=7, color="k",
                 label="published")
        ax2.set_xlabel(("−" if fa < 0 else "") + a.name)
        ax2.set_ylabel(("−" if fb < 0 else "") + b.name)
        if a.log:
            ax2.set_xscale("log")
        if b.log:
            ax2.set_yscale("log")
    else:
        a = ps[0]
        ax2.scatter([r[a.param] for r in rows], loss, c="tab:blue", s=20)
        ax2.set_xlabel(a.name)
        ax2.set_ylabel("loss")
    if ax2.get_legend_handles_labels()[0]:
        ax2.legend(fontsize=7)
    ax2.set_title("candidates (colour: loss)", fontsize=9)
    return fig


def write_outputs(spec: FitSpec, name: str, study, out: FitResult, results: Path) -> dict[str, Path]:
    from aidm._model import json_safe
    from aidm.experiments.gsa import _write_text
    from aidm.viz.experiment_figures import save_png

    files = {k: results / f for k, f in (("best", "best.toml"), ("history", "history.csv"), ("search", "search.png"),
                                         ("json", "fit.json"), ("markdown", "fit.md"))}
    _write_text(files["best"], best_toml(spec, name, out.best))
    rows = history_rows(spec, study)
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    _write_text(files["history"], buf.getvalue())
    save_png(search_figure(spec, rows, out.best), files["search"], dpi=110)
    record = {"name": name, "spec": spec.model_dump(mode="json"), "best": out.best, "evaluations": len(rows),
              "final": out.final, "history": rows}
    _write_text(files["json"], json.dumps(json_safe(record), indent=1, default=str) + "\n")
    table = final_table(out.final)
    md = [f"# aidm fit {name}", "", f"Best of {len(rows)} evaluations: trial {out.best['trial']}, loss {out.best['loss']:.6g}", "",
          "| parameter | best | published |", "|---|---|---|"]
    from aidm.experiments.ranges import preset_value

    for r in spec.parameters:
        md.append(f"| {r.param} | {out.best['values'][r.param]:.6g} | {preset_value(r.param, spec.preset):.6g} |")
    md += ["", "Metrics (mean ± SD of the sampling distribution; SNR of best vs published, * |SNR| > 3):", "",
           "| set | metric | published | best | SNR |", "|---|---|---|---|---|"]
    md += ["| " + " | ".join(row) + " |" for row in table]
    _write_text(files["markdown"], "\n".join(md) + "\n")
    return files
