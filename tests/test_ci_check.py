"""The CI speed guard's comparison (benchmarks/ci_check.py): calibrated against machine speed."""

from __future__ import annotations

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location("ci_check", Path(__file__).resolve().parents[1] / "benchmarks" / "ci_check.py")
ci_check = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ci_check)

REF = {"extend_median_s": 0.08, "replan_median_s": 0.27, "calibration_s": 0.034}


def test_a_slower_machine_alone_does_not_fail():
    m = {"extend_median_s": 0.20, "replan_median_s": 0.60, "calibration_s": 0.068}  # 2x slower machine, 2.5x raw
    assert ci_check.compare(m, REF, 2.0) == []


def test_slower_code_on_the_same_machine_fails():
    m = {"extend_median_s": 0.17, "replan_median_s": 0.27, "calibration_s": 0.034}
    failures = ci_check.compare(m, REF, 2.0)
    assert len(failures) == 1 and failures[0].startswith("extend_median_s")


def test_without_a_recorded_calibration_the_raw_ratio_is_used():
    ref = {k: v for k, v in REF.items() if k != "calibration_s"}
    m = {"extend_median_s": 0.17, "replan_median_s": 0.5, "calibration_s": 0.068}
    assert len(ci_check.compare(m, ref, 2.0)) == 1
    assert ci_check.compare({"extend_median_s": 0.15, "replan_median_s": None, "calibration_s": 0.03}, ref, 2.0) == []


def test_a_fast_calibration_alone_does_not_fail_unchanged_code():
    m = {"extend_median_s": 0.09, "replan_median_s": 0.30, "calibration_s": 0.015}  # calibration 2.3x faster
    assert ci_check.compare(m, REF, 2.0) == []


def test_slower_code_on_a_slower_day_fails():
    m = {"extend_median_s": 0.40, "replan_median_s": 0.27, "calibration_s": 0.045}  # 5x raw, 3.8x calibrated
    failures = ci_check.compare(m, REF, 2.0)
    assert len(failures) == 1 and failures[0].startswith("extend_median_s")
