"""Several other road users (issue 24): the K-slot generative model's combination rules, its
padding, and the driver API's list form. The K = 1 bit-for-bit equivalence with the
one-vehicle driver over the scenario grid is ``scripts/equivalence_k1.py`` (and the slow test
at the end of this file)."""

import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import aidm
from aidm.agent.bundle import numeric
from aidm.agent.epistemic import epistemic_per_step, estimator_full
from aidm.agent.layout import MAX_OTHERS
from aidm.agent.preferences import make_pragmatic
from aidm.agent.presets import resolve
from aidm.world.scenarios_lib import front_to_rear


def _ctx(h=8, n=6, seed=0, x0=20.0):
    sc = front_to_rear(15, 1.0)
    num = numeric(resolve(scenario_overrides=sc.driver_overrides))
    k = jax.random.split(jax.random.key(seed), 4)
    ego0 = jnp.array([0.0, 0.4, 0.02, 0.0, 15.0])
    ov = jnp.zeros((h, n, 7)).at[..., 0].set(x0 + jnp.arange(h)[:, None] * 2.5 + jax.random.normal(k[0], (h, n)) * 3)
    ov = ov.at[..., 1].set(jax.random.normal(k[1], (h, n)) * 1.5).at[..., 4].set(12.5).at[..., 5].set(-2.0)
    ctx = {"ego0": ego0, "ego_noise": jax.random.normal(k[2], (h, n, 5)) * 0.01, "ov_obs": ov, "desired_speed": 15.0,
           "epistemic": 0.0}
    pols = jax.random.normal(k[3], (5, h, 2)) * jnp.array([3.0, 0.1])
    return sc, num, ctx, pols


def _far_behind(ov):
    return ov.at[..., 0].add(-1000.0)


@pytest.mark.parametrize("rule", ["min", "sum"])
def test_far_or_padded_second_vehicle_costs_nothing(rule):
    sc, num, ctx, pols = _ctx()
    prag = make_pragmatic(0.2, sc.road, True, True, True, True, True, "code", 2, 9, "aligned", rule, rule)
    one = np.asarray(prag(num, ctx, pols))
    assert np.any(one[:, 6] < -1.0)  # the lead's conflict term is active
    far = np.asarray(prag(num, {**ctx, "ov_obs": (ctx["ov_obs"], _far_behind(ctx["ov_obs"]))}, pols))
    np.testing.assert_array_equal(far, one)
    # a padded slot costs nothing whatever it holds (here a copy of the lead)
    padded = {**ctx, "ov_obs": (ctx["ov_obs"], ctx["ov_obs"]), "active": jnp.array([True, False])}
    np.testing.assert_array_equal(np.asarray(prag(num, padded, pols)), one)
    # and the order of the slots does not matter
    swapped = {**ctx, "ov_obs": (ctx["ov_obs"], ctx["ov_obs"]), "active": jnp.array([False, True])}
    np.testing.assert_array_equal(np.asarray(prag(num, swapped, pols)), one)


def test_min_rule_is_the_worst_vehicle_and_sum_adds():
    sc, num, ctx, pols = _ctx()
    mk = lambda rule: make_pragmatic(0.2, sc.road, True, True, True, True, True, "code", 2, 9, "aligned", rule, rule)  # noqa: E731
    two = {**ctx, "ov_obs": (ctx["ov_obs"], ctx["ov_obs"])}
    one = np.asarray(mk("min")(num, ctx, pols))
    # min over two copies of the same vehicle is that vehicle (SI Eq. 47's min over nu)
    np.testing.assert_array_equal(np.asarray(mk("min")(num, two, pols)), one)
    summed = np.asarray(mk("sum")(num, two, pols))
    np.testing.assert_array_equal(summed[:, :6], one[:, :6])  # the ego-only components are shared
    assert np.all(summed[:, 6] <= one[:, 6] + 1e-9) and np.any(summed[:, 6] < one[:, 6] - 1.0)
    # a nearer second lead: the min rule takes the worse of the two per step and particle
    near = ctx["ov_obs"].at[..., 0].add(-8.0)
    both = np.asarray(mk("min")(num, {**ctx, "ov_obs": (ctx["ov_obs"], near)}, pols))
    alone = np.asarray(mk("min")(num, {**ctx, "ov_obs": near}, pols))
    assert np.all(both[:, 6] <= np.minimum(one[:, 6], alone[:, 6]) + 1e-9)


