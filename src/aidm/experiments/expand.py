"""Expansion of a spec into runs: identity -> seed, resolved parameters, run key.

- **Identity** of a run: (scenario name, scenario condition, variant, repetition) and, for a
  parameter set other than ``default``, the set's changes. The seed is
  ``aidm.seeding.run_seed`` of the first four for the default parameter set (so a sweep's run
  is the run ``aidm simulate`` makes for the same repetition), and the same SHA-256 ->
  ``SeedSequence`` construction over the identity extended by ``"param_set"`` otherwise.
  Neither the spec's name nor the preset, the spec-wide ``overrides`` or the run's position
  enter the seed: quick and paper draw the same numbers for the same repetition, and the
  seed does not depend on the number or order of workers.
- **Parameters**: ``resolve(preset, variant, overrides, scenario_overrides=
  scenario.driver_overrides, custom_variants)`` with overrides = the spec-wide overrides, then
  the parameter set (``set`` values; ``scale`` factors multiply the value resolved without
  the set).
- **Run id**: SHA-256 (hex) of the canonical JSON (sorted keys, no whitespace, non-finite
  floats as strings) of ``{"aidm_version", "config": {"preset", "variant", "driver"[,
  "variants"]}, "scenario": <every scenario field but the free-text description>, "seed"}``:
  what the run is, whatever code computes it (the run key of stores made before model
  fingerprints, which is how their runs are recognised).
- **Run key**: SHA-256 (hex) of ``{"model_fingerprint", "run_id"}``: the run as computed by
  this model code (``aidm.fingerprint``). The store names files by it; a stored run of another
  fingerprint is *stale* (``aidm.experiments.store``).
- **Order**: runs that share a static configuration (everything that changes the compiled
  driver: the non-float parameters, the road, the norms, dt) are contiguous, in the order
  the spec first names them; ``Run.group`` numbers these configurations.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

import aidm
from aidm._model import json_safe
from aidm.fingerprint import model_fingerprint
from aidm.agent.accumulator import HOST_SIDE_SECTIONS
from aidm.agent.bundle import static_key
from aidm.agent.params import DriverParams
from aidm.agent.presets import ConfigError, resolve
from aidm.analysis.summaries import describe_scenario
from aidm.experiments.spec import Block, LoadedSpec, SpecError, builder_parameters, nest
from aidm.seeding import run_identity, run_seed
from aidm.world.scenario import Scenario


def canonical_json(value: Any) -> str:
    return json.dumps(json_safe(value), sort_keys=True, separators=(",", ":"), allow_nan=False)


def _canonical_identity(value: Any) -> Any:
    """Numbers as floats (as ``aidm.seeding`` does), so 15 and 15.0 name the same thing."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    if isinstance(value, Mapping):
        return {str(k): _canonical_identity(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical_identity(v) for v in value]
    raise TypeError(f"cannot use {type(value).__name__} in a run identity")


def sweep_seed(scenario_name: str, condition: Mapping[str, Any], variant: str, repetition: int,
               param_set: Mapping[str, Any] | None = None) -> int:
    """Seed in [0, 2**63) of a run; equals ``run_seed`` when ``param_set`` is None or empty."""
    if not param_set or not any(param_set.values()):
        return run_seed(scenario_name, condition, variant, repetition)
    ident = json.loads(run_identity(scenario_name, condition, variant, repetition))
    ident["param_set"] = _canonical_identity(dict(param_set))
    text = json.dumps(ident, sort_keys=True, separators=(",", ":"), allow_nan=False)
    digest = hashlib.sha256(text.encode()).digest()
    seq = np.random.SeedSequence(int.from_bytes(digest, "big"))
    return int(seq.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def config_record(preset: str, variant: str, params: DriverParams, custom_variants: Mapping[str, Any]) -> dict[str, Any]:
    """The resolved configuration in the structure ``aidm simulate --config`` reads."""
    rec: dict[str, Any] = {"preset": preset, "variant": variant, "driver": params.model_dump()}
    if custom_variants:
        rec["variants"] = dict(custom_variants)
    return rec


def run_id(config_json: str, scenario_json: str, seed: int, version: str | None = None) -> str:
    """SHA-256 of ``{"aidm_version", "config", "scenario", "seed"}`` as canonical JSON, built
    from the canonical JSON texts of the configuration and the scenario (``expand`` passes the
    scenario without its free-text ``description``): the run's identity, without the code."""
    version = aidm.__version__ if version is None else version
    text = f'{{"aidm_version":{json.dumps(version)},"config":{config_json},"scenario":{scenario_json},"seed":{int(seed)}}}'
    return hashlib.sha256(text.encode()).hexdigest()


def run_key(identity: str, fingerprint: str | None = None) -> str:
    """SHA-256 of ``{"model_fingerprint", "run_id"}``: the run ``identity`` (``run_id``) as
    computed by the model code of ``fingerprint`` (default: this package's,
    ``aidm.fingerprint.model_fingerprint``)."""
    fingerprint = model_fingerprint() if fingerprint is None else fingerprint
    text = f'{{"model_fingerprint":{json.dumps(fingerprint)},"run_id":{json.dumps(identity)}}}'
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its identity, what it simulates, its seed and key."""

    spec: str
    block: str
    scenario_source: str
    scenario_kwargs: dict[str, Any]
    variant: str
    param_set: str
    param_changes: dict[str, Any]
    repetition: int
    seed: int
    run_key: str
    group: int
    scenario: Scenario = field(repr=False)
    params: DriverParams = field(repr=False)
    config_json: str = field(repr=False)
    particles: bool = False
    run_id: str = ""
    """The run's identity without the code (``run_id``); the stored key of a stale run."""
    model_fingerprint: str = ""
    """The model fingerprint the key was made with."""

    def identity_row(self) -> dict[str, Any]:
        """The summary-row fields known before the run (everything but the measurements,
        status, error and wall time)."""
        return {
            "run_key": self.run_key,
            "spec": self.spec,
            **describe_scenario(self.scenario),
            "variant": self.variant,
            "param_set": self.param_set,
            "repetition": int(self.repetition),
            "seed": int(self.seed),
            "version": aidm.__version__,
            "run_id": self.run_id,
            "model_fingerprint": self.model_fingerprint,
            "config_json": self.config_json,
        }


# ----------------------------------------------------------------------------- scenarios


def _registry():
    """Kind name -> builder of the registered scenario kinds (``aidm.scenario_kinds``)."""
    from aidm import scenario_kinds

    return scenario_kinds.builders()


def _with_steps(scenario: Scenario, n_steps: int | None) -> Scenario:
    if n_steps is None or n_steps == scenario.n_steps:
        return scenario
    return Scenario.model_validate({**scenario.model_dump(), "n_steps": int(n_steps)})  # validated: bounded


def _scenario_file(name: str, base: Path) -> str | Path:
    p = Path(name)
    if not p.is_absolute() and (base / p).is_file():
        return base / p
    return name


def build_scenario(block: Block, kwargs: dict[str, Any], n_steps: int | None, base: Path, where: str) -> Scenario:
    """The block's scenario for one grid point (registry builder or scenario file)."""
    registry = _registry()
    if block.scenario in registry:
        builder = registry[block.scenario]
        accepted = builder_parameters(builder)
        for key in kwargs:
            if key not in accepted:
                raise SpecError(f"{where}: {block.scenario} takes no argument {key!r} (it takes: {', '.join(k for k in accepted if k != 'n_steps')})")
        try:
            scenario = builder(**kwargs)
        except (TypeError, ValueError) as e:
            raise SpecError(f"{where}: {block.scenario}({', '.join(f'{k}={v!r}' for k, v in kwargs.items())}): {e}") from None
        return _with_steps(scenario, n_steps)
    if kwargs:
        raise SpecError(f"{where}: {block.scenario!r} is a scenario file, which takes no kwargs/grid "
                        f"(registry scenarios: {', '.join(registry)})")
    from aidm.world.loader import load_scenario

    try:
        scenario = load_scenario(_scenario_file(block.scenario, base))
    except ValueError as e:
        raise SpecError(f"{where}.scenario: {e}") from None
    return _with_steps(scenario, n_steps)


def _grid_points(block: Block) -> list[dict[str, Any]]:
    keys = list(block.grid)
    points = []
    for combo in itertools.product(*(block.grid[k] for k in keys)):
        points.append({**block.kwargs, **dict(zip(keys, combo))})
    return points or [dict(block.kwargs)]


# ----------------------------------------------------------------------------- parameter sets


@dataclass(frozen=True)
class ParamChanges:
    """One parameter set as used by the expansion: ``values`` set, ``scale`` multiplied, and
    (a sweep value) ``coupled`` parameters scaled by value / default of the one set."""

    label: str
    values: dict[str, Any] = field(default_factory=dict)
    scale: dict[str, float] = field(default_factory=dict)
    coupled: tuple[str, ...] = ()

    @property
    def is_default(self) -> bool:
        return not self.values and not self.scale

    def identity(self) -> dict[str, Any]:
        """What enters the run's seed (the changes, not the label)."""
        ident: dict[str, Any] = {"set": dict(self.values), "scale": dict(self.scale)}
        if self.coupled:
            ident["scale_with"] = list(self.coupled)
        return ident


def _sweep_label(param: str, value: Any) -> str:
    return f"{param}={value:g}" if isinstance(value, float) else f"{param}={value}"


def param_sets(loaded: LoadedSpec, block: Block) -> list[ParamChanges]:
    """The block's parameter sets: its own ``param_sets``/``sweeps`` or else the spec's, with
    the unchanged configuration (``default``) first where ``include_default`` (default true)
    or where there are none."""
    spec = loaded.spec
    own = block.param_sets is not None or block.sweeps is not None
    sets = [ParamChanges(p.name(), dict(p.values), dict(p.scale)) for p in ((block.param_sets if own else spec.param_sets) or [])]
    for sw in (block.sweeps if own else spec.sweeps) or []:
        for value in sw.values:
            sets.append(ParamChanges(_sweep_label(sw.param, value), {sw.param: value}, {}, tuple(sw.scale_with)))
    include = block.include_default if block.include_default is not None else spec.include_default
    if not sets or (include and not any(s.is_default for s in sets)):
        sets.insert(0, ParamChanges("default"))
    names = [s.label for s in sets]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SpecError(f"{loaded.source}: block {block.label!r}: parameter sets with the same label: {', '.join(dup)}")
    return sets


def _get(params: DriverParams, path: str) -> Any:
    node: Any = params
    for part in path.split("."):
        node = getattr(node, part)
    return node


def _scaled(base: DriverParams, path: str, factor: float) -> Any:
    value = _get(base, path)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{path}: cannot scale a non-numeric parameter ({value!r})")
    out = value * factor
    return int(round(out)) if isinstance(value, int) else float(out)


def resolve_params(loaded: LoadedSpec, variant: str, pset: ParamChanges, scenario: Scenario) -> DriverParams:
    """Validated parameters of one (variant, parameter set, scenario)."""
    spec = loaded.spec
    custom = {name: nest(body) for name, body in spec.variants.items()}
    common = dict(spec.overrides)
    try:
        base = resolve(spec.preset, variant, nest(common), scenario.driver_overrides, custom)
        changes = dict(pset.values)
        for path, factor in pset.scale.items():
            changes[path] = _scaled(base, path, factor)
        if pset.coupled:
            (param, value), = pset.values.items()
            default = _get(base, param)
            if isinstance(default, bool) or not isinstance(default, (int, float)) or default == 0:
                raise SpecError(f"{param}: scale_with needs a nonzero numeric default, got {default!r}")
            for path in pset.coupled:
                changes[path] = _scaled(base, path, float(value) / float(default))
        if not changes:
            return base
        return resolve(spec.preset, variant, nest({**common, **changes}), scenario.driver_overrides, custom)
    except ConfigError as e:
        raise SpecError(f"{loaded.source}: variant {variant!r}, parameter set {pset.label!r}: {e}") from None


# ----------------------------------------------------------------------------- expansion


def _static_signature(params: DriverParams, scenario: Scenario) -> str:
    return canonical_json({
        "params": [list(kv) for kv in static_key(params, exclude=HOST_SIDE_SECTIONS)],
        "elite_fraction": params.planner.elite_fraction,
        "road": scenario.road.model_dump(),
        "norms": [n.model_dump() for n in scenario.other_norms],
        "dt": scenario.dt,
    })


def expand(loaded: LoadedSpec) -> list[Run]:
    """Every run of the spec, ordered by static configuration (see module doc).

    Raises ``SpecError`` (naming the block and the problem) for scenario arguments or
    parameter values that do not validate, and for two runs with the same key."""
    spec = loaded.spec
    fingerprint = model_fingerprint()
    custom_json = {name: nest(body) for name, body in spec.variants.items()}
    groups: dict[str, int] = {}
    runs: list[Run] = []
    config_cache: dict[tuple, tuple[DriverParams, str]] = {}
    for bi, block in enumerate(spec.blocks):
        where = f"{loaded.source}: blocks[{bi}] ({block.label})"
        reps = block.repetitions or spec.repetitions
        n_steps = block.n_steps or spec.n_steps
        sets = param_sets(loaded, block)
        for kwargs in _grid_points(block):
            scenario = build_scenario(block, kwargs, n_steps, loaded.base, where)
            # The description is free text: rewording it must not change what a run is, so it
            # stays out of the run key (every other field of the scenario enters it).
            scenario_json = canonical_json(scenario.model_dump(exclude={"description"}))
            overrides_json = canonical_json(scenario.driver_overrides)
            for variant in block.variants:
                for pset in sets:
                    ck = (variant, canonical_json(pset.identity()), overrides_json)
                    if ck not in config_cache:
                        params = resolve_params(loaded, variant, pset, scenario)
                        used = {variant: custom_json[variant]} if variant in custom_json else {}
                        config_cache[ck] = (params, canonical_json(config_record(spec.preset, variant, params, used)))
                    params, config_json = config_cache[ck]
                    group = groups.setdefault(_static_signature(params, scenario), len(groups))
                    ident = None if pset.is_default or spec.paired_seeds else pset.identity()
                    for rep in range(reps):
                        seed = sweep_seed(scenario.name, scenario.condition, variant, rep, ident)
                        identity = run_id(config_json, scenario_json, seed)
                        runs.append(Run(
                            spec=loaded.name, block=block.label, scenario_source=block.scenario,
                            scenario_kwargs=copy.deepcopy(kwargs), variant=variant, param_set=pset.label,
                            param_changes=pset.identity(), repetition=rep, seed=seed,
                            run_key=run_key(identity, fingerprint), group=group,
                            scenario=scenario, params=params, config_json=config_json, particles=spec.particles,
                            run_id=identity, model_fingerprint=fingerprint,
                        ))
    seen: dict[str, Run] = {}
    for r in runs:
        if r.run_key in seen:
            o = seen[r.run_key]
            raise SpecError(f"{loaded.source}: two runs are the same run (key {r.run_key[:12]}): block {o.block!r} "
                            f"{o.variant}/{o.param_set}/rep {o.repetition} and block {r.block!r} {r.variant}/{r.param_set}/rep {r.repetition}")
        seen[r.run_key] = r
    order = sorted(range(len(runs)), key=lambda i: runs[i].group)  # stable: spec order within a group
    return [runs[i] for i in order]


def count_by(runs: list[Run], *fields: str) -> dict[tuple, int]:
    """Number of runs per value combination of the given ``Run`` / identity-row fields."""
    out: dict[tuple, int] = {}
    for r in runs:
        row = r.identity_row()
        k = tuple(row.get(f, getattr(r, f, None)) for f in fields)
        out[k] = out.get(k, 0) + 1
    return out
