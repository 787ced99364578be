"""Scenario description, the paper's scenarios and the TOML loader (no driver runs).

The world is stepped alone with a zero ego action; the other vehicle's paths are compared
with the paper's Source Data example runs (Figs. 4-5; docs/scenarios.md).
"""

from __future__ import annotations

import math
import textwrap
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import aidm  # noqa: F401  (float64)
from aidm.agent.norms import make_normative_probability
from aidm.world import scenarios_lib as L
from aidm.world.loader import load_scenario, parse_scenario, shipped_scenarios
from aidm.world.norms import LaneNorm, PavedNorm, RegionNorm, StopLineNorm
from aidm.world.road import ArcBand, Band, Fillet, Lane, Polygon, Rect, StopLine, StraightRoad
from aidm.world.scenario import Scenario, VehicleInit
from aidm.world.scenarios_lib import front_to_rear
from aidm.world.scripts import (
    Active,
    IncursionScript,
    ReplayScript,
    SteeringProfileScript,
    TimeTrigger,
    TTCTrigger,
    bicycle_np,
    controls,
    time_to_collision,
)
from aidm.world.vehicle import VehicleParams, bicycle_step
from aidm.world.world import World

def trace_from(t, ego, other, *, action=None, collided=None, departed=None, meta=None):
    """A ``Trace`` with the given states; the driver's internals zero."""
    from aidm.sim.trace import Trace

    n = len(t)
    z = np.zeros
    return Trace(
        t=np.asarray(t, float), ego=np.asarray(ego, float), other=np.asarray(other, float),
        action=z((n, 2)) if action is None else np.asarray(action, float), surprise=z(n), evidence=z(n),
        replanned=z(n, bool), components_reference=z((n, 8)), components_executed=z((n, 8)),
        belief_mean=z((n, 12)), belief_sd=z((n, 12)),
        collided=z(n, bool) if collided is None else np.asarray(collided, bool),
        departed=z(n, bool) if departed is None else np.asarray(departed, bool),
        predicted_ov_xy=z((n, 1, 1, 2)), planned_ego=z((n, 1, 5)), meta=dict(meta or {}),
    )


NUM = SimpleNamespace(prediction=SimpleNamespace(marginal_level=1e-3, violation_factor=1e-2))


def run_world(sc: Scenario, n: int | None = None):
    """Step the world with a zero ego action; (t (T,), other (T, 7), ego (T, 5), memories)."""
    w = World(sc)
    s = w.reset()
    ts, other, ego, mem = [s.t], [s.other.copy()], [s.ego.copy()], [s.commanded]
    for _ in range((n or sc.n_steps) - 1):
        s = w.step(s, np.zeros(2))
        ts.append(s.t)
        other.append(s.other.copy())
        ego.append(s.ego.copy())
        mem.append(s.commanded)
    return np.array(ts), np.array(other), np.array(ego), mem


@pytest.fixture(scope="module")
def paths():
    out = {v: run_world(L.lateral_incursion(v)) for v in ("steep", "medium", "shallow")}
    out.update({v: run_world(L.intersection(v, 15.5)) for v in ("rs", "rns")})
    return out


def _at(ref, t, other):
    ref = np.asarray(ref)
    k = np.round(ref[:, 0] / 0.2).astype(int)
    keep = k < len(t)
    return ref[keep], other[k[keep]]


# ------------------------------------------------------------------------------------------
# Lateral incursion
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("variant", ["steep", "medium"])
def test_incursion_path_matches_source_data(paths, variant):
    t, other, _, _ = paths[variant]
    ref, sim = _at(L.REFERENCE_PATHS[variant], t, other)
    dy, dx = sim[:, 1] - ref[:, 2], sim[:, 0] - ref[:, 1]
    early = ref[:, 0] <= 6.0 + 1e-9  # the stored / steered part (steep y after 4.8 s is extrapolated)
    assert np.max(np.abs(dy[early])) < 0.03, np.round(dy, 3)
    assert np.max(np.abs(dy)) < 0.05
    assert np.max(np.abs(dx)) < 0.04


