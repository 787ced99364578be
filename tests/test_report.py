"""The HTML report (aidm.viz.report) and the experiment figures, from a synthetic results store
written by hand, rendered in a real headless browser (Debian ``chromium``)."""

from __future__ import annotations

import base64
import html
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from aidm.analysis import human
from aidm.analysis import statistics as S
from aidm import scenario_kinds as K
from aidm.scenario_kinds import lateral_incursion as LAT_KIND
from aidm.viz import experiment_figures as F
from aidm.viz import report as R

SCHEMA = pa.schema([
    ("run_key", pa.string()), ("spec", pa.string()), ("scenario", pa.string()), ("scenario_variant", pa.string()),
    ("speed", pa.float64()), ("gap", pa.float64()), ("variant", pa.string()), ("param_set", pa.string()),
    ("repetition", pa.int64()), ("seed", pa.int64()), ("status", pa.string()), ("error", pa.string()),
    ("outcome", pa.string()), ("brake_rt", pa.float64()), ("steer_rt", pa.float64()), ("brake_onset", pa.float64()),
    ("perception_delay", pa.float64()), ("first_replan_after_onset", pa.float64()), ("min_acceleration", pa.float64()),
    ("brake_rt_fit", pa.float64()), ("decel_slope", pa.float64()), ("inverse_ttc_at_brake", pa.float64()),
    ("collided", pa.bool_()), ("departed", pa.bool_()), ("wall_s", pa.float64()), ("version", pa.string()),
    ("config_json", pa.string()),
])


def _row(**kw):
    base = {name: None for name in SCHEMA.names}
    base.update(spec="quick", status="ok", param_set="default", collided=False, departed=False, wall_s=1.5, version="0.1.0")
    base.update(kw)
    base["run_key"] = base["run_key"] or f"k{abs(hash(json.dumps(kw, sort_keys=True, default=str))) % 10**12:012d}"
    base["config_json"] = base["config_json"] or json.dumps({"scenario": base["scenario"], "variant": base["variant"],
                                                             "param_set": base["param_set"]})
    return base


def synthetic_rows(variants=("full", "no-pedal-constraints"), seeds=2, sensitivity=True):
    rng = np.random.default_rng(0)
    rt_line, dec_line = human.rt_vs_gap_line(), human.decel_vs_inverse_ttc_line()
    rows = []
    for vi, variant in enumerate(variants):
        shift = -0.2 * vi  # the second variant brakes 0.2 s earlier
        for speed in (10.0, 15.0, 20.0, 25.0):
            for gap in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5):
                for seed in range(seeds):
                    braked = speed < 20 or seed == 0
                    rt = float(rt_line(gap)) + shift + rng.normal(0, 0.1) if braked else None
                    ittc = float(np.clip(0.6 / gap + rng.normal(0, 0.03), 0, None)) if braked else None
                    acc = float(dec_line(ittc)) + rng.normal(0, 0.3) if braked else -0.1
                    outcome = "collision" if gap == 0.5 and speed == 10 else ("brake_only" if speed <= 15 and braked else "lane_change")
                    rows.append(_row(scenario="front-to-rear", speed=speed, gap=gap, variant=variant, repetition=seed, seed=seed,
                                     outcome=outcome, brake_rt_fit=rt, decel_slope=None if acc is None or not braked else acc + 0.5,
                                     inverse_ttc_at_brake=ittc, min_acceleration=acc, brake_rt=rt,
                                     brake_onset=None if rt is None else rt + 0.1, first_replan_after_onset=0.6,
                                     perception_delay=0.2, collided=outcome == "collision"))
        for sv in ("steep", "medium", "shallow"):
            pct = human.rt_percentiles("lateral-incursion")
            for seed in range(4 * seeds):
                outcome = {"steep": "passed_left", "medium": "collision" if seed % 4 else "passed_left", "shallow": "passed_right"}[sv]
                rows.append(_row(scenario="lateral-incursion", scenario_variant=sv, variant=variant, repetition=seed, seed=seed,
                                 outcome=outcome, brake_rt=float(pct[(sv, "brake")].median + shift + rng.normal(0, 0.2)),
                                 steer_rt=float(pct[(sv, "steer")].median + rng.normal(0, 0.2)), collided=outcome == "collision"))
        for sv in ("rs", "rns"):
            pct = human.rt_percentiles("intersection")
            for speed in (10.0, 15.0):
                for seed in range(2 * seeds):
                    outcome = "collision" if sv == "rns" and seed % 2 else "avoided_by_braking"
                    rows.append(_row(scenario="intersection", scenario_variant=sv, speed=speed, variant=variant, repetition=seed,
                                     seed=seed, outcome=outcome, brake_rt=float(pct[(sv, "brake")].median + rng.normal(0, 0.1)),
                                     steer_rt=None if seed % 2 else float(pct[(sv, "steer")].median), collided=outcome == "collision"))
    rows.append(_row(scenario="front-to-rear", speed=25.0, gap=3.5, variant="full", repetition=99, seed=99, status="error",
                     error="Traceback (most recent call last):\nRuntimeError: synthetic failure <&>"))
    if sensitivity:
        for value in (-5.75, -6.15):
            for r in [r for r in rows if r["variant"] == "full" and r["status"] == "ok"][::3]:
                s = dict(r, param_set=f"log10_rate={value}", run_key=r["run_key"] + f"s{value}")
                if s["brake_rt_fit"] is not None:
                    s["brake_rt_fit"] += 0.5 * (value + 5.95)
                rows.append(s)
    return rows


