"""Static occluders and the line-of-sight test (issue 25, docs/scenarios.md "Occluded crossing").

An ``Occluder`` is an axis-aligned rectangle on or beside the road (a parked bus or truck) that
blocks sight but is not itself a road user the driver predicts. Visibility is **binary** and
is decided for one point of the target (its centre): the target is visible from the eye point
when the segment eye -> target centre does not cross any occluder (slab test of a segment
against an axis-aligned rectangle). A pedestrian's body (0.5 m) is small against the
distances at which its line of sight opens (tens of metres), so a graded share of the body
would change the first-visible time by well under one 0.2-s step; binary keeps the test one
cheap vectorised expression that the planner evaluates for every (policy, step, particle).

``visible`` works on NumPy and on JAX arrays (``xp``), elementwise over broadcast shapes.

``HiddenPrior`` is scenario data like the other vehicles' norms: what the driver expects of a
road user that may be hidden (used by ``aidm.agent.hidden``).

Eye point: the driver's eye sits ``eye_forward`` [m] ahead of and ``eye_left`` [m] to the left
of the ego's centre, in the ego frame (``eye_point``).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field, model_validator

from aidm._model import StrictModel, param

PARALLEL_EPS = 1e-12
"""|direction| below this is treated as parallel to an axis in the slab test (a zero segment
component: the segment lies inside or outside that slab for its whole length)."""


class Occluder(StrictModel):
    """A static sight-blocking rectangle x_min <= x <= x_max, y_min <= y <= y_max [m]."""

    name: str = param("occluder", "-", "scenario", "label (e.g. 'bus')")
    x_min: float = param(..., "m", "scenario", "smallest x of the rectangle")
    x_max: float = param(..., "m", "scenario", "largest x of the rectangle")
    y_min: float = param(..., "m", "scenario", "smallest y of the rectangle")
    y_max: float = param(..., "m", "scenario", "largest y of the rectangle")

    @model_validator(mode="after")
    def _check(self) -> "Occluder":
        if not self.x_max > self.x_min:
            raise ValueError(f"occluder {self.name!r}: length x_max - x_min = {self.x_max - self.x_min:g} m must be > 0")
        if not self.y_max > self.y_min:
            raise ValueError(f"occluder {self.name!r}: width y_max - y_min = {self.y_max - self.y_min:g} m must be > 0")
        return self

    def as_array(self) -> np.ndarray:
        """(4,) x_min, x_max, y_min, y_max."""
        return np.array([self.x_min, self.x_max, self.y_min, self.y_max], dtype=float)


class HiddenPrior(StrictModel):
    """What the driver expects of a road user that may be hidden (``aidm.agent.hidden``); every
    value is our choice (the paper's Supplementary demonstration is not available, issue 25)."""

    region: Occluder = Field(description="where the road user may wait unseen (a rectangle [m])")
    presence_prior: float = param(0.5, "-", "our choice (maximal uncertainty)", "prior probability that someone is there",
                                  gt=0, lt=1)
    heading: float = param(math.pi / 2, "rad", "our choice (crossing toward +y)", "walking direction")
    walking_speed: float = param(1.4, "m/s", "our choice (typical adult walking speed)", "mean walking speed", gt=0)
    walking_speed_sd: float = param(0.2, "m/s", "our choice", "sd of the walking speed", ge=0)
    min_walking_speed: float = param(0.5, "m/s", "our choice", "slowest walking speed drawn", gt=0)
    step_out_rate: float = param(0.25, "1/s", "our choice (mean wait 4 s)", "hazard rate of stepping out", ge=0)
    occluded_noise_factor: float = param(1e8, "-", "our choice (no information)", "sd multiplier of a hidden particle", gt=1)
    eye_forward: float = param(0.0, "m", "our choice", "driver's eye ahead of the vehicle centre")
    eye_left: float = param(0.4, "m", "our choice (left seat, right-hand traffic)", "driver's eye left of the vehicle centre")
    epistemic_particles: int = param(30, "-", "our choice (cost: N^2 per policy and step)",
                                     "particles of the per-policy epistemic estimator", ge=2)
    body_length: float = param(0.5, "m", "our choice", "pedestrian body extent along its heading", gt=0)
    body_width: float = param(0.6, "m", "our choice", "pedestrian body extent across its heading", gt=0)


def occluder_array(occluders) -> np.ndarray:
    """(B, 4) rows x_min, x_max, y_min, y_max of a sequence of ``Occluder`` (B may be 0)."""
    return np.array([o.as_array() for o in occluders], dtype=float).reshape(-1, 4)


def eye_point(x, y, theta, eye_forward: float, eye_left: float, xp=np):
    """(eye x, eye y) [m] of an ego at centre (x, y) with heading theta [rad]; elementwise."""
    c, s = xp.cos(theta), xp.sin(theta)
    return x + eye_forward * c - eye_left * s, y + eye_forward * s + eye_left * c


def _blocked_by(ex, ey, tx, ty, box, xp):
    """True where the segment (ex, ey) -> (tx, ty) crosses the rectangle ``box`` (4,)."""
    dx, dy = tx - ex, ty - ey
    t_lo, t_hi = 0.0, 1.0
    for d, p, lo, hi in ((dx, ex, box[0], box[1]), (dy, ey, box[2], box[3])):
        parallel = xp.abs(d) < PARALLEL_EPS
        d_safe = xp.where(parallel, 1.0, d)
        t1, t2 = (lo - p) / d_safe, (hi - p) / d_safe
        near, far = xp.minimum(t1, t2), xp.maximum(t1, t2)
        inside = (p >= lo) & (p <= hi)
        # a parallel segment is inside the slab for all t or for none
        near = xp.where(parallel, xp.where(inside, -xp.inf, xp.inf), near)
        far = xp.where(parallel, xp.where(inside, xp.inf, -xp.inf), far)
        t_lo, t_hi = xp.maximum(t_lo, near), xp.minimum(t_hi, far)
    return t_lo <= t_hi


def visible(ex, ey, tx, ty, boxes, xp=np):
    """True where the target point (tx, ty) is in sight of the eye (ex, ey) [m].

    ``boxes``: (B, 4) occluder rectangles (``occluder_array``), a static NumPy array (the loop
    over occluders is unrolled); with B = 0 everything is visible. Shapes broadcast.
    """
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
    out = xp.ones(xp.broadcast_shapes(xp.shape(ex), xp.shape(ey), xp.shape(tx), xp.shape(ty)), dtype=bool)
    for b in boxes:
        out = out & ~_blocked_by(ex, ey, tx, ty, b, xp)
    return out
