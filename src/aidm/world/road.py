"""Road and junction description as data (right-hand traffic, y positive to the left).

The ego's road is a ``StraightRoad`` along the x axis: lanes (centre line y and direction of
travel) between two road edges. It is what a scenario hands the driver for its lateral
preferences, and what the world uses for the road-departure test on true states
(docs/model.md §0.4).

Junctions are described by optional extras on the same road:

- ``paved``: further paved areas (cross roads, corner fillets), as regions; the paved area of
  the whole plan is the road strip between the edges plus these regions;
- ``stop_lines``: named stop (yield) lines, each a segment with the heading of the traffic that
  must stop at it; a stop line must lie on the paved area;
- ``regions``: named regions of the junction plan (the turning corridor, the ego's carriageway,
  ...), which norms refer to by name.

Regions are rectangles, bands (infinite strips along x), polygons, annular sectors
(``arc_band``) and corner fillets (``fillet``). Every region answers ``contains(x, y, xp)`` with array operations of ``xp``
(NumPy by default; the driver passes ``jax.numpy`` when it compiles the norms), so one
implementation serves the world, the norms and the figures. The driver's lateral preference
uses only the lanes and the two edges.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import Field, field_validator, model_validator

from aidm._model import StrictModel, param
from aidm.world.geometry import HALF_LANE_WIDTH, LANE_WIDTH

Point = tuple[float, float]


class Lane(StrictModel):
    """One lane of a straight road."""

    centre_y: float = param(0.0, "m", "scenario", "lateral position of the lane centre line")
    direction: Literal[1, -1] = param(1, "-", "scenario", "+1 travels toward +x (the ego's direction), -1 opposite")


# ------------------------------------------------------------------------------------------
# Regions
# ------------------------------------------------------------------------------------------


class Rect(StrictModel):
    """Axis-aligned rectangle x_min <= x <= x_max, y_min <= y <= y_max."""

    kind: Literal["rect"] = "rect"
    name: str = param("", "-", "scenario", "name other parts of the scenario refer to (optional)")
    x_min: float = param(..., "m", "scenario", "smallest x")
    x_max: float = param(..., "m", "scenario", "largest x")
    y_min: float = param(..., "m", "scenario", "smallest y")
    y_max: float = param(..., "m", "scenario", "largest y")

    @model_validator(mode="after")
    def _check(self) -> "Rect":
        if not (self.x_min < self.x_max and self.y_min < self.y_max):
            raise ValueError(f"rect {self.name!r}: needs x_min < x_max and y_min < y_max")
        return self

    def contains(self, x, y, xp=np):
        return (x >= self.x_min) & (x <= self.x_max) & (y >= self.y_min) & (y <= self.y_max)

    def grown(self, margin: float, name: str = "") -> "Rect":
        return Rect(name=name, x_min=self.x_min - margin, x_max=self.x_max + margin, y_min=self.y_min - margin, y_max=self.y_max + margin)

    def outline(self, n: int = 0, x_range: tuple[float, float] | None = None) -> np.ndarray:
        return np.array([[self.x_min, self.y_min], [self.x_max, self.y_min], [self.x_max, self.y_max], [self.x_min, self.y_max]])


class Band(StrictModel):
    """Strip along the whole x axis: y_min <= y <= y_max (e.g. a carriageway of the straight road)."""

    kind: Literal["band"] = "band"
    name: str = param("", "-", "scenario", "name other parts of the scenario refer to (optional)")
    y_min: float = param(..., "m", "scenario", "smallest y")
    y_max: float = param(..., "m", "scenario", "largest y")

    @model_validator(mode="after")
    def _check(self) -> "Band":
        if not self.y_min < self.y_max:
            raise ValueError(f"band {self.name!r}: needs y_min < y_max")
        return self

    def contains(self, x, y, xp=np):
        return (y >= self.y_min) & (y <= self.y_max) & xp.isfinite(x)

    def grown(self, margin: float, name: str = "") -> "Band":
        return Band(name=name, y_min=self.y_min - margin, y_max=self.y_max + margin)

    def outline(self, n: int = 0, x_range: tuple[float, float] | None = None) -> np.ndarray:
        x0, x1 = x_range or (-1e3, 1e3)
        return np.array([[x0, self.y_min], [x1, self.y_min], [x1, self.y_max], [x0, self.y_max]])


class Polygon(StrictModel):
    """Simple polygon (vertices in order, not repeated; convex or not)."""

    kind: Literal["polygon"] = "polygon"
    name: str = param("", "-", "scenario", "name other parts of the scenario refer to (optional)")
    vertices: tuple[Point, ...] = param(..., "m", "scenario", "corner points (x, y), in order")

    @field_validator("vertices")
    @classmethod
    def _check(cls, v):
        if len(v) < 3:
            raise ValueError(f"a polygon needs at least 3 vertices, got {len(v)}")
        return v

    def contains(self, x, y, xp=np):
        """Crossing-number test (points exactly on an edge may go either way)."""
        vx = xp.asarray([p[0] for p in self.vertices])
        vy = xp.asarray([p[1] for p in self.vertices])
        wx, wy = xp.roll(vx, -1), xp.roll(vy, -1)
        xe, ye = x[..., None], y[..., None]
        straddles = (vy > ye) != (wy > ye)
        dy = xp.where(wy == vy, 1.0, wy - vy)
        x_cross = vx + (ye - vy) * (wx - vx) / dy
        hits = straddles & (xe < x_cross)
        return (xp.sum(hits, axis=-1) % 2) == 1

    def outline(self, n: int = 0, x_range: tuple[float, float] | None = None) -> np.ndarray:
        return np.array(self.vertices, dtype=float)


class ArcBand(StrictModel):
    """Annular sector: r_inner <= |p - centre| <= r_outer, polar angle swept counter-clockwise
    from angle_start to angle_end [rad]. A curved lane corridor (e.g. a turning path)."""

    kind: Literal["arc_band"] = "arc_band"
    name: str = param("", "-", "scenario", "name other parts of the scenario refer to (optional)")
    centre: Point = param(..., "m", "scenario", "centre (x, y) of the arcs")
    r_inner: float = param(..., "m", "scenario", "inner radius", ge=0)
    r_outer: float = param(..., "m", "scenario", "outer radius", gt=0)
    angle_start: float = param(..., "rad", "scenario", "polar angle where the sector starts")
    angle_end: float = param(..., "rad", "scenario", "polar angle where it ends (counter-clockwise from angle_start)")

    @model_validator(mode="after")
    def _check(self) -> "ArcBand":
        if not self.r_inner < self.r_outer:
            raise ValueError(f"arc_band {self.name!r}: needs r_inner < r_outer")
        return self

    @property
    def sweep(self) -> float:
        s = (self.angle_end - self.angle_start) % (2 * math.pi)
        return 2 * math.pi if s == 0 else s

    def contains(self, x, y, xp=np):
        dx, dy = x - self.centre[0], y - self.centre[1]
        r2 = dx * dx + dy * dy
        ang = xp.mod(xp.arctan2(dy, dx) - self.angle_start, 2 * math.pi)
        return (r2 >= self.r_inner**2) & (r2 <= self.r_outer**2) & (ang <= self.sweep + 1e-12)

    def grown(self, margin: float, name: str = "") -> "ArcBand":
        """Radially widened by ``margin``; the angular ends are extended by margin / r_inner."""
        r_in = max(self.r_inner - margin, 0.0)
        extra = margin / max(r_in, 1e-9) if r_in > 0 else math.pi
        return ArcBand(name=name, centre=self.centre, r_inner=r_in, r_outer=self.r_outer + margin,
                       angle_start=self.angle_start - extra, angle_end=self.angle_end + extra)

    def outline(self, n: int = 32, x_range: tuple[float, float] | None = None) -> np.ndarray:
        a = self.angle_start + np.linspace(0.0, self.sweep, max(n, 2))
        cx, cy = self.centre
        outer = np.stack([cx + self.r_outer * np.cos(a), cy + self.r_outer * np.sin(a)], axis=1)
        inner = np.stack([cx + self.r_inner * np.cos(a[::-1]), cy + self.r_inner * np.sin(a[::-1])], axis=1)
        return np.concatenate([outer, inner])


class Fillet(StrictModel):
    """Paved corner fillet (curb return) between two perpendicular roads: the part of the
    square with corner ``corner`` and side ``radius``, extending in direction ``quadrant``
    (sx, sy) from it, that lies outside the curb circle of that radius (centred at
    corner + radius (sx, sy)). ``corner`` is where the two road edges would meet."""

    kind: Literal["fillet"] = "fillet"
    name: str = param("", "-", "scenario", "name other parts of the scenario refer to (optional)")
    corner: Point = param(..., "m", "scenario", "meeting point (x, y) of the two road edges")
    radius: float = param(..., "m", "scenario", "curb-return radius", gt=0)
    quadrant: tuple[Literal[1, -1], Literal[1, -1]] = param(..., "-", "scenario", "direction (sx, sy) of the fillet from the corner")

    def contains(self, x, y, xp=np):
        (cx, cy), (sx, sy), r = self.corner, self.quadrant, self.radius
        u, v = sx * (x - cx), sy * (y - cy)
        return (u >= 0) & (u <= r) & (v >= 0) & (v <= r) & ((u - r) ** 2 + (v - r) ** 2 >= r * r)

    def outline(self, n: int = 32, x_range: tuple[float, float] | None = None) -> np.ndarray:
        (cx, cy), (sx, sy), r = self.corner, self.quadrant, self.radius
        a = np.linspace(0.0, math.pi / 2, max(n, 2))
        # curb arc from (cx, cy + sy r) to (cx + sx r, cy), around (cx + sx r, cy + sy r)
        arc = np.stack([cx + sx * r * (1 - np.cos(a)), cy + sy * r * (1 - np.sin(a))], axis=1)[::-1]
        return np.concatenate([[[cx, cy]], arc])


Region = Annotated[Union[Rect, Band, Polygon, ArcBand, Fillet], Field(discriminator="kind")]


def in_any(regions, x, y, xp=np):
    """True where (x, y) lies in at least one of ``regions``; shape of ``x``."""
    out = xp.zeros(xp.shape(x), dtype=bool)
    for r in regions:
        out = out | r.contains(x, y, xp)
    return out


def fillet(corner: Point, radius: float, quadrant: tuple[int, int], name: str = "") -> Fillet:
    """Shorthand for ``Fillet``."""
    return Fillet(name=name, corner=corner, radius=radius, quadrant=quadrant)


# ------------------------------------------------------------------------------------------
# Stop lines
# ------------------------------------------------------------------------------------------


class StopLine(StrictModel):
    """A stop (yield) line: a segment and the heading of the traffic that must stop behind it.

    A vehicle has passed the line when its front bumper is beyond the line's infinite
    extension in the direction ``heading`` (half-plane test).
    """

    name: str = param(..., "-", "scenario", "name the norms refer to")
    start: Point = param(..., "m", "scenario", "one end (x, y)")
    end: Point = param(..., "m", "scenario", "other end (x, y)")
    heading: float = param(..., "rad", "scenario", "direction of travel of the traffic that must stop (pi/2 = toward +y)")

    @model_validator(mode="after")
    def _check(self) -> "StopLine":
        if self.start == self.end:
            raise ValueError(f"stop line {self.name!r}: start and end coincide")
        return self

    def beyond(self, x, y, xp=np):
        """Signed distance [m] of (x, y) past the line along ``heading`` (> 0: past it)."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        return (x - self.start[0]) * c + (y - self.start[1]) * s