def test_unknown_combination_refused():
    sc, _, _, _ = _ctx()
    with pytest.raises(ValueError, match="combination"):
        make_pragmatic(0.2, sc.road, True, True, True, True, True, "code", 2, 9, "aligned", "max")


def test_epistemic_adds_over_vehicles_and_ignores_padding():
    rng = np.random.default_rng(0)
    h, n = 3, 5
    a = jnp.asarray(rng.normal(size=(h, n, 7)))
    b = jnp.asarray(rng.normal(size=(h, n, 7)) * 2)
    oa, ob = a + jnp.asarray(rng.normal(size=a.shape)) * 0.3, b + jnp.asarray(rng.normal(size=b.shape)) * 0.3
    sd, ego_noise, ego_sd = jnp.full(7, 0.3), jnp.asarray(rng.normal(size=(h, n, 5)) * 0.1), jnp.full(5, 0.1)
    ea = epistemic_per_step(a, oa, sd, ego_noise, ego_sd)
    ov_a, ov_b = estimator_full(a, oa, sd), estimator_full(b, ob, sd)
    ego_term = ea - ov_a  # the degenerate ego factor, counted once
    both = epistemic_per_step((a, b), (oa, ob), sd, ego_noise, ego_sd)
    np.testing.assert_allclose(np.asarray(both), np.asarray(ov_a + ov_b + ego_term), rtol=1e-12, atol=1e-12)
    padded = epistemic_per_step((a, b), (oa, ob), sd, ego_noise, ego_sd, jnp.array([True, False]))
    np.testing.assert_array_equal(np.asarray(padded), np.asarray(ea))


def _obs(ego, ov):
    return np.concatenate([ego, ov])


def test_driver_with_a_padded_slot_acts_as_the_one_vehicle_driver():
    """K = 2 with the second slot empty: the same actions and components as K = 1 (same keys
    for slot 0; the empty slot is masked out of every term)."""
    from aidm.agent.driver import Driver

    sc = front_to_rear(15, 1.5, n_steps=6)
    params = resolve("published", "full", scenario_overrides=sc.driver_overrides)
    one = Driver(params, sc.road, sc.other_norms, sc.dt)
    two = Driver(params, sc.road, sc.other_norms, sc.dt, n_others=2)
    ego = np.array([0.0, 0.0, 0.0, 0.0, 15.0])
    ov = np.array([22.5 + 4.2, 0.0, 0.0, 0.0, 15.0, 0.0, 0.0])
    key = jax.random.key(3)
    s1 = one.init(_obs(ego, ov), key)
    empty = _obs(ego, np.full(7, np.nan))  # an empty slot: its other-vehicle part is NaN
    s2 = two.init(np.stack([_obs(ego, ov), empty]), key)
    for k in range(4):
        ov = ov + np.array([3.0, 0, 0, 0, -1.0, -5.0, 0]) * (k > 0)
        o1 = _obs(ego, ov)
        a1, s1, i1 = one.step(s1, o1, jax.random.fold_in(key, k))
        a2, s2, i2 = two.step(s2, np.stack([o1, _obs(ego, np.full(7, np.nan))]), jax.random.fold_in(key, k))
        np.testing.assert_allclose(a2, a1, rtol=0, atol=1e-12)
        np.testing.assert_allclose(i2.components_executed, i1.components_executed, rtol=1e-12, atol=1e-9)
        assert i2.replanned == i1.replanned
        assert list(i2.active) == [True, False]
        assert i2.particles_all.shape == (2,) + i1.particles.shape
        assert i2.predicted_xy_all.shape == (2,) + i1.predicted_ov_xy.shape
        np.testing.assert_array_equal(i2.particles, i1.particles)  # slot 0 draws the one-slot driver's numbers
        ego = ego + np.array([ego[4] * 0.2, 0, 0, 0, 0])
    assert s1.particles.shape == i1.particles.shape and s2.particles.shape == (2,) + i1.particles.shape



