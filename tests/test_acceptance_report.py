"""scripts/acceptance_report.py: the issue-3 verdicts from constructed acceptance CSVs."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import acceptance_report as ar  # noqa: E402


def _write(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _lat(variant, outcome, rep, brake="4.0", steer="4.1", kind="full"):
    return {"kw_variant": variant, "outcome": outcome, "repetition": str(rep), "brake_rt": brake,
            "steer_rt": steer, "variant": kind}


def test_lateral_verdicts_and_x10_fall(tmp_path):
    rows = [_lat("steep", "passed_left", r) for r in range(10)]
    rows += [_lat("medium", "collision" if r < 8 else "passed_left", r) for r in range(10)]
    rows += [_lat("shallow", "passed_right" if r < 7 else "collision", r) for r in range(10)]
    x10 = [_lat("medium", "collision" if r < 6 else "passed_left", r, kind="policies-x10") for r in range(10)]
    _write(tmp_path / "lateral.csv", rows)
    _write(tmp_path / "lateral-x10.csv", x10)
    lines = ar.lateral(ar._rows(tmp_path / "lateral.csv"), ar._rows(tmp_path / "lateral-x10.csv"))
    text = "\n".join(lines)
    assert "steep (n=10): passed left 1.00, collisions 0.00 (>= 0.90, 0): met" in text
    assert "medium (n=10): collisions 0.80 (0.60-0.95): met" in text
    # shallow: 0.7 passed right and 0.3 collisions misses both bounds
    assert "shallow (n=10): passed right 0.70, collisions 0.30 (>= 0.80, <= 0.15): **not met**" in text
    # 0.8 -> 0.6 is a 25 % fall: met (the bound is inclusive)
    assert "collisions 0.80 -> 0.60 (fall 25%, >= 25 %): met" in text


def test_rt_outside_human_range_is_not_met(tmp_path):
    rows = [_lat("steep", "passed_left", r, brake="9.0") for r in range(4)]
    lines = ar.lateral(rows, [])
    assert any(line.startswith("- steep median brake RT 9.00 s") and line.endswith("**not met**") for line in lines)
    assert lines[-1] == "- policies-x10: no runs"


def test_intersection_and_benign(tmp_path):
    rows = [{"kw_variant": "rs", "outcome": "avoided_by_steering", "brake_rt": "3.2", "steer_rt": "3.3"}] * 8
    rows += [{"kw_variant": "rns", "outcome": "collision" if i < 6 else "avoided_by_braking",
              "brake_rt": "1.3", "steer_rt": ""} for i in range(8)]
    text = "\n".join(ar.intersection(rows))
    assert "RS (n=8): collisions 0.00 (<= 0.15): met" in text
    assert "RNS (n=8): collisions 0.75 (>= RS + 0.25, ours; humans 0.58): met" in text
    assert "median brake RT RNS, RS: 1.30, 3.20 s (RNS shorter): met" in text
    # no RNS run steered: no median, so "shorter" cannot be shown
    assert "median steer RT RNS, RS: none, 3.30 s (RNS shorter): **not met**" in text

    def b(var, dv, y):
        return {"variant": var, "max_abs_speed_change": str(dv), "max_abs_y": str(y), "min_accel": "-0.1",
                "replan_times": ""}

    ok = ar.benign([b("full", 0.4, 0.001)] * 8 + [b("no-norms", 9.0, 0.5)] * 8)
    assert ok[0].endswith(": met") and "no-norms (n=8): max |dv| 9.00-9.00" in ok[1]
    bad = ar.benign([b("full", 0.4, 0.001)] * 7 + [b("full", 1.5, 0.001)])
    assert bad[0].endswith("**not met**")
    # out of the lane's normal band, (3.65 - 1.72) / 2 = 0.965 m on the shipped benign road
    assert "|y| <= 0.965" in ok[0]
    assert ar.benign([b("full", 0.4, 1.0)])[0].endswith("**not met**")