def test_incursion_targets_at_nominal_contact(paths):
    for variant, y in (("steep", -1.46), ("medium", 0.0), ("shallow", 1.6425)):
        t, other, _, _ = paths[variant]
        assert np.interp(5.56, t, other[:, 1]) == pytest.approx(y, abs=2e-3), variant
    t, other, _, _ = paths["medium"]
    assert abs(np.interp(5.56, t, other[:, 1])) < 0.005


def test_incursion_trigger_fires_at_0_4_s(paths):
    ego0, ov0 = np.array([0.0, 0, 0, 0, 17.88]), np.array([L._oncoming_start(), 3.65, math.pi, 0, 17.88])
    # TTC 5.35 s at t = 0.2 and 5.150 s at t = 0.4 (the vehicles close at 35.76 m/s)
    for tk, ttc in ((0.2, 5.35), (0.4, 5.15)):
        e, o = ego0 + [17.88 * tk, 0, 0, 0, 0], ov0 - [17.88 * tk, 0, 0, 0, 0]
        assert time_to_collision(e, o, 4.2) == pytest.approx(ttc, abs=1e-9)
    for variant in ("steep", "medium", "shallow"):
        t, other, _, mem = paths[variant]
        first = next(k for k, m in enumerate(mem) if isinstance(m, Active))
        assert t[first] == pytest.approx(0.6) and mem[first].t0 == pytest.approx(0.4)
        np.testing.assert_allclose(other[:3, 1], 3.65, atol=1e-12)
        assert other[3, 1] < 3.65 - 1e-3  # first lateral motion at 0.6 s
        assert np.flatnonzero(np.abs(other[:, 6]) > 0)[0] == 3  # backward-looking omega at 0.6 s


def test_incursion_shape_two_pulses_then_straight(paths):
    for variant in ("steep", "medium", "shallow"):
        t, other, _, _ = paths[variant]
        after = t >= 3.6 - 1e-9
        assert np.max(np.abs(other[after, 3])) < 1e-12  # delta = 0 from 3.6 s: straight, no return
        assert np.ptp(other[after, 2]) < 1e-12
        # the centre crosses the lane line 3.18 s after the trigger
        assert np.interp(-1.825, -other[:, 1], t) == pytest.approx(3.58, abs=1e-6)
        # speed along the initial heading kept at 17.88 m/s
        vx = -other[:, 4] * np.cos(other[:, 2])
        np.testing.assert_allclose(vx[1:], 17.88, atol=2e-3)


def test_shallow_leaves_escape_toward_shoulder(paths):
    t, other, _, _ = paths["shallow"]
    sc = L.lateral_incursion("shallow")
    half_d = 1.72 / 2
    y = other[:, 1]
    assert np.all(y + half_d > 1.825)  # never entirely inside the ego lane
    yc = np.interp(5.56, t, y)
    assert yc - half_d < 1.825 - 0.9  # but its body is ~1 m inside at contact
    room = (yc - half_d) - sc.road.edge_right_y
    assert room > 1.72 + 0.5  # the ego fits between it and the road edge
    assert (yc - half_d) - (-1.825) > 1.72  # ... even within the ego lane


def test_incursion_steering_profile_replays_source_data():
    """The published per-step steering rates through a steering_profile script (backward-looking
    rates: the one at t + 0.2 acts over [t, t + 0.2])."""
    for variant in ("steep", "medium"):
        rates = L.REFERENCE_STEER_RATES[variant]
        script = SteeringProfileScript(trigger=TTCTrigger(ttc=5.15), t=tuple(0.2 * i for i in range(17)), omega=tuple(rates[3:]) + (0.0,), speed="keep_progress")
        sc = L.lateral_incursion(variant).model_copy(update={"other_script": script})
        t, other, _, _ = run_world(sc, 31)
        ref, sim = _at(L.REFERENCE_PATHS[variant], t, other)
        assert np.max(np.abs(sim[:, 1] - ref[:, 2])) < 0.01, variant


