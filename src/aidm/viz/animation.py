"""Videos of one run, like the paper's supplementary movies: ``animate_run(trace, path)``.

Each frame is one simulation step k (``fps = 5`` plays a 0.2 s-step run in real time):

- top row: the top-down view (the scenario's road with its stop lines and junction regions,
  ``aidm.viz.figures.draw_road``; both vehicles as boxes with their headings and their paths so
  far; where the trace has them, the other vehicle's predicted particle trajectories, the
  driver's belief particles of its position and the driver's planned trajectory), and beside
  it the evidence bar, filled to E_k, with the re-plan threshold marked (green on a re-plan
  step). A trace without predicted particles (``aidm simulate`` without ``--particles``) or
  without plans (a sweep's stored trace) still animates; a note in the view says what it lacks;
- bottom row: time series of speed, acceleration and steering angle over the whole run, drawn
  solid up to t_k with a moving time cursor.

The view is fixed for the whole run (both vehicles and the plans at every step). Straight roads
are drawn with an exaggerated lateral scale, junctions at equal scale.

Frames are rendered with the Agg canvas (no pyplot) into a 12.8 x 7.2 in figure (1280 x 720
pixels at ``dpi = 100``; sizes are padded to multiples of 16 for the encoder). MP4 (H.264)
goes through the ffmpeg binary of ``imageio-ffmpeg`` (``imageio.v2.get_writer``); GIF through
Pillow. Either is written to a temporary file in the target folder and renamed into place.

``load_trace(path)`` reads a trace Parquet file back into a ``Trace``, with the particle
arrays where the file has them (``Trace.to_parquet(path, particles=True)``, ``aidm simulate
... --particles``).
"""

from __future__ import annotations

import contextlib
import json
import os
import uuid
import warnings
from pathlib import Path
from typing import Iterator

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from aidm.agent import layout as L
from aidm.agent.preferences import COMPONENTS
from aidm.sim.trace import STATE_NAMES, Trace
from aidm.viz import figures as F
from aidm.world.road import StraightRoad

FORMATS = ("mp4", "gif")
FIGSIZE = (12.8, 7.2)
DEFAULT_DPI = {"mp4": 100, "gif": 80}
EVIDENCE_COLOUR = "tab:orange"
REPLAN_COLOUR = "tab:green"


# ----------------------------------------------------------------------------- reading traces


def has_particles(trace: Trace) -> bool:
    """True where the trace holds the other vehicle's predicted particles."""
    return trace.predicted_ov_xy.size > 0


def has_plan(trace: Trace) -> bool:
    """True where the trace holds the driver's planned ego trajectories."""
    return trace.planned_ego.size > 0


def missing_note(trace: Trace) -> str:
    """What the video cannot show because the trace does not hold it ("" when complete)."""
    missing = [what for what, held in (("predicted particles", has_particles(trace)), ("planned trajectory", has_plan(trace)))
               if not held]
    if not missing:
        return ""
    return (" and ".join(missing) + " not stored in this trace"
            + (" (aidm simulate ... --particles stores them)" if not has_particles(trace) else ""))


