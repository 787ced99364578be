"""Measurements on traces and fit statistics against human data.

Pure functions of ``aidm.sim.Trace`` objects and of per-run summary rows; nothing here knows
how a run was executed. Modules: ``front_to_rear``, ``lateral_incursion``, ``intersection``,
``responses`` (threshold response times), ``summaries`` (one summary row per run),
``statistics`` (I, JSD, Wasserstein, bootstrap, SNR), ``human`` (the shipped human data).
"""

from aidm.analysis import front_to_rear, human, intersection, lateral_incursion, responses, statistics

__all__ = ["front_to_rear", "human", "intersection", "lateral_incursion", "responses", "statistics"]
