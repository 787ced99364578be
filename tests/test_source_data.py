"""The shipped Source Data (aidm.analysis.source_data) and the paper's I values recomputed from
the deposit's own Fig. 6 points with the package's statistics (decision D4)."""

import numpy as np
import pytest

from aidm.analysis import human, source_data as sd, statistics as S


def _metric(setting, outcomes):
    pts = [sd.fig6_points(setting, o) for o in outcomes]
    gap = np.concatenate([p.gap for p in pts])
    rt = np.concatenate([p.rt for p in pts])
    x = np.concatenate([p.inverse_ttc for p in pts])
    a = np.concatenate([p.a_min for p in pts])
    lines = human.front_to_rear_lines()
    i_rt = S.rt_vs_gap_mae(gap, rt, rng=0, line=lines[human.RT_VS_GAP])
    i_a = S.decel_vs_inverse_ttc_mae(x, a, rng=0, line=lines[human.DECEL_VS_INVERSE_TTC])
    return i_rt, i_a


def test_fig6_files_and_shapes():
    assert len(sd.fig6_points(7, "brake")) == 269 and len(sd.fig6_points(7, "collision")) == 65
    assert len(sd.fig6_points(5, "brake")) == 269 and len(sd.fig6_points(5, "brake_steer")) == 131
    p = sd.fig6_points(7, "brake")
    assert set(np.round(p.speed)) <= {10.0, 15.0, 20.0, 25.0}
    assert np.all((p.rt > 0.5) & (p.rt < 2.5)) and np.all(p.a_min < 0)
    with pytest.raises(KeyError, match="no Fig. 6 file"):
        sd.fig6_points(7, "brake_steer")  # missing from the extraction


def test_paper_i_values_from_the_deposit_points():
    # the paper's Fig. 6: no-epistemic 0.01 +- 0.01 s and 0.51 +- 0.06 m/s^2; full model
    # 0.02 +- 0.01 s and 0.50 +- 0.06 m/s^2 (brake-only points; its brake_steer file is missing)
    i_rt, i_a = _metric(5, ("brake", "brake_steer"))
    assert i_rt.n + i_rt.n_dropped == 400
    assert abs(i_rt.mean - 0.01) <= 0.01 and abs(i_a.mean - 0.51) <= 0.05
    i_rt, i_a = _metric(7, ("brake",))
    assert abs(i_rt.mean - 0.02) <= 0.01 and abs(i_a.mean - 0.50) <= 0.05


def test_collision_points_are_not_in_the_paper_i():
    # adding the collision points moves I_a away from the paper's 0.50 (why only brake +
    # brake_steer runs enter: FIT_OUTCOMES)
    _, with_collisions = _metric(7, ("brake", "collision"))
    assert abs(with_collisions.mean - 0.50) > 0.08


def test_deposit_rewards_structure():
    for exp, speed, gap, replans in ((22, 15.0, 3.0, (2.0, 7.0)), (4, 25.0, 1.0, (1.4, 3.6, 5.4, 7.8, 9.6))):
        r = sd.deposit_rewards(exp)
        assert (r.speed, r.gap) == (speed, gap)
        assert tuple(np.round(r.replan_times, 6)) == replans
        # the pragmatic column is the sum of the seven components (the epistemic term is not in it)
        np.testing.assert_allclose(r.components.sum(axis=1), r.pragmatic, rtol=1e-5, atol=1e-9)
        # the evidence is the running sum of the pragmatic increments, restarting at 0 on a re-plan
        e = 0.0
        for k in range(r.t.size):
            if r.replan_row[k]:
                assert r.evidence[k] == 0.0
                e = 0.0
                continue
            e += r.pragmatic[k]
            assert r.evidence[k] == pytest.approx(e, rel=1e-5)
        assert r.increments().size == 60 and r.step_times()[-1] == pytest.approx(11.8)
