"""Straight multi-lane road along the x axis (right-hand traffic, y positive to the left).

A road is data: lanes (centre line y and direction of travel) and the two road edges. It is
what a scenario hands the driver for its lateral preferences, and what the world uses for the
road-departure test on true states (spec/experiments.md §2.1).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import model_validator

from aidm._model import StrictModel, param


class Lane(StrictModel):
    """One lane of a straight road."""

    centre_y: float = param(0.0, "m", "scenario", "lateral position of the lane centre line")
    direction: Literal[1, -1] = param(1, "-", "scenario", "+1 travels toward +x (the ego's direction), -1 opposite")


class StraightRoad(StrictModel):
    """Lanes of equal width between two road edges."""

    lane_width: float = param(3.65, "m", "Paper Table 1", "lane width w", gt=0)
    lanes: tuple[Lane, ...] = param((Lane(),), "-", "scenario", "lanes, any order")
    edge_right_y: float = param(-1.825, "m", "Code via Review", "right road edge (smaller y)")
    edge_left_y: float = param(5.475, "m", "Code via Review", "left road edge (larger y)")

    @model_validator(mode="after")
    def _check_geometry(self) -> "StraightRoad":
        if not self.lanes:
            raise ValueError("road needs at least one lane")
        c = np.sort([lane.centre_y for lane in self.lanes])
        if len(c) > 1 and np.min(np.diff(c)) < self.lane_width - 1e-9:
            raise ValueError(
                f"lanes overlap: centre lines closer than the lane width {self.lane_width} m"
            )
        if self.edge_right_y >= self.edge_left_y:
            raise ValueError("edge_right_y must be smaller than edge_left_y")
        half = self.lane_width / 2
        if c[0] - half < self.edge_right_y - 1e-9 or c[-1] + half > self.edge_left_y + 1e-9:
            raise ValueError("a lane lies partly outside the road edges")
        return self

    def lane_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(centres (L,), directions (L,)) sorted by centre."""
        order = np.argsort([lane.centre_y for lane in self.lanes])
        centres = np.array([self.lanes[i].centre_y for i in order], dtype=float)
        dirs = np.array([self.lanes[i].direction for i in order], dtype=float)
        return centres, dirs

    def departed(self, y: np.ndarray, vehicle_width: float) -> np.ndarray:
        """True where the body (centre y, width d) crosses a road edge; shape of ``y``."""
        y = np.asarray(y)
        return (y - vehicle_width / 2 < self.edge_right_y) | (y + vehicle_width / 2 > self.edge_left_y)
