"""scripts/equivalence_statistical.py: the paired comparison of optimised and reference runs
(issue 5's statistical fallback) accepts equal distributions and rejects a shifted one."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import equivalence_statistical as eq  # noqa: E402


def _write(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _runs(shift_brake: float = 0.0, flip_outcomes: int = 0, seed: int = 0):
    rng = np.random.default_rng(seed)
    f2r, lat = [], []
    for speed in (10, 15):
        for gap in (1.0, 2.0):
            for s in range(8):
                out = "brake" if s % 3 else "lane change"
                if flip_outcomes and len(f2r) < flip_outcomes:
                    out = "collision"
                f2r.append({"speed": speed, "gap": gap, "seed": s, "outcome": out,
                            "brake_onset": round(1.0 + gap / 2 + 0.1 * rng.normal() + shift_brake * (1 + 0.3 * rng.random()), 6),
                            "perception_delay": 3, "first_replan_after_onset": 0.8})
    for v in ("steep", "medium"):
        for r in range(16):
            lat.append({"kw_variant": v, "repetition": r, "outcome": "collision" if r % 2 else "passed left",
                        "brake_rt": 1.5 + 0.01 * r, "steer_rt": "" if r % 4 == 0 else 1.7})
    return f2r, lat


def _setup(tmp_path, ref_kwargs):
    for mode, kw in (("optimised", {}), ("reference", ref_kwargs)):
        f2r, lat = _runs(**kw)
        _write(tmp_path / mode / "front_to_rear_runs_full.csv", f2r)
        _write(tmp_path / mode / "lateral.csv", lat)


def test_identical_runs_are_accepted_and_reported(tmp_path):
    _setup(tmp_path, {})
    assert eq.compare(tmp_path, 0.05) == 0
    text = (tmp_path / "equivalence_statistical.md").read_text()
    assert "32 paired runs" in text and "32 identical" in text and "No test rejects" in text


def test_a_shifted_brake_onset_and_flipped_outcomes_are_rejected(tmp_path):
    _setup(tmp_path, {"shift_brake": 0.3, "flip_outcomes": 12})
    assert eq.compare(tmp_path, 0.05) == 1
    text = (tmp_path / "equivalence_statistical.md").read_text()
    assert "front-to-rear brake_onset" in text and "front-to-rear outcome collision" in text


def test_mcnemar_and_wilcoxon_on_small_tables():
    pairs = [({"o": "a", "t": "1.0"}, {"o": "a", "t": "1.0"}), ({"o": "a", "t": ""}, {"o": "b", "t": "2.0"})]
    table = eq.mcnemar_by_class(pairs, "o")
    assert table["a"][:4] == (2, 1, 1, 0) and table["b"][:4] == (0, 1, 0, 1)
    assert eq.wilcoxon_paired(pairs, "t") == (1, 0, 0.0, 1.0)  # only the first pair has both values


def test_baseline_tree_runs_that_trees_scripts_without_reference_paths(tmp_path, monkeypatch):
    """--baseline-tree: the baseline side runs the other tree's scripts on its own sources
    (PYTHONPATH), not AIDM_REFERENCE_PATHS; the report names the baseline."""
    calls = []
    monkeypatch.setattr(eq.subprocess, "run", lambda cmd, check, env: calls.append((cmd, env)))
    tree = tmp_path / "before"
    eq._run("reference", tmp_path / "out", 2, 8, 16, tree)
    eq._run("optimised", tmp_path / "out", 2, 8, 16, tree)
    (ref_grid, ref_env), (ref_lat, _), (opt_grid, opt_env), _ = calls
    assert ref_grid[1] == str(tree / "scripts" / "front_to_rear_grid.py") and ref_lat[1] == str(tree / "scripts" / "scenario_acceptance.py")
    assert ref_env["PYTHONPATH"].split(eq.os.pathsep)[0] == str(tree / "src") and "AIDM_REFERENCE_PATHS" not in ref_env
    assert opt_grid[1] == str(eq.HERE / "front_to_rear_grid.py") and "AIDM_REFERENCE_PATHS" not in opt_env
    eq._run("reference", tmp_path / "out2", 2, 8, 16, None)
    assert calls[-1][1]["AIDM_REFERENCE_PATHS"] == "1"
    _setup(tmp_path, {})
    eq.compare(tmp_path, 0.05, "the code of abc123")
    assert "optimised vs the code of abc123" in (tmp_path / "equivalence_statistical.md").read_text()
