"""The candidate readings of issue 28 (docs/identification.md) change the mechanism they name.

Each new switch of ``PreferenceParams`` / ``PlannerParams`` is checked on a small hand-made
context: the reading on and off differ exactly where, and by what, the reading says, and the
default reproduces the earlier behaviour.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import aidm  # noqa: F401  (float64)
from aidm.agent.bundle import numeric
from aidm.agent.params import DriverParams
from aidm.agent.presets import resolve
from aidm.world.scenarios_lib import front_to_rear

H, N, M = 6, 3, 2
DT = 0.2


def _params(**pref):
    sc = front_to_rear(15.0, 1.5)
    return resolve("published", overrides={"preferences": pref} if pref else None, scenario_overrides=sc.driver_overrides)


def _prag(tools, f2r, **pref):
    p = _params(**pref)
    return tools.build_pragmatic(p, f2r.road), numeric(p)


def _ctx(tools, ov, ego0=(0.0, 0.0, 0.0, 0.0, 15.0), v_des=15.0):
    return tools.make_ctx(list(ego0), ov, np.zeros((H, N, 5)), v_des)


def _far_ov(v=15.0):
    ov = np.zeros((H, N, 7))
    ov[..., 0] = -500.0  # far behind: no conflict
    ov[..., 4] = v
    return ov


def test_defaults_are_the_earlier_behaviour():
    p = DriverParams()
    assert p.preferences.collision_gate == "none"
    assert p.preferences.safety_after_collision is True
    assert p.preferences.off_road_adds_lane_cost is False
    assert p.preferences.horizon_states == "after-action"
    assert p.preferences.severity_form == "code"
    assert p.planner.extension_sampling == "fresh"


@pytest.mark.parametrize("field,value", [("preferences.collision_gate", "ahead"), ("preferences.horizon_states", "t0"),
                                         ("preferences.severity_form", "max"), ("planner.extension_sampling", "hold")])
def test_unknown_readings_are_rejected_naming_the_field(field, value):
    from aidm.config import ConfigError

    section, name = field.split(".")
    with pytest.raises(ConfigError, match=name):
        resolve("published", overrides={section: {name: value}})


def test_off_road_adds_the_lane_cost(tools, f2r):
    """C8: every off-road step costs g_LL + g_LC (16 000) instead of g_LL."""
    ctx = _ctx(tools, _far_ov(), ego0=(0.0, -1.5, 0.0, 0.0, 15.0))  # centre 1.5 m right of lane 0: body off the road
    zeros = jnp.zeros((M, H, 2))
    rep, num = _prag(tools, f2r)
    add, num_a = _prag(tools, f2r, off_road_adds_lane_cost=True)
    lat_rep = float(np.asarray(rep(num, ctx, zeros))[0, 3])
    lat_add = float(np.asarray(add(num_a, ctx, zeros))[0, 3])
    assert lat_rep == pytest.approx(H * -15000.0)
    assert lat_add == pytest.approx(H * -16000.0)
    # on the road nothing changes
    ctx_in = _ctx(tools, _far_ov(), ego0=(0.0, 0.5, 0.0, 0.0, 15.0))
    assert np.asarray(add(num_a, ctx_in, zeros))[0, 3] == pytest.approx(np.asarray(rep(num, ctx_in, zeros))[0, 3])


def _collision_ctx(tools, dv, heading=0.0):
    """The OV overlaps the ego's centre (lon = 0) at every step, slower by dv."""
    v = 10.0
    ov = np.zeros((H, N, 7))
    ov[..., 0] = v * DT * np.arange(1, H + 1)[:, None]
    ov[..., 2] = heading
    ov[..., 4] = v - dv
    return _ctx(tools, ov, ego0=(0.0, 0.0, 0.0, 0.0, v), v_des=v)


def test_handbook_severity(tools, f2r):
    """C2: severity max(dv / 10, 0.2) against the code's 0.2 + 0.8 dv / 10."""
    zeros = jnp.zeros((M, H, 2))
    code, num_c = _prag(tools, f2r)
    hb, num_h = _prag(tools, f2r, severity_form="handbook")
    for dv, sev_code, sev_hb in ((5.0, 0.6, 0.5), (1.0, 0.28, 0.2), (0.0, 0.2, 0.2)):
        ctx = _collision_ctx(tools, dv)
        c = float(np.asarray(code(num_c, ctx, zeros))[0, 6])
        h = float(np.asarray(hb(num_h, ctx, zeros))[0, 6])
        assert c == pytest.approx(H * -10000.0 * sev_code)
        assert h == pytest.approx(H * -10000.0 * sev_hb)


