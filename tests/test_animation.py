"""Videos of runs (aidm.viz.animation), the trace reader, the general road drawing of the
figures, and ``aidm animate`` on a recorded trace file. No simulation: the traces are
constructed, so everything here runs in seconds."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from typer.testing import CliRunner

from aidm.cli import app
from aidm.viz import animation as A
from aidm.viz import figures as F
from aidm.world.scenarios_lib import build

runner = CliRunner()
T, H, N, NB = 7, 4, 3, 5


def _trace(scenario_name: str = "intersection", **kwargs):
    """A short trace on a paper scenario's road: the ego at its start speed, the OV moving
    along its initial heading, fanned predicted particles, a straight plan, rising evidence
    with one re-plan, belief particles around the OV."""
    from test_analysis import make_trace

    sc = build(scenario_name, **kwargs)
    tr = make_trace(T=T, H=H, N=N)
    t = tr.t
    tr.meta = {"scenario": sc.name, "condition": dict(sc.condition), "seed": 0, "dt": sc.dt, "onset_time": sc.onset_time,
               "road": sc.road.model_dump(mode="json"), "evidence_threshold": 1.0}
    tr.ego[:] = 0.0
    tr.ego[:, 0] = sc.ego.x + sc.ego.v * t
    tr.ego[:, 1] = sc.ego.y
    tr.ego[:, 4] = sc.ego.v
    v_ov = max(sc.other.v, 3.0)
    tr.other[:] = 0.0
    tr.other[:, 0] = sc.other.x + v_ov * np.cos(sc.other.theta) * t
    tr.other[:, 1] = sc.other.y + v_ov * np.sin(sc.other.theta) * t
    tr.other[:, 2] = sc.other.theta
    tr.other[:, 4] = v_ov
    steps = np.arange(1, H + 1) * sc.dt
    for k in range(T):
        for j in range(N):
            heading = sc.other.theta + 0.1 * (j - 1)
            tr.predicted_ov_xy[k, :, j, 0] = tr.other[k, 0] + v_ov * np.cos(heading) * steps
            tr.predicted_ov_xy[k, :, j, 1] = tr.other[k, 1] + v_ov * np.sin(heading) * steps
        tr.planned_ego[k, :, 0] = tr.ego[k, 0] + sc.ego.v * steps
        tr.planned_ego[k, :, 4] = sc.ego.v
    tr.evidence[:] = np.linspace(0.0, 1.2, T)
    tr.replanned[5] = True
    rng = np.random.default_rng(0)
    tr.belief_particles = np.zeros((T, NB, 12))
    tr.belief_particles[..., 5] = tr.other[:, None, 0] + rng.normal(0, 0.3, (T, NB))
    tr.belief_particles[..., 6] = tr.other[:, None, 1] + rng.normal(0, 0.3, (T, NB))
    return tr


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


# --------------------------------------------------------------------------- reading traces


def test_load_trace_round_trips_a_trace_with_particles(tmp_path):
    tr = _trace()
    path = tr.to_parquet(tmp_path / "run.parquet", particles=True)
    back = A.load_trace(path)
    for name in ("t", "ego", "other", "action", "surprise", "evidence", "replanned", "components_reference",
                 "components_executed", "belief_mean", "belief_sd", "collided", "departed", "predicted_ov_xy",
                 "planned_ego", "belief_particles"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name), err_msg=name)
    assert back.predicted_ov_xy.shape == (T, H, N, 2) and back.planned_ego.shape == (T, H, 5)
    assert back.belief_particles.shape == (T, NB, 12)
    assert back.replanned.dtype == bool and A.has_particles(back)
    assert back.meta["scenario"] == "intersection-rs" and "units" not in back.meta
    assert F.road_of(back) == build("intersection").road


def test_load_trace_without_particles_and_of_other_files(tmp_path):
    tr = _trace()
    path = tr.to_parquet(tmp_path / "plain.parquet")
    back = A.load_trace(path)
    assert not A.has_particles(back) and back.predicted_ov_xy.shape == (T, 0, 0, 2) and back.belief_particles is None
    np.testing.assert_array_equal(back.ego, tr.ego)

    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"t": [0.0, 0.2]}), tmp_path / "other.parquet")
    with pytest.raises(ValueError, match="not an aidm trace file"):
        A.load_trace(tmp_path / "other.parquet")
    (tmp_path / "junk.parquet").write_bytes(b"not parquet")
    with pytest.raises(ValueError, match="not a readable Parquet file"):
        A.load_trace(tmp_path / "junk.parquet")


# --------------------------------------------------------------------------- videos


@pytest.mark.skipif(A.ffmpeg_exe() is None, reason="no ffmpeg binary (imageio-ffmpeg)")
def test_animate_run_writes_an_mp4_with_one_frame_per_step(tmp_path):
    path = tmp_path / "video" / "run.mp4"
    n = A.animate_run(_trace(), path)
    assert n == T
    assert path.stat().st_size > 1000
    assert A.count_frames(path) == T
    assert [p.name for p in path.parent.iterdir()] == ["run.mp4"]  # no temporary file left
    assert stat.S_IMODE(path.stat().st_mode) == _umask_mode()
    import imageio.v2 as imageio

    with A._quiet_fork():
        reader = imageio.get_reader(path)
        try:
            frame = reader.get_data(0)
        finally:
            reader.close()
    assert frame.shape == (720, 1280, 3)  # 12.8 x 7.2 in at 100 dpi, multiples of 16


def test_animate_run_writes_a_gif(tmp_path):
    path = tmp_path / "run.gif"
    tr = _trace("lateral-incursion", variant="steep")
    n = A.animate_run(tr, path, fps=5, dpi=40)
    assert n == T and A.count_frames(path) == T
    from PIL import Image

    with Image.open(path) as im:
        assert im.size == (512, 288)
        assert im.info["duration"] == 200  # 1 / fps


def test_frames_show_the_run_advancing():
    frames = list(A.render_frames(_trace(), dpi=40))
    assert len(frames) == T and all(f.shape == frames[0].shape and f.dtype == np.uint8 for f in frames)
    assert all(np.any(a != b) for a, b in zip(frames, frames[1:]))  # vehicles, cursor, evidence move


def test_animate_run_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="format"):
        A.animate_run(_trace(), tmp_path / "run.avi")
    with pytest.raises(ValueError, match="fps"):
        A.animate_run(_trace(), tmp_path / "run.gif", fps=0)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- the road in figures


def test_draw_road_draws_edges_lanes_stop_lines_regions_and_paved_areas():
    road = build("intersection", variant="rns").road
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    F.draw_road(ax, road, (-60.0, 40.0), (-25.0, 8.0))
    lines = ax.get_lines()
    stop = [ln for ln in lines if ln.get_label() == "stop line"]
    assert len(stop) == 1
    np.testing.assert_allclose(stop[0].get_ydata(), [-11.82, -11.82])
    # the right road edge is interrupted where the cross road and the fillet join it
    right = [ln for ln in lines if np.allclose(np.nan_to_num(ln.get_ydata(), nan=road.edge_right_y), road.edge_right_y)
             and ln.get_color() == "k" and ln.get_linewidth() == 1.5]
    assert len(right) == 1
    xs, ys = right[0].get_xdata(), right[0].get_ydata()
    assert np.all(np.isnan(ys[(xs > -1.0) & (xs < 1.0)])) and np.all(np.isfinite(ys[xs < -10.0]))
    left = [ln for ln in lines if np.allclose(ln.get_ydata(), road.edge_left_y)]
    assert len(left) == 1 and np.all(np.isfinite(left[0].get_ydata()))
    labels = {p.get_label() for p in ax.patches}
    assert {"paved area", "junction regions"} <= labels
    assert len(ax.patches) == 1 + len(road.paved) + 2 * len(road.regions)
    # opposite-direction lanes get a solid centre line, same-direction lanes a dashed one
    two_way = build("lateral-incursion", variant="medium").road
    ax2 = fig.add_subplot()
    F.draw_road(ax2, two_way, (0.0, 200.0))
    centre = [ln for ln in ax2.get_lines() if np.allclose(ln.get_ydata(), 3.65 / 2)]
    assert len(centre) == 1 and centre[0].get_linestyle() == "-"


def test_vehicle_boxes_carry_their_heading():
    box = F._box(1.0, 2.0, np.pi / 2, 4.2, 1.72)
    nose = F._nose(1.0, 2.0, np.pi / 2, 4.2, 1.72)
    np.testing.assert_allclose(nose[0], [1.0, 2.0 + 2.1], atol=1e-12)  # tip at the front bumper, toward +y
    assert np.all(nose[:, 1] >= box[:, 1].min() - 1e-12) and np.all(nose[:, 1] <= box[:, 1].max() + 1e-12)


def test_snapshot_and_onset_of_other_scenarios_use_the_scenario_onset(tmp_path):
    tr = _trace("intersection", variant="rns")  # onset 0.704 s -> step 4; re-plan at step 5
    assert F.onset_step(tr) == 4 and F.snapshot_step(tr) == 5
    assert F.onset_time(tr) == pytest.approx(0.7045, abs=1e-4)  # drawn where the RTs are measured from
    assert F.other_name(tr) == "OV"
    path = F.plot_run(tr, tmp_path / "run.png")
    assert path.read_bytes()[:4] == b"\x89PNG"


# --------------------------------------------------------------------------- aidm animate on a trace file


def test_cli_animates_a_recorded_trace_and_falls_back_to_gif(tmp_path, monkeypatch):
    trace_file = _trace().to_parquet(tmp_path / "run.parquet", particles=True)
    if A.ffmpeg_exe() is not None:
        result = runner.invoke(app, ["animate", str(trace_file), "--dpi", "40"])
        assert result.exit_code == 0, result.output
        assert A.count_frames(tmp_path / "run.mp4") == T
        assert "wrote" in result.stdout
    monkeypatch.setattr(A, "ffmpeg_exe", lambda: None)
    out = tmp_path / "video" / "v.mp4"
    result = runner.invoke(app, ["animate", str(trace_file), "--out", str(out), "--dpi", "40"])
    assert result.exit_code == 0, result.output
    assert "writing a GIF instead" in result.stderr
    assert not out.exists() and A.count_frames(out.with_suffix(".gif")) == T


@pytest.mark.parametrize("args,field", [
    (["--out", "{tmp}/v.avi"], "out"),
    (["--gif", "--out", "{tmp}/v.mp4"], "out"),
    (["--out", "{tmp}"], "out"),
    (["--fps", "0"], "fps"),
    (["--seed", "1"], "seed"),
    (["--variant", "steep"], "variant"),
])
def test_cli_animate_rejects_bad_input(tmp_path, args, field):
    trace_file = _trace().to_parquet(tmp_path / "run.parquet", particles=True)
    result = runner.invoke(app, ["animate", str(trace_file), *[a.format(tmp=tmp_path) for a in args]])
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {field}: "), result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.parquet"]


def test_cli_animate_rejects_missing_files_and_unknown_targets(tmp_path):
    for target, needle in ((str(tmp_path / "missing.parquet"), "no such file"), ("no-such-scenario", "unknown scenario or file")):
        result = runner.invoke(app, ["animate", target])
        assert result.exit_code == 2, result.output
        assert result.stderr.startswith("error: target: ") and needle in result.stderr, result.stderr
    assert list(tmp_path.iterdir()) == []


def test_plan_without_particles_round_trips_and_says_what_is_missing(tmp_path):
    tr = _trace()
    back = A.load_trace(tr.to_parquet(tmp_path / "plan.parquet", plan=True))  # what aidm simulate writes
    assert A.has_plan(back) and not A.has_particles(back) and back.belief_particles is None
    np.testing.assert_array_equal(back.planned_ego, tr.planned_ego)
    assert A.missing_note(back) == "predicted particles not stored in this trace (aidm simulate ... --particles stores them)"
    bare = A.load_trace(tr.to_parquet(tmp_path / "bare.parquet"))  # a sweep's stored trace
    assert not A.has_plan(bare) and A.missing_note(bare).startswith("predicted particles and planned trajectory not stored")
    assert A.missing_note(A.load_trace(tr.to_parquet(tmp_path / "full.parquet", particles=True))) == ""
    scene = A._Scene(back, F.road_of(back), 1.0, "title", 40, F.VEHICLE_LENGTH, F.VEHICLE_WIDTH)
    assert A.missing_note(back) in [t.get_text() for t in scene.top.texts]  # the note is in the video
    labels = scene.top.get_legend_handles_labels()[1]
    assert "planned ego trajectory" in labels and not any("predicted" in x for x in labels)
    first, later = scene.frame(0), scene.frame(T - 1)
    assert first.shape == later.shape and np.any(first != later)


@pytest.mark.parametrize("kw", [{"plan": True}, {}])
def test_cli_animates_a_trace_without_particles(tmp_path, kw):
    trace_file = _trace().to_parquet(tmp_path / "run.parquet", **kw)
    out = tmp_path / "run.gif"
    result = runner.invoke(app, ["animate", str(trace_file), "--gif", "--out", str(out), "--dpi", "30"])
    assert result.exit_code == 0, result.output
    assert "note: predicted particles" in result.stderr and "not stored in this trace" in result.stderr
    assert A.count_frames(out) == T


# --------------------------------------------------------------------------- several other vehicles


def _trace_with_others():
    """The front-to-rear trace plus two vehicles in the adjacent lane (slots 1 and 2): one
    beside the ego and one far ahead."""
    tr = _trace("front-to-rear", speed=15.0, gap=1.0)
    beside, ahead = tr.other.copy(), tr.other.copy()
    beside[:, 0], beside[:, 1] = tr.ego[:, 0], 3.65
    ahead[:, 0], ahead[:, 1] = 200.0 + 15.0 * tr.t, 3.65
    tr.others = np.stack([tr.other, beside, ahead], axis=1)
    return tr


def test_run_figures_and_videos_draw_every_other_vehicle(tmp_path):
    tr = _trace_with_others()
    extra = F.extra_others(tr)
    assert [label for _, _, label in extra] == ["vehicle 2", "vehicle 3"]
    assert F.extra_others(_trace("front-to-rear", speed=15.0, gap=1.0)) == []
    xlim, _ = F.view_limits(tr, F.road_of(tr), [0])
    assert xlim[1] > 200.0  # the far vehicle is in view
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    F._draw_top_down(ax, tr, 2, F.road_of(tr), F.VEHICLE_LENGTH, F.VEHICLE_WIDTH)
    boxes = {p.get_label(): p for p in ax.patches if p.get_label() in ("vehicle 2", "vehicle 3")}
    assert set(boxes) == {"vehicle 2", "vehicle 3"}
    centre = boxes["vehicle 2"].get_xy()[:4].mean(axis=0)
    np.testing.assert_allclose(centre, tr.others[2, 1, :2], atol=1e-9)
    assert F.plot_run(tr, tmp_path / "run.png").read_bytes()[:4] == b"\x89PNG"
    # a trace file keeps every vehicle, and the video draws them
    back = A.load_trace(tr.to_parquet(tmp_path / "run.parquet", particles=True))
    np.testing.assert_array_equal(back.others, tr.others)
    assert A.load_trace(_trace().to_parquet(tmp_path / "one.parquet")).others is None
    with_others = next(iter(A.render_frames(tr, dpi=40)))
    tr.others = None
    without = next(iter(A.render_frames(tr, dpi=40)))
    assert with_others.shape == without.shape and np.any(with_others != without)