def load_trace(path: str | os.PathLike) -> Trace:
    """A ``Trace`` from a Parquet file written by ``Trace.to_parquet``.

    Without the particle columns ``predicted_ov_xy`` is (T, 0, 0, 2) (``has_particles`` is
    False); without the plan (``to_parquet(plan=True)``, which ``aidm simulate`` always writes)
    ``planned_ego`` is (T, 0, 5) (``has_plan`` is False); ``belief_particles`` is None unless
    stored.
    ``timing`` is empty (the file does not hold it). Raises ``ValueError`` naming the problem
    for a file that is not a trace.
    """
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as e:  # pyarrow's ArrowInvalid is a ValueError
        raise ValueError(f"{path}: not a readable Parquet file ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None
    md = table.schema.metadata or {}
    try:
        meta = json.loads(md.get(b"aidm.meta", b"{}"))
        shape = json.loads(md[b"aidm.particle_shape"]) if b"aidm.particle_shape" in md else None
        plan_shape = json.loads(md[b"aidm.plan_shape"]) if b"aidm.plan_shape" in md else None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: unreadable aidm metadata ({e})") from None
    names = set(table.column_names)
    ego_cols = [f"ego_{n}" for n in STATE_NAMES]
    other_cols = [f"other_{n}" for n in STATE_NAMES + ("a", "omega")]
    belief_names = ego_cols + other_cols
    required = ["t", *ego_cols, *other_cols, "ego_a", "ego_omega", "surprise", "evidence", "replanned", "collided", "departed"]
    required += [f"pragmatic_ref_{c}" for c in COMPONENTS] + [f"pragmatic_{c}" for c in COMPONENTS]
    required += [f"belief_mean_{n}" for n in belief_names] + [f"belief_sd_{n}" for n in belief_names]
    missing = [c for c in required if c not in names]
    if missing:
        raise ValueError(f"{path}: not an aidm trace file (missing column(s) {', '.join(missing[:4])}{', ...' if len(missing) > 4 else ''})")

    def col(name: str, dtype=float) -> np.ndarray:
        return np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=dtype)

    def stack(names_: list[str]) -> np.ndarray:
        return np.stack([col(n) for n in names_], axis=1)

    t = col("t")
    T = len(t)

    def lists(name: str, tail: tuple[int, ...]) -> np.ndarray:
        values = table.column(name).to_pylist()
        try:
            return np.asarray(values, dtype=float).reshape((T, *tail))
        except ValueError:
            raise ValueError(f"{path}: column {name} does not hold {T} rows of shape {tail}") from None

    predicted, planned = np.zeros((T, 0, 0, 2)), np.zeros((T, 0, 5))
    if shape is not None and "predicted_ov_xy" in names:
        if not (isinstance(shape, list) and len(shape) == 3 and all(isinstance(s, int) and s >= 0 for s in shape)):
            raise ValueError(f"{path}: aidm.particle_shape must be [H, N, 2], got {shape!r}")
        H, N, _ = shape
        predicted = lists("predicted_ov_xy", (H, N, 2))
        if plan_shape is None:  # files written before aidm.plan_shape: the plan has the particles' horizon
            plan_shape = [H, 5]
    if plan_shape is not None and "planned_ego" in names:
        if not (isinstance(plan_shape, list) and len(plan_shape) == 2 and all(isinstance(s, int) and s >= 0 for s in plan_shape)):
            raise ValueError(f"{path}: aidm.plan_shape must be [H, 5], got {plan_shape!r}")
        planned = lists("planned_ego", tuple(plan_shape))
    belief_particles = None
    if "belief_particles" in names:
        flat = table.column("belief_particles").to_pylist()
        n_b = len(flat[0]) // 12 if flat else 0
        belief_particles = lists("belief_particles", (n_b, 12))
    meta.pop("units", None)
    return Trace(
        t=t, ego=stack(ego_cols), other=stack(other_cols), action=stack(["ego_a", "ego_omega"]),
        surprise=col("surprise"), evidence=col("evidence"), replanned=col("replanned", bool),
        components_reference=stack([f"pragmatic_ref_{c}" for c in COMPONENTS]),
        components_executed=stack([f"pragmatic_{c}" for c in COMPONENTS]),
        belief_mean=stack([f"belief_mean_{n}" for n in belief_names]), belief_sd=stack([f"belief_sd_{n}" for n in belief_names]),
        collided=col("collided", bool), departed=col("departed", bool), predicted_ov_xy=predicted, planned_ego=planned,
        belief_particles=belief_particles, meta=meta, timing={}, others=_others_columns(table, names, stack(other_cols)),
    )


# ----------------------------------------------------------------------------- encoders


