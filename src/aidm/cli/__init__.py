"""The ``aidm`` command line: a thin typed layer over the Python API.

Commands (module of ``aidm.cli`` in brackets):
  aidm simulate front-to-rear   one run: summary table, trace (Parquet), figure (PNG), record (JSON)  [simulate]
  aidm simulate lateral-incursion | intersection | benign | FILE.toml
                                the other scenarios, same outputs  [simulate, scenarios]
  aidm animate TRACE.parquet | SCENARIO ...   a video of a run (MP4, or GIF)  [animate]
  aidm bench                    compile time and wall time per driver step (JSON)  [bench]
  aidm config show              the resolved configuration, as a file ``--config`` accepts  [config]
  aidm run SPEC                 an experiment spec over local processes or Dask (resumable)  [sweep]
  aidm query "SQL"              DuckDB over a results folder (views summaries, runs)  [results]
  aidm report                   the HTML report of a results folder (aidm.viz.report)  [results]
  aidm validate                 the fidelity comparisons and their verdicts  [validate]
  aidm reproduce --profile P    run the quick, paper or sensitivity spec, then the report  [sweep]
  aidm gsa SPEC                 a global sensitivity design (Morris/Sobol) and its indices  [fit]
  aidm fit SPEC                 calibrate parameters to the human data  [fit]
  aidm identify SPEC            score candidate readings with the pre-registered loss  [identify]
  aidm sumo SCENARIO|CFG.sumocfg  aidm vehicles inside Eclipse SUMO: traces (Parquet), SUMO FCD and collisions  [sumo]

``aidm.cli.common`` holds the input handling every command shares (``InputError`` and the
one-line error with exit code 2, ``--config`` / ``--set``, number formatting, tables);
``aidm.cli.main`` assembles the application. What is not about the command line lives in the
library, where scripts and tests use it too: configuration files and ``--set`` items in
``aidm.config``, the benchmark in ``aidm.sim.benchmark``, file helpers in ``aidm.io``.

Configuration files (TOML; ``.json`` with the same structure also works, and so does the JSON
record a run writes)::

    preset = "published"          # optional; --preset wins
    variant = "full"              # optional; --variant wins
    [driver.belief]               # overrides of any parameter section of DriverParams
    n_particles = 8
    [variants.fast.planner]       # user-defined variants: named overrides, like the built-ins
    n_policies = 10

Every input is validated before anything runs; bad input prints one line
``error: <field>: <problem>`` on stderr and exits with code 2, writing nothing. Outputs are
written only at the end, each atomically.

This package imports nothing on import: ``app`` (the console script ``aidm = aidm.cli:app``)
loads ``aidm.cli.main`` and the commands on first use.
"""

from __future__ import annotations

__all__ = ["app"]


def __getattr__(name: str):
    if name == "app":
        from aidm.cli.main import app

        return app
    raise AttributeError(f"module 'aidm.cli' has no attribute {name!r}")
