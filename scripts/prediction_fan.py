"""The driver's predicted OV particles at the two published snapshots, beside the deposit's.

    python scripts/prediction_fan.py --seeds 8 [--set prediction.norm_projection=held-steering-angle] [--ablation no-norms]
    python scripts/prediction_fan.py --kinematics

Two snapshots of the paper's Source Data (the predicted particles of Figs. 4b and 5a):
- **Fig 4b**, medium lateral incursion at t = 5.0 s (the OV already deep in the ego lane, so the
  trust cap makes the tournament near-uniform and the fan is the prediction kinematics alone).
  Printed: the OV's predicted x (mean, sd, range), y (sd, range) and the share of particles
  inside the OV's own lane band (|y - 3.65| < 0.965 m) at +1.0, +2.0 s and the last step of the
  horizon, against the deposit's 75 particles.
- **Fig 5a**, intersection RS at 15.5 m/s, t = 3.4 s (the OV past its waiting line, turning):
  how many of the N particles stop or crawl (predicted path over 5.8 s shorter than 10 / 16 m);
  the deposit: "about 8-10 of the 75".

- **Kinematics alone** (``--kinematics``): the OV's control random walk of docs/model.md §3.1 without
  norms, from a straight-driving OV at 17.88 m/s, 20 000 particles in plain NumPy, with the
  steering *rate* walking (the model's reading) and, for comparison, with the
  steering *angle* walking (iid steering-rate noise; no source), at the Fig 4b horizons.

The deposit's figures are one run (case 24 and case 0) of 75 particles; ours are given per
seed so the seed-to-seed spread is visible. Prints markdown; writes nothing.
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import parse_sets

# Deposit, Fig 4b (the Source Data's predicted particles, Exp_1-case=24): +1.0 s, +2.0 s, +5.8 s.
DEPOSIT_4B = {
    "+1.0 s": {"x_mean": 95.61, "x_sd": 0.51, "x_range": (94.15, 96.68), "y_sd": 1.50, "y_range": (-3.74, 2.47)},
    "+2.0 s": {"x_mean": 79.57, "x_sd": 2.83, "x_range": (73.12, 85.55), "y_sd": 7.97, "y_range": (-15.9, 12.5)},
    "+5.8 s": {"x_mean": 60.6, "x_sd": 31.5, "x_range": (-41.7, 107.2), "y_sd": 55.8, "y_range": (-91.7, 102.8)},
}
OWN_LANE_CENTRE, OWN_LANE_HALF = 3.65, 0.965


def _run(name, kwargs, t_snap, overrides, seed, ablation):
    from aidm.agent.presets import resolve
    from aidm.seeding import run_seed
    from aidm.sim import run
    from aidm.world.scenarios_lib import build

    sc = build(name, **kwargs)
    n = int(round(t_snap / sc.dt)) + 1
    sc = sc.model_copy(update={"n_steps": n})
    params = resolve("published", ablation, overrides=overrides, scenario_overrides=sc.driver_overrides)
    # the seed of the same repetition in every sweep and in ``aidm validate`` (aidm.seeding.run_seed)
    tr = run(sc, params, seed=run_seed(sc.name, kwargs, ablation, seed))
    k = int(np.argmin(np.abs(tr.t - t_snap)))
    return tr.predicted_ov_xy[k], tr.other[k, :2], sc.dt  # (H, N, 2), (2,)


def fig4b(seeds, overrides, ablation):
    print("### Fig 4b: medium incursion, t = 5.0 s\n")
    print("| seed | horizon | x mean | x sd | x range | y sd | y range | in own lane |")
    print("|---|---|---|---|---|---|---|---|")
    for s in seeds:
        pred, _, dt = _run("lateral-incursion", {"variant": "medium"}, 5.0, overrides, s, ablation)
        horizon = pred.shape[0]
        for label, h in (("+1.0 s", 4), ("+2.0 s", 9), (f"+{dt * horizon:.1f} s", horizon - 1)):
            x, y = pred[h, :, 0], pred[h, :, 1]
            own = np.mean(np.abs(y - OWN_LANE_CENTRE) < OWN_LANE_HALF)
            print(f"| {s} | {label} | {x.mean():.2f} | {x.std():.2f} | {x.min():.1f} … {x.max():.1f} | {y.std():.2f} | "
                  f"{y.min():.1f} … {y.max():.1f} | {own:.2f} |")
    for label, d in DEPOSIT_4B.items():
        print(f"| deposit | {label} | {d['x_mean']:.2f} | {d['x_sd']:.2f} | {d['x_range'][0]} … {d['x_range'][1]} | "
              f"{d['y_sd']:.2f} | {d['y_range'][0]} … {d['y_range'][1]} | 0.08–0.12 (+1 to +2 s) |")
    print()


def fig5a(seeds, overrides, ablation):
    print("### Fig 5a: intersection RS, 15.5 m/s, t = 3.4 s\n")
    print("| seed | particles | path < 10 m | path < 16 m | median path [m] |")
    print("|---|---|---|---|---|")
    for s in seeds:
        pred, start, _ = _run("intersection", {"variant": "rs", "speed": 15.5}, 3.4, overrides, s, ablation)
        steps = min(29, pred.shape[0])  # 5.8 s, the deposit's plotted look-ahead
        pts = np.concatenate([np.broadcast_to(start, (1,) + pred.shape[1:]), pred[:steps]], axis=0)
        path = np.linalg.norm(np.diff(pts, axis=0), axis=-1).sum(axis=0)  # (N,)
        print(f"| {s} | {path.size} | {np.sum(path < 10)} | {np.sum(path < 16)} | {np.median(path):.1f} |")
    print("| deposit | 75 | about 8–10 stop or crawl within a few metres | | |\n")


def kinematics(n=20_000, v0=17.88, sd_a=0.6, sd_w=0.0915, seed=0):
    """Spread of the OV's random walk alone (no norms), straight start along +x: progress
    (mean, sd) and lateral sd at +1.0, +2.0, +5.8 s. Bicycle as aidm.world.vehicle (L = 4.2 m,
    reference point mid-wheelbase, |delta| <= pi/4, |a| <= 8, no reversing, trapezoid rule)."""
    dt, lr, delta_max, a_max, w_max = 0.2, 2.1, np.pi / 4, 8.0, 1.22
    print("### Kinematics alone (the tournament's random walk, docs/model.md §3.1, no norms; NumPy, 20 000 particles)\n")
    print("| walk | horizon | progress mean | progress sd | y sd |")
    print("|---|---|---|---|---|")
    for walk in ("steering rate (spec)", "steering angle (iid rate)"):
        rng = np.random.default_rng(seed)
        x, y, th, d, a, w = (np.zeros(n) for _ in range(6))
        v = np.full(n, v0)
        for k in range(1, 30):
            a = np.clip(a + rng.normal(0, sd_a, n), -a_max, a_max)
            eps = rng.normal(0, sd_w, n)
            w = np.clip(w + eps if walk.startswith("steering rate") else eps, -w_max, w_max)
            v_new = v + np.maximum(a, -v / dt) * dt
            d_new = np.clip(d + w * dt, -delta_max, delta_max)
            w = (d_new - d) / dt  # the effective rate is what the particle carries
            b0, b1 = np.arctan(0.5 * np.tan(d)), np.arctan(0.5 * np.tan(d_new))
            th_new = th + 0.5 * dt * (v * np.sin(b0) + v_new * np.sin(b1)) / lr
            x += 0.5 * dt * (v * np.cos(th + b0) + v_new * np.cos(th_new + b1))
            y += 0.5 * dt * (v * np.sin(th + b0) + v_new * np.sin(th_new + b1))
            th, v, d = th_new, v_new, d_new
            if k in (5, 10, 29):
                print(f"| {walk} | +{k * dt:.1f} s | {x.mean():.2f} | {x.std():.2f} | {y.std():.2f} |")
    for label, d in DEPOSIT_4B.items():
        print(f"| deposit (113.27 - x) | {label} | {113.27 - d['x_mean']:.2f} | {d['x_sd']:.2f} | {d['y_sd']:.2f} |")
    print()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=4, help="repetitions 0 .. N-1 per snapshot")
    ap.add_argument("--set", action="append", default=[], help="driver parameter override, section.field=value")
    ap.add_argument("--ablation", default="full", help="driver variant (no-norms: the fan without norm conditioning)")
    ap.add_argument("--kinematics", action="store_true", help="only the NumPy random-walk reference (seconds)")
    args = ap.parse_args()
    if args.kinematics:
        kinematics()
        return
    overrides = parse_sets(args.set)
    seeds = range(args.seeds)
    print(f"driver variant: {args.ablation}; overrides: {overrides or 'none'}\n")
    fig4b(seeds, overrides, args.ablation)
    fig5a(seeds, overrides, args.ablation)


if __name__ == "__main__":
    main()
