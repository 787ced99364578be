"""What the driver believes and predicts about the adjacent vehicle when its lane change starts
(issue 24, blocked escape): one run, step by step.

    python scripts/blocked_escape_diagnosis.py --speed 20 --gap 1.0 --variant alongside [--seed 0] [--json out.json]

Prints, per step from 1 s before the lane-change start to 2 s after it: the true ego and
adjacent-vehicle (slot 1) positions and speeds, the centre-to-centre dx, the belief's mean of
slot 1 (x, v), and over the step's executed plan (H steps) the share of (step, particle) pairs
in which slot 1's predicted position falls inside the model's collision box (1.15 x the summed
half extents: |dy| <= 1.15 d and |dx| <= 1.15 L, aligned vehicles), the smallest predicted
|dx| over the plan's steps where the planned ego is laterally within 1.15 d of slot 1 (the
only place where the collision and safety terms of slot 1 are non-zero), and the executed
plan's collision-and-safety component. ``seed`` is the repetition number (as the acceptance
script's). The geometry here restates docs/model.md §4 for the diagnosis; the driver's own
numbers are the ``components_executed`` it reports.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--speed", type=float, default=20.0)
    ap.add_argument("--gap", type=float, default=1.0)
    ap.add_argument("--variant", default="alongside")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json")
    args = ap.parse_args()

    from aidm.agent.presets import resolve
    from aidm.agent.preferences import COMPONENTS
    from aidm.api import HumanDriver
    from aidm.scenario_kinds.blocked_escape import LANE_LEAVE_OFFSET
    from aidm.seeding import run_seed
    from aidm.sim.run import ClosedLoop
    from aidm.world.geometry import VEHICLE_LENGTH, VEHICLE_WIDTH
    from aidm.world.scenarios_lib import build

    sc = build("blocked-escape", speed=args.speed, gap=args.gap, variant=args.variant)
    params = resolve("published", "full", scenario_overrides=sc.driver_overrides)
    box = params.preferences.collision_box_factor
    seed = run_seed(sc.name, dict(sc.condition), "full", args.seed)
    loop = ClosedLoop(sc, HumanDriver.from_params(params, seed=seed, dt=sc.dt))
    loop.reset()
    rows = []
    i_cs = COMPONENTS.index("collision_safety")
    while not loop.done:
        st = loop.state
        loop.step()
        info = loop.driver.explain().info
        ego, adj = st.ego, (st.others[1] if len(st.others) > 1 else None)
        row = {"t": round(float(st.t), 3), "ego_x": float(ego[0]), "ego_y": float(ego[1]), "ego_v": float(ego[4]),
               "a": float(loop.trace(particles=False).action[-1, 0]), "replanned": bool(info.replanned),
               "cs_exec": float(info.components_executed[i_cs])}
        if adj is not None:
            pred = info.predicted_xy_all[1]  # (H, N, 2)
            plan = info.planned_ego  # (H, 5)
            dx = pred[..., 0] - plan[:, None, 0]
            dy = pred[..., 1] - plan[:, None, 1]
            inside = (np.abs(dy) <= box * VEHICLE_WIDTH) & (np.abs(dx) <= box * VEHICLE_LENGTH)
            lat_near = np.abs(dy) <= box * VEHICLE_WIDTH
            row.update({"adj_x": float(adj[0]), "adj_v": float(adj[4]), "dx": float(adj[0] - ego[0]),
                        "belief_adj_x": float(info.belief_mean_all[1][5]), "belief_adj_v": float(info.belief_mean_all[1][9]),
                        "plan_in_box_share": float(inside.mean()),
                        "plan_lat_near_steps": int(lat_near.any(axis=1).sum()),
                        "plan_min_abs_dx_lat_near": float(np.abs(dx)[lat_near].min()) if lat_near.any() else None,
                        "plan_end_y": float(plan[-1, 1])})
        rows.append(row)
    tr = loop.trace(particles=False)
    left = np.flatnonzero(tr.ego[:, 1] > LANE_LEAVE_OFFSET)
    k0 = int(left[0]) if left.size else None
    print(f"{sc.name} speed {args.speed} gap {args.gap} seed {args.seed}: lane-change start step {k0}"
          + (f" (t = {tr.t[k0]:.1f} s)" if k0 is not None else ""))
    lo, hi = (max(0, k0 - 5), min(len(rows), k0 + 11)) if k0 is not None else (0, len(rows))
    keys = [k for k in rows[0] if k != "t"]
    print("   t " + " ".join(f"{k[:12]:>12}" for k in keys))
    for r in rows[lo:hi]:
        print(f"{r['t']:4.1f} " + " ".join(f"{r[k]:12.3f}" if isinstance(r[k], float) else f"{r[k]!s:>12}" for k in keys))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"scenario": sc.name, "speed": args.speed, "gap": args.gap, "seed": args.seed,
                       "lane_change_step": k0, "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