def test_surprise_attribution_per_slot_is_a_diagnostic_of_the_same_run():
    """``Driver.attribution``: the per-slot conflict part of the surprise. It changes no number
    of the run; a vehicle far behind carries none of it; with the min rule the combined part lies
    between the largest slot's value and their sum; with one slot it is the conflict part."""
    from aidm.agent.driver import Driver
    from aidm.agent.preferences import COMPONENTS

    i_cs = COMPONENTS.index("collision_safety")
    sc = front_to_rear(15, 1.0, n_steps=6)
    params = resolve("published", "full", scenario_overrides=sc.driver_overrides)
    plain = Driver(params, sc.road, sc.other_norms, sc.dt, n_others=3)
    diag = Driver(params, sc.road, sc.other_norms, sc.dt, n_others=3, attribution=True)
    one = Driver(params, sc.road, sc.other_norms, sc.dt, attribution=True)
    ego = np.array([0.0, 0.0, 0.0, 0.0, 15.0])
    lead = np.array([15.0 + 4.2, 0.0, 0.0, 0.0, 15.0, 0.0, 0.0])
    near = np.array([8.0 + 4.2, 0.0, 0.0, 0.0, 13.0, 0.0, 0.0])  # a nearer, slower vehicle in the ego lane
    far = np.array([-300.0, 3.65, 0.0, 0.0, 15.0, 0.0, 0.0])
    key = jax.random.key(5)
    obs = lambda: np.stack([_obs(ego, lead), _obs(ego, near), _obs(ego, far)])  # noqa: E731
    sp, sd, s1 = plain.init(obs(), key), diag.init(obs(), key), one.init(_obs(ego, lead), key)
    seen = 0.0
    for k in range(4):
        kk = jax.random.fold_in(key, k)
        ap, sp, ip = plain.step(sp, obs(), kk)
        ad, sd, idg = diag.step(sd, obs(), kk)
        a1, s1, i1 = one.step(s1, _obs(ego, lead), kk)
        assert ip.conflict_by_slot is None and i1.conflict_by_slot.shape == (1,)
        np.testing.assert_array_equal(ad, ap)
        np.testing.assert_array_equal(idg.components_executed, ip.components_executed)
        assert idg.surprise == ip.surprise
        by = idg.conflict_by_slot
        combined = -idg.components_reference[i_cs]
        assert by.shape == (3,) and np.all(by >= 0) and by[2] == 0.0
        tol = 1e-6 * max(1.0, combined)
        assert by.max() - tol <= combined <= by.sum() + tol
        np.testing.assert_allclose(i1.conflict_by_slot[0], -i1.components_reference[i_cs], rtol=1e-9, atol=1e-9)
        seen = max(seen, by[1])
        lead, near = lead + np.array([3.0, 0, 0, 0, 0, 0, 0]), near + np.array([2.6, 0, 0, 0, 0, 0, 0])
        ego = ego + np.array([3.0, 0, 0, 0, 0])
    assert seen > 1.0  # the nearer vehicle carries a part of the surprise

def test_driver_refuses_wrong_shapes_and_slot_counts():
    from aidm.agent.driver import Driver

    sc = front_to_rear(15, 1.5)
    params = resolve("published", "full", scenario_overrides=sc.driver_overrides)
    with pytest.raises(ValueError, match="n_others"):
        Driver(params, sc.road, sc.other_norms, sc.dt, n_others=MAX_OTHERS + 1)
    with pytest.raises(ValueError, match="n_others"):
        Driver(params, sc.road, sc.other_norms, sc.dt, n_others=0)


def _road():
    return aidm.RoadDescription.straight(lanes=2, other_lane="any")


def test_human_driver_list_errors_name_the_field():
    d = aidm.HumanDriver(seed=0)
    ego = aidm.VehicleState(x=0.0, y=0.0, heading=0.0, speed=15.0)
    lead = aidm.VehicleState(x=30.0, y=0.0, heading=0.0, speed=15.0)
    with pytest.raises(aidm.InputError, match=r"^other: needs at least one"):
        d.reset(_road(), ego, [])
    with pytest.raises(aidm.InputError, match=r"^other: the number of other-vehicle slots must be 1\.\.8"):
        d.reset(_road(), ego, [lead] * (MAX_OTHERS + 1))
    with pytest.raises(aidm.InputError, match=r"^slots:"):
        d.reset(_road(), ego, [lead], slots=0)
    with pytest.raises(aidm.InputError, match=r"^other\[1\]: expected an aidm.VehicleState"):
        d.reset(_road(), ego, [lead, (1, 2)])
    with pytest.raises(aidm.InputError, match=r"^other\[1\]: \(30, 50\) m is off the paved area"):
        d.reset(_road(), ego, [lead, aidm.VehicleState(x=30.0, y=50.0, heading=0.0, speed=15.0)])
    with pytest.raises(aidm.InputError, match=r"^other: 3 other vehicles for a driver with 2 slot"):
        d.reset(_road(), ego, [lead, lead, lead], slots=2)


