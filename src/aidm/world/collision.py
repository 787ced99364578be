"""Oriented-rectangle overlap (separating-axis test) on true vehicle states.

Outcome definition of a collision (spec/experiments.md §6.1e recommendation): the two
length x width boxes, centred at the vehicles' reference points and rotated by their
headings, overlap. The agent's 1.15-inflated box is agent-side and not used here.
"""

from __future__ import annotations

import numpy as np


def box_corners(x: float, y: float, theta: float, length: float, width: float) -> np.ndarray:
    """(4, 2) corners of an oriented box, counter-clockwise."""
    c, s = np.cos(theta), np.sin(theta)
    hl, hw = length / 2, width / 2
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.array([x, y])


def boxes_overlap(a: np.ndarray, b: np.ndarray, length: float, width: float) -> bool:
    """True if boxes of states ``a`` and ``b`` (each ``x, y, theta, ...``) overlap."""
    ca = box_corners(a[0], a[1], a[2], length, width)
    cb = box_corners(b[0], b[1], b[2], length, width)
    for corners in (ca, cb):
        for i in range(2):
            edge = corners[i + 1] - corners[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = ca @ axis, cb @ axis
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True