def test_collision_gate_drops_opposite_heading(tools, f2r):
    """C1: with the path-and-heading gate an overlapping OV heading the other way is no imagined
    collision; one heading the same way still is."""
    zeros = jnp.zeros((M, H, 2))
    none, num_n = _prag(tools, f2r)
    gated, num_g = _prag(tools, f2r, collision_gate="path-and-heading")
    same, opposite = _collision_ctx(tools, 0.0), _collision_ctx(tools, 0.0, heading=np.pi)
    assert np.asarray(none(num_n, opposite, zeros))[0, 6] < -1000.0
    assert np.asarray(gated(num_g, opposite, zeros))[0, 6] == 0.0
    assert np.asarray(gated(num_g, same, zeros))[0, 6] == pytest.approx(np.asarray(none(num_n, same, zeros))[0, 6])


def test_no_safety_cost_after_the_collision(tools, f2r):
    """C3: an OV ahead that the ego runs into: the safety cost stops at the colliding step."""
    zeros = jnp.zeros((M, H, 2))
    v = 15.0
    x_ego = v * DT * np.arange(1, H + 1)
    ov = np.zeros((H, N, 7))
    # 10 m ahead and stopped for the first steps (unsafe, not colliding), then 4.3 m ahead
    # (inside the inflated box, lon >= L: both the collision and the safety test fire)
    ov[..., 0] = (x_ego + np.where(np.arange(H) < 2, 10.0, 4.3))[:, None]
    ov[..., 4] = 0.0
    ctx = _ctx(tools, ov, ego0=(0.0, 0.0, 0.0, 0.0, v), v_des=v)
    on, num_on = _prag(tools, f2r)
    off, num_off = _prag(tools, f2r, safety_after_collision=False)
    c_on = float(np.asarray(on(num_on, ctx, zeros))[0, 6])
    c_off = float(np.asarray(off(num_off, ctx, zeros))[0, 6])
    sev = 0.2 + 0.8 * v / 10.0
    # the 4 colliding steps each lose their safety charge 0.5 g_C sev
    assert c_off - c_on == pytest.approx(4 * 0.5 * 10000.0 * sev)


def test_before_action_does_not_score_the_last_action_consequence(tools, f2r):
    """C9a: with 'before-action' the last action changes only its own effort and steering
    terms; with 'after-action' it also moves the last scored state."""
    ov = _far_ov()
    ctx = _ctx(tools, ov, ego0=(0.0, 0.9, 0.05, 0.05, 15.0))  # near the lane line, turning left
    base = np.zeros((M, H, 2))
    pols = base.copy()
    pols[1, -1, 1] = -0.5  # the second policy counter-steers in its last action only
    after, num_a = _prag(tools, f2r)
    before, num_b = _prag(tools, f2r, horizon_states="before-action")
    ca = np.asarray(after(num_a, ctx, jnp.asarray(pols)))
    cb = np.asarray(before(num_b, ctx, jnp.asarray(pols)))
    assert ca[0, 3] != ca[1, 3]  # after-action: the lateral term sees the last action
    assert cb[0, 3] == cb[1, 3]  # before-action: it does not
    assert cb[0, 2] != cb[1, 2]  # ... while the last action's steering cost still counts
    # before-action scores the current state first: a zero policy from a straddling start
    # costs the start's lane cost once more than ... the same states shifted by one step
    zero = jnp.zeros((1, H, 2))
    lat_b = float(np.asarray(before(num_b, ctx, zero))[0, 3])
    lat_a = float(np.asarray(after(num_a, ctx, zero))[0, 3])
    assert lat_b != lat_a


@pytest.mark.parametrize("reading", ["after-action", "before-action"])
def test_extension_shortcut_equals_full_scoring(tools, f2r, reading):
    """The driver's prefix + last-step shortcut equals scoring the whole policies, under both
    horizon readings and with the new switches on."""
    p = _params(horizon_states=reading, safety_after_collision=False, off_road_adds_lane_cost=True,
                collision_gate="path-and-heading")
    prag, num = tools.build_pragmatic(p, f2r.road), numeric(p)
    k = jax.random.split(jax.random.key(1), 4)
    v = 15.0
    ov = np.zeros((H, N, 7))
    ov[..., 0] = (v * DT * np.arange(1, H + 1) + 6.0)[:, None] + np.asarray(jax.random.normal(k[0], (H, N)))
    ov[..., 1] = np.asarray(jax.random.normal(k[1], (H, N))) * 0.5
    ov[..., 4] = 10.0
    ov[..., 5] = -4.0
    ctx = tools.make_ctx([0.0, 0.9, 0.03, 0.02, v], ov, np.asarray(jax.random.normal(k[2], (H, N, 5))) * 0.01, v)
    prefix = jnp.stack([jnp.linspace(0.5, -3, H - 1), jnp.linspace(0.05, -0.08, H - 1)], -1)
    last = jax.random.normal(k[3], (5, 2)) * jnp.array([3.0, 0.1])
    full = jnp.concatenate([jnp.broadcast_to(prefix, (5,) + prefix.shape), last[:, None, :]], axis=1)
    np.testing.assert_allclose(np.asarray(prag.last_step(num, ctx, prag.prefix(num, ctx, prefix), last)),
                               np.asarray(prag(num, ctx, full)), rtol=1e-12, atol=1e-8)


