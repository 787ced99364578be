"""Measurements on traces: response times, outcome classes (and, later, fit statistics).

Pure functions of ``aidm.sim.Trace`` objects; nothing here knows how a run was executed.
"""

from aidm.analysis import front_to_rear

__all__ = ["front_to_rear"]
