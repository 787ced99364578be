"""highway-env integration (``aidm.integrations.highway_env``).

The default tests use the tiny driver (tests/conftest.py shapes) on a highway-env road built
to equal the front-to-rear road (two 3.65 m lanes), so they share the front-to-rear
compilation with the other tests. A run in ``highway-v0`` itself compiles the driver for
its 4 x 4 m road and is marked slow; so is the full-model brake comparison.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

pytest.importorskip("highway_env")
gymnasium = pytest.importorskip("gymnasium")

from highway_env.road.lane import LineType, StraightLane  # noqa: E402
from highway_env.road.road import Road, RoadNetwork  # noqa: E402

from conftest import TINY_OVERRIDES  # noqa: E402
from aidm import InputError  # noqa: E402
from aidm.agent.presets import resolve  # noqa: E402
from aidm.analysis.front_to_rear import brake_onset  # noqa: E402
from aidm.integrations import highway_env as H  # noqa: E402
from aidm.sim import run  # noqa: E402
from aidm.world.scenarios_lib import front_to_rear  # noqa: E402

TINY = TINY_OVERRIDES
F2R_OVERRIDES = front_to_rear(15.0, 1.5).driver_overrides  # what the published preset applies in front-to-rear


class PaperLead(H.BrakingVehicle):
    LENGTH, WIDTH = 4.2, 1.72


def paper_sized(name: str, overrides: dict | None):
    """An AIDMVehicle of the paper's size (4.2 x 1.72 m) with the front-to-rear norms: its
    driver then equals the one ``aidm simulate front-to-rear`` runs."""
    from aidm.agent.presets import deep_merge

    over = deep_merge(overrides or {}, F2R_OVERRIDES)
    return H.AIDMVehicle.configure(name, length=4.2, width=1.72, norms="own-lane", n_perceived=1, overrides=over)


def three_lane_road() -> Road:
    """Three 4 m lanes (highway-v0's width); highway-env's lane 0 (y = 0) is the leftmost."""
    net = RoadNetwork()
    for y in (0.0, 4.0, 8.0):
        net.add_lane("a", "b", StraightLane([0.0, y], [5000.0, y], width=4.0, line_types=(LineType.STRIPED, LineType.STRIPED)))
    return Road(network=net, np_random=np.random.default_rng(0))


def paper_road(np_random=None) -> Road:
    """Two 3.65 m lanes; in highway-env's frame (y to the right) the left lane is at y = -3.65."""
    net = RoadNetwork()
    for i, y in enumerate((0.0, -3.65)):
        net.add_lane("a", "b", StraightLane([0.0, y], [5000.0, y], width=3.65, line_types=(LineType.STRIPED, LineType.STRIPED)))
    return Road(network=net, np_random=np_random or np.random.default_rng(0))


def brake_in_highway_env(cls, speed: float, gap: float, seed: int, seconds: float = 12.0, frequency: int = 15):
    """A lead braking at -6 m/s^2 ahead of an AIDMVehicle on ``paper_road``, simulated by
    highway-env's own road loop at ``frequency`` Hz. Returns (vehicle, lead)."""
    road = paper_road()
    ego = cls(road, [0.0, 0.0], 0.0, speed, seed=seed)
    lead = PaperLead(road, [speed * gap + 4.2, 0.0], 0.0, speed)
    road.vehicles += [ego, lead]
    for _ in range(int(round(seconds * frequency))):
        road.act()
        road.step(1.0 / frequency)
    return ego, lead


def highway_brake_onset(ego, lead) -> float | None:
    """Brake onset measured as ``aidm.analysis.front_to_rear.brake_onset`` measures it: the
    lead's onset is the first driver step whose *recorded* (backward-looking) acceleration is
    below -0.1 m/s^2, i.e. the end of its first braking step; then the first step at or after
    it with a commanded acceleration <= -1 m/s^2."""
    starts = [t for t, a in lead.accel_log if a < -0.1]
    if not starts:
        return None
    onset = round(starts[0] + lead.PERIOD, 9)
    hits = [e["t"] for e in ego.aidm_log if e["t"] >= onset - 1e-9 and e["accel"] <= -1.0]
    return round(hits[0] - onset, 9) if hits else None


# --------------------------------------------------------------------------- no compilation


def test_imports_without_the_extra_say_which_extra_to_install():
    for module, blocked in (("aidm.integrations.highway_env", "highway_env"), ("aidm.gym", "gymnasium")):
        code = f"import sys; sys.modules[{blocked!r}] = None\ntry:\n    import {module}\nexcept ImportError as e:\n    print(e)\n"
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        assert "pip install -e '.[integrations]'" in out.stdout, out.stdout + out.stderr
    # the core package does not need them
    code = "import sys; sys.modules['gymnasium'] = None; sys.modules['highway_env'] = None\nimport aidm, aidm.sim, aidm.api\nprint('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "ok", out.stderr


def test_road_description_of_highway_roads():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gymnasium.make("highway-v0")
        env.reset(seed=0)
    rd = H.road_description(env.unwrapped.road)
    assert [(lane.centre_y, lane.direction) for lane in rd.road.lanes] == [(0.0, 1), (4.0, 1), (8.0, 1), (12.0, 1)]
    assert (rd.road.lane_width, rd.road.edge_right_y, rd.road.edge_left_y) == (4.0, -2.0, 14.0)
    assert rd.other_norms[0].kind == "regions"
    # the paper's two-lane road, seen from highway-env's frame, is the front-to-rear road
    f2r = front_to_rear(15.0, 1.5)
    own = H.road_description(paper_road(), 1, 1.72, "own-lane", 0.0)
    assert own.road == f2r.road and own.other_norms == f2r.other_norms
    # two-way-v0: the strip with traffic both ways is the driver's oncoming lane
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gymnasium.make("two-way-v0")
        env.reset(seed=0)
    two = H.road_description(env.unwrapped.road, 1)
    assert [(lane.centre_y, lane.direction) for lane in two.road.lanes] == [(0.0, 1), (4.0, -1)]
    with pytest.raises(InputError):
        H.road_description(paper_road(), 1, norms="sideways")


def test_frame_maps_highway_states_to_the_driver_frame():
    road = paper_road()
    frame = H._Frame.for_road(road, 1)
    # highway-env: left lane at y = -3.65 (y to the right), heading +0.1 turns right
    assert frame.xy([10.0, -3.65]) == (10.0, pytest.approx(3.65))
    assert frame.heading(0.1) == pytest.approx(-0.1)
    back = H._Frame.for_road(road, -1)
    assert back.xy([10.0, -3.65]) == (-10.0, pytest.approx(0.0))
    assert back.heading(math.pi) == pytest.approx(0.0)


def test_configure_checks_and_registers_by_path():
    cls = H.AIDMVehicle.configure("CheckedAIDM", overrides={"belief.n_particles": 8})
    assert cls.path == "aidm.integrations.highway_env.CheckedAIDM"
    from highway_env.utils import class_from_path

    assert class_from_path(cls.path) is cls
    assert cls.driver_kwargs()["overrides"]["vehicle"]["length"] == 5.0
    with pytest.raises(InputError) as e:
        H.AIDMVehicle.configure("BadAIDM", overrides={"belief": {"n_particles": 0}})
    assert "\n" not in str(e.value) and e.value.field.startswith("belief.n_particles")
    with pytest.raises(InputError):
        H.AIDMVehicle.configure("AIDMVehicle")  # an existing name of the module
    with pytest.raises(InputError):
        H.AIDMVehicle.configure("X2", seed=3)
    assert H.AIDMVehicle.N_PERCEIVED == 3 and H.AIDMVehicle.configure("OneSlot", n_perceived=1).N_PERCEIVED == 1
    for bad, field in (({"n_perceived": 0}, "n_perceived"), ({"n_perceived": 9}, "n_perceived"), ({"n_perceived": 2.0}, "n_perceived"),
                       ({"norms": "own-lane"}, "norms"), ({"norms": "own-lane", "n_perceived": 2}, "norms")):
        with pytest.raises(InputError) as e:
            H.AIDMVehicle.configure("BadSlots", **bad)
        assert e.value.field == field and "\n" not in str(e.value)


def test_perceived_vehicles_k_nearest_slots():
    """The slot rule on a constructed three-lane road (module doc, "Perception"): the leader,
    the nearest ahead / alongside in each adjacent lane, then (K >= 4) the nearest others."""
    from aidm import VehicleState

    road = three_lane_road()
    ego = H.AIDMVehicle(road, [100.0, 4.0], 0.0, 20.0, seed=0)  # the middle lane
    frame = H._Frame.for_road(road, 1)
    rd = H.road_description(road, 1)
    me = VehicleState(x=100.0, y=4.0, heading=0.0, speed=20.0)

    def car(x, y, v=20.0):
        c = H.BrakingVehicle(road, [x, y], 0.0, v, brake_start=1e9)
        road.vehicles.append(c)
        return c

    road.vehicles.append(ego)
    lead, lead2 = car(130.0, 4.0), car(160.0, 4.0)
    left_beside, left_ahead = car(101.0, 0.0), car(120.0, 0.0)  # highway-env y = 0: the left lane
    right_behind = car(92.0, 8.0)  # 8 m behind: within the half lengths (5 m) + one car length (5 m)
    right_far = car(60.0, 8.0)  # 40 m behind at the same speed: not perceived
    assert H.perceived_vehicles(ego, me, frame, rd, 1) == [lead]
    assert H.perceived_vehicles(ego, me, frame, rd, 2) == [lead, left_beside]
    assert H.perceived_vehicles(ego, me, frame, rd, 3) == [lead, left_beside, right_behind]
    # K = 4: the nearest remaining one ahead or alongside (left_ahead, 20.4 m; lead2 is 60 m)
    assert H.perceived_vehicles(ego, me, frame, rd, 4) == [lead, left_beside, right_behind, left_ahead]
    assert H.perceived_vehicles(ego, me, frame, rd, 5)[-1] is lead2
    # a faster vehicle coming up from behind is perceived from as far as it closes in 3 s
    right_behind.position[0] = 70.0  # 30 m behind at the same speed: out of reach
    assert H.perceived_vehicles(ego, me, frame, rd, 3) == [lead, left_beside]
    right_far.speed = 28.0  # 40 m behind, 8 m/s faster: reach 10 + 24 = 34 m: still out
    assert right_far not in H.perceived_vehicles(ego, me, frame, rd, 3)
    right_behind.speed = 28.0  # 30 m behind, 8 m/s faster: within 34 m
    assert H.perceived_vehicles(ego, me, frame, rd, 3) == [lead, left_beside, right_behind]
    # the leftmost lane has one adjacent lane: K = 3 leaves a slot free
    me_left = VehicleState(x=100.0, y=8.0, heading=0.0, speed=20.0)  # driver frame: y = 8 is highway-env's lane 0
    got = H.perceived_vehicles(ego, me_left, frame, rd, 3)
    assert got == [left_beside, lead]  # the leader just ahead in its lane; the nearest in the middle lane (|dx| 30 < 60)
    # nobody ahead in the lane: the phantom leads
    road.vehicles[:] = [ego, left_beside]
    assert H.perceived_vehicles(ego, me, frame, rd, 3) == [H.PHANTOM, left_beside]


def test_slot_assignment_is_sticky():
    a, b, c, d = (object() for _ in range(4))
    assert H.assign_slots([None, None, None], [a, b]) == [a, b, None]
    assert H.assign_slots([a, b, None], [a, b, c]) == [a, b, c]
    assert H.assign_slots([a, b, c], [c, a]) == [a, None, c]  # b left its slot; the others keep theirs
    assert H.assign_slots([a, None, c], [d, a, b]) == [a, d, b]  # c left: d takes the empty slot, b c's
    # a new vehicle prefers a slot that was empty at the last call
    assert H.assign_slots([a, None, c], [a, d]) == [a, d, None]
    import copy

    assert copy.deepcopy(H.PHANTOM) is H.PHANTOM and copy.copy([H.PHANTOM])[0] is H.PHANTOM


# --------------------------------------------------------------------------- tiny driver


@pytest.mark.timeout(900)
def test_brake_response_matches_aidm_simulate_tiny():
    cls = paper_sized("PaperTinyAIDM", TINY)
    speed, gap, seed = 15.0, 1.5, 4
    ego, lead = brake_in_highway_env(cls, speed, gap, seed)
    sc = front_to_rear(speed, gap)
    params = resolve("published", "full", TINY, sc.driver_overrides)
    assert ego.driver.params == params  # the same driver as aidm simulate's
    assert ego.driver.road.road == sc.road and ego.driver.road.other_norms == sc.other_norms
    trace = run(sc, params, seed)
    ref = brake_onset(trace)
    got = highway_brake_onset(ego, lead)
    assert ref is not None and got is not None
    assert abs(got - ref) <= 0.2 + 1e-9, (got, ref)
    # it held each command for 0.2 s: one call per 0.2 s (60 in 12 s unless it crashed: the
    # tiny driver may run into the lead, and a crashed highway-env vehicle is not driven)
    log = ego.aidm_log
    assert len(log) == 60 or ego.crashed
    np.testing.assert_allclose([e["t"] for e in log], 0.2 * np.arange(len(log)), atol=1e-9)
    assert all(e["target"] == id(lead) for e in log)
    assert ego.explain().step == len(log) - 1
    assert lead.speed == 0.0 and ego.speed >= 0.0


def test_attention_nearest_ahead_in_lane_or_cutting_in():
    road = paper_road()
    ego = H.AIDMVehicle(road, [0.0, 0.0], 0.0, 15.0, seed=0)
    frame = H._Frame.for_road(road, 1)
    rd = H.road_description(road, 1)
    from aidm import VehicleState

    me = VehicleState(x=0.0, y=0.0, heading=0.0, speed=15.0)
    behind = H.BrakingVehicle(road, [-20.0, 0.0], 0.0, 15.0)
    beside = H.BrakingVehicle(road, [10.0, -3.65], 0.0, 15.0)  # left lane, driving straight
    far = H.BrakingVehicle(road, [80.0, 0.0], 0.0, 15.0)
    road.vehicles += [ego, behind, beside, far]
    assert H.attended_vehicle(ego, me, frame, rd) is far
    near = H.BrakingVehicle(road, [40.0, 0.0], 0.0, 15.0)
    road.vehicles.append(near)
    assert H.attended_vehicle(ego, me, frame, rd) is near
    beside.heading = 0.12  # highway-env: turning right, into the ego's lane, 1.4 m/s laterally
    assert H.attended_vehicle(ego, me, frame, rd) is beside
    beside.heading = -0.12  # turning away
    assert H.attended_vehicle(ego, me, frame, rd) is near
    road.vehicles[:] = [ego, behind]
    assert H.attended_vehicle(ego, me, frame, rd) is None


@pytest.mark.timeout(900)
def test_attention_switches_from_the_phantom_to_a_vehicle():
    cls = paper_sized("PaperTinyAIDM2", TINY)
    road = paper_road()
    ego = cls(road, [0.0, 0.0], 0.0, 15.0, seed=1)
    road.vehicles.append(ego)
    ego.act()
    assert ego.attended is None  # nobody ahead: the phantom, 200 m ahead at its speed
    assert ego.perceived == [H.PHANTOM] and ego.driver.slots == 1 and ego.aidm_log[0]["targets"] == ("phantom",)
    assert ego.explain().belief_other.x == pytest.approx(H.PHANTOM_DISTANCE, abs=1.0)
    for _ in range(2):
        ego.step(1 / 15)
        ego.act()
    assert len(ego.aidm_log) == 1  # held: the next call is due at 0.2 s
    ego.step(1 / 15)
    ego.act()
    ego.explain()  # collects the step running on the worker thread
    assert len(ego.aidm_log) == 2 and ego.aidm_log[1]["t"] == pytest.approx(0.2)
    lead = H.BrakingVehicle(road, [40.0, 0.0], 0.0, 12.0, brake_start=1e9)
    road.vehicles.append(lead)
    for _ in range(3):
        ego.step(1 / 15)
        ego.act()
    ego.explain()
    assert ego.attended is lead and ego.perceived == [lead] and len(ego.aidm_log) == 3
    assert ego.explain().belief_other.x == pytest.approx(40.0, abs=1.0)
    assert ego.explain().belief_other.speed == pytest.approx(12.0, abs=1.0)
    assert ego.aidm_log[-1]["target"] == id(lead) and ego.aidm_log[0]["target"] is None


@pytest.mark.timeout(900)
def test_three_slots_closed_loop_perceive_the_lead_and_the_vehicle_beside():
    """A short closed loop with K = 3 (the default): the lead and the vehicle alongside in the
    adjacent lane each have a slot and a belief; a vehicle that appears takes a free slot with
    a belief from its first look; one that leaves frees its slot."""
    cls = H.AIDMVehicle.configure("TinyThreeSlots", overrides=TINY)
    road = paper_road()
    ego = cls(road, [0.0, 0.0], 0.0, 15.0, seed=2)
    lead = H.BrakingVehicle(road, [40.0, 0.0], 0.0, 15.0, brake_start=1e9)
    beside = H.BrakingVehicle(road, [2.0, -3.65], 0.0, 15.0, brake_start=1e9)  # the left lane, alongside
    road.vehicles += [ego, lead, beside]

    def drive(seconds):
        for _ in range(int(round(seconds * 15))):
            road.act()
            road.step(1 / 15)
        return ego.explain()

    ex = drive(1.0)
    assert ego.driver.slots == 3 and len(ego.aidm_log) == 5
    assert ego.perceived == [lead, beside, None] and ego.attended is lead
    assert ego.aidm_log[-1]["targets"] == (id(lead), id(beside), None) and ego.aidm_log[-1]["target"] == id(lead)
    assert list(ex.info.active) == [True, True, False]
    mine = ex.belief_others
    seen_at = ego.aidm_log[-1]["t"]  # the last driver call (0.8 s): the lead was then at 40 + 15 x 0.8 m
    assert mine[0].x == pytest.approx(40.0 + 15.0 * seen_at, abs=1.5) and mine[0].y == pytest.approx(0.0, abs=0.5)
    assert mine[1].y == pytest.approx(3.65, abs=0.5) and mine[2] is None  # driver frame: the left lane at y = +3.65
    # the vehicle beside leaves; a new one appears beside: it takes the slot that was empty
    road.vehicles.remove(beside)
    newcomer = H.BrakingVehicle(road, [float(ego.position[0]) - 3.0, -3.65], 0.0, 17.0, brake_start=1e9)
    road.vehicles.append(newcomer)
    ex = drive(0.4)
    assert ego.perceived == [lead, None, newcomer] and list(ex.info.active) == [True, False, True]
    assert ex.belief_others[2].x == pytest.approx(float(newcomer.position[0]) - 17.0 * 0.2, abs=1.5)  # seen 0.2 s ago
    assert ex.belief_others[2].speed == pytest.approx(17.0, abs=1.5)
    assert ego.aidm_log[-1]["targets"] == (id(lead), None, id(newcomer))
    assert not ego.crashed and all(math.isfinite(e["accel"]) for e in ego.aidm_log)


@pytest.mark.timeout(900)
def test_parallel_driver_steps_and_copies_give_the_same_run():
    import copy

    serial = paper_sized("PaperTinySerial", TINY)
    serial.PARALLEL = False
    parallel = paper_sized("PaperTinyParallel", TINY)
    assert parallel.PARALLEL
    runs = [brake_in_highway_env(cls, 15.0, 1.5, seed=9, seconds=3.0)[0] for cls in (serial, parallel)]
    assert [e["accel"] for e in runs[0].aidm_log] == [e["accel"] for e in runs[1].aidm_log]
    assert len(runs[0].aidm_log) == 15
    # a deep copy of the road (highway-env copies its environment to plan ahead) continues alike
    road = runs[1].road
    twin = copy.deepcopy(road)
    assert twin.vehicles[0] is not road.vehicles[0] and twin.vehicles[0].driver is not road.vehicles[0].driver
    assert twin.vehicles[0].attended is twin.vehicles[1]
    for r in (road, twin):
        for _ in range(6):
            r.act()
            r.step(1 / 15)
    logs = [[e["accel"] for e in r.vehicles[0].aidm_log] for r in (road, twin)]
    assert logs[0] == logs[1] and len(logs[0]) == 17


@pytest.mark.timeout(900)
def test_unsupported_lane_raises_one_line():
    from highway_env.road.lane import CircularLane

    cls = paper_sized("PaperTinyAIDM3", TINY)
    net = RoadNetwork()
    net.add_lane("a", "b", CircularLane([0.0, 0.0], 50.0, 0.0, math.pi / 2))
    road = Road(network=net, np_random=np.random.default_rng(0))
    v = cls(road, [50.0, 0.0], math.pi / 2, 10.0, seed=0)
    road.vehicles.append(v)
    with pytest.raises(H.UnsupportedRoadError) as e:
        v.act()
    assert "straight roads" in str(e.value) and "\n" not in str(e.value)


# --------------------------------------------------------------------------- slow


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_highway_v0_with_aidm_traffic_runs():
    """highway-v0, default traffic (50 vehicles) all of them AIDMVehicles (tiny driver), 40
    policy steps (or until the controlled vehicle crashes)."""
    cls = H.AIDMVehicle.configure("TinyTraffic", overrides=TINY)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gymnasium.make("highway-v0", config={"other_vehicles_type": cls.path})
        env.reset(seed=0)
    aidm_vehicles = [v for v in env.unwrapped.road.vehicles if isinstance(v, H.AIDMVehicle)]
    assert len(aidm_vehicles) == 50
    for _ in range(40):
        _, _, terminated, truncated, _ = env.step(1)
        if terminated or truncated:
            break
    assert all(len(v.aidm_log) > 0 for v in aidm_vehicles)


@pytest.mark.slow
@pytest.mark.timeout(3600)
@pytest.mark.parametrize("speed, gap", [(15.0, 1.5), (20.0, 1.0), (10.0, 2.5)])
def test_brake_response_matches_aidm_simulate_published(speed, gap):
    """The published full model: brake onset in highway-env within 0.2 s of aidm simulate."""
    from aidm.seeding import run_seed

    cls = paper_sized(f"PaperAIDM_{int(speed)}_{int(gap * 10)}", None)
    sc = front_to_rear(speed, gap)
    seed = run_seed(sc.name, sc.condition, "full", 0)
    ego, lead = brake_in_highway_env(cls, speed, gap, seed)
    ref = brake_onset(run(sc, resolve("published", "full", None, sc.driver_overrides), seed))
    got = highway_brake_onset(ego, lead)
    assert ref is not None and got is not None
    assert abs(got - ref) <= 0.2 + 1e-9, (got, ref)