def _tiny_driver(tools, f2r, **planner):
    from aidm.agent.driver import Driver

    p = tools.tiny_params()
    p = p.model_copy(update={"planner": p.planner.model_copy(update={"a_sd_init": 1e-3, "w_sd_init": 1e-4, **planner})})
    return Driver(p, f2r.road, f2r.other_norms, f2r.dt)


@pytest.mark.slow
@pytest.mark.parametrize("sampling", ["fresh", "around-previous", "acceleration-only"])
def test_extension_sampling(tools, f2r, sampling):
    """C9b/C9c: the new last action of an extension is drawn around 0 ('fresh'), around the
    previous plan's last action ('around-previous'), or keeps its steering rate
    ('acceleration-only')."""
    drv = _tiny_driver(tools, f2r, extension_sampling=sampling)
    _, _, obs = tools.first_observation(f2r)
    st = tools.strong_state(drv.init(obs, jax.random.key(0)))
    h = drv.params.prediction.horizon
    pol = jnp.tile(jnp.array([[0.0, 0.0]]), (h, 1)).at[-1].set(jnp.array([0.0, 0.05]))
    st = st._replace(policy=pol, t=jnp.asarray(1, dtype=jnp.int64))
    _, new, info = drv.step(st, obs, jax.random.key(1))
    last = np.asarray(info.policy)[-1] if not info.replanned else None
    assert last is not None
    if sampling == "fresh":
        assert abs(last[1]) < 1e-3
    else:
        assert last[1] == pytest.approx(0.05, abs=1e-3)


def test_linear_linger_growth(tools, f2r):
    """C8b: with 'linear' growth a straddle step with consecutive count c > 9 costs
    2 g_LC x (c - 9) on top of g_LC; 'constant' charges 2 g_LC for every such step."""
    h = 14
    ov = np.zeros((h, N, 7))
    ov[..., 0] = -500.0
    ov[..., 4] = 15.0
    ctx = tools.make_ctx([0.0, 1.825, 0.0, 0.0, 15.0], ov, np.zeros((h, N, 5)), 15.0)  # on the lane line all along
    zeros = jnp.zeros((1, h, 2))
    const, num_c = _prag(tools, f2r)
    lin, num_l = _prag(tools, f2r, linger_growth="linear")
    c = float(np.asarray(const(num_c, ctx, zeros))[0, 3])
    li = float(np.asarray(lin(num_l, ctx, zeros))[0, 3])
    # the start straddles (count 1), so the scored steps have counts 2 .. h + 1
    counts = np.arange(2, h + 2)
    over = np.clip(counts - 9, 0, None)
    assert c == pytest.approx(-1000.0 * h - 2000.0 * np.count_nonzero(over))
    assert li == pytest.approx(-1000.0 * h - 2000.0 * over.sum())


def test_linear_lane_cost_toward_the_road_edge(tools, f2r):
    """C8c: beyond x0 on the road-edge side (no lane marker there) the lane cost keeps growing
    as |y_rel| / x0 x g_LC; toward the neighbouring lane it stays clamped at g_LC."""
    zeros = jnp.zeros((M, H, 2))
    clamp, num_c = _prag(tools, f2r)
    lin, num_l = _prag(tools, f2r, edge_lane_cost="linear")
    x0 = (3.65 - 1.72) / 2
    # 0.96 m right of lane 0's centre is inside x0: equal; the road's body-on-edge test is at 0.965
    for y in (-0.5, 0.96, 1.2):  # inside the lane, and past x0 toward the neighbouring lane
        ctx = _ctx(tools, _far_ov(), ego0=(0.0, y, 0.0, 0.0, 15.0))
        assert np.asarray(lin(num_l, ctx, zeros))[0, 3] == pytest.approx(np.asarray(clamp(num_c, ctx, zeros))[0, 3])
    # with the off-road cost added to the lane cost, an off-road step past the edge grows with |y|
    both, num_b = _prag(tools, f2r, edge_lane_cost="linear", off_road_adds_lane_cost=True)
    ctx = _ctx(tools, _far_ov(), ego0=(0.0, -1.2, 0.0, 0.0, 15.0))
    assert np.asarray(both(num_b, ctx, zeros))[0, 3] == pytest.approx(H * -(15000.0 + 1000.0 * 1.2 / x0))


