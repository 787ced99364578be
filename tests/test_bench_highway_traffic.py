"""The collision classification of benchmarks/bench_highway_traffic.py (issue 24, item 5)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

_spec = importlib.util.spec_from_file_location("bench_highway_traffic", Path(__file__).resolve().parents[1] / "benchmarks" / "bench_highway_traffic.py")
B = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(B)


def car(x, y, speed=20.0, heading=0.0):
    return {"x": x, "y": y, "heading": heading, "speed": speed, "length": 5.0, "width": 2.0}


def test_rear_end_which_one_hit_which():
    aidm = car(0.0, 0.0, 25.0)
    ahead = car(5.5, 0.1, 20.0)  # 0.5 m bumper gap, closing at 5 m/s
    assert B.contact_axis(aidm, ahead) == "longitudinal"
    assert B.classify(aidm, ahead) == "rear_end_aidm_behind"
    behind = car(-5.5, 0.0, 30.0)
    assert B.classify(car(0.0, 0.0, 20.0), behind) == "rear_end_aidm_ahead"


def test_side_swipe_by_whose_lateral_motion():
    # alongside (longitudinal overlap), 0.3 m lateral gap; highway-env's y to the right
    changing = car(0.0, 0.0, 20.0, heading=0.05)  # moving right at 1 m/s, toward the other
    straight = car(1.0, 2.3, 20.0)
    assert B.contact_axis(changing, straight) == "lateral"
    assert B.classify(changing, straight) == "side_swipe_aidm_lane_change"
    assert B.classify(straight, changing) == "side_swipe_other_lane_change"
    # the longitudinal gap closes last: a rear-end even though it moves laterally
    assert B.classify(car(0.0, 0.0, 25.0, heading=0.05), car(6.0, 2.1, 20.0)) == "rear_end_aidm_behind"


def test_not_closing_is_other_and_lane_change_flag():
    apart = car(0.0, 0.0, 20.0)
    assert B.contact_axis(apart, car(10.0, 4.0, 25.0)) is None
    assert B.classify(apart, car(10.0, 4.0, 25.0)) == "other"
    lanes = [0.0, 4.0, 8.0]
    assert not B._changing_lane(car(0.0, 4.1), lanes)
    assert B._changing_lane(car(0.0, 2.0), lanes)  # between lanes
    assert B._changing_lane(car(0.0, 4.0, 20.0, heading=math.asin(0.5 / 20.0)), lanes)  # 0.5 m/s lateral
