"""The occluded-crossing kind's report section (aidm.viz.occluded_crossing), from a results store
of synthetic traces written through ``Store.write`` (no simulation: fast)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from aidm.analysis.summaries import describe_scenario, summarise
from aidm.experiments.store import Store
from aidm.sim.trace import Trace
from aidm.viz import occluded_crossing as OCR
from aidm.viz import report as R
from aidm.world.occluded_crossing import occluded_crossing

T = 60


def _trace(variant: str, v_ego: float, stop_at: float | None = None, swerve: float = 0.0) -> Trace:
    t = np.arange(T) * 0.2
    x = v_ego * t if stop_at is None else np.minimum(v_ego * t, stop_at)
    v = np.where(np.diff(np.append(x, x[-1] + v_ego * 0.2)) > 1e-9, v_ego, 0.0)
    ego = np.zeros((T, 5))
    ego[:, 0], ego[:, 1], ego[:, 4] = x, swerve * np.clip((x - 40.0) / 40.0, 0.0, 1.0), v
    others = [np.tile([86.0, -3.35, 0, 0, 0, 0, 0], (T, 1))]
    if variant == "present":
        ped = np.tile([93.0, -3.2, math.pi / 2, 0, 0, 0, 0], (T, 1))
        walking = t >= 6.4
        ped[walking, 1] = -3.2 + 1.4 * (t[walking] - 6.4)
        others.append(ped)
    others = np.stack(others, axis=1)
    replanned = np.zeros(T, bool)
    replanned[[5, 20]] = True
    exe, ref = np.zeros((T, 8)), np.zeros((T, 8))
    exe[replanned, 0], exe[replanned, 7] = 3.0, 1.0  # share 1 / 4 at each re-plan
    z12 = np.zeros((T, 12))
    return Trace(t=t, ego=ego, other=others[:, 0], action=np.zeros((T, 2)), surprise=np.zeros(T), evidence=np.zeros(T),
                 replanned=replanned, components_reference=ref, components_executed=exe, belief_mean=z12, belief_sd=z12,
                 collided=np.zeros(T, bool), departed=np.zeros(T, bool), predicted_ov_xy=np.zeros((T, 1, 1, 2)),
                 planned_ego=np.zeros((T, 1, 5)), others=others, meta={"onset_time": 6.4})


def _store(tmp_path):
    """full: stops short of the bus in present, swerves 0.5 m in absent; no-epistemic: drives on.
    One no-epistemic / absent run has no trace (deleted)."""
    store = Store(tmp_path)
    n = 0
    for model in ("full", "no-epistemic"):
        for sv in ("present", "absent"):
            for seed in range(2):
                sc = occluded_crossing(sv)
                tr = _trace(sv, 10.0, stop_at=70.0 if (model, sv) == ("full", "present") else None,
                            swerve=0.5 if (model, sv) == ("full", "absent") else 0.0)
                row = {**describe_scenario(sc), **summarise(tr, sc), "run_key": f"k{n:04d}", "spec": "oc", "variant": model,
                       "param_set": "default", "repetition": seed, "seed": seed, "status": "ok", "wall_s": 1.0,
                       "version": "0", "config_json": "{}"}
                store.write(row, tr)
                n += 1
    (tmp_path / "runs" / "k0006.parquet").unlink()  # no-epistemic / absent, seed 0: its trace deleted
    return store


def test_trace_round_trip_keeps_the_pedestrian(tmp_path):
    tr = _trace("present", 10.0)
    tr.to_parquet(tmp_path / "t.parquet")
    back = OCR.load_trace(tmp_path / "t.parquet")
    assert back.others.shape == (T, 2, 7)
    np.testing.assert_allclose(back.others, tr.others)


def test_section_measures_the_stored_traces(tmp_path):
    _store(tmp_path)
    rows = R.load_summaries(tmp_path)
    by = {}
    for r in rows:
        by.setdefault(r["variant"], []).append(r)
    [(title, body)] = OCR.report_sections(by, results_dir=tmp_path)
    assert "Occluded crossing" in title
    assert "1 finished run(s) without a stored trace" in body
    assert body.count("<img") == 1 and "data:image/png;base64," in body
    for label in ("min. speed before the occluder", "lateral offset at the occluder", "first sight of the hidden region",
                  "pedestrian: collision", "pedestrian: stopped", "epistemic share"):
        assert label in body
    header = re.search(r"<thead>(.*?)</thead>", body).group(1)
    assert header.count("<th>") == 2 + 4 and "full<br>present" in header and "no-epistemic<br>absent" in header
    table = re.search(r"<tbody>(.*?)</tbody>", body).group(1)
    cells = {re.search(r"<td>(.*?)</td>", tr).group(1): re.findall(r"<td>(.*?)</td>", tr)[2:]
             for tr in re.findall(r"<tr>(.*?)</tr>", table)}
    # columns: full/absent, full/present, no-epistemic/absent, no-epistemic/present (order of the runs' variants)
    cols = re.findall(r"<th>([^<]*)<br>([^<]*)</th>", header)
    i = {c: k for k, c in enumerate(cols)}
    assert cells["runs"][i[("no-epistemic", "absent")]] == "1"  # k0006 lost its trace
    assert cells["min. speed before the occluder"][i[("full", "present")]].startswith("0 ± 0")
    assert cells["min. speed before the occluder"][i[("no-epistemic", "present")]].startswith("10 ± 0")
    assert cells["lateral offset at the occluder&#x27;s rear end"][i[("full", "absent")]].startswith("0.5 ± 0")
    assert cells["pedestrian: stopped"][i[("full", "present")]].startswith("100.0 %")
    assert cells["pedestrian: collision"][i[("no-epistemic", "present")]].startswith("100.0 %")
    assert cells["never saw the hidden region"][i[("full", "present")]].startswith("100.0 %")
    assert cells["epistemic share of the value gain"][i[("full", "absent")]].startswith("0.25 ± 0")
    assert "—" in cells["pedestrian: collision"][i[("full", "absent")]]


def test_no_section_without_runs_and_a_note_without_traces(tmp_path):
    assert OCR.report_sections({"full": [{"scenario": "front-to-rear", "status": "ok"}]}, results_dir=tmp_path) == []
    rows = [{"scenario": "occluded-crossing", "scenario_variant": "present", "status": "ok", "run_key": "gone"}]
    [(_, body)] = OCR.report_sections({"full": rows}, results_dir=tmp_path)
    assert "No stored traces" in body and "<img" not in body


def test_build_report_shows_the_section(tmp_path):
    _store(tmp_path / "res")
    out = R.build_report(tmp_path / "res", tmp_path / "report.html", n_samples=50)
    text = out.read_text()
    assert "<h2>Occluded crossing: the kind&#x27;s measurements per model and scenario variant</h2>" in text
    assert "min. speed before the occluder" in text


@pytest.mark.parametrize("hook_takes_dir", [True, False])
def test_section_hooks_with_and_without_results_dir(tmp_path, hook_takes_dir):
    seen = {}

    def with_dir(rows, results_dir=None):
        seen["dir"] = results_dir
        return [("t", "h")]

    def without(rows):
        seen["dir"] = "not given"
        return [("t", "h")]

    hook = with_dir if hook_takes_dir else without
    assert R._call_section(hook, {}, tmp_path) == [("t", "h")]
    assert seen["dir"] == (tmp_path if hook_takes_dir else "not given")


def test_a_real_run_measured_from_its_stored_trace_as_in_memory(tmp_path):
    """One simulated run (full model, present): the section's values, read back from the stored
    trace, are the kind's ``details`` of the in-memory trace."""
    from aidm.agent.presets import resolve
    from aidm.scenario_kinds.occluded_crossing import details
    from aidm.sim.run import run

    sc = occluded_crossing("present")
    tr = run(sc, resolve("published", "full", scenario_overrides=sc.driver_overrides), repetition=0, variant="full")
    row = {**describe_scenario(sc), **summarise(tr, sc), "run_key": "real0", "variant": "full", "param_set": "default",
           "status": "ok", "seed": int(tr.meta["seed"])}
    Store(tmp_path).write(row, tr)
    [rec], missing = OCR.measure_runs([row], tmp_path)
    assert missing == 0
    want = details(tr, sc)
    for key, value in want.items():
        assert rec[key] == (pytest.approx(value) if isinstance(value, float) else value), key
    [(_, body)] = OCR.report_sections({"full": [row]}, results_dir=tmp_path)
    assert f"{want['min_speed_before']:.3g} <span" in body and "<img" in body