def test_benign_oncoming_keeps_lane(paths):
    sc = L.benign()
    t, other, ego, _ = run_world(sc)
    np.testing.assert_allclose(other[:, 1], 3.65)
    np.testing.assert_allclose(other[:, 4], 17.88)
    assert sc.road == L.lateral_incursion("medium").road and sc.other_norms == L.lateral_incursion("medium").other_norms
    assert not any(World(sc).collided(SimpleNamespace(ego=e, other=o)) for e, o in zip(ego, other))


def test_incursion_norms_levels():
    p_n = make_normative_probability(L.lateral_incursion("medium").other_norms)
    ov = jnp.array([[100.0, 3.65, math.pi, 0, 17.88], [100.0, 3.65 - 1.1, math.pi, 0, 17.88], [100.0, 0.0, math.pi, 0, 17.88], [100.0, 3.65, math.pi, 0, 0.0]])
    p = np.asarray(p_n(NUM, ov))
    assert p[0] == pytest.approx(1.0) and p[1] == pytest.approx(1e-3) and p[2] == pytest.approx(1e-5)
    assert p[3] == pytest.approx(math.sqrt(1e-3), rel=1e-6)  # a stopping oncoming vehicle is abnormal


# ------------------------------------------------------------------------------------------
# Intersection
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("variant", ["rs", "rns"])
def test_intersection_path_matches_source_data(paths, variant):
    t, other, _, _ = paths[variant]
    ref, sim = _at(L.REFERENCE_PATHS[variant], t, other)
    err = np.hypot(sim[:, 0] - ref[:, 1], sim[:, 1] - ref[:, 2])
    assert np.max(err) < 0.2 and np.sqrt(np.mean(err**2)) < 0.08, np.round(err, 3)
    # close near the conflict (the OV centre enters the ego lane at ~4.87 s RS / 2.85 s RNS)
    t_conf = 4.8 if variant == "rs" else 2.8
    near = np.abs(ref[:, 0] - t_conf) < 0.45
    assert np.max(err[near]) < 0.11


def test_intersection_ov_kinematics(paths):
    t, other, _, mem = paths["rs"]
    assert np.all(other[:3, 4] == 0) and np.all(other[:3, 1] == L.RS_WAIT_Y)  # waits to 0.4 s
    np.testing.assert_allclose(other[3:26, 5], 1.4715, atol=1e-9)  # 0.15 g on the steps to 0.6 ... 5.0 s
    assert other[26, 4] == pytest.approx(6.802) and np.all(np.abs(other[26:, 4] - 6.802) < 1e-9)
    t, other, _, mem = paths["rns"]
    np.testing.assert_allclose(other[:, 4], 6.802)
    assert other[3, 3] == 0.0 and other[4, 3] < -0.05  # steering starts on the step 0.6 -> 0.8 s
    for variant in ("rs", "rns"):
        t, other, _, mem = paths[variant]
        info = next(m for m in mem if isinstance(m, Active)).info
        assert 13.0 < info["radius"] < 14.5
        assert abs(other[-1, 1]) < 1e-6 and abs(other[-1, 2]) < 1e-9  # ends on the ego-lane centre, heading +x


@pytest.mark.parametrize("speed,osf_rs,osf_rns", [(14.66, -62.7, -35.6), (15.50, -66.5, -37.9), (16.33, -70.3, -40.1)])
def test_intersection_start_rule_matches_osf(speed, osf_rs, osf_rns):
    assert L.intersection("rs", speed).ego.x == pytest.approx(osf_rs, abs=0.08)
    assert L.intersection("rns", speed).ego.x == pytest.approx(osf_rns, abs=0.07)
    assert L.intersection("rs", 15.5).ego.x == pytest.approx(-66.492) and L.intersection("rns", 15.5).ego.x == pytest.approx(-37.871)
    # RS starts at t = 0.4 s at every speed (the ego's TTA trigger)
    t, other, _, mem = run_world(L.intersection("rs", speed), 5)
    assert next(m for m in mem if isinstance(m, Active)).t0 == pytest.approx(0.4)


