"""Oriented-rectangle overlap (separating-axis test) on true vehicle states.

Outcome definition of a collision (our choice, docs/model.md §0.7; the sources give none): the two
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
    return bodies_overlap(a, (length, width), b, (length, width))


def bodies_overlap(a: np.ndarray, a_size: tuple[float, float], b: np.ndarray, b_size: tuple[float, float]) -> bool:
    """True if the bodies of states ``a`` and ``b`` (each ``x, y, theta, ...``), of sizes
    (length, width) [m] each, overlap (separating axes; e.g. a pedestrian against a car)."""
    ca = box_corners(a[0], a[1], a[2], *a_size)
    cb = box_corners(b[0], b[1], b[2], *b_size)
    for corners in (ca, cb):
        for i in range(2):
            edge = corners[i + 1] - corners[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = ca @ axis, cb @ axis
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (P,) of points p (P, 2) to the segment a-b."""
    ab = b - a
    f = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + f[:, None] * ab), axis=1)


def box_distance(a: np.ndarray, b: np.ndarray, length: float, width: float) -> float:
    """Shortest distance [m] between the bodies of states ``a`` and ``b`` (each ``x, y,
    theta, ...``), 0 when the boxes overlap."""
    return bodies_distance(a, (length, width), b, (length, width))


def bodies_distance(a: np.ndarray, a_size: tuple[float, float], b: np.ndarray, b_size: tuple[float, float]) -> float:
    """``box_distance`` for two bodies of sizes (length, width) [m] each."""
    if bodies_overlap(a, a_size, b, b_size):
        return 0.0
    ca = box_corners(a[0], a[1], a[2], *a_size)
    cb = box_corners(b[0], b[1], b[2], *b_size)
    best = np.inf
    for p, q in ((ca, cb), (cb, ca)):
        for i in range(4):
            best = min(best, float(_point_segment_distance(p, q[i], q[(i + 1) % 4]).min()))
    return best


def time_to_collision(a: np.ndarray, b: np.ndarray, length: float, width: float) -> float:
    """Time [s] until the boxes of ``a`` and ``b`` (states ``x, y, theta, delta, v, ...``)
    first overlap if both keep their heading and speed (constant velocity v (cos theta,
    sin theta)); 0 if they overlap now, inf if they never do. Exact: with the headings fixed
    the separating axes are fixed, and on each the centre gap changes linearly in time, so
    the boxes overlap on the intersection of one time interval per axis."""
    lo, hi = 0.0, np.inf
    va = a[4] * np.array([np.cos(a[2]), np.sin(a[2])])
    vb = b[4] * np.array([np.cos(b[2]), np.sin(b[2])])
    dp = np.array([b[0] - a[0], b[1] - a[1]])
    dv = vb - va
    hl, hw = length / 2, width / 2
    for th in (a[2], a[2] + np.pi / 2, b[2], b[2] + np.pi / 2):
        u = np.array([np.cos(th), np.sin(th)])
        reach = sum(hl * abs(np.cos(h - th)) + hw * abs(np.sin(h - th)) for h in (a[2], b[2]))
        s0, ds = float(dp @ u), float(dv @ u)
        if abs(ds) < 1e-12:
            if abs(s0) >= reach:
                return float("inf")
            continue
        t1, t2 = sorted(((-reach - s0) / ds, (reach - s0) / ds))
        lo, hi = max(lo, t1), min(hi, t2)
        if lo >= hi:
            return float("inf")
    return float(lo)
