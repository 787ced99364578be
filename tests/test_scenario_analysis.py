"""Response times and outcome classes of the lateral-incursion and intersection runs, on
constructed traces (no driver runs)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import aidm  # noqa: F401
from aidm.analysis import intersection as IX
from aidm.analysis import lateral_incursion as LI
from aidm.analysis import responses as R
from aidm.sim.trace import Trace

DT = 0.2


def make_trace(n=30, *, ego_y=None, ego_x=None, ego_delta=None, accel=None, other_x=None, other_y=None, other_omega=None,
               other_v=None, collided=None, departed=None, onset=0.4):
    t = np.round(np.arange(n) * DT, 10)
    ego = np.zeros((n, 5))
    ego[:, 0] = 17.88 * t if ego_x is None else ego_x
    ego[:, 1] = 0.0 if ego_y is None else ego_y
    ego[:, 3] = 0.0 if ego_delta is None else ego_delta
    ego[:, 4] = 17.88
    other = np.zeros((n, 7))
    other[:, 0] = 100.0 - 17.88 * t if other_x is None else other_x
    other[:, 1] = 3.65 if other_y is None else other_y
    other[:, 2] = math.pi
    other[:, 4] = 17.88 if other_v is None else other_v
    if other_omega is not None:
        other[:, 6] = other_omega
    action = np.zeros((n, 2))
    if accel is not None:
        action[:, 0] = accel
    z = np.zeros
    return Trace(
        t=t, ego=ego, other=other, action=action, surprise=z(n), evidence=z(n), replanned=z(n, bool),
        components_reference=z((n, 8)), components_executed=z((n, 8)), belief_mean=z((n, 12)), belief_sd=z((n, 12)),
        collided=z(n, bool) if collided is None else np.asarray(collided, bool),
        departed=z(n, bool) if departed is None else np.asarray(departed, bool),
        predicted_ov_xy=z((n, 1, 1, 2)), planned_ego=z((n, 1, 5)), meta={"onset_time": onset, "dt": DT},
    )


# ------------------------------------------------------------------------------------------
# Threshold crossings
# ------------------------------------------------------------------------------------------


def test_crossing_time_interpolates_between_the_bracketing_samples():
    t = np.array([0.0, 0.2, 0.4, 0.6])
    # Source Data RS example: a = -0.2 at 3.4 s, -4.219 at 3.6 s -> crossing 3.4 + 0.2 * 0.8 / 4.019
    assert R.crossing_time([3.4, 3.6], [-0.2, -4.219], -1.0, below=True) == pytest.approx(3.4 + 0.2 * 0.8 / 4.019)
    assert R.crossing_time(t, [0.0, -0.5, -1.5, -3.0], -1.0, below=True) == pytest.approx(0.3)
    assert R.crossing_time(t, [0.0, 0.004, 0.0114, 0.02], 0.0077, below=False) == pytest.approx(0.3)
    assert R.crossing_time(t, [-2.0, -3.0, 0.0, 0.0], -1.0, below=True) == 0.0  # already past at t0
    assert R.crossing_time(t, [0.0, -1.0, -0.9, 0.0], -1.0, below=True) is None  # touching is not crossing
    # only the first crossing counts
    assert R.crossing_time(t, [0.0, -2.0, 0.0, -2.0], -1.0, below=True) == pytest.approx(0.1)


def test_brake_and_steer_rt_from_onset():
    accel = np.zeros(30)
    accel[20], accel[21:] = -0.2, -4.0  # a0 hold at 4.0 s, braking from 4.2 s
    delta = np.zeros(30)
    delta[19:] = np.linspace(0.0, 0.05, 11)  # |delta| ramps 0.005 rad per step from 3.8 s
    tr = make_trace(accel=accel, ego_delta=-delta)  # steering to the right counts as well (absolute)
    assert R.brake_time(tr) == pytest.approx(4.0 + 0.2 * 0.8 / 3.8)
    assert R.brake_response_time(tr) == pytest.approx(4.0 + 0.2 * 0.8 / 3.8 - 0.4)
    assert R.steer_time(tr) == pytest.approx(4.0 + 0.2 * (0.0077 - 0.005) / 0.005)
    assert R.steer_response_time(tr, onset=1.0) == pytest.approx(3.0 + 0.2 * 0.54)
    none = make_trace()
    assert R.brake_response_time(none) is None and R.steer_response_time(none) is None
    # a response before the onset is negative (human RNS data have such responses)
    early = np.zeros(30)
    early[2:] = -3.0
    assert R.brake_response_time(make_trace(accel=early), onset=0.7) == pytest.approx(0.2 + 0.2 / 3.0 - 0.7)
    with pytest.raises(ValueError, match="onset"):
        tr.meta.pop("onset_time")
        R.brake_response_time(tr)


def test_collision_and_departure_flags():
    c = np.zeros(30, bool)
    c[27] = True
    d = np.zeros(30, bool)
    d[12:] = True
    tr = make_trace(collided=c, departed=d)
    assert R.collided(tr) and R.collision_time(tr) == pytest.approx(5.4)
    assert R.departed(tr) and R.departure_time(tr) == pytest.approx(2.4)
    assert not R.collided(make_trace()) and not R.departed(make_trace())


# ------------------------------------------------------------------------------------------
# Lateral incursion
# ------------------------------------------------------------------------------------------


def test_incursion_onset_read_from_the_ov_steering():
    om = np.zeros(30)
    om[3:8] = 0.01  # backward-looking: first steering recorded at 0.6 s -> it started at 0.4 s
    assert LI.incursion_onset(make_trace(other_omega=om, onset=9.9)) == pytest.approx(0.4)
    om = np.zeros(30)
    om[5] = -0.02
    assert LI.incursion_onset(make_trace(other_omega=om)) == pytest.approx(0.8)
    assert LI.incursion_onset(make_trace(onset=0.4)) == 0.4  # never steers: the scenario's onset


def test_incursion_outcomes():
    # vehicles pass at t = 100 / 35.76 = 2.80 s
    left = make_trace(ego_y=np.linspace(0.0, 3.0, 30), other_y=np.full(30, 0.5))
    assert LI.outcome(left) == "passed_left"
    right = make_trace(ego_y=np.linspace(0.0, -1.0, 30), other_y=np.full(30, 1.4))
    assert LI.outcome(right) == "passed_right"
    p = LI.passing(right)
    assert p[0] == pytest.approx(100 / 35.76) and p[1] == pytest.approx(np.interp(p[0], right.t, right.ego[:, 1]) - 1.4)
    c = np.zeros(30, bool)
    c[14] = True
    assert LI.outcome(make_trace(ego_y=np.linspace(0.0, 3.0, 30), other_y=np.full(30, 0.5), collided=c)) == "collision"
    # the side is read at the passing instant, not at the end (the ego returns to its lane later)
    y = np.where(np.arange(30) < 20, 3.0, 0.0)
    assert LI.outcome(make_trace(ego_y=y, other_y=np.full(30, 0.5))) == "passed_left"
    # never passed (ego stopped early): the last step's side
    stopped = make_trace(ego_x=np.full(30, 10.0), other_x=np.full(30, 50.0), ego_y=np.full(30, -1.0), other_y=np.full(30, 0.5))
    assert LI.passing(stopped) is None and LI.outcome(stopped) == "passed_right"
    assert set(LI.DEPOSIT_NAMES) == set(LI.OUTCOMES)


def test_incursion_summary_with_departure():
    om = np.zeros(30)
    om[3] = 0.01
    d = np.zeros(30, bool)
    d[16:] = True
    accel = np.zeros(30)
    accel[21:] = -5.0
    s = LI.summary(make_trace(other_omega=om, departed=d, accel=accel, ego_y=np.linspace(0, -3, 30), other_y=np.full(30, 1.6)))
    assert s["outcome"] == "passed_right" and s["departed"] and s["departure_time"] == pytest.approx(3.2)
    assert s["onset_time"] == pytest.approx(0.4) and s["brake_rt"] == pytest.approx(4.0 + 0.2 / 5 - 0.4)
    assert s["steer_rt"] is None and s["collision_time"] is None


# ------------------------------------------------------------------------------------------
# Intersection
# ------------------------------------------------------------------------------------------


def _turning_ov(n=50):
    """OV going north on x = 0 at 6.802 m/s from y = -18.712 (RNS-like, no turn needed here)."""
    t = np.arange(n) * DT
    other = np.zeros((n, 7))
    other[:, 1] = -18.712 + 6.802 * t
    other[:, 2] = math.pi / 2
    other[:, 4] = 6.802
    return other


def test_intersection_outcomes_and_flags():
    base = dict(other_x=None, onset=0.7045)
    # steered into the escape lane
    y = np.clip(np.linspace(-1.0, 5.0, 50), 0.0, 3.65)
    delta = np.zeros(50)
    delta[10:14] = 0.03
    tr = make_trace(50, ego_y=y, ego_delta=delta, **base)
    assert IX.outcome(tr) == "avoided_by_steering"
    s = IX.summary(tr)
    assert s["steered"] and not s["braked"] and s["steer_rt"] == pytest.approx(1.8 + 0.2 * 0.0077 / 0.03 - 0.7045)
    # braked, stayed in its lane
    accel = np.zeros(50)
    accel[8:] = -6.0
    tr = make_trace(50, accel=accel, ego_y=np.full(50, 0.4), **base)
    assert IX.outcome(tr) == "avoided_by_braking"
    s = IX.summary(tr)
    assert s["braked"] and s["brake_rt"] == pytest.approx(1.4 + 0.2 / 6 - 0.7045)
    # collision wins over both
    c = np.zeros(50, bool)
    c[17] = True
    assert IX.outcome(make_trace(50, accel=accel, ego_y=y, collided=c, **base)) == "collision"
    assert IX.summary(make_trace(50, collided=c, **base))["collision_time"] == pytest.approx(3.4)


def test_intersection_onset_helpers():
    from aidm.world.road import StopLine

    line = StopLine(name="ov_stop", start=(-1.825, -11.82), end=(1.825, -11.82), heading=math.pi / 2)
    tr = make_trace(50)
    tr.other[:] = _turning_ov()
    # front bumper (centre + 2.1 m) reaches y = -11.82 at (-11.82 + 16.612) / 6.802 s
    assert IX.stop_line_crossing_time(tr, line) == pytest.approx(4.792 / 6.802)
    assert IX.motion_start_time(tr) is None  # moving from the start
    rs = make_trace(50)
    rs.other[:, 2] = math.pi / 2
    rs.other[:, 1] = -13.922
    rs.other[:, 4] = np.r_[0, 0, 0, 1.4715 * DT * np.arange(1, 48)]
    assert IX.motion_start_time(rs) == pytest.approx(0.4)