def write_store(tmp_path: Path, rows) -> Path:
    """Rows split over three summary files, one of them without the trace-only columns."""
    store = tmp_path / "results"
    (store / "summaries").mkdir(parents=True)
    (store / "runs").mkdir()
    thirds = [rows[0::3], rows[1::3], rows[2::3]]
    for i, part in enumerate(thirds):
        table = pa.Table.from_pylist(part, schema=SCHEMA)
        if i == 2:
            table = table.drop_columns(["perception_delay", "decel_slope"])
        pq.write_table(table, store / "summaries" / f"part-{i}.parquet")
    pq.write_table(pa.table({"junk": [1]}), store / "summaries" / ".tmp-inflight.parquet")  # a writer in progress
    return store


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    rows = synthetic_rows()
    store = write_store(tmp, rows)
    out = R.build_report(store, tmp / "out" / "report.html", n_samples=300, seed=1)
    return rows, store, out


# --- reading and building -----------------------------------------------------------------------


def test_load_summaries_unions_files_and_skips_temporaries(tmp_path):
    rows = synthetic_rows(variants=("full",), seeds=1, sensitivity=False)
    store = write_store(tmp_path, rows)
    got = R.load_summaries(store, engine="pyarrow")
    assert len(got) == len(rows)
    assert all("junk" not in r for r in got)
    assert sum(r["perception_delay"] is None for r in got) >= len(rows) // 3  # the file without the column
    try:
        import duckdb  # noqa: F401
    except ImportError:
        pytest.skip("duckdb not installed: only the pyarrow reader was checked")
    via_duckdb = R.load_summaries(store, engine="duckdb")
    key = lambda r: r["run_key"]  # noqa: E731
    assert [dict(sorted(r.items())) for r in sorted(via_duckdb, key=key)] == [dict(sorted(r.items())) for r in sorted(got, key=key)]


def test_empty_store_is_an_error(tmp_path):
    (tmp_path / "summaries").mkdir()
    with pytest.raises(FileNotFoundError, match="no summary files"):
        R.build_report(tmp_path, tmp_path / "r.html")


def test_report_is_self_contained_and_complete(built):
    rows, store, out = built
    text = out.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert not list(out.parent.glob(".tmp-*"))  # written atomically, nothing left behind
    # no external resources: every src/href is inline data, no scripts, no url()
    refs = re.findall(r'\b(?:src|href)\s*=\s*"([^"]*)"', text)
    assert refs and all(r.startswith("data:image/png;base64,") for r in refs)
    assert "<script" not in text and "url(" not in text and "<link" not in text
    for label, _unit in K.METRICS.values():
        assert label in text
    for v in ("full", "no-pedal-constraints"):
        assert f"<th>{v}</th>" in text
    # missing human numbers are said, not invented
    assert "n/a: " + LAT_KIND.NO_LATERAL_COUNTS in text  # in the table cells
    assert html.escape(human.MISSING["lateral_incursion_outcome_counts"]) in text  # the human column and the data section
    # targets (aidm/data/targets): the deposit's front-to-rear collision rate and medium-incursion share
    assert "7.3 %" in text and "82.8 %" in text
    # configuration, version, counts and the failure (escaped)
    assert "package version(s) of the runs" in text and "0.1.0" in text
    assert "synthetic failure &lt;&amp;&gt;" in text and "Failed runs (1)" in text
    assert "&quot;variant&quot;: &quot;full&quot;" in text or '"variant": "full"' in text
    assert "Sensitivity analysis" in text and "log10_rate=-5.75" in text


