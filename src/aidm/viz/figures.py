"""Figures of one run, styled after the paper's Fig. 3a/b.

``plot_run(trace, path)`` draws a top-down view at one snapshot step (the scenario's road, both
vehicles as boxes with their headings, the predicted OV particle trajectories and the planned
ego trajectory) above six time series: speed, acceleration, steering angle, lateral position,
the pragmatic-value components of the executed plan and the evidence E. Rendering uses the Agg
canvas directly (no pyplot, no global backend switch) and the PNG is written atomically
(temporary file, then ``os.replace``).

The road is drawn generally (``draw_road``): the road strip and any further paved areas
(cross roads, corner fillets) in grey, the road edges (interrupted where a paved area joins),
lane lines (dashed between lanes of the same direction, solid between opposite directions),
stop lines (thick black segments) and the junction regions the norms refer to (dashed
outlines). ``aidm.viz.animation`` reuses these pieces for the videos.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path
from typing import Mapping

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from aidm.agent import layout as L
from aidm.agent.preferences import COMPONENTS
from aidm.analysis.front_to_rear import lead_onset_step
from aidm.sim.trace import Trace
from aidm.world.geometry import VEHICLE_LENGTH, VEHICLE_WIDTH
from aidm.world.road import StraightRoad, in_any

LOG10_RATE = -5.95
"""log10 lambda of the evidence accumulator (Paper Table 1); scales the component panel."""
EGO_COLOUR = "tab:blue"
OTHER_COLOUR = "tab:red"
BELIEF_COLOUR = "tab:orange"
PAVED_COLOUR = "0.88"
REGION_COLOUR = "tab:purple"
N_PRAGMATIC = 7  # COMPONENTS[:7]; the 8th (epistemic) is not a log-preference
EXTRA_COLOURS = ("tab:brown", "tab:olive", "tab:cyan", "tab:pink", "tab:gray", "goldenrod", "tab:green")
"""Colours of the other vehicles after the first (slots 1..K-1 of ``Trace.others``), in order."""


# ----------------------------------------------------------------------------- run facts


def onset_step(trace: Trace) -> int | None:
    """Step of the conflict onset: front-to-rear, the lead's braking onset (first a_OV <
    -0.1 m/s^2); other scenarios, the first step at or after ``meta["onset_time"]`` (None
    where the trace has neither)."""
    if trace.meta.get("scenario", "front-to-rear") == "front-to-rear" or trace.meta.get("onset_time") is None:
        return lead_onset_step(trace)
    later = np.flatnonzero(np.asarray(trace.t) >= float(trace.meta["onset_time"]) - 1e-9)
    return int(later[0]) if later.size else None


def onset_time(trace: Trace) -> float | None:
    """Time [s] of the conflict onset: ``meta["onset_time"]`` for scenarios other than
    front-to-rear, else the time of ``onset_step``."""
    if trace.meta.get("scenario", "front-to-rear") != "front-to-rear" and trace.meta.get("onset_time") is not None:
        return float(trace.meta["onset_time"])
    k = onset_step(trace)
    return None if k is None else float(trace.t[k])


def snapshot_step(trace: Trace) -> int:
    """The first re-plan at or after the conflict onset (``onset_step``), else the onset,
    else step 0."""
    onset = onset_step(trace)
    if onset is None:
        return 0
    later = np.flatnonzero(np.asarray(trace.replanned, dtype=bool)[onset:])
    return int(onset + later[0]) if later.size else int(onset)


def other_name(trace: Trace) -> str:
    """What the panels call the other vehicle: ``lead`` in front-to-rear runs, else ``OV``."""
    return "lead" if trace.meta.get("scenario", "front-to-rear") == "front-to-rear" else "OV"


def extra_others(trace: Trace) -> list[tuple[np.ndarray, str, str]]:
    """The other vehicles after the first, as (true states (T, 7), colour, label) per slot
    1..K-1 of ``trace.others`` (empty for a one-vehicle trace). The driver's predictions and
    belief drawn in the panels are those of the first vehicle (what the trace records)."""
    others = getattr(trace, "others", None)
    if others is None or others.ndim != 3 or others.shape[1] < 2:
        return []
    return [(others[:, k], EXTRA_COLOURS[(k - 1) % len(EXTRA_COLOURS)], f"vehicle {k + 1}") for k in range(1, others.shape[1])]


def road_of(trace: Trace) -> StraightRoad:
    """The road a trace was simulated on: ``meta["road"]`` (written by ``aidm simulate``),
    else rebuilt from the scenario name and condition by its kind's builder
    (``aidm.scenario_kinds.build_from_name``), else the default ``StraightRoad``."""
    meta = trace.meta
    if isinstance(meta.get("road"), Mapping):
        try:
            return StraightRoad.model_validate(meta["road"])
        except ValueError:
            pass
    name = str(meta.get("scenario", ""))
    cond = meta.get("condition") or {}
    try:
        from aidm import scenario_kinds

        return scenario_kinds.build_from_name(name, cond, n_steps=1).road
    except (KeyError, TypeError, ValueError):
        pass
    return StraightRoad()


def _default_road(trace: Trace) -> StraightRoad:  # the former name
    return road_of(trace)


def has_junction(road: StraightRoad) -> bool:
    """True where the road has paved areas, stop lines or regions beyond the straight strip."""
    return bool(road.paved or road.stop_lines or road.regions)


# ----------------------------------------------------------------------------- drawing pieces


def _lane_lines(road: StraightRoad) -> np.ndarray:
    """y of the markings between adjacent lanes [m]."""
    centres, _ = road.lane_arrays()
    return (centres[:-1] + centres[1:]) / 2


def _box(x: float, y: float, theta: float, length: float, width: float) -> np.ndarray:
    """(4, 2) corners of a vehicle box centred at (x, y) with heading theta."""
    c, s = np.cos(theta), np.sin(theta)
    half = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [length / 2, width / 2]
    return np.stack([x + half[:, 0] * c - half[:, 1] * s, y + half[:, 0] * s + half[:, 1] * c], axis=1)


def _nose(x: float, y: float, theta: float, length: float, width: float) -> np.ndarray:
    """(3, 2) corners of the heading marker: a triangle in the front third of the box, its tip
    at the middle of the front bumper."""
    c, s = np.cos(theta), np.sin(theta)
    local = np.array([[length / 2, 0.0], [length / 6, width * 0.32], [length / 6, -width * 0.32]])
    return np.stack([x + local[:, 0] * c - local[:, 1] * s, y + local[:, 0] * s + local[:, 1] * c], axis=1)


def draw_vehicle(ax, state, colour: str, label: str | None, length: float = VEHICLE_LENGTH, width: float = VEHICLE_WIDTH,
                 alpha: float = 0.85) -> tuple[Polygon, Polygon]:
    """A vehicle box with a white heading marker at state (x, y, theta, ...); returns the two
    patches (move them with ``place_vehicle``)."""
    box = Polygon(_box(state[0], state[1], state[2], length, width), closed=True, fc=colour, ec="k", lw=0.8,
                  alpha=alpha, label=label, zorder=5)
    nose = Polygon(_nose(state[0], state[1], state[2], length, width), closed=True, fc="white", ec="none", alpha=0.9, zorder=6)
    ax.add_patch(box)
    ax.add_patch(nose)
    return box, nose


def place_vehicle(patches: tuple[Polygon, Polygon], state, length: float = VEHICLE_LENGTH, width: float = VEHICLE_WIDTH) -> None:
    box, nose = patches
    box.set_xy(_box(state[0], state[1], state[2], length, width))
    nose.set_xy(_nose(state[0], state[1], state[2], length, width))


def view_limits(trace: Trace, road: StraightRoad, steps, length: float = VEHICLE_LENGTH, margin: float = 3.0,
                include_plans: bool = True) -> tuple[tuple[float, float], tuple[float, float]]:
    """(x limits, y limits) [m] covering both vehicles (and the planned ego trajectory) at
    ``steps``, the stop lines and the road strip between its edges."""
    steps = np.atleast_1d(np.asarray(steps, dtype=int))
    pts = [trace.ego[steps, :2], trace.other[steps, :2], *(states[steps, :2] for states, _, _ in extra_others(trace))]
    if include_plans and trace.planned_ego.size:
        pts.append(trace.planned_ego[steps][..., :2].reshape(-1, 2))
    pts += [np.array([sl.start, sl.end], dtype=float) for sl in road.stop_lines]
    p = np.concatenate(pts)
    p = p[np.all(np.isfinite(p), axis=1)]
    x0, x1 = p[:, 0].min() - length - margin, p[:, 0].max() + length + margin
    y0 = min(road.edge_right_y - 0.6, p[:, 1].min() - length / 2 - 1.0)
    y1 = max(road.edge_left_y + 0.6, p[:, 1].max() + length / 2 + 1.0)
    return (float(x0), float(x1)), (float(y0), float(y1))


def draw_road(ax, road: StraightRoad, xlim: tuple[float, float], ylim: tuple[float, float] | None = None,
              legend: bool = True) -> None:
    """Draw the road of a scenario over the x range ``xlim`` (see module doc). Regions of
    infinite extent along x are drawn over ``xlim`` widened by its length on both sides."""
    x0, x1 = xlim
    span = max(x1 - x0, 1.0)
    wide = (x0 - span, x1 + span)
    # paved area: strip and extra paved regions
    ax.add_patch(Polygon([[wide[0], road.edge_right_y], [wide[1], road.edge_right_y], [wide[1], road.edge_left_y],
                          [wide[0], road.edge_left_y]], closed=True, fc=PAVED_COLOUR, ec="none", zorder=0,
                         label="paved area" if legend and road.paved else None))
    for region in road.paved:
        ax.add_patch(Polygon(region.outline(64, wide), closed=True, fc=PAVED_COLOUR, ec="none", zorder=0))
    # road edges, interrupted where a paved area joins from outside
    xs = np.linspace(wide[0], wide[1], max(int((wide[1] - wide[0]) / 0.1), 2))
    for y_edge, outward in ((road.edge_right_y, -1.0), (road.edge_left_y, 1.0)):
        ys = np.full_like(xs, y_edge)
        joined = in_any(road.paved, xs, ys + outward * 0.05) if road.paved else np.zeros(xs.shape, dtype=bool)
        ax.plot(xs, np.where(joined, np.nan, ys), color="k", lw=1.5, zorder=1)
    # lane markings
    centres, dirs = road.lane_arrays()
    for j in range(len(centres) - 1):
        y_line = (centres[j] + centres[j + 1]) / 2
        if dirs[j] == dirs[j + 1]:
            ax.plot(wide, [y_line, y_line], color="0.35", lw=1.0, ls=(0, (6, 6)), zorder=1)
        else:
            ax.plot(wide, [y_line, y_line], color="goldenrod", lw=1.4, zorder=1)
    # junction regions
    for i, region in enumerate(road.regions):
        outline = region.outline(64, wide)
        ax.add_patch(Polygon(outline, closed=True, fc=REGION_COLOUR, ec=REGION_COLOUR, alpha=0.06, lw=0, zorder=1))
        ax.add_patch(Polygon(outline, closed=True, fill=False, ec=REGION_COLOUR, lw=0.7, ls="--", alpha=0.7, zorder=2,
                             label="junction regions" if legend and i == 0 else None))
    # stop lines
    for i, sl in enumerate(road.stop_lines):
        ax.plot([sl.start[0], sl.end[0]], [sl.start[1], sl.end[1]], color="k", lw=3.0, solid_capstyle="butt", zorder=3,
                label="stop line" if legend and i == 0 else None)
    ax.set_xlim(x0, x1)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.set_facecolor("white")


def _draw_top_down(ax, trace: Trace, k: int, road: StraightRoad, length: float, width: float) -> None:
    ego, other = trace.ego[k], trace.other[k]
    pred = trace.predicted_ov_xy[k]  # (H, N, 2)
    plan = trace.planned_ego[k]  # (H, 5)
    xlim, ylim = view_limits(trace, road, [k], length)
    if pred.size:  # show the predictions where they reach, within reason
        finite = pred[np.all(np.isfinite(pred), axis=-1)]
        if finite.size:
            xlim = (min(xlim[0], float(finite[:, 0].min()) - 1.0), max(xlim[1], float(finite[:, 0].max()) + 1.0))
    draw_road(ax, road, xlim, ylim)
    ax.plot(trace.ego[: k + 1, 0], trace.ego[: k + 1, 1], color=EGO_COLOUR, lw=0.8, alpha=0.5)
    ax.plot(trace.other[: k + 1, 0], trace.other[: k + 1, 1], color=OTHER_COLOUR, lw=0.8, alpha=0.5)
    if pred.size:
        ax.plot(pred[..., 0], pred[..., 1], color=OTHER_COLOUR, lw=0.5, alpha=0.25, zorder=3)
    if plan.size:
        ax.plot(plan[:, 0], plan[:, 1], color=EGO_COLOUR, lw=1.6, marker=".", ms=3, label="planned ego trajectory", zorder=4)
    ax.plot([], [], color=OTHER_COLOUR, lw=0.8, alpha=0.5, label=f"predicted {other_name(trace)} particles")
    draw_vehicle(ax, ego, EGO_COLOUR, "ego", length, width)
    draw_vehicle(ax, other, OTHER_COLOUR, other_name(trace), length, width)
    for states, colour, label in extra_others(trace):
        ax.plot(states[: k + 1, 0], states[: k + 1, 1], color=colour, lw=0.8, alpha=0.5)
        draw_vehicle(ax, states[k], colour, label, length, width)
    if has_junction(road):
        ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right", fontsize=7, ncol=4)


def _band(ax, t, mean, sd, colour, label):
    ax.plot(t, mean, color=colour, lw=1.0, ls="--", label=label)
    ax.fill_between(t, mean - sd, mean + sd, color=colour, alpha=0.25, lw=0)


def _mark_events(ax, trace: Trace, onset: int | None) -> None:
    for tk in trace.t[np.asarray(trace.replanned, dtype=bool)]:
        ax.axvline(tk, color="tab:green", lw=0.7, ls="--", alpha=0.7)
    if onset is not None:
        ax.axvline(onset_time(trace), color="k", lw=0.9, ls="--")


def plot_run(
    trace: Trace,
    path: str | os.PathLike,
    *,
    step: int | None = None,
    road: StraightRoad | None = None,
    log10_rate: float = LOG10_RATE,
    evidence_threshold: float = 1.0,
    vehicle_length: float = VEHICLE_LENGTH,
    vehicle_width: float = VEHICLE_WIDTH,
    title: str | None = None,
    dpi: int = 120,
) -> Path:
    """Write the Fig. 3a/b-style figure of ``trace`` to ``path`` (PNG) atomically.

    Args:
      trace: the run; uses t (T,), ego (T, 5), other (T, 7), action (T, 2), evidence (T,),
        replanned (T,), components_executed (T, 8), belief_mean/belief_sd (T, 12),
        predicted_ov_xy (T, H, N, 2) and planned_ego (T, H, 5).
      step: snapshot step of the top-down view; default ``snapshot_step(trace)``.
      road: road to draw; default ``road_of(trace)`` (``meta["road"]``, or rebuilt from the
        scenario name for the registry scenarios).
      log10_rate: log10 lambda; the component panel shows -lambda x log-preference.
      evidence_threshold: re-plan threshold drawn in the evidence panel.
    Returns the path written.
    """
    path = Path(path)
    k = snapshot_step(trace) if step is None else int(step)
    if not 0 <= k < len(trace.t):
        raise ValueError(f"step: must be in [0, {len(trace.t) - 1}], got {k}")
    road = road or road_of(trace)
    onset = onset_step(trace)
    ov = other_name(trace)
    t = trace.t
    bm, bs = trace.belief_mean, trace.belief_sd

    fig = Figure(figsize=(12, 12.5), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(4, 2, height_ratios=[1.25, 1, 1, 1])
    top = fig.add_subplot(grid[0, :])
    _draw_top_down(top, trace, k, road, vehicle_length, vehicle_width)
    top.set_title(f"t = {t[k]:.1f} s (step {k}{_snapshot_label(trace, k, onset)})", fontsize=9)

    ax_v, ax_a, ax_d, ax_y, ax_c, ax_e = (fig.add_subplot(grid[1 + i // 2, i % 2]) for i in range(6))

    ax_v.plot(t, trace.ego[:, 4], color=EGO_COLOUR, label="ego")
    ax_v.plot(t, trace.other[:, 4], color=OTHER_COLOUR, lw=2.0, alpha=0.7, label=f"{ov} (true)")
    _band(ax_v, t, bm[:, L.OV_V], bs[:, L.OV_V], BELIEF_COLOUR, f"{ov} (belief mean ± sd)")
    for states, colour, label in extra_others(trace):
        ax_v.plot(t, states[:, 4], color=colour, lw=1.2, alpha=0.8, label=f"{label} (true)")
    ax_v.set_ylabel("v [m/s]")

    ax_a.step(t, trace.action[:, 0], where="post", color=EGO_COLOUR, label="ego (executed)")
    ax_a.plot(t, trace.other[:, 5], color=OTHER_COLOUR, lw=2.0, alpha=0.7, label=f"{ov} (true)")
    _band(ax_a, t, bm[:, L.OV_A], bs[:, L.OV_A], BELIEF_COLOUR, f"{ov} (belief mean ± sd)")
    ax_a.set_ylabel("a [m/s²]")

    ax_d.plot(t, trace.ego[:, 3], color=EGO_COLOUR, label="ego")
    ax_d.set_ylabel("steering angle δ [rad]")

    ax_y.plot(t, trace.ego[:, 1], color=EGO_COLOUR, label="ego")
    ax_y.plot(t, trace.other[:, 1], color=OTHER_COLOUR, label=ov)
    for states, colour, label in extra_others(trace):
        ax_y.plot(t, states[:, 1], color=colour, label=label)
    for y_line in _lane_lines(road):
        ax_y.axhline(y_line, color="0.4", lw=0.8, ls="--")
    ax_y.set_ylabel("lateral position y [m]")

    scaled = -(10.0**log10_rate) * np.asarray(trace.components_executed)[:, :N_PRAGMATIC]
    positive = [i for i in range(N_PRAGMATIC) if np.any(scaled[:, i] > 0)]
    for i in positive:
        ax_c.plot(t, np.where(scaled[:, i] > 0, scaled[:, i], np.nan), lw=1.0, label=COMPONENTS[i])
    if positive:
        ax_c.set_yscale("log")
    ax_c.set_ylabel("−λ · log-preference (executed plan)")

    ax_e.plot(t, trace.evidence, color="k", label="evidence E")
    ax_e.axhline(evidence_threshold, color="tab:purple", lw=0.9, ls=":", label="threshold")
    ax_e.set_ylabel("E")

    for ax in (ax_v, ax_a, ax_d, ax_y, ax_c, ax_e):
        _mark_events(ax, trace, onset)
        ax.axvline(t[k], color="0.6", lw=3, alpha=0.3)
        ax.set_xlim(t[0], t[-1] + trace.dt)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    for ax in (ax_c, ax_e):
        ax.set_xlabel("t [s]")
    onset_name = "lead onset" if ov == "lead" else "conflict onset"
    fig.suptitle((title or _default_title(trace)) + f"   (dashed: black = {onset_name}, green = re-plans)", fontsize=10)
    save_figure_atomic(fig, path, dpi=dpi)
    return path


def save_figure_atomic(fig: Figure, path: Path, dpi: int = 120) -> None:
    """Save ``fig`` as PNG to ``path`` through a temporary file in the same folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    # Not mkstemp: its 0600 mode would survive the rename; a fresh name keeps the umask's mode.
    tmp = path.parent / f".tmp-{uuid.uuid4().hex}.png"
    try:
        fig.savefig(tmp, format="png", dpi=dpi)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _snapshot_label(trace: Trace, k: int, onset: int | None) -> str:
    if onset is not None and k >= onset and trace.replanned[k] and not np.any(trace.replanned[onset:k]):
        return ", first re-plan after onset"
    return (", lead onset" if other_name(trace) == "lead" else ", conflict onset") if k == onset else ""


def _default_title(trace: Trace) -> str:
    m = trace.meta
    cond = ", ".join(f"{k} {v:g}" for k, v in (m.get("condition") or {}).items() if isinstance(v, (int, float)))
    parts = [str(m.get("scenario", "run")), cond, f"seed {m['seed']}" if "seed" in m else ""]
    return " · ".join(p for p in parts if p)
