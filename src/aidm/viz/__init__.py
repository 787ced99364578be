"""Figures of runs (animations and the HTML report will live here too)."""

from aidm.viz.figures import plot_run, snapshot_step

__all__ = ["plot_run", "snapshot_step"]