def test_intersection_onset_is_stop_line_crossing(paths):
    from aidm.analysis.intersection import motion_start_time, stop_line_crossing_time
    road = L.intersection_road()
    for variant in ("rs", "rns"):
        t, other, ego, _ = paths[variant]
        tr = trace_from(t, ego, other, meta={"onset_time": L.intersection_onset(variant)})
        cross = stop_line_crossing_time(tr, road.stop_line("ov_stop"))
        if variant == "rs":
            assert motion_start_time(tr) == pytest.approx(0.4) == L.intersection_onset("rs")
            assert 0.4 < cross < 0.45
        else:
            assert cross == pytest.approx(L.intersection_onset("rns"), abs=1e-3) and cross == pytest.approx(0.7045, abs=1e-3)


def test_intersection_norms_along_the_published_path(paths):
    sc = L.intersection("rs")
    stop, regions, paved = (make_normative_probability([n]) for n in sc.other_norms)
    t, other, _, _ = paths["rs"]
    ov = jnp.asarray(other)
    s, r, p = (np.asarray(f(NUM, ov)) for f in (stop, regions, paved))
    assert np.all(s[:3] == 1.0)  # waiting at the line: yielding
    assert s[3] == pytest.approx(1e-3)  # past the line, not yet in the carriageway
    assert np.all(s[t > 5.0] == pytest.approx(1e-5))  # in the ego's carriageway
    assert np.all(r == 1.0) and np.all(p == 1.0)  # turns within the corridor, on the paved area
    # a vehicle cutting the corner / off the paved area
    cut = jnp.array([[6.0, -8.0, 0.8, 0, 5.0], [10.0, -10.0, 0.8, 0, 5.0], [1.1, -20.0, math.pi / 2, 0, 5.0]])
    assert np.asarray(regions(NUM, cut)).tolist() == pytest.approx([1e-5, 1e-5, 1e-3])
    pv = np.asarray(paved(NUM, cut))
    assert pv[1] == pytest.approx(1e-5) and pv[2] == pytest.approx(1e-3)  # centre off / one corner off


def test_junction_norms_compile_under_jit():
    sc = L.intersection("rns")
    p_n = jax.jit(lambda ov: make_normative_probability(sc.other_norms)(NUM, ov))
    ov = jnp.zeros((3, 4, 7)).at[..., 1].set(-20.0).at[..., 2].set(math.pi / 2)
    assert p_n(ov).shape == (3, 4) and np.allclose(p_n(ov), 1.0)
    assert hash(sc.road) == hash(L.intersection("rns").road) and hash(sc.other_norms)  # driver cache key


def test_cut_in_toml_runs_in_the_world():
    sc = load_scenario("cut_in")
    t, other, ego, _ = run_world(sc)
    assert np.all(other[t < 1.0 + 1e-9, 1] == 3.65)
    assert abs(other[-1, 1]) < 0.01 and abs(other[-1, 2]) < 1e-9  # ends straight in the ego lane
    w = World(sc)
    hit = [w.collided(SimpleNamespace(ego=e, other=o)) for e, o in zip(ego, other)]
    assert any(hit) and t[hit.index(True)] > 4.2  # a non-reacting ego runs into it after the cut-in
    assert sc.other_script.kind == "steering_profile"


# ------------------------------------------------------------------------------------------
# Library pieces
# ------------------------------------------------------------------------------------------


def test_bicycle_np_matches_world_step():
    vp = VehicleParams()
    rng = np.random.default_rng(0)
    for _ in range(20):
        s = np.array([rng.normal(0, 10), rng.normal(0, 3), rng.normal(0, 1), rng.normal(0, 0.2), abs(rng.normal(10, 5))])
        a, w = rng.normal(0, 3), rng.normal(0, 0.3)
        ref = np.asarray(bicycle_step(s, np.array([a, w]), 0.2, vp.lf, vp.lr, vp.a_max, vp.w_max, vp.delta_max, vp.v_max)[0])
        np.testing.assert_allclose(bicycle_np(s, a, w, 0.2, vp), ref, rtol=1e-12, atol=1e-12)


