"""The human reference data shipped in the package (aidm.analysis.human)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from aidm.analysis import human

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "human"
EXPECTED_FILES = [
    "front_to_rear_human_lines.csv", "intersection_human_outcomes.csv", "intersection_human_rt_percentiles.csv",
    "markkula2016_model_presets.csv", "odli_human_outcome_bounds.csv", "odli_human_rt_percentiles.csv",
]


def test_every_file_ships_and_keeps_its_provenance():
    assert human.files() == EXPECTED_FILES
    for name in EXPECTED_FILES:
        tab = human.load_table(name)
        assert tab.rows, name
        assert tab.provenance[0].startswith(f"file: {name}"), name  # the comment lines are kept
        assert all(not c.startswith("#") for c in tab.columns)
    assert "Missing (do not invent)" in human.readme()


@pytest.mark.skipif(not SHARED.is_dir(), reason="no ../shared/data/human beside the checkout")
def test_package_copy_equals_the_shared_data():
    for name in EXPECTED_FILES + ["README.md"]:
        shipped = human._resource(name).read_bytes()
        assert shipped == (SHARED / name).read_bytes(), name


def test_front_to_rear_lines():
    rt = human.rt_vs_gap_line()
    assert (rt.slope, rt.intercept, rt.support) == (0.446, 0.277, (0.9, 3.6))
    assert rt(0.9) == pytest.approx(0.68, abs=0.005) and rt(3.6) == pytest.approx(1.88, abs=0.005)
    assert rt.x_unit == "s" and rt.y_unit == "s" and rt.confidence == "medium"
    dec = human.decel_vs_inverse_ttc_line()
    assert (dec.slope, dec.intercept, dec.support) == (-2.02, -5.73, (0.0, 1.0))
    np.testing.assert_allclose(dec([0.0, 1.0]), [-5.73, -7.75])
    assert dec.y_at_x_max_range == (-7.89, -7.69)
    assert any("NOT published" in p for p in dec.provenance)  # back-calculated, and it says so
    assert "back-calculated" in human.MISSING["front_to_rear_line_coefficients"]


def test_rt_percentiles_and_their_pseudo_sample():
    odli = human.rt_percentiles("lateral-incursion")
    assert sorted(odli) == sorted((v, r) for v in ("steep", "medium", "shallow") for r in ("brake", "steer"))
    med = odli[("medium", "brake")]
    assert med.values == (3.2024, 3.8066, 4.2447, 4.6601, 5.0227)
    assert med.median == 4.2447 and med.n_participants == (21, 22) and med.n_responders is None
    sample = med.pseudo_sample()
    assert sample.size == 21
    np.testing.assert_allclose(np.percentile(sample, [0, 25, 50, 75, 100]), med.values, rtol=1e-12)  # exact for n = 21
    inter = human.rt_percentiles("intersection")
    rns = inter[("rns", "steer")]
    assert rns.values[0] == -0.83 and rns.n_participants == (26, 26)  # responses before time zero are kept
    s26 = rns.pseudo_sample()
    assert s26.size == 26 and (s26.min(), s26.max()) == (-0.83, 2.13)
    np.testing.assert_allclose(np.percentile(s26, [25, 50, 75]), rns.values[1:4], atol=0.05)  # within the spacing
    assert rns.box_stats()["med"] == 0.785
    with pytest.raises(KeyError):
        human.rt_percentiles("front-to-rear")


def test_intersection_outcomes_are_counts():
    out = human.intersection_outcomes()
    assert out["rs"].counts == {"collision": 0, "avoided": 26}
    assert out["rns"].counts == {"collision": 15, "avoided": 11}
    assert out["rns"].shares()["collision"] == pytest.approx(15 / 26)
    assert out["rns"].available and out["rns"].reason is None


def test_lateral_incursion_outcomes_are_missing_with_a_reason():
    out = human.lateral_incursion_outcomes()
    assert sorted(out) == ["medium", "shallow", "steep"]
    for o in out.values():
        assert o.counts is None and o.shares() is None and not o.available
        assert "not data" in o.reason
    bounds = human.lateral_incursion_outcome_bounds()
    assert not bounds["medium"].is_data and bounds["medium"].confidence == "low"
    assert bounds["medium"].shares["collision"] == (0.67, 0.95)
    assert any("NOT data" in p for p in bounds["medium"].provenance)
