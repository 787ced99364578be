"""Experiments: specifications as data, their expansion into runs, executors, the results store.

- ``spec``: the TOML specification format validated by pydantic; ``loading``: reading it
  (``load_spec``, ``parse_spec``; shipped: ``paper``, ``quick``, ``sensitivity`` and more);
- ``expand``: runs with their identity, seed, resolved parameters and run key;
- ``executors`` / ``worker``: local processes (default) or Dask;
- ``store``: one atomic Parquet trace and summary row per run; ``query``: DuckDB views;
- ``sweep.run_sweep``: all of it, resumable (what ``aidm run`` calls).

docs/experiments.md describes the formats and the commands.
"""

from aidm.experiments.expand import Run, expand, sweep_seed
from aidm.experiments.loading import load_spec, parse_spec
from aidm.experiments.spec import SpecError, shipped_specs
from aidm.experiments.store import Store
from aidm.experiments.sweep import run_sweep


def __getattr__(name):
    # generated from the scenario-kind registry on every access (aidm.experiments.store)
    if name in ("SUMMARY_COLUMNS", "SUMMARY_SCHEMA"):
        from aidm.experiments import store

        return getattr(store, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Run", "expand", "sweep_seed", "SpecError", "load_spec", "parse_spec", "shipped_specs",
    "SUMMARY_COLUMNS", "SUMMARY_SCHEMA", "Store", "run_sweep",
]