def test_controls_keeps_old_signature():
    from aidm.world.scripts import BrakingScript, ConstantScript

    assert controls(BrakingScript(), 0.6, 0.2, 0.0)[:2] == (-2.0, 0.0)
    assert controls(ConstantScript(), 1.0, 0.2, 0.0) == (0.0, 0.0, 0.0)
    with pytest.raises(TypeError, match="OV state"):
        controls(IncursionScript(rel_target=0.0), 0.4, 0.2, 0.0)


def test_regions_contains():
    x, y = np.array([0.0, 5.0, 20.0]), np.array([0.0, 5.0, 0.0])
    assert Rect(x_min=-1, x_max=1, y_min=-1, y_max=1).contains(x, y).tolist() == [True, False, False]
    assert Band(y_min=-1, y_max=1).contains(x, y).tolist() == [True, False, True]
    tri = Polygon(vertices=((0, 0), (10, 0), (0, 10)))
    assert tri.contains(np.array([1.0, 6.0, -1.0]), np.array([1.0, 6.0, 1.0])).tolist() == [True, False, False]
    arc = ArcBand(centre=(0, 0), r_inner=9, r_outer=11, angle_start=0, angle_end=math.pi / 2)
    assert arc.contains(np.array([10.0, 0.0, -10.0, 7.07]), np.array([0.0, 10.0, 0.0, 7.07])).tolist() == [True, True, False, True]
    f = Fillet(corner=(0, 0), radius=10, quadrant=(1, -1))
    assert f.contains(np.array([0.5, 5.0, 9.0, 11.0]), np.array([-0.5, -5.0, -9.0, -0.5])).tolist() == [True, False, False, False]
    assert f.contains(np.array([2.0]), np.array([-2.0]))[0]


def test_replay_script_states_and_controls(tmp_path):
    t, other, _, _ = run_world(L.lateral_incursion("medium"), 31)
    f = tmp_path / "ov.csv"
    f.write_text("# recorded OV\nt,x,y,theta,v\n" + "\n".join(f"{a:.1f},{o[0]:.17g},{o[1]:.17g},{o[2]:.17g},{o[4]:.17g}" for a, o in zip(t, other)))
    sc = L.lateral_incursion("medium").model_copy(update={"other_script": ReplayScript(file=str(f), mode="states")})
    t2, other2, _, _ = run_world(sc, 31)
    assert np.max(np.abs(other2[:, :2] - other[:, :2])) < 0.02
    np.testing.assert_allclose(other2[:, 2], other[:, 2], atol=1e-6)
    g = tmp_path / "ctrl.csv"
    g.write_text("t,a,omega\n" + "\n".join(f"{a:.1f},{o[5]:.17g},{o[6]:.17g}" for a, o in zip(t, other)))
    sc = L.lateral_incursion("medium").model_copy(update={"other_script": ReplayScript(file=str(g), convention="backward")})
    t3, other3, _, _ = run_world(sc, 31)
    np.testing.assert_allclose(other3[:, :5], other[:, :5], atol=1e-9)


def test_registry_build():
    assert set(L.SCENARIOS) == {"front-to-rear", "lateral-incursion", "intersection", "benign", "blocked-escape",
                                "occluded-crossing"}
    assert L.build("lateral-incursion", variant="steep") == L.lateral_incursion("steep")
    assert L.build("front-to-rear", speed=15.0, gap=1.5) == front_to_rear(15.0, 1.5)
    assert L.build("intersection", variant="rns", speed=16.33).ego.v == 16.33
    with pytest.raises(ValueError, match="unknown scenario"):
        L.build("roundabout")
    with pytest.raises(ValueError, match="variant"):
        L.lateral_incursion("gentle")
    # The lateral scenarios use the default w_sd_model 0.4575; the intersection only selects the
    # rotated conflict box for its crossing traffic.
    assert L.lateral_incursion("shallow").driver_overrides == {}
    assert L.intersection("rs").driver_overrides == {"preferences": {"collision_geometry": "heading-aware"}}


