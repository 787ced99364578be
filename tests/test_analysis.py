"""Front-to-rear measurements (aidm.analysis.front_to_rear) on hand-built traces."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aidm.analysis import front_to_rear as f2r
from aidm.sim.trace import Trace

DT = 0.2


def make_trace(T: int = 20, onset: int | None = 4, H: int = 3, N: int = 2, **changes) -> Trace:
    """Both vehicles at 15 m/s in the ego lane, 26.7 m apart (centre to centre); the lead
    brakes from step ``onset`` (-2, -4, then -6 m/s^2, as its script does). ``changes`` maps a
    Trace field to a list of (index, value) assignments, applied in order."""
    t = np.arange(T) * DT
    ego = np.zeros((T, 5))
    ego[:, 0] = 15.0 * t
    ego[:, 4] = 15.0
    other = np.zeros((T, 7))
    other[:, 0] = 26.7 + 15.0 * t
    other[:, 4] = 15.0
    if onset is not None:
        other[onset:, 5] = np.maximum(-2.0 * np.arange(1, T - onset + 1), -6.0)
    tr = Trace(
        t=t, ego=ego, other=other, action=np.zeros((T, 2)), surprise=np.zeros(T), evidence=np.zeros(T),
        replanned=np.zeros(T, dtype=bool), components_reference=np.zeros((T, 8)), components_executed=np.zeros((T, 8)),
        belief_mean=np.zeros((T, 12)), belief_sd=np.zeros((T, 12)), collided=np.zeros(T, dtype=bool),
        departed=np.zeros(T, dtype=bool), predicted_ov_xy=np.zeros((T, H, N, 2)), planned_ego=np.zeros((T, H, 5)),
        meta={"scenario": "front-to-rear", "condition": {"speed": 15.0, "gap": 1.5}, "seed": 0},
        timing={"extend": [], "replan": []},
    )
    for name, assignments in changes.items():
        arr = getattr(tr, name)
        for index, value in assignments:
            arr[index] = value
    return tr


def FROM(k: int) -> slice:
    """Steps k .. T-1."""
    return slice(k, None)


ALL = slice(None)
DX20 = [((ALL, 0), np.arange(20) * DT * 15.0 + 6.7)]  # ego x such that dx = 20 m throughout
BRAKE = [((FROM(6), 0), -3.0)]  # the ego brakes at -3 m/s^2 from 0.4 s after the onset


def test_lead_onset_is_first_step_below_minus_0_1():
    tr = make_trace(onset=4)
    assert f2r.lead_onset_step(tr) == 4
    assert f2r.lead_onset_time(tr) == pytest.approx(0.8)
    at_threshold = make_trace(onset=None, other=[((2, 5), -0.1)])  # -0.1 is not below -0.1
    assert f2r.lead_onset_step(at_threshold) is None
    assert f2r.lead_onset_time(at_threshold) is None


def test_perception_delay_counts_from_onset_to_belief_below_minus_0_5():
    assert f2r.perception_delay(make_trace(belief_mean=[((FROM(7), 10), -0.6)])) == pytest.approx(3 * DT)
    # a dip before the onset does not count, and -0.5 itself is not below the threshold
    assert f2r.perception_delay(make_trace(belief_mean=[((1, 10), -3.0), ((FROM(5), 10), -0.5)])) is None
    # belief of the OV speed (column 9) is not the acceleration (column 10)
    assert f2r.perception_delay(make_trace(belief_mean=[((ALL, 9), -9.0)])) is None
    assert f2r.perception_delay(make_trace(onset=None, belief_mean=[((ALL, 10), -5.0)])) is None


def test_replan_times_and_first_replan_at_or_after_onset():
    tr = make_trace(replanned=[([1, 7, 9], True)])
    assert f2r.replan_times(tr) == pytest.approx([0.2, 1.4, 1.8])
    assert f2r.first_replan_after_onset(tr) == pytest.approx(3 * DT)
    assert f2r.first_replan_after_onset(make_trace(replanned=[(4, True)])) == 0.0
    assert f2r.first_replan_after_onset(make_trace(replanned=[(3, True)])) is None
    assert f2r.replan_times(make_trace()) == []


def test_brake_onset_is_first_executed_a_at_most_minus_1_at_or_after_onset():
    tr = make_trace(action=[((5, 0), -0.99), ((FROM(6), 0), -1.0)])
    assert f2r.brake_onset(tr) == pytest.approx(2 * DT)
    assert f2r.brake_onset(make_trace(action=[((slice(5, 7), 0), -0.5)])) is None
    assert f2r.brake_onset(make_trace(action=[((2, 0), -5.0)])) is None  # before the onset


def test_min_acceleration_only_after_onset():
    tr = make_trace(action=[((2, 0), -7.0), ((9, 0), -5.5), ((10, 0), 1.0)])
    assert f2r.min_acceleration_after_onset(tr) == -5.5
    assert f2r.min_acceleration_after_onset(make_trace(onset=None)) is None


def test_detection_prediction_matches_the_looming_threshold():
    # dx = 20 m: the threshold closing speed is 0.00215 (20^2 + 1.72^2 / 4) / 1.72 = 0.50092 m/s.
    # The ego closes at 0.4 m/s over steps 6-8 and at 0.6 m/s from step 9.
    tr = make_trace(ego=DX20 + [((slice(6, 9), 4), 15.4), ((FROM(9), 4), 15.6)])
    assert f2r.detection_prediction(tr) == pytest.approx((9 - 4) * DT)
    rate = f2r.looming_rate(tr)
    assert rate[8] < f2r.LOOMING_THRESHOLD < rate[9]
    assert rate[9] == pytest.approx(1.72 * 0.6 / (400 + 1.72**2 / 4))
    # just below the threshold: no detection
    assert f2r.detection_prediction(make_trace(ego=DX20 + [((ALL, 4), 15.5)])) is None
    # closing all along: detected at the onset step itself (first k >= onset), not before
    assert f2r.detection_prediction(make_trace(ego=DX20 + [((ALL, 4), 16.0)])) == 0.0
    assert f2r.detection_prediction(make_trace(onset=None, ego=DX20 + [((ALL, 4), 16.0)])) is None


OUTCOME_CASES = {
    "none": {},
    "leave_road": {"departed": [(FROM(12), True)]},
    "collision": {"collided": [(FROM(12), True)]},
    "braking_pre": {"action": [((FROM(2), 0), -2.0)]},
    "lane_change": {"ego": [((FROM(10), 1), 1.9)], "action": BRAKE},
    "brake_steer": {"ego": [((FROM(10), 1), 0.5)], "action": BRAKE},
    "brake_only": {"ego": [((FROM(10), 1), 0.49)], "action": BRAKE},
}


@pytest.mark.parametrize("expected", list(OUTCOME_CASES))
def test_outcome_classes(expected):
    assert f2r.outcome(make_trace(**OUTCOME_CASES[expected])) == expected


def test_outcome_precedence():
    def flagged(departs, collides):
        return make_trace(departed=[(FROM(departs), True)], collided=[(FROM(collides), True)], action=[((FROM(2), 0), -3.0)])

    assert f2r.outcome(flagged(8, 10)) == "leave_road"  # departed first
    assert f2r.outcome(flagged(10, 8)) == "collision"  # collided first
    assert f2r.outcome(flagged(9, 9)) == "collision"  # tie
    # steering without braking (and without crossing the lane line) is no brake class
    assert f2r.outcome(make_trace(ego=[((FROM(10), 1), 1.0)])) == "none"
    # a lane change wins over braking
    assert f2r.outcome(make_trace(ego=[((FROM(10), 1), 1.83)], action=BRAKE)) == "lane_change"
    # the lateral threshold of brake_steer is a parameter, and |y| counts (steering right too)
    braked_steered = make_trace(ego=[((FROM(10), 1), -0.3)], action=BRAKE)
    assert f2r.outcome(braked_steered) == "brake_only"
    assert f2r.outcome(braked_steered, steer_lateral=0.3) == "brake_steer"
    # without a lead onset every brake is before it, and there is no "after onset"
    assert f2r.outcome(make_trace(onset=None, action=[((FROM(15), 0), -2.0)])) == "braking_pre"
    assert f2r.outcome(make_trace(onset=None, ego=[((FROM(10), 1), 2.0)])) == "none"


def test_summary_is_json_ready_and_complete():
    tr = make_trace(replanned=[(6, True)], action=[((FROM(7), 0), -4.0)], belief_mean=[((FROM(6), 10), -2.0)])
    s = f2r.summary(tr)
    json.dumps(s, allow_nan=False)
    assert s["lead_onset_time"] == pytest.approx(0.8)
    assert s["perception_delay"] == pytest.approx(0.4)
    assert s["first_replan_after_onset"] == pytest.approx(0.4)
    assert s["brake_onset"] == pytest.approx(0.6)
    assert s["min_acceleration"] == -4.0
    assert s["replan_times"] == pytest.approx([1.2])
    assert s["outcome"] == "brake_only"
    assert s["detection_prediction"] is None
    assert (s["collided"], s["departed"], s["max_abs_lateral"], s["min_speed"]) == (False, False, 0.0, 15.0)


def test_step_timing_separates_extension_and_replan():
    tr = make_trace()
    tr.timing = {"extend": [30.0, 0.01, 0.02, 0.03], "replan": [0.5]}
    st = f2r.step_timing(tr)
    assert st["extend"]["count"] == 4 and st["extend"]["median_s"] == pytest.approx(0.025)
    assert (st["extend"]["max_s"], st["extend"]["first_s"]) == (30.0, 30.0)
    assert st["extend"]["median_after_first_s"] == pytest.approx(0.02)
    assert st["replan"] == {"count": 1, "median_s": 0.5, "mean_s": 0.5, "max_s": 0.5, "first_s": 0.5, "median_after_first_s": None}
    tr.timing = {"extend": [0.01]}
    assert set(f2r.step_timing(tr)["replan"].values()) == {0, None}
