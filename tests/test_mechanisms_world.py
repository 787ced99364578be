"""Mechanisms of the generative process (aidm.world): bicycle, scripts, collisions, road, scenarios.

Model: docs/model.md §0.3-0.5 (vehicle dynamics, road, other vehicle), checked against the
paper's Fig. 3a Source Data (trapezoid rule and the lead braking trace).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st


def floats(lo, hi):
    # XLA-CPU flushes subnormals to zero; they are irrelevant to the model.
    return st.floats(lo, hi, allow_nan=False, allow_subnormal=False)


import aidm  # noqa: F401  (float64)
from aidm.world.collision import box_corners, boxes_overlap
from aidm.world.road import Lane, StraightRoad
from aidm.world.scenarios_lib import front_to_rear
from aidm.world.scripts import BrakingScript, ConstantScript, controls
from aidm.world.vehicle import VehicleParams, bicycle_step
from aidm.world.world import World

VP = VehicleParams()
DT = 0.2
LENGTH, WIDTH = VP.length, VP.width


@jax.jit
def _step(state, control):
    return bicycle_step(state, control, DT, VP.lf, VP.lr, VP.a_max, VP.w_max, VP.delta_max, VP.v_max)


def step(state, control):
    new, a_eff = _step(jnp.asarray(state, dtype=jnp.float64), jnp.asarray(control, dtype=jnp.float64))
    return np.asarray(new), float(a_eff)


# ----------------------------------------------------------------------------------------------
# Bicycle model (docs/model.md §0.3)
# ----------------------------------------------------------------------------------------------


@settings(deadline=None, max_examples=60)
@given(
    x=floats(-1e3, 1e3), y=floats(-10, 10), v=floats(0, 40),
)
def test_zero_control_straight_line_keeps_speed_and_lane_exactly(x, y, v):
    s = np.array([x, y, 0.0, 0.0, v])
    for _ in range(5):
        new, a_eff = step(s, [0.0, 0.0])
        assert new[1] == y and new[2] == 0.0 and new[3] == 0.0 and new[4] == v  # exact
        assert a_eff == 0.0
        assert new[0] == pytest.approx(s[0] + v * DT, rel=1e-14, abs=1e-12)
        s = new
    assert s[0] == pytest.approx(x + 5 * v * DT, rel=1e-13, abs=1e-11)


@settings(deadline=None, max_examples=80)
@given(v=floats(0, 40), a=floats(-8, 8), x=floats(-100, 100))
def test_straight_line_trapezoid_rule(v, a, x):
    new, a_eff = step([x, 0.0, 0.0, 0.0, v], [a, 0.0])
    v1 = new[4]
    assert v1 == pytest.approx(max(v + a * DT, 0.0), abs=1e-12)
    assert new[0] == pytest.approx(x + DT * (v + v1) / 2, rel=1e-13, abs=1e-12)
    assert new[1] == 0.0 and new[2] == 0.0
    assert a_eff == pytest.approx((v1 - v) / DT, abs=1e-9)


def test_constant_acceleration_from_rest_matches_closed_form():
    # Trapezoid rule is exact for constant acceleration: x = a t^2 / 2.
    s = np.zeros(5)
    for k in range(1, 11):
        s, _ = step(s, [2.0, 0.0])
        t = k * DT
        assert s[4] == pytest.approx(2.0 * t, rel=1e-12)
        assert s[0] == pytest.approx(0.5 * 2.0 * t**2, rel=1e-12)


def test_no_reversing_under_strong_braking():
    s = np.array([0.0, 0.0, 0.0, 0.0, 1.0])
    new, a_eff = step(s, [-8.0, 0.0])
    assert new[4] == 0.0  # 1 m/s - 8 * 0.2 would be -0.6
    assert a_eff == pytest.approx(-1.0 / DT, rel=1e-12)  # a_eff = -v / dt at the last step
    assert new[0] == pytest.approx(0.5 * DT * 1.0, rel=1e-12)  # trapezoid with v' = 0
    xs = [new[0]]
    for _ in range(5):
        new, a_eff = step(new, [-8.0, 0.0])
        assert new[4] == 0.0 and a_eff == 0.0
        xs.append(new[0])
    assert np.all(np.diff(xs) == 0.0)  # standing still, never backwards


@settings(deadline=None, max_examples=100)
@given(v=floats(0, 40), a=floats(-1e3, 1e3), theta=floats(-math.pi, math.pi),
       delta=floats(-math.pi / 4, math.pi / 4), w=floats(-1e3, 1e3))
def test_limits_clip(v, a, theta, delta, w):
    s = np.array([0.0, 0.0, theta, delta, v])
    new, a_eff = step(s, [a, w])
    assert new[4] >= 0.0
    assert abs(new[3]) <= VP.delta_max + 1e-15
    assert abs(new[3] - delta) <= VP.w_max * DT + 1e-12
    assert abs(a_eff) <= VP.a_max + 1e-9
    assert a_eff >= -v / DT - 1e-9
    if abs(a) <= VP.a_max and v + a * DT >= 0:
        assert a_eff == pytest.approx(a, abs=1e-9)  # inside the limits nothing is clipped
    # the clipped control is exactly what a huge one does
    clipped, a_clip = step(s, [np.clip(a, -VP.a_max, VP.a_max), np.clip(w, -VP.w_max, VP.w_max)])
    np.testing.assert_array_equal(new, clipped)


def test_steering_angle_saturates_at_pi_over_4():
    s = np.array([0.0, 0.0, 0.0, 0.0, 10.0])
    for _ in range(10):
        s, _ = step(s, [0.0, 100.0])
    assert s[3] == pytest.approx(math.pi / 4, abs=1e-15)
    assert s[2] > 0 and s[1] > 0  # turning left


def test_constant_steering_angle_follows_a_circle():
    # Kinematic bicycle, constant delta: turning radius R = lr / sin(beta), |centre - pos| = R.
    delta = 0.1
    beta = math.atan(VP.lr / (VP.lf + VP.lr) * math.tan(delta))
    radius = VP.lr / math.sin(beta)
    s = np.array([0.0, 0.0, 0.0, delta, 10.0])
    centre = np.array([-radius * math.sin(beta), radius * math.cos(beta)])
    for _ in range(20):
        s, _ = step(s, [0.0, 0.0])
        assert np.hypot(*(s[:2] - centre)) == pytest.approx(radius, rel=2e-3)
    assert s[2] == pytest.approx(20 * DT * 10.0 * math.sin(beta) / VP.lr, rel=1e-12)


# ----------------------------------------------------------------------------------------------
# Lead braking script in the World (docs/model.md §0.5; the paper's Fig. 3 Source Data)
# ----------------------------------------------------------------------------------------------


def test_braking_script_controls_sequence():
    script, commanded, got = BrakingScript(), 0.0, []
    for k in range(10):
        a, w, commanded = controls(script, round(k * DT, 10), DT, commanded)
        assert w == 0.0
        got.append(a)
    assert got == pytest.approx([0, 0, 0, -2, -4, -6, -6, -6, -6, -6], abs=1e-12)
    assert controls(ConstantScript(), 3.0, DT, -5.0)[:2] == (0.0, 0.0)


def test_world_lead_braking_profile_standstill_no_reversing():
    sc = front_to_rear(15.0, 1.5)
    world = World(sc)
    state = world.reset()
    accel, speed, xs = [], [state.other[4]], [state.other[0]]
    for _ in range(30):
        state = world.step(state, np.zeros(2))
        accel.append(state.other[5])
        speed.append(state.other[4])
        xs.append(state.other[0])
    accel, speed, xs = map(np.asarray, (accel, speed, xs))
    # step starting at 0.6 s applies -2, then -4, then -6 held
    np.testing.assert_allclose(accel[:7], [0, 0, 0, -2, -4, -6, -6], atol=1e-9)
    stop = int(np.argmax(speed == 0.0))
    assert stop > 0 and np.all(speed[stop:] == 0.0) and np.all(speed >= 0.0)
    # last braking step: a_eff = -v/dt (partial step), then no acceleration at standstill
    assert accel[stop - 1] == pytest.approx(-speed[stop - 1] / DT, abs=1e-9)
    assert accel[stop - 1] > -6.0
    np.testing.assert_allclose(accel[6:stop - 1], -6.0, atol=1e-9)
    assert np.all(accel[stop:] == 0.0)
    assert np.all(np.diff(xs) >= 0.0)  # never reverses
    assert np.all(state.other[1:4] == 0.0)  # straight line, no steering
    # ego with zero action: constant speed, exactly in lane
    assert state.ego[4] == 15.0 and state.ego[1] == 0.0
    assert state.ego[0] == pytest.approx(15.0 * 30 * DT, rel=1e-12)


def test_world_lead_trace_matches_fig3a_source_data():
    # the paper's Fig. 3a Source Data (15 m/s, 45 m bumper gap = 3.0 s): lead x, v.
    sd = {0.8: (14.6, 61.16), 1.0: (13.8, 64.0), 1.2: (12.6, 66.64), 1.4: (11.4, 69.04), 2.0: (7.8, 74.8),
          3.0: (1.8, 79.6), 3.2: (0.6, 79.84), 3.4: (0.0, 79.9), 5.0: (0.0, 79.9)}
    world = World(front_to_rear(15.0, 3.0))
    state = world.reset()
    assert state.other[0] == pytest.approx(49.2)
    seen = {}
    while state.t < 5.0 + 1e-9:
        seen[round(state.t, 1)] = (state.other[4], state.other[0])
        state = world.step(state, np.zeros(2))
    for t, (v, x) in sd.items():
        assert seen[t][0] == pytest.approx(v, abs=1e-3), t
        assert seen[t][1] == pytest.approx(x, abs=1e-3), t


# ----------------------------------------------------------------------------------------------
# Oriented-box overlap (collision outcome)
# ----------------------------------------------------------------------------------------------


def _overlap(a, b):
    return boxes_overlap(np.asarray(a, float), np.asarray(b, float), LENGTH, WIDTH)


def _segments_intersect(p1, p2, q1, q2):
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return (d1 * d2 < 0) and (d3 * d4 < 0)


def _inside(p, corners):
    # convex, counter-clockwise polygon
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        if (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) < 0:
            return False
    return True


def _reference_overlap(a, b):
    """Independent polygon test: an edge crossing, or one box containing a corner of the other."""
    ca = box_corners(a[0], a[1], a[2], LENGTH, WIDTH)
    cb = box_corners(b[0], b[1], b[2], LENGTH, WIDTH)
    for i in range(4):
        for j in range(4):
            if _segments_intersect(ca[i], ca[(i + 1) % 4], cb[j], cb[(j + 1) % 4]):
                return True
    return any(_inside(p, cb) for p in ca) or any(_inside(p, ca) for p in cb)


def test_box_corners_size_and_centre():
    c = box_corners(3.0, -1.0, 0.7, LENGTH, WIDTH)
    np.testing.assert_allclose(c.mean(axis=0), [3.0, -1.0], atol=1e-12)
    sides = np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)
    np.testing.assert_allclose(sides, [LENGTH, WIDTH, LENGTH, WIDTH], atol=1e-12)
    area2 = np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])
    assert area2 == pytest.approx(2 * LENGTH * WIDTH)  # counter-clockwise


@pytest.mark.parametrize(
    "b,expected",
    [
        ((0.0, 0.0, 0.0), True),  # identical
        ((4.19, 0.0, 0.0), True),  # bumpers 1 cm into each other
        ((4.21, 0.0, 0.0), False),  # 1 cm gap behind/ahead
        ((0.0, 1.71, 0.0), True),  # side by side, 1 cm overlap
        ((0.0, 1.73, 0.0), False),  # side by side, 1 cm gap
        ((4.19, 1.71, 0.0), True),  # corner on corner
        ((4.21, 1.71, 0.0), False),
        ((2.1 + 0.86 - 0.05, 0.0, math.pi / 2), True),  # crossing vehicle nose into the front
        ((2.1 + 0.86 + 0.05, 0.0, math.pi / 2), False),
        ((3.6, 2.8, math.pi / 4), False),  # bounding boxes overlap, rotated boxes do not
        ((2.9, 1.2, math.pi / 4), True),
        ((0.0, 0.0, 1.234), True),  # same centre, any heading
        ((-4.19, 0.0, math.pi), True),  # head-on, rotated by pi
        ((-4.21, 0.0, math.pi), False),
    ],
)
def test_box_overlap_known_pairs(b, expected):
    a = (0.0, 0.0, 0.0)
    assert _overlap(a, b) == expected
    assert _reference_overlap(np.asarray(a), np.asarray(b)) == expected  # the table itself is right


def test_box_overlap_aabb_case_is_a_real_rotated_case():
    # The (3.6, 2.8, pi/4) case: axis-aligned bounding boxes overlap, so a test that ignored
    # rotation would call it a collision.
    cb = box_corners(3.6, 2.8, math.pi / 4, LENGTH, WIDTH)
    assert cb[:, 0].min() < LENGTH / 2 and cb[:, 1].min() < WIDTH / 2


_pose = st.tuples(floats(-8, 8), floats(-5, 5), floats(-math.pi, math.pi))


@settings(deadline=None, max_examples=300)
@given(a=_pose, b=_pose)
def test_box_overlap_symmetric_and_matches_reference(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert _overlap(a, b) == _overlap(b, a)
    ref = _reference_overlap(a, b)
    # skip near-touching configurations where the two tests may legitimately round differently
    grown = _reference_overlap_scaled(a, b, 1.001)
    shrunk = _reference_overlap_scaled(a, b, 0.999)
    assume(grown == shrunk)
    assert _overlap(a, b) == ref


def _reference_overlap_scaled(a, b, f):
    global LENGTH, WIDTH
    keep = LENGTH, WIDTH
    LENGTH, WIDTH = keep[0] * f, keep[1] * f
    try:
        return _reference_overlap(a, b)
    finally:
        LENGTH, WIDTH = keep


@settings(deadline=None, max_examples=200)
@given(a=_pose, heading=floats(-math.pi, math.pi), direction=floats(-math.pi, math.pi),
       dist=floats(math.hypot(4.2, 1.72) + 1e-6, 1e4))
def test_boxes_far_apart_never_overlap(a, heading, direction, dist):
    # centres farther apart than the box diagonal (4.54 m) cannot overlap
    b = (a[0] + dist * math.cos(direction), a[1] + dist * math.sin(direction), heading)
    assert not _overlap(a, b)
    assert not _overlap(b, a)


def test_world_collided_uses_true_boxes(f2r):
    world = World(f2r)
    s = world.reset()
    assert not world.collided(s)
    touching = s.__class__(t=s.t, ego=s.ego, other=np.r_[s.ego[0] + 4.0, s.other[1:]], commanded=0.0)
    assert world.collided(touching)


# ----------------------------------------------------------------------------------------------
# Road (docs/model.md §0.4) and the front-to-rear scenario
# ----------------------------------------------------------------------------------------------


def test_front_to_rear_road_departure_thresholds(f2r):
    road = f2r.road
    y = np.array([-0.966, -0.964, 0.0, 3.65, 4.614, 4.616, -5.0, 10.0])
    np.testing.assert_array_equal(road.departed(y, WIDTH), [True, False, False, False, False, True, True, True])
    world = World(f2r)
    s = world.reset()
    for yy, exp in [(-0.97, True), (-0.96, False), (4.61, False), (4.62, True)]:
        moved = s.__class__(t=0.0, ego=np.r_[s.ego[0], yy, s.ego[2:]], other=s.other, commanded=0.0)
        assert world.departed(moved) is exp


def test_front_to_rear_road_geometry(f2r):
    centres, dirs = f2r.road.lane_arrays()
    np.testing.assert_allclose(centres, [0.0, 3.65])
    np.testing.assert_array_equal(dirs, [1, 1])
    assert f2r.road.edge_right_y == pytest.approx(-1.825) and f2r.road.edge_left_y == pytest.approx(5.475)


def test_straight_road_rejects_overlapping_lanes():
    with pytest.raises(ValueError, match="overlap"):
        StraightRoad(lanes=(Lane(centre_y=0.0), Lane(centre_y=3.0)), edge_right_y=-2.0, edge_left_y=6.0)
    # exactly one lane width apart is fine
    StraightRoad(lanes=(Lane(centre_y=0.0), Lane(centre_y=3.65)), edge_right_y=-1.825, edge_left_y=5.475)
    with pytest.raises(ValueError):
        StraightRoad(lanes=(), edge_right_y=-2.0, edge_left_y=2.0)
    with pytest.raises(ValueError):
        StraightRoad(lanes=(Lane(centre_y=0.0),), edge_right_y=2.0, edge_left_y=-2.0)
    with pytest.raises(ValueError, match="outside"):
        StraightRoad(lanes=(Lane(centre_y=0.0),), edge_right_y=-1.0, edge_left_y=5.0)


@pytest.mark.parametrize("speed,gap", [(0.0, 1.5), (-1.0, 1.5), (float("nan"), 1.5), (15.0, 0.0), (15.0, -0.5), (15.0, float("nan"))])
def test_front_to_rear_rejects_bad_conditions(speed, gap):
    with pytest.raises(ValueError):
        front_to_rear(speed, gap)


@pytest.mark.parametrize("speed,gap", [(15.0, 1.5), (25.0, 1.0), (10.0, 3.5), (15.0, 3.0)])
def test_front_to_rear_places_lead(speed, gap):
    sc = front_to_rear(speed, gap)
    assert sc.other.x == pytest.approx(speed * gap + 4.2)
    assert sc.ego.x == 0.0 and sc.ego.y == 0.0 and sc.other.y == 0.0
    assert sc.ego.v == speed and sc.other.v == speed
    assert isinstance(sc.other_script, BrakingScript)
    assert sc.driver_overrides == {"prediction": {"w_sd_model": 0.0045}}