def test_human_driver_perceives_a_list_and_fills_an_empty_slot():
    sc = front_to_rear(15, 1.5, n_steps=5)
    d = aidm.HumanDriver.from_params(resolve("published", "full", scenario_overrides=sc.driver_overrides), seed=1)
    ego = aidm.VehicleState(x=0.0, y=0.0, heading=0.0, speed=15.0)
    lead = aidm.VehicleState(x=26.7, y=0.0, heading=0.0, speed=15.0)
    beside = aidm.VehicleState(x=2.0, y=3.5, heading=0.0, speed=15.0)
    d.reset(sc, ego, [lead], slots=2)
    assert d.slots == 2
    d.act(ego, [lead, None])
    ex = d.explain()
    assert ex.observation.shape == (2, 12)
    assert ex.predicted_others_xy.shape[0] == 2 and list(ex.info.active) == [True, False]
    assert ex.belief_others[1] is None and abs(ex.belief_others[0].x - 26.7) < 1.0
    d.act(ego, [lead, beside])  # the adjacent vehicle enters slot 1: its belief is built from this look
    ex = d.explain()
    assert list(ex.info.active) == [True, True]
    assert abs(ex.belief_others[1].y - 3.5) < 0.5 and abs(ex.belief_others[1].x - 2.0) < 1.0
    assert np.all(np.abs(ex.predicted_others_xy[1, 0, :, 1] - 3.5) < 1.0)
    with pytest.raises(aidm.InputError, match=r"^slot:"):
        d.attend(slot=2)
    d.attend(beside, slot=1)
    d.act(ego, [lead, beside])


def _cut_in_with_lead() -> str:
    from aidm.world.loader import scenario_path

    return Path(scenario_path("cut_in_with_lead")).read_text()


_LEAD_START = "start = { x = 50.0, y = 0.0, v = 20.0 }"
_EXTRA = "[[others]]\nstart = {{ x = {x}.0, y = 0.0, v = 20.0 }}\nscript = {{ kind = \"constant\" }}\nnorms = []\n"
BAD_MANY = {
    "zero others": (lambda t: t[:t.index("\n[[others]]")].replace("[road]", "others = []\n\n[road]"),
                    "others: needs at least one other vehicle"),
    "above the maximum": (lambda t: t + "".join(_EXTRA.format(x=60 + 10 * i) for i in range(MAX_OTHERS - 1)),
                          "others: at most 8 other vehicles, got 9"),
    "overlapping starts": (lambda t: t.replace(_LEAD_START, "start = { x = 26.0, y = 3.0, v = 20.0 }"),
                           "others[1].start: overlaps others[0] at the start"),
    "overlapping the ego": (lambda t: t.replace(_LEAD_START, "start = { x = 2.0, y = 0.5, v = 20.0 }"),
                            "others[1].start: overlaps ego at the start"),
    "entry missing its start": (lambda t: t.replace(_LEAD_START + "\n", ""), "others[1].start: missing"),
    "entry missing its script": (lambda t: t.replace('script = { kind = "constant" }\n', ""), "others[1].script: missing"),
    "entry missing its norms": (lambda t: t[:t.rindex("norms = [")], "others[1].norms: missing"),
    "both forms": (lambda t: t.replace("[ego]", "[other]\nx = 5.0\n\n[ego]"), "others: give either other"),
}


@pytest.mark.parametrize("case", list(BAD_MANY))
def test_bad_other_vehicle_lists_are_refused_in_one_line_and_nothing_is_written(case, tmp_path):
    from typer.testing import CliRunner

    from aidm.cli import app

    edit, needle = BAD_MANY[case]
    path = tmp_path / "bad.toml"
    path.write_text(edit(_cut_in_with_lead()))
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["simulate", str(path), "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: scenario: ") and needle in lines[0], result.stderr
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_scenario_with_several_others_runs_each_by_its_script():
    from aidm.world.loader import load_scenario
    from aidm.world.world import World

    sc = load_scenario("cut_in_with_lead")
    assert sc.n_others == 2 and [o.start.x for o in sc.other_vehicles] == [25.0, 50.0]
    world = World(sc)
    st = world.reset()
    assert st.others.shape == (2, 7) and np.array_equal(st.other, st.others[0])
    for _ in range(15):
        st = world.step(st, np.zeros(2))
    assert st.others[0, 1] < 3.0  # the cut-in vehicle is moving into the ego lane
    np.testing.assert_allclose(st.others[1, [1, 4]], [0.0, 20.0])  # the lead keeps its lane and speed
    # the single form is one entry of other_vehicles, and its world state has no others array
    single = front_to_rear(15, 1.5)
    assert single.n_others == 1 and World(single).reset().others is None


