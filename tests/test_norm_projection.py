"""The norm projection's speed reading (prediction.norm_projection_speed): "per-norm" judges
path norms with the speed held and motion norms with the acceleration held."""

import jax
import jax.numpy as jnp
import numpy as np

from aidm.agent.bundle import numeric
from aidm.agent.norms import make_normative_probability
from aidm.agent.prediction import make_predict, make_transition
from aidm.agent.presets import resolve
from aidm.world.norms import LaneNorm, SpeedNorm, split_norms
from aidm.world.scenarios_lib import build


def _predict(norms, speed_mode, *, steer_sd=0.0045, n=40, seed=2):
    num = numeric(resolve("published", "full", {"prediction": {"w_sd_model": steer_sd}}))
    p_n = make_normative_probability(norms)
    path, motion = split_norms(norms)
    tr = make_transition(p_n, 32, 20, 0.2, "held-steering-angle", speed_mode,
                         p_path=make_normative_probability(path) if path else None,
                         p_motion=make_normative_probability(motion) if motion else None)
    ov = jnp.tile(jnp.array([50.0, 0.0, 0.0, 0.0, 15.0, 0.0, 0.0]), (n, 1))
    return np.asarray(jax.jit(make_predict(tr, 30))(num, ov, jax.random.key(seed)))


def test_split_norms_by_what_they_constrain():
    sc = build("intersection", variant="rns", speed=15.5)
    path, motion = split_norms(sc.other_norms)
    assert {type(n).__name__ for n in path} <= {"LaneNorm", "PavedNorm", "RegionNorm"}
    assert {type(n).__name__ for n in motion} == {"StopLineNorm"}
    assert len(path) + len(motion) == len(sc.other_norms)


def test_per_norm_equals_the_single_readings_when_one_kind_is_present():
    lane = (LaneNorm(),)
    np.testing.assert_array_equal(_predict(lane, "per-norm"), _predict(lane, "held-speed"))
    speed = (SpeedNorm(v_ref=15.0),)
    np.testing.assert_array_equal(_predict(speed, "per-norm"), _predict(speed, "held-acceleration"))


def test_held_acceleration_makes_a_lane_norm_favour_braking():
    """Why path norms hold the speed: with the acceleration held, a braking candidate stops
    inside the 4-s projection and cannot leave its lane, so the tournament keeps choosing braking
    and the predicted lead, at a constant 15 m/s, slows on average (docs/model_choices.md)."""
    lane = (LaneNorm(),)
    held_acc = _predict(lane, "held-acceleration", n=200)[-1, :, 4].mean()
    held_speed = _predict(lane, "held-speed", n=200)[-1, :, 4].mean()
    no_steer = _predict(lane, "held-acceleration", steer_sd=1e-9, n=200)[-1, :, 4].mean()
    assert held_acc < 10.0 < 13.0 < held_speed and no_steer > 13.0