def test_ablation_shift_is_flagged_by_snr(built):
    _, _, out = built
    text = out.read_text(encoding="utf-8")
    # the ablation's lateral brake RTs are 0.2 s earlier, its front-to-rear RTs off the human line by 0.2 s
    assert 'class="num sig"' in text and "SNR" in text


def test_figures_embed_as_png(built):
    _, _, out = built
    text = out.read_text(encoding="utf-8")
    images = re.findall(r'<img alt="([^"]+)" src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    alts = [a for a, _ in images]
    for expected in ("P(brake only) vs gap", "brake RT vs gap", "deceleration vs inverse TTC", "lateral-incursion outcomes",
                     "lateral-incursion response times", "intersection outcomes", "intersection response times",
                     "Fig. 6-style ablation grid", "sensitivity full"):
        assert expected in alts
    for _, data in images:
        png = base64.b64decode(data)
        assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 5000


def test_report_is_reproducible(built, tmp_path):
    rows, store, out = built
    again = R.build_report(store, tmp_path / "again.html", n_samples=300, seed=1)
    strip = lambda t: re.sub(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", "", t)  # noqa: E731
    assert strip(again.read_text()) == strip(out.read_text())


def test_figure_functions_cope_with_missing_scenarios():
    for fig in (F.p_brake_only_vs_gap([]), F.brake_rt_vs_gap([]), F.decel_vs_inverse_ttc([]),
                F.outcome_bars([], "lateral-incursion"), F.rt_boxplots([], "intersection"),
                F.ablation_grid({"full": K.all_metrics([], rng=0, n_samples=10)}), F.sensitivity_boxplots({})):
        assert F.png_bytes(fig).startswith(b"\x89PNG")


def test_order_variants_and_param_labels():
    assert F.order_variants(["no-norms", "zeta", "full", "no-evidence-accumulation"]) == [
        "full", "no-evidence-accumulation", "no-norms", "zeta"]
    assert F.split_param_set("log10_rate=-5.75") == ("log10_rate", "-5.75")
    assert F.split_param_set("custom") == ("custom", "")


def test_save_png_is_atomic(tmp_path):
    path = F.save_png(F.p_brake_only_vs_gap([]), tmp_path / "fig" / "a.png")
    assert path.read_bytes().startswith(b"\x89PNG") and [p.name for p in path.parent.iterdir()] == ["a.png"]


# --- in a real browser ----------------------------------------------------------------------------


def chromium_binary() -> str | None:
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


CHROMIUM = chromium_binary()
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="no chromium binary on PATH or at /usr/bin/chromium (Debian: apt-get install -y chromium; .ci/run installs it)")


def run_chromium(tmp_path: Path, *args: str, timeout: int = 180) -> subprocess.CompletedProcess:
    profile = tmp_path / "profile"
    profile.mkdir(exist_ok=True)
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage",
           f"--user-data-dir={profile}", *args]
    return subprocess.run(cmd, capture_output=True, timeout=timeout, check=False)


@needs_chromium
def test_report_renders_in_headless_chromium(built, tmp_path):
    _, _, out = built
    url = out.resolve().as_uri()
    dom = run_chromium(tmp_path, "--dump-dom", url)
    assert dom.returncode == 0, dom.stderr.decode(errors="replace")[-2000:]
    html_text = dom.stdout.decode("utf-8", errors="replace")
    imgs = re.findall(r'<img alt="[^"]+" src="data:image/png;base64,([A-Za-z0-9+/=]{1000,})"', html_text)
    assert len(imgs) >= 9  # the browser parsed every figure with its data
    assert "Reproduction table" in html_text and "D_JS intersection outcomes" in html_text

    shot = tmp_path / "shot.png"
    res = run_chromium(tmp_path, f"--screenshot={shot}", "--window-size=1400,6000", "--hide-scrollbars", url)
    assert res.returncode == 0 and shot.exists(), res.stderr.decode(errors="replace")[-2000:]
    from matplotlib.image import imread

    px = imread(shot)[..., :3]
    assert px.shape[0] >= 6000 * 0.9 and px.std() > 0.05  # not blank
    colours = np.unique((px[::4, ::4] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 200  # figures, not just text on white
    # matplotlib's tab:blue (31, 119, 180) only occurs inside the embedded figures: they were drawn
    blue = np.all(np.abs(px * 255 - np.array([31, 119, 180])) < 12, axis=-1)
    assert blue.sum() > 500
