"""How large is the epistemic term against the pragmatic ones in the occluded crossing? (issue 25)

Drives the full model through ``occluded-crossing-absent`` (repetition 0) and, at chosen steps
of the approach, scores a fixed set of candidate plans with the driver's own compiled pieces on
that step's context (its belief, predictions and shared noise draws): the 7 pragmatic sums
(``aidm.agent.preferences``) and the hidden road user's policy-dependent epistemic value
(``aidm.agent.hidden.epistemic``). Prints, per step and plan, the differences to the "hold"
plan (keep speed and lane): the epistemic gain and the pragmatic gain [nats].

    python scripts/occluded_crossing_magnitudes.py [--steps 10,20,30,35,40] [--out results/occluded_crossing_magnitudes.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def candidates(h: int, dt: float) -> dict[str, np.ndarray]:
    """(H, 2) plans: a [m/s^2], omega [rad/s]."""
    t = np.arange(h) * dt
    plans = {"hold": np.zeros((h, 2))}
    slow = np.zeros((h, 2))
    slow[t < 2.0, 0] = -1.5
    plans["slow 3 m/s"] = slow
    brake = np.zeros((h, 2))
    brake[t < 2.0, 0] = -4.0
    plans["brake to 2 m/s"] = brake
    left = np.zeros((h, 2))  # a lane-internal offset: steer left, then back to straight
    left[(t >= 0.0) & (t < 0.6), 1] = 0.04
    left[(t >= 0.6) & (t < 1.2), 1] = -0.04
    plans["offset left"] = left
    faster = np.zeros((h, 2))
    faster[t < 1.0, 0] = 1.0
    plans["speed up 1 m/s"] = faster
    return plans


def main(argv=None) -> int:
    import jax
    import jax.numpy as jnp

    from aidm.agent import hidden as hid
    from aidm.agent import layout as L
    from aidm.agent.driver import model_parts
    from aidm.agent.perception import planning_sds
    from aidm.agent.presets import resolve
    from aidm.agent.preferences import ego_rollout
    from aidm.api import HumanDriver
    from aidm.sim.run import ClosedLoop
    from aidm.world.occluded_crossing import occluded_crossing

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", default="5,15,25,30,35,40")
    ap.add_argument("--variant", default="absent")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    steps = sorted(int(s) for s in args.steps.split(","))

    sc = occluded_crossing(args.variant)
    params = resolve("published", "full", scenario_overrides=sc.driver_overrides)
    from aidm.seeding import run_seed

    loop = ClosedLoop(sc, HumanDriver.from_params(params, seed=run_seed(sc.name, sc.condition, "full", 0), dt=sc.dt))
    loop.reset()
    hd = loop.driver
    dt, h = sc.dt, params.prediction.horizon
    plans = candidates(h, dt)
    names = list(plans)
    pols = jnp.asarray(np.stack([plans[n] for n in names]))
    rows = []
    while loop.k <= steps[-1]:
        k = loop.k
        if k in steps:
            d, st = hd._driver, hd._state
            state = loop.state
            ego5 = state.ego
            others7 = [o for i, o in enumerate(state.all_others) if i != (sc.hidden.index if sc.hidden.index is not None else -1)]
            obs = hd._observation(ego5, list(others7), np.zeros(hd._noise_sd.size))
            hidden = None if sc.hidden.index is None else state.others[sc.hidden.index]
            from aidm.api import VehicleState

            obs_h = d._hidden_observation(obs, hd._hidden_observation(ego5, None if hidden is None else VehicleState.from_array(hidden)))
            key = jax.random.fold_in(hd._key, k)
            k_prep, _ = jax.random.split(key)
            _, ctx, _, _, _ = d._prepare(d.num, st, jnp.asarray(obs), k_prep, None, None, obs_h)
            prag = model_parts(d.params, d.road, d.slot_norms[0], dt).pragmatic(d.num, ctx, pols)
            ego = ego_rollout(d.num, dt, ctx["ego0"], pols)
            hc = ctx["hidden"]
            ep = hid.epistemic(d.hidden, hc["pred"], hc["presence"], hc["z"], planning_sds(d.num)[L.OV], ego)
            prag_sum = np.asarray(prag).sum(axis=1)
            ep = np.asarray(ep) * d.num.planner.epistemic_weight
            row = {"step": k, "t": k * dt, "ego_x": float(ego5[0]), "ego_v": float(ego5[4]),
                   "presence": float(np.mean(np.asarray(hc["presence"]))),
                   "plans": {n: {"epistemic_gain": float(ep[i] - ep[0]), "pragmatic_gain": float(prag_sum[i] - prag_sum[0]),
                                 "epistemic": float(ep[i]), "pragmatic": float(prag_sum[i])} for i, n in enumerate(names)}}
            rows.append(row)
            print(f"t = {row['t']:.1f} s, ego x = {row['ego_x']:.1f} m, v = {row['ego_v']:.2f} m/s, presence share {row['presence']:.2f}")
            for n in names:
                p = row["plans"][n]
                print(f"   {n:16s} epistemic {p['epistemic']:8.2f} (gain {p['epistemic_gain']:+8.2f})   "
                      f"pragmatic {p['pragmatic']:12.1f} (gain {p['pragmatic_gain']:+12.1f}) nats")
        loop.step()
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