def _c3_ovs():
    """Slot 0: the C3 lead that the ego runs into (colliding from step 3); slot 1: a stopped
    vehicle 10 m ahead all along (unsafe at every step, never colliding)."""
    v = 15.0
    x_ego = v * DT * np.arange(1, H + 1)
    hit = np.zeros((H, N, 7))
    hit[..., 0] = (x_ego + np.where(np.arange(H) < 2, 10.0, 4.3))[:, None]
    unsafe = np.zeros((H, N, 7))
    unsafe[..., 0] = (x_ego + 10.0)[:, None]
    return v, jnp.asarray(hit), jnp.asarray(unsafe)


def test_conflict_readings_act_per_slot(tools, f2r):
    """The K-slot port (issue 24): with the conflict readings on, a far second slot changes
    nothing, and safety_after_collision's 'hit' is kept per slot and particle: colliding with
    slot 0's vehicle stops slot 0's safety cost only, slot 1's vehicle is still charged."""
    zeros = jnp.zeros((M, H, 2))
    v, hit, unsafe = _c3_ovs()
    on = dict(collision_gate="path-and-heading", severity_form="handbook", safety_after_collision=False)
    prag, num = _prag(tools, f2r, **on)
    one = _ctx(tools, hit, ego0=(0.0, 0.0, 0.0, 0.0, v), v_des=v)
    far = {**one, "ov_obs": (one["ov_obs"], one["ov_obs"].at[..., 0].add(-1000.0))}
    np.testing.assert_array_equal(np.asarray(prag(num, far, zeros)), np.asarray(prag(num, one, zeros)))
    # linear in the slots (sum rules, no running minimum): slot 1's safety survives slot 0's collision
    lin = dict(collision_running_min=False, others_conflict_combination="sum", others_safety_combination="sum")
    p_on, n_on = _prag(tools, f2r, **lin)
    p_off, n_off = _prag(tools, f2r, **lin, safety_after_collision=False)
    two = {**one, "ov_obs": (hit, unsafe)}
    c_on, c_off = (float(np.asarray(p(n, two, zeros))[0, 6]) for p, n in ((p_on, n_on), (p_off, n_off)))
    sev = 0.2 + 0.8 * v / 10.0
    assert c_off - c_on == pytest.approx(4 * 0.5 * 10000.0 * sev)  # slot 0's 4 colliding steps only
    alone = {**one, "ov_obs": unsafe}
    assert float(np.asarray(p_off(n_off, alone, zeros))[0, 6]) == pytest.approx(float(np.asarray(p_on(n_on, alone, zeros))[0, 6]))
    assert float(np.asarray(p_on(n_on, alone, zeros))[0, 6]) < -1000.0  # slot 1 alone is charged


@pytest.mark.parametrize("reading", ["after-action", "before-action"])
def test_extension_shortcut_with_two_slots(tools, f2r, reading):
    """The prefix + last-step shortcut with K = 2 slots and the readings on (the per-slot 'hit'
    carry goes through the segments) equals scoring the whole policies."""
    p = _params(horizon_states=reading, safety_after_collision=False, collision_gate="path-and-heading")
    prag, num = tools.build_pragmatic(p, f2r.road), numeric(p)
    v, hit, unsafe = _c3_ovs()
    ctx = _ctx(tools, hit, ego0=(0.0, 0.0, 0.0, 0.0, v), v_des=v)
    ctx = {**ctx, "ov_obs": (hit, unsafe.at[..., 1].add(0.3))}
    k = jax.random.split(jax.random.key(2), 2)
    prefix = jnp.stack([jnp.linspace(0.5, -3, H - 1), jnp.linspace(0.05, -0.08, H - 1)], -1)
    last = jax.random.normal(k[0], (5, 2)) * jnp.array([3.0, 0.1])
    full = jnp.concatenate([jnp.broadcast_to(prefix, (5,) + prefix.shape), last[:, None, :]], axis=1)
    np.testing.assert_allclose(np.asarray(prag.last_step(num, ctx, prag.prefix(num, ctx, prefix), last)),
                               np.asarray(prag(num, ctx, full)), rtol=1e-12, atol=1e-8)
