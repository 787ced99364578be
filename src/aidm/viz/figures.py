"""Figures of one run, styled after the paper's Fig. 3a/b.

``plot_run(trace, path)`` draws a top-down view at one snapshot step (road, both vehicles, the
predicted OV particle trajectories and the planned ego trajectory) above six time series:
speed, acceleration, steering angle, lateral position, the pragmatic-value components of the
executed plan and the evidence E. Rendering uses the Agg canvas directly (no pyplot, no global
backend switch) and the PNG is written atomically (temporary file, then ``os.replace``).
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from aidm.agent import layout as L
from aidm.agent.preferences import COMPONENTS
from aidm.analysis.front_to_rear import lead_onset_step
from aidm.sim.trace import Trace
from aidm.world.road import StraightRoad

LOG10_RATE = -5.95
"""log10 lambda of the evidence accumulator (Paper Table 1); scales the component panel."""
VEHICLE_LENGTH = 4.2
VEHICLE_WIDTH = 1.72
EGO_COLOUR = "tab:blue"
OTHER_COLOUR = "tab:red"
BELIEF_COLOUR = "tab:orange"
N_PRAGMATIC = 7  # COMPONENTS[:7]; the 8th (epistemic) is not a log-preference


def snapshot_step(trace: Trace) -> int:
    """The first re-plan at or after the lead onset, else the onset, else step 0."""
    onset = lead_onset_step(trace)
    if onset is None:
        return 0
    later = np.flatnonzero(np.asarray(trace.replanned, dtype=bool)[onset:])
    return int(onset + later[0]) if later.size else int(onset)


def _default_road(trace: Trace) -> StraightRoad:
    if trace.meta.get("scenario") == "front-to-rear" and trace.meta.get("condition"):
        from aidm.world.scenario import front_to_rear

        cond = trace.meta["condition"]
        return front_to_rear(float(cond["speed"]), float(cond["gap"]), n_steps=1).road
    return StraightRoad()


def _lane_lines(road: StraightRoad) -> np.ndarray:
    """y of the markings between adjacent lanes [m]."""
    centres, _ = road.lane_arrays()
    return (centres[:-1] + centres[1:]) / 2


def _box(x: float, y: float, theta: float, length: float, width: float) -> np.ndarray:
    """(4, 2) corners of a vehicle box centred at (x, y) with heading theta."""
    c, s = np.cos(theta), np.sin(theta)
    half = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [length / 2, width / 2]
    return np.stack([x + half[:, 0] * c - half[:, 1] * s, y + half[:, 0] * s + half[:, 1] * c], axis=1)


def _draw_top_down(ax, trace: Trace, k: int, road: StraightRoad, length: float, width: float) -> None:
    ego, other = trace.ego[k], trace.other[k]
    pred = trace.predicted_ov_xy[k]  # (H, N, 2)
    plan = trace.planned_ego[k]  # (H, 5)
    xs = np.concatenate([[ego[0], other[0]], pred[..., 0].ravel(), plan[:, 0]])
    xs = xs[np.isfinite(xs)]
    x0, x1 = xs.min() - length - 3.0, xs.max() + length + 3.0
    ax.axhline(road.edge_right_y, color="k", lw=1.5)
    ax.axhline(road.edge_left_y, color="k", lw=1.5)
    for y_line in _lane_lines(road):
        ax.axhline(y_line, color="0.4", lw=1.0, ls="--")
    ax.plot(trace.ego[: k + 1, 0], trace.ego[: k + 1, 1], color=EGO_COLOUR, lw=0.8, alpha=0.5)
    ax.plot(pred[..., 0], pred[..., 1], color=OTHER_COLOUR, lw=0.5, alpha=0.25)
    ax.plot(plan[:, 0], plan[:, 1], color=EGO_COLOUR, lw=1.6, marker=".", ms=3, label="planned ego trajectory")
    ax.plot([], [], color=OTHER_COLOUR, lw=0.8, alpha=0.5, label="predicted OV particles")
    for state, colour, name in ((ego, EGO_COLOUR, "ego"), (other, OTHER_COLOUR, "lead")):
        ax.add_patch(Polygon(_box(state[0], state[1], state[2], length, width), closed=True, fc=colour, ec="k", alpha=0.8, label=name))
    ax.set_xlim(x0, x1)
    ax.set_ylim(road.edge_right_y - 0.6, road.edge_left_y + 0.6)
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
        ax.axvline(trace.t[onset], color="k", lw=0.9, ls="--")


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
      road: road to draw; default: rebuilt from ``trace.meta`` for front-to-rear runs.
      log10_rate: log10 lambda; the component panel shows -lambda x log-preference.
      evidence_threshold: re-plan threshold drawn in the evidence panel.
    Returns the path written.
    """
    path = Path(path)
    k = snapshot_step(trace) if step is None else int(step)
    if not 0 <= k < len(trace.t):
        raise ValueError(f"step: must be in [0, {len(trace.t) - 1}], got {k}")
    road = road or _default_road(trace)
    onset = lead_onset_step(trace)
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
    ax_v.plot(t, trace.other[:, 4], color=OTHER_COLOUR, lw=2.0, alpha=0.7, label="lead (true)")
    _band(ax_v, t, bm[:, L.OV_V], bs[:, L.OV_V], BELIEF_COLOUR, "lead (belief mean ± sd)")
    ax_v.set_ylabel("v [m/s]")

    ax_a.step(t, trace.action[:, 0], where="post", color=EGO_COLOUR, label="ego (executed)")
    ax_a.plot(t, trace.other[:, 5], color=OTHER_COLOUR, lw=2.0, alpha=0.7, label="lead (true)")
    _band(ax_a, t, bm[:, L.OV_A], bs[:, L.OV_A], BELIEF_COLOUR, "lead (belief mean ± sd)")
    ax_a.set_ylabel("a [m/s²]")

    ax_d.plot(t, trace.ego[:, 3], color=EGO_COLOUR, label="ego")
    ax_d.set_ylabel("steering angle δ [rad]")

    ax_y.plot(t, trace.ego[:, 1], color=EGO_COLOUR, label="ego")
    ax_y.plot(t, trace.other[:, 1], color=OTHER_COLOUR, label="lead")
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
    fig.suptitle((title or _default_title(trace)) + "   (dashed: black = lead onset, green = re-plans)", fontsize=10)

    path.parent.mkdir(parents=True, exist_ok=True)
    # Not mkstemp: its 0600 mode would survive the rename; a fresh name keeps the umask's mode.
    tmp = path.parent / f".tmp-{uuid.uuid4().hex}.png"
    try:
        fig.savefig(tmp, format="png", dpi=dpi)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _snapshot_label(trace: Trace, k: int, onset: int | None) -> str:
    if onset is not None and k >= onset and trace.replanned[k] and not np.any(trace.replanned[onset:k]):
        return ", first re-plan after onset"
    return ", lead onset" if k == onset else ""


def _default_title(trace: Trace) -> str:
    m = trace.meta
    cond = ", ".join(f"{k} {v:g}" for k, v in (m.get("condition") or {}).items())
    parts = [str(m.get("scenario", "run")), cond, f"seed {m['seed']}" if "seed" in m else ""]
    return " · ".join(p for p in parts if p)