# ------------------------------------------------------------------------------------------
# The road
# ------------------------------------------------------------------------------------------


class StraightRoad(StrictModel):
    """Lanes of equal width between two road edges, plus optional junction data."""

    lane_width: float = param(LANE_WIDTH, "m", "Paper Table 1", "lane width w", gt=0)
    lanes: tuple[Lane, ...] = param((Lane(),), "-", "scenario", "lanes, any order")
    edge_right_y: float = param(-HALF_LANE_WIDTH, "m", "Code via Review", "right road edge (smaller y)")
    edge_left_y: float = param(5.475, "m", "Code via Review", "left road edge (larger y)")
    paved: tuple[Region, ...] = param((), "-", "scenario", "paved areas beyond the road strip (cross roads, corner fillets)")
    stop_lines: tuple[StopLine, ...] = param((), "-", "scenario", "named stop / yield lines; each must lie on the paved area")
    regions: tuple[Region, ...] = param((), "-", "scenario", "named regions of the junction plan that norms refer to")

    @model_validator(mode="after")
    def _check_geometry(self) -> "StraightRoad":
        if not self.lanes:
            raise ValueError("road needs at least one lane")
        order = np.argsort([lane.centre_y for lane in self.lanes], kind="stable")
        c = np.array([self.lanes[i].centre_y for i in order])
        for j in range(len(c) - 1):
            if c[j + 1] - c[j] < self.lane_width - 1e-9:
                raise ValueError(
                    f"lanes overlap: lanes[{order[j]}] (centre y = {c[j]:g} m) and lanes[{order[j + 1]}] "
                    f"(centre y = {c[j + 1]:g} m) are {c[j + 1] - c[j]:g} m apart, closer than the lane width {self.lane_width:g} m"
                )
        if self.edge_right_y >= self.edge_left_y:
            raise ValueError("edge_right_y must be smaller than edge_left_y")
        half = self.lane_width / 2
        if c[0] - half < self.edge_right_y - 1e-9 or c[-1] + half > self.edge_left_y + 1e-9:
            raise ValueError("a lane lies partly outside the road edges")
        names = [r.name for r in self.regions]
        if any(not n for n in names):
            raise ValueError("every entry of regions needs a name")
        for kind, ns in (("region", names), ("stop line", [s.name for s in self.stop_lines])):
            dup = sorted({n for n in ns if ns.count(n) > 1})
            if dup:
                raise ValueError(f"duplicate {kind} name(s): {', '.join(dup)}")
        for sl in self.stop_lines:
            for end_name, (px, py) in (("start", sl.start), ("end", sl.end)):
                if not bool(self.on_paved(np.array(px), np.array(py))):
                    raise ValueError(
                        f"stop line {sl.name!r} lies off the road: its {end_name} ({px:g}, {py:g}) is outside the paved area "
                        f"(road strip y in [{self.edge_right_y:g}, {self.edge_left_y:g}] m and the {len(self.paved)} paved region(s))"
                    )
        return self

    # --- geometry queries -----------------------------------------------------------------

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

    def strip(self, name: str = "carriageway") -> Band:
        """The road strip between the two edges as a region."""
        return Band(name=name, y_min=self.edge_right_y, y_max=self.edge_left_y)

    def paved_area(self) -> tuple[Region, ...]:
        """Regions whose union is the paved area: the road strip plus ``paved``."""
        return (self.strip("road"),) + tuple(self.paved)

    def on_paved(self, x, y, xp=np):
        return in_any(self.paved_area(), x, y, xp)

    def region(self, name: str) -> Region:
        for r in self.regions:
            if r.name == name:
                return r
        if name == "carriageway":
            return self.strip()
        raise KeyError(name)

    def stop_line(self, name: str) -> StopLine:
        for s in self.stop_lines:
            if s.name == name:
                return s
        raise KeyError(name)