@contextlib.contextmanager
def _quiet_fork():
    """Silence JAX's os.fork() warning: the ffmpeg subprocess is fork + exec (no Python runs
    in the child), which is safe in a multithreaded process."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
        yield


def ffmpeg_exe() -> str | None:
    """Path of the ffmpeg binary imageio-ffmpeg uses (its own, or ``IMAGEIO_FFMPEG_EXE``),
    or None where there is none (then only GIF is possible)."""
    try:
        import imageio_ffmpeg

        with _quiet_fork():
            exe = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError, OSError):
        return None
    return exe if exe and os.path.exists(exe) else None


def _pad16(frame: np.ndarray) -> np.ndarray:
    """Pad an (h, w, 3) frame with white to multiples of 16 (H.264 macro blocks)."""
    h, w = frame.shape[:2]
    ph, pw = (-h) % 16, (-w) % 16
    if not (ph or pw):
        return frame
    return np.pad(frame, ((0, ph), (0, pw), (0, 0)), constant_values=255)


def _write_mp4(frames: Iterator[np.ndarray], path: Path, fps: float) -> int:
    import imageio.v2 as imageio

    with _quiet_fork():
        return _append_all(imageio, frames, path, fps)


def _append_all(imageio, frames: Iterator[np.ndarray], path: Path, fps: float) -> int:
    n = 0
    writer = imageio.get_writer(path, format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p",
                                macro_block_size=16, quality=8, ffmpeg_log_level="error")
    try:
        for frame in frames:
            writer.append_data(_pad16(frame))
            n += 1
    finally:
        writer.close()
    return n


def _write_gif(frames: Iterator[np.ndarray], path: Path, fps: float) -> int:
    from PIL import Image

    images = [Image.fromarray(f).quantize(colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE) for f in frames]
    if not images:
        raise ValueError("no frames to write")
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0,
                   optimize=False, disposal=1)
    return len(images)


# ----------------------------------------------------------------------------- frames


def _others_columns(table, names: set, first: np.ndarray) -> np.ndarray | None:
    """(T, K, 7) every other vehicle from the ``other{k}_*`` columns of a trace with several
    (``Trace.columns``), the first being ``other_*``; None where the file holds one."""
    extra = []
    k = 1
    while all(f"other{k}_{n}" in names for n in STATE_NAMES + ("a", "omega")):
        extra.append(np.stack([np.asarray(table.column(f"other{k}_{n}").to_numpy(zero_copy_only=False), dtype=float)
                               for n in STATE_NAMES + ("a", "omega")], axis=1))
        k += 1
    return np.stack([first, *extra], axis=1) if extra else None


class _Scene:
    """The figure of a video, built once; ``frame(k)`` moves its artists to step k and returns
    the RGB pixels."""

    def __init__(self, trace: Trace, road: StraightRoad, evidence_threshold: float, title: str, dpi: int,
                 length: float, width: float):
        self.trace, self.length, self.width = trace, length, width
        self.threshold = float(evidence_threshold)
        self.title = title
        tr = trace
        T = len(tr.t)
        ov = F.other_name(tr)
        self.ov = ov
        fig = Figure(figsize=FIGSIZE, dpi=dpi, layout="constrained")
        self.canvas = FigureCanvasAgg(fig)
        self.fig = fig
        grid = fig.add_gridspec(2, 4, height_ratios=[1.35, 1], width_ratios=[1, 1, 1, 0.13])
        top = fig.add_subplot(grid[0, :3])
        bar = fig.add_subplot(grid[0, 3])
        self.top, self.bar = top, bar

        # --- top-down view
        xlim, ylim = F.view_limits(tr, road, np.arange(T), length, include_plans=True)
        F.draw_road(top, road, xlim, ylim)
        self.trail_ego, = top.plot([], [], color=F.EGO_COLOUR, lw=0.9, alpha=0.5, zorder=4)
        self.trail_ov, = top.plot([], [], color=F.OTHER_COLOUR, lw=0.9, alpha=0.5, zorder=4)
        self.pred = LineCollection([], colors=F.OTHER_COLOUR, linewidths=0.6, alpha=0.3, zorder=3)
        top.add_collection(self.pred)
        if has_particles(tr):
            top.plot([], [], color=F.OTHER_COLOUR, lw=0.8, alpha=0.5, label=f"predicted {ov} particles")
        self.belief = top.scatter([], [], s=4, color=F.BELIEF_COLOUR, alpha=0.8, zorder=7,
                                  label=f"belief particles ({ov} position)" if tr.belief_particles is not None else None)
        self.plan, = top.plot([], [], color=F.EGO_COLOUR, lw=1.6, marker=".", ms=3, zorder=4,
                              label="planned ego trajectory" if has_plan(tr) else None)
        # say in the video what the trace could not show, rather than refusing to animate it
        self.note = missing_note(tr)
        if self.note:
            top.text(0.5, 0.02, self.note, transform=top.transAxes, ha="center", va="bottom", fontsize=8, color="0.25",
                     style="italic", zorder=11, bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": "0.6", "alpha": 0.85})
        self.ego_patch = F.draw_vehicle(top, tr.ego[0], F.EGO_COLOUR, "ego", length, width)
        self.ov_patch = F.draw_vehicle(top, tr.other[0], F.OTHER_COLOUR, ov, length, width)
        # the other vehicles after the first: their boxes and trails (states (T, 7), trail, patches)
        self.extra = [(states, top.plot([], [], color=colour, lw=0.9, alpha=0.5, zorder=4)[0],
                       F.draw_vehicle(top, states[0], colour, label, length, width))
                      for states, colour, label in F.extra_others(tr)]
        top.set_title(" ", fontsize=10)  # room for the clock and the status line above the view
        self.clock = top.text(0.0, 1.012, "", transform=top.transAxes, ha="left", va="bottom", fontsize=10, zorder=10)
        self.status = top.text(1.0, 1.012, "", transform=top.transAxes, ha="right", va="bottom", fontsize=10, color="tab:red",
                               fontweight="bold", zorder=10)
        top.set_xlabel("x [m]")
        top.set_ylabel("y [m]" if F.has_junction(road) else "y [m] (lateral scale exaggerated)")
        top.legend(loc="lower left" if F.has_junction(road) else "upper right", fontsize=7, ncol=3)

        # --- evidence bar
        finite_e = np.asarray(tr.evidence, dtype=float)
        finite_e = finite_e[np.isfinite(finite_e)]
        top_e = max(1.25 * self.threshold, 1e-9) if self.threshold > 0 else max(float(finite_e.max()) if finite_e.size else 1.0, 1.0)
        self.e_max = top_e
        self.e_bar = bar.bar([0.0], [0.0], width=0.8, color=EVIDENCE_COLOUR, edgecolor="k", lw=0.6)[0]
        bar.axhline(self.threshold, color="tab:purple", lw=1.5, ls=":")
        self.e_text = bar.text(0.5, -0.01, "", transform=bar.transAxes, ha="center", va="top", fontsize=8)
        bar.set_xlim(-0.5, 0.5)
        bar.set_ylim(0.0, top_e)
        bar.set_xticks([])
        bar.set_title("E", fontsize=9)
        bar.set_ylabel("evidence E  (dotted: re-plan threshold)", fontsize=7)
        bar.tick_params(labelsize=7)

        # --- time series
        t = tr.t
        self.t = t
        series = (
            ("speed v [m/s]", [(tr.ego[:, 4], F.EGO_COLOUR, "ego"), (tr.other[:, 4], F.OTHER_COLOUR, ov)]),
            ("acceleration a [m/s²]", [(tr.action[:, 0], F.EGO_COLOUR, "ego (executed)"), (tr.other[:, 5], F.OTHER_COLOUR, ov)]),
            ("steering angle δ [rad]", [(tr.ego[:, 3], F.EGO_COLOUR, "ego"), (tr.other[:, 3], F.OTHER_COLOUR, ov)]),
        )
        onset = F.onset_time(tr)
        self.lines: list[tuple] = []
        self.cursors = []
        for i, (ylabel, curves) in enumerate(series):
            ax = fig.add_subplot(grid[1, i] if i < 2 else grid[1, 2:])
            for values, colour, label in curves:
                ax.plot(t, values, color=colour, lw=1.0, alpha=0.2)
                line, = ax.plot([], [], color=colour, lw=1.5, label=label)
                self.lines.append((line, values))
            for tk in t[np.asarray(tr.replanned, dtype=bool)]:
                ax.axvline(tk, color=REPLAN_COLOUR, lw=0.6, ls="--", alpha=0.5)
            if onset is not None:
                ax.axvline(onset, color="k", lw=0.8, ls="--")
            self.cursors.append(ax.axvline(t[0], color="0.3", lw=1.2))
            ax.set_xlim(t[0], t[-1] + tr.dt)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(ylabel, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="best")

        fig.suptitle(self.title, fontsize=10)
        self.animated = sorted(
            [self.pred, self.trail_ego, self.trail_ov, self.belief, self.plan, *self.ego_patch, *self.ov_patch, self.status,
             self.e_bar, self.e_text, *(line for line, _ in self.lines), *self.cursors, self.clock,
             *(a for _, trail, patches in self.extra for a in (trail, *patches))],
            key=lambda a: a.get_zorder())
        self._freeze(road)

    def _freeze(self, road: StraightRoad) -> None:
        """Lay the figure out once (constrained layout), give a junction view equal scale by
        widening the shorter range to the box's aspect, then switch the layout engine off and
        keep the static background for blitting."""
        for artist in self.animated:
            artist.set_animated(True)
        self.canvas.draw()
        if F.has_junction(road):
            bbox = self.top.get_window_extent()
            (x0, x1), (y0, y1) = self.top.get_xlim(), self.top.get_ylim()
            per_m = min(bbox.width / (x1 - x0), bbox.height / (y1 - y0))
            cx, cy, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, bbox.width / per_m / 2, bbox.height / per_m / 2
            self.top.set_xlim(cx - hx, cx + hx)
            self.top.set_ylim(cy - hy, cy + hy)
        self.fig.set_layout_engine("none")
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    def frame(self, k: int) -> np.ndarray:
        tr, length, width = self.trace, self.length, self.width
        F.place_vehicle(self.ego_patch, tr.ego[k], length, width)
        F.place_vehicle(self.ov_patch, tr.other[k], length, width)
        self.trail_ego.set_data(tr.ego[: k + 1, 0], tr.ego[: k + 1, 1])
        self.trail_ov.set_data(tr.other[: k + 1, 0], tr.other[: k + 1, 1])
        for states, trail, patches in self.extra:
            F.place_vehicle(patches, states[k], length, width)
            trail.set_data(states[: k + 1, 0], states[: k + 1, 1])
        pred = tr.predicted_ov_xy[k]  # (H, N, 2)
        self.pred.set_segments([pred[:, j, :] for j in range(pred.shape[1])] if pred.size else [])
        if tr.belief_particles is not None and tr.belief_particles.size:
            self.belief.set_offsets(tr.belief_particles[k][:, [L.OV_X, L.OV_Y]])
        plan = tr.planned_ego[k]
        if plan.size:
            self.plan.set_data(plan[:, 0], plan[:, 1])
        e = float(tr.evidence[k])
        replan = bool(tr.replanned[k])
        self.e_bar.set_height(min(max(e, 0.0), self.e_max) if np.isfinite(e) else 0.0)
        self.e_bar.set_facecolor(REPLAN_COLOUR if replan else EVIDENCE_COLOUR)
        self.e_text.set_text(f"{e:.2f}" + ("\nre-plan" if replan else "\n"))
        for line, values in self.lines:
            line.set_data(self.t[: k + 1], values[: k + 1])
        for cursor in self.cursors:
            cursor.set_xdata([self.t[k], self.t[k]])
        flags = []
        if np.any(tr.collided[: k + 1]):
            flags.append("collision")
        if np.any(tr.departed[: k + 1]):
            flags.append("road departure")
        self.status.set_text("  ".join(flags))
        self.clock.set_text(f"t = {self.t[k]:.1f} s   (step {k} of {len(self.t) - 1})")
        self.canvas.restore_region(self.background)
        for artist in self.animated:
            (artist.axes or self.fig).draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def render_frames(trace: Trace, *, road: StraightRoad | None = None, evidence_threshold: float | None = None,
                  title: str | None = None, dpi: int = DEFAULT_DPI["mp4"], vehicle_length: float = F.VEHICLE_LENGTH,
                  vehicle_width: float = F.VEHICLE_WIDTH) -> Iterator[np.ndarray]:
    """The (h, w, 3) uint8 frames of the video, one per step (see module doc)."""
    if len(trace.t) == 0:
        raise ValueError("trace has no steps")
    road = road or F.road_of(trace)
    threshold = evidence_threshold if evidence_threshold is not None else float(trace.meta.get("evidence_threshold", 1.0))
    scene = _Scene(trace, road, threshold, title or F._default_title(trace), dpi, vehicle_length, vehicle_width)
    for k in range(len(trace.t)):
        yield scene.frame(k)


def animate_run(trace: Trace, path: str | os.PathLike, *, format: str | None = None, fps: float = 5.0,
                road: StraightRoad | None = None, evidence_threshold: float | None = None, title: str | None = None,
                dpi: int | None = None, vehicle_length: float = F.VEHICLE_LENGTH, vehicle_width: float = F.VEHICLE_WIDTH) -> int:
    """Write the video of ``trace`` to ``path`` atomically; returns the number of frames.

    Args:
      format: ``mp4`` (needs ffmpeg, ``ffmpeg_exe``) or ``gif``; default from the suffix.
      fps: frames (steps) per second; 1 / dt plays the run in real time.
      road: road to draw; default ``aidm.viz.figures.road_of(trace)``.
      evidence_threshold: the re-plan threshold of the evidence bar; default
        ``meta["evidence_threshold"]`` (written by ``aidm simulate``), else 1.
      dpi: pixels per inch of the 12.8 x 7.2 in frame (default 100 for MP4, 80 for GIF).
    """
    path = Path(path)
    fmt = (format or path.suffix.lstrip(".")).lower()
    if fmt not in FORMATS:
        raise ValueError(f"format: must be mp4 or gif, got {fmt!r}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: must be a finite number > 0, got {fps}")
    if fmt == "mp4" and ffmpeg_exe() is None:
        raise RuntimeError("no ffmpeg binary (install imageio-ffmpeg, or write a GIF)")
    frames = render_frames(trace, road=road, evidence_threshold=evidence_threshold, title=title,
                           dpi=dpi or DEFAULT_DPI[fmt], vehicle_length=vehicle_length, vehicle_width=vehicle_width)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".tmp-{uuid.uuid4().hex}.{fmt}"
    try:
        n = (_write_mp4 if fmt == "mp4" else _write_gif)(frames, tmp, fps)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return n


def count_frames(path: str | os.PathLike) -> int:
    """Number of frames of an MP4 (through ffmpeg) or GIF (Pillow) file."""
    path = Path(path)
    if path.suffix.lower() == ".gif":
        from PIL import Image

        with Image.open(path) as im:
            return int(im.n_frames)
    import imageio_ffmpeg

    with _quiet_fork():
        return int(imageio_ffmpeg.count_frames_and_secs(str(path))[0])
