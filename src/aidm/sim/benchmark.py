"""The measurement ``aidm bench`` makes: compile time and wall time per driver step.

``run_benchmark`` runs a front-to-rear scenario twice with the same seed, a warm-up run (which
compiles) and the measured run, and returns a JSON-ready record: the machine, the source state
(git commit), the sizes that set the cost of a step, and the extension and re-plan step times
separately. ``disable_persistent_cache`` switches JAX's persistent compilation cache off, so
that ``compile_s`` measures compilation rather than a load from disk. Used by ``aidm bench``,
``benchmarks/bench_step.py`` and ``benchmarks/bench_api.py``.
"""

from __future__ import annotations

import os
import platform
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

import aidm
from aidm.agent.params import DriverParams
from aidm.agent.presets import resolve
from aidm.config import DEFAULT_PRESET, DEFAULT_VARIANT
from aidm.seeding import run_seed
from aidm.world.scenario import Scenario
from aidm.world.scenarios_lib import front_to_rear

__all__ = ["disable_persistent_cache", "run_benchmark"]


def run_benchmark(
    speed: float = 15.0,
    gap: float = 1.5,
    steps: int = 30,
    seed: int = 0,
    preset: str = DEFAULT_PRESET,
    variant: str = DEFAULT_VARIANT,
    params: DriverParams | None = None,
    scenario: Scenario | None = None,
) -> dict[str, Any]:
    """Wall time of the driver step: a warm-up run (compiles), then the same run measured.

    ``scenario``: the run to time (default: front-to-rear at ``speed`` / ``gap`` with
    ``steps`` steps; ``speed``, ``gap`` and ``steps`` are then ignored in favour of the
    scenario's own condition and ``n_steps``).

    ``compile_s`` is the warm-up's extra wall time over the measured run (JIT compilation and
    first-call overhead; a load from disk where the persistent compilation cache is on, see
    ``disable_persistent_cache``). Extension and re-plan steps are reported separately
    (median, mean, min, max [s] of the driver's ``step`` call, from ``Trace.timing``).
    """
    import jax

    from aidm.analysis.front_to_rear import step_timing
    from aidm.sim import run

    if scenario is None:
        scenario = front_to_rear(speed, gap, n_steps=steps)
    steps = scenario.n_steps
    if params is None:
        params = resolve(preset, variant, None, scenario.driver_overrides)
    seed_value = run_seed(scenario.name, scenario.condition, variant, seed)
    load_before = _load_average()
    t0 = time.perf_counter()
    warm = run(scenario, params, seed_value)
    warm_wall = time.perf_counter() - t0
    t0 = time.perf_counter()
    trace = run(scenario, params, seed_value)
    wall = time.perf_counter() - t0
    timing = step_timing(trace)
    for kind in ("extend", "replan"):
        xs = trace.timing.get(kind, [])
        timing[kind]["min_s"] = float(min(xs)) if xs else None
    pl, pred = params.planner, params.prediction
    cache_dir = jax.config.jax_compilation_cache_dir
    return {
        "aidm_version": aidm.__version__,
        "source": _source_state(),
        "timestamp": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpu_count": os.cpu_count(),
            "jax": jax.__version__,
            "backend": jax.default_backend(),
            "devices": [str(d) for d in jax.devices()],
            # 1-minute load average before and after: other work on the machine inflates times
            "load_average_1min": [load_before, _load_average()],
        },
        # With the persistent cache on, compile_s measures loading compiled code from disk.
        "persistent_compile_cache": bool(cache_dir) and bool(jax.config.jax_enable_compilation_cache),
        "scenario": {"name": scenario.name, "condition": dict(scenario.condition), "n_steps": steps},
        "preset": preset,
        "variant": variant,
        "seed": seed_value,
        "sizes": {
            "n_policies": pl.n_policies, "n_particles": params.belief.n_particles, "horizon": pred.horizon,
            "n_norm": pred.n_norm, "norm_horizon": pred.norm_horizon,
            "iterations_extend": pl.iterations_extend, "iterations_replan": pl.iterations_replan,
        },
        "compile_s": warm_wall - wall,
        "warmup_wall_s": warm_wall,
        "run_wall_s": wall,
        "wall_per_step_s": wall / steps,
        "replan_compiled_in_warmup": bool(np.any(warm.replanned)),
        "extend": timing["extend"],
        "replan": timing["replan"],
    }


def _source_state() -> dict[str, Any]:
    """Git commit of the package source and whether it has uncommitted changes (None outside
    a git checkout), so a benchmark figure can be traced to the code it measured."""
    import subprocess

    src = Path(aidm.__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=src, capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=src, capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "uncommitted_changes": None}
    return {"git_commit": commit, "uncommitted_changes": bool(dirty)}


def _load_average() -> float | None:
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):  # not on every platform
        return None


def disable_persistent_cache() -> None:
    """Switch JAX's persistent compilation cache off for this process, so that a benchmark
    measures compilation; effective only before the process compiles anything."""
    import jax

    jax.config.update("jax_enable_compilation_cache", False)