# ------------------------------------------------------------------------------------------
# TOML files
# ------------------------------------------------------------------------------------------


def _flat(d, prefix=""):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _flat(v, f"{prefix}.{k}")
    elif isinstance(d, (list, tuple)):
        for i, v in enumerate(d):
            yield from _flat(v, f"{prefix}[{i}]")
    else:
        yield prefix, d


def _assert_same(a: Scenario, b: Scenario):
    da, db = dict(_flat(a.model_dump(exclude={"description"}))), dict(_flat(b.model_dump(exclude={"description"})))
    assert da.keys() == db.keys(), sorted(set(da) ^ set(db))
    for k in da:
        if isinstance(da[k], float):
            assert da[k] == pytest.approx(db[k], abs=1e-9), k
        else:
            assert da[k] == db[k], k


@pytest.mark.parametrize(
    "name,built",
    [
        ("front_to_rear", lambda: front_to_rear(15.0, 1.5)),
        ("lateral_incursion_steep", lambda: L.lateral_incursion("steep")),
        ("lateral_incursion_medium", lambda: L.lateral_incursion("medium")),
        ("lateral_incursion_shallow", lambda: L.lateral_incursion("shallow")),
        ("intersection_rs", lambda: L.intersection("rs", 15.5)),
        ("intersection_rns", lambda: L.intersection("rns", 15.5)),
        ("benign", lambda: L.benign()),
    ],
)
def test_shipped_toml_equals_builder(name, built):
    _assert_same(load_scenario(name), built())


def test_every_shipped_toml_loads():
    names = shipped_scenarios()
    assert {"front_to_rear", "lateral_incursion_steep", "lateral_incursion_medium", "lateral_incursion_shallow", "intersection_rs", "intersection_rns", "benign", "cut_in"} <= set(names)
    for n in names:
        assert isinstance(load_scenario(n), Scenario)
    assert load_scenario("intersection-rns") == load_scenario("intersection_rns.toml")


BASE = """
name = "bad"
[road]
lane_width = 3.65
edge_right_y = -1.825
edge_left_y = 5.475
lanes = [{ centre_y = 0.0 }, { centre_y = 3.65 }]
[ego]
v = 10.0
[other]
x = 30.0
v = 10.0
[other_script]
kind = "constant"
"""