def test_blocked_escape_builds_the_grid_and_measures_a_blocked_lane_change():
    from types import SimpleNamespace

    from aidm.scenario_kinds import blocked_escape as BE
    from aidm.scenario_kinds import kind_of
    from aidm.world.scenarios_lib import build

    none, beside, behind = (build("blocked-escape", speed=15.0, gap=1.0, variant=v) for v in ("none", "alongside", "approaching"))
    assert (none.n_others, beside.n_others, behind.n_others) == (1, 2, 2)
    assert none.others[0].start == front_to_rear(15.0, 1.0).other
    assert (beside.others[1].start.x, beside.others[1].start.v) == (0.0, 15.0)
    assert (behind.others[1].start.x, behind.others[1].start.v) == (-8.4, 20.0)
    assert kind_of(beside.name).name == "blocked-escape"
    with pytest.raises(ValueError, match="unknown blocked-escape variant"):
        build("blocked-escape", speed=15.0, gap=1.0, variant="beside")
    # a lane change that starts with the adjacent vehicle 5 m ahead (within 2 car lengths) is blocked
    t = np.arange(5) * 0.2
    ego = np.zeros((5, 5))
    ego[:, 0] = t * 15
    ego[:, 1] = [0.0, 0.3, 0.8, 1.2, 2.0]
    others = np.zeros((5, 2, 7))
    others[:, 0, 0] = 40.0
    others[:, 1, 0] = ego[:, 0] + 5.0
    others[:, 1, 1] = 3.65
    k, blocked = BE.lane_change(SimpleNamespace(ego=ego, others=others))
    assert (k, blocked) == (3, True)
    ego[:, 4], others[:, 1, 4] = 12.0, 20.0
    # ahead by 5 m and pulling away at 8 m/s; the bodies overlap laterally (|dy| = 1.65 m < d)
    # only at the last step, 5 - 4.2 = 0.8 m bumper to bumper
    got = BE.beside_adjacent(SimpleNamespace(ego=ego, others=others), k)
    assert got == pytest.approx({"lane_change_dx": 5.0, "lane_change_opening_speed": 8.0, "adjacent_min_gap_in_lane": 0.8})
    assert BE.beside_adjacent(SimpleNamespace(ego=ego[:4], others=others[:4]), k)["adjacent_min_gap_in_lane"] is None
    assert set(BE.beside_adjacent(SimpleNamespace(ego=ego, others=others[:, :1]), k).values()) == {None}
    others[:, 1, 0] = ego[:, 0] + 9.0
    assert BE.lane_change(SimpleNamespace(ego=ego, others=others)) == (3, False)
    # an evasion to the right (toward the shoulder) is no lane change into the adjacent lane
    others[:, 1, 0] = ego[:, 0] + 5.0
    assert BE.lane_change(SimpleNamespace(ego=ego * np.array([1, -1, 1, 1, 1]), others=others)) == (None, None)


@pytest.mark.slow
def test_k1_equivalence_grid(tmp_path):
    """The K-slot driver with one slot against the recorded one-vehicle driver: the 28
    front-to-rear conditions, the three lateral incursions and the two intersections at seed 0,
    every trace array identical. Needs a recording of the parent tree (``AIDM_K1_REFERENCE``:
    ``PYTHONPATH=<old tree>/src python scripts/equivalence_k1.py record --out DIR``)."""
    import os

    ref = os.environ.get("AIDM_K1_REFERENCE")
    if not ref:
        pytest.skip("set AIDM_K1_REFERENCE to a recording of the one-vehicle driver")
    script = Path(__file__).resolve().parents[1] / "scripts" / "equivalence_k1.py"
    subprocess.run([sys.executable, str(script), "record", "--out", str(tmp_path / "k1")], check=True)
    out = subprocess.run([sys.executable, str(script), "compare", ref, str(tmp_path / "k1")], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout
    assert "33/33 cases bit-identical" in out.stdout