def _load_text(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(textwrap.dedent(text))
    return load_scenario(p)


def test_good_base_file_loads(tmp_path):
    assert _load_text(tmp_path, BASE).other_script.kind == "constant"


@pytest.mark.parametrize(
    "old,new,expect",
    [
        ("{ centre_y = 3.65 }]", "{ centre_y = 3.0 }]", r"road: lanes overlap: lanes\[0\] .* and lanes\[1\]"),
        ("lanes = [", 'stop_lines = [{ name = "bar", start = [10.0, -8.0], end = [12.0, -8.0], heading = 1.57 }]\nlanes = [', r"road: stop line 'bar' lies off the road"),
        ('kind = "constant"', 'kind = "steering_profile"\nt = [-0.2, 1.0]\nomega = [0.1, 0.0]', r"other_script: t: the profile starts at t = -0.2 s, before t = 0"),
        ('kind = "constant"', 'kind = "turn"\ntrigger = { kind = "time", t = -1.0 }', r"other_script.trigger.t: Input should be greater than or equal to 0"),
        ('kind = "constant"', 'kind = "braking"\nt_start = -0.5', r"other_script.t_start: Input should be greater than or equal to 0"),
        ('kind = "constant"', 'kind = "incursion"', r"other_script.rel_target: missing \(required field\)"),
        ('kind = "constant"', 'kind = "warp"', r"other_script: .*'warp'.*does not match"),
        ('kind = "constant"', 'kind = "constant"\n[[other_norms]]\nkind = "lane"\ncentre_y = "left"', r"other_norms\[0\].centre_y: Input should be a valid number"),
        ('kind = "constant"', 'kind = "constant"\n[[other_norms]]\nkind = "regions"\nnormal = [{ kind = "rect", x_min = 0.0, x_max = 1.0, y_min = 0.0 }]', r"other_norms\[0\].normal\[0\].y_max: missing"),
        ('kind = "constant"', 'kind = "constant"\n[[other_norms]]\nkind = "stop_line"\nline = "nowhere"', r"other_norms\[0\].line: no stop line named 'nowhere'"),
        ('kind = "constant"', 'kind = "constant"\n[[other_norms]]\nkind = "regions"\nnormal = ["turn"]', r"other_norms\[0\].normal\[0\]: no region named 'turn'"),
        ("v = 10.0\n[other]", "v = 10.0\nwheels = 4\n[other]", r"ego.wheels: Extra inputs are not permitted"),
        ("v = 10.0\n[other]", 'v = "10"\n[other]', r"ego.v: Input should be a valid number"),
        ('kind = "constant"', 'kind = "steering_profile"\nt = [0.0, "1.0"]\nomega = [0.1, 0.0]', r"other_script.t\[1\]: Input should be a valid number"),
    ],
)
def test_bad_files_are_rejected_naming_the_problem(tmp_path, old, new, expect):
    assert old in BASE
    with pytest.raises(ValueError, match=expect) as info:
        _load_text(tmp_path, BASE.replace(old, new, 1))
    assert "not a valid scenario" in str(info.value)


def test_malformed_toml_and_missing_file(tmp_path):
    with pytest.raises(ValueError, match="malformed TOML"):
        _load_text(tmp_path, BASE + "\n[road\nlanes = 3\n")
    with pytest.raises(ValueError, match="no scenario file"):
        load_scenario(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match="file .*: missing column"):
        bad = tmp_path / "r.csv"
        bad.write_text("t,a\n0,0\n0.2,0\n")
        _load_text(tmp_path, BASE.replace('kind = "constant"', 'kind = "replay"\nfile = "r.csv"'))


def test_replay_relative_path_and_start(tmp_path):
    (tmp_path / "r.csv").write_text("t,a,omega\n0.0,0.0,0.0\n1.0,-1.0,0.0\n")
    sc = _load_text(tmp_path, BASE.replace('kind = "constant"', 'kind = "replay"\nfile = "r.csv"'))
    assert controls(sc.other_script, 0.5, 0.2, 0.0, other=np.zeros(7))[0] == pytest.approx(-0.5)
    (tmp_path / "r.csv").write_text("t,a,omega\n-0.2,0.0,0.0\n1.0,-1.0,0.0\n")
    with pytest.raises(ValueError, match="before t = 0"):
        _load_text(tmp_path, BASE.replace('kind = "constant"', 'kind = "replay"\nfile = "r.csv"'))


def test_norm_names_resolved_from_the_road():
    sc = load_scenario("intersection_rs")
    stop, regions, paved = sc.other_norms
    assert isinstance(stop, StopLineNorm) and stop.line.name == "ov_stop" and stop.protected[0].name == "carriageway"
    assert isinstance(regions, RegionNorm) and [r.name for r in regions.normal] == ["approach", "turn", "exit"]
    assert isinstance(paved, PavedNorm) and [r.name for r in paved.regions] == ["road", "cross_road", "corner_fillet"]
    with pytest.raises(ValueError, match="needs regions"):
        PavedNorm()
    with pytest.raises(ValueError, match="off the road"):
        StraightRoad(stop_lines=(StopLine(name="s", start=(0, -5.0), end=(1, -5.0), heading=1.0),))
    with pytest.raises(ValueError, match="duplicate region"):
        StraightRoad(regions=(Rect(name="a", x_min=0, x_max=1, y_min=0, y_max=1), Rect(name="a", x_min=0, x_max=1, y_min=0, y_max=1)))
    parse_scenario({"other_norms": [LaneNorm().model_dump()]})
    with pytest.raises(ValueError):
        Scenario(other=VehicleInit(v=-1.0))
    assert TimeTrigger().t == 0.0 and Lane().direction == 1
