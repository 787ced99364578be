"""The two worked examples of docs/driver_api.md, and their figures.

1. highway-env: a ``highway-v0`` episode (15 Hz simulation, 5 Hz policy) with one
   ``AIDMVehicle`` 1.5 s behind a car that brakes at -6 m/s^2 (``BrakingVehicle``), beside
   ``aidm simulate front-to-rear`` at the same speed and gap -> ``highway_env_braking.png``.
2. Gymnasium: ``aidm/Scenario-v0`` with the shipped ``cut_in`` start, and a simple policy as
   the agent: a lateral controller that takes the other vehicle into the driver's lane from
   t = 1 s, then brakes at -4 m/s^2 for 2 s -> ``gym_cut_in.png`` (``aidm.viz.plot_run``).

    python examples/integration_figures.py [--out results/integration_figures] [--quick]

The figures go to ``results/integration_figures/`` (ignored by git) by default, so running the
example changes nothing tracked; the maintainers regenerate the figures the docs show with
``--out docs/figures``. ``--quick`` uses a tiny driver (a check that the script runs; the figures are not the
model's). Needs ``pip install -e '.[integrations]'``.
"""

from __future__ import annotations

import argparse
import os
import warnings
from pathlib import Path

import numpy as np

os.environ.setdefault("OFFSCREEN_RENDERING", "1")  # highway-env draws without a window

TINY = {
    "belief": {"n_particles": 8},
    "planner": {"n_policies": 10, "iterations_extend": 2, "iterations_replan": 3},
    "prediction": {"horizon": 8, "n_norm": 4, "norm_horizon": 4},
}


def highway_braking(out: Path, overrides: dict | None, speed: float = 20.0, gap: float = 1.5, seconds: float = 12.0) -> dict:
    """One AIDMVehicle behind a braking car in highway-v0; figure with the aidm simulate run."""
    import gymnasium
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aidm.agent.presets import resolve
    from aidm.analysis.front_to_rear import brake_onset
    from aidm.integrations.highway_env import AIDMVehicle, BrakingVehicle
    from aidm.seeding import run_seed
    from aidm.sim import run
    from aidm.world.scenarios_lib import front_to_rear

    # one perceived vehicle (the leader): the one-vehicle driver that aidm simulate front-to-rear runs
    cls = AIDMVehicle.configure("ExampleAIDM", n_perceived=1, **({"overrides": overrides} if overrides else {}))
    sc = front_to_rear(speed, gap)
    seed = run_seed(sc.name, sc.condition, "full", 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gymnasium.make("highway-v0", render_mode="rgb_array",
                             config={"vehicles_count": 0, "policy_frequency": 5, "duration": seconds, "lanes_count": 3, "initial_lane_id": 0,
                                     "screen_width": 900, "screen_height": 120, "scaling": 6.0, "offscreen_rendering": True})
        env.reset(seed=0)
    base = env.unwrapped
    road, me = base.road, base.vehicle
    lane = road.network.get_lane(("0", "1", 2))  # the rightmost lane (the controlled vehicle drives in the leftmost)
    x0 = me.position[0] + 150.0  # well ahead of the controlled vehicle (the driver does not perceive it: one vehicle)
    driver = cls(road, lane.position(x0, 0.0), 0.0, speed, seed=seed)
    lead = BrakingVehicle(road, lane.position(x0 + speed * gap + BrakingVehicle.LENGTH, 0.0), 0.0, speed)
    driver.color, lead.color = (40, 110, 220), (120, 120, 120)  # highway-env draws vehicle.color
    road.vehicles += [driver, lead]
    frames, t, speeds = [], [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env.render()
        base.viewer.observer_vehicle = driver  # follow the aidm driver
        for k in range(int(round(seconds * 5))):
            t.append(k * 0.2)
            speeds.append((driver.speed, lead.speed))
            if k in (10, 20):
                frames.append((k * 0.2, env.render()))
            env.step(1)  # the controlled vehicle: IDLE
    t, speeds = np.array(t), np.array(speeds)
    acc_d = np.array([e["accel"] for e in driver.aidm_log])[: len(t)]
    t_d = np.array([e["t"] for e in driver.aidm_log])[: len(t)]
    acc_l = np.array([a for _, a in lead.accel_log])[: len(t)]
    t_l = np.array([tt for tt, _ in lead.accel_log])[: len(t)]
    onset = float(t_l[np.flatnonzero(acc_l < -0.1)[0]] + 0.2)
    hits = np.flatnonzero((t_d >= onset - 1e-9) & (acc_d <= -1.0))
    hw_onset = float(t_d[hits[0]] - onset) if hits.size else None

    params = resolve("published", "full", overrides, sc.driver_overrides)
    ref = run(sc, params, seed)
    ref_onset = brake_onset(ref)

    fig = plt.figure(figsize=(9, 6.4))
    gs = fig.add_gridspec(4, 1, height_ratios=[0.55, 0.55, 1, 1], hspace=0.5)
    for i, (tf, img) in enumerate(frames):
        ax = fig.add_subplot(gs[i])
        ax.imshow(img)
        ax.set_axis_off()
        ax.set_title(f"highway-v0 at t = {tf:.1f} s (blue: AIDMVehicle, grey: braking lead)", fontsize=8)
    ax = fig.add_subplot(gs[2])
    ax.plot(t, speeds[:, 1], color="0.4", label="lead (highway-env)")
    ax.plot(t, speeds[:, 0], color="C0", label="AIDMVehicle (highway-env, 15 Hz)")
    ax.plot(ref.t, ref.ego[:, 4], "--", color="C1", label="aidm simulate front-to-rear")
    ax.set_ylabel("speed [m/s]")
    ax.legend(fontsize=7, loc="lower left")
    ax = fig.add_subplot(gs[3], sharex=ax)
    ax.step(t_l, acc_l, where="post", color="0.4", label="lead")
    ax.step(t_d, acc_d, where="post", color="C0", label="AIDMVehicle")
    ax.step(ref.t, ref.action[:, 0], "--", where="post", color="C1", label="aidm simulate")
    ax.axvline(onset, color="0.6", lw=0.8, ls=":")
    ax.set_ylabel("acceleration [m/s²]")
    ax.set_xlabel("t [s]")
    fmt = lambda v: "—" if v is None else f"{v:.1f} s"  # noqa: E731
    ax.set_title(f"brake onset after the lead's onset: highway-env {fmt(hw_onset)}, aidm simulate {fmt(ref_onset)} "
                 f"(v0 {speed:g} m/s, gap {gap:g} s, seed {seed % 1000})", fontsize=8)
    ax.legend(fontsize=7, loc="lower left")
    path = out / "highway_env_braking.png"
    fig.savefig(path, dpi=80, bbox_inches="tight")
    plt.close(fig)
    return {"figure": str(path), "brake_onset_highway_env": hw_onset, "brake_onset_simulate": ref_onset}


def cut_in_policy(obs: np.ndarray, t: float) -> np.ndarray:
    """The agent: keep the left lane until t = 1 s, then steer into the driver's lane (y = 0)
    with a lateral-position / heading controller, and brake at -4 m/s^2 from 3 s to 5 s."""
    y, heading, delta = obs[6], obs[7], obs[8]
    target_y = 3.65 if t < 1.0 else 0.0
    heading_ref = np.clip(0.06 * (target_y - y), -0.1, 0.1)
    delta_ref = np.clip(0.5 * (heading_ref - heading), -0.08, 0.08)
    omega = np.clip((delta_ref - delta) / 0.2, -0.5, 0.5)
    accel = -4.0 if 3.0 <= t < 5.0 else 0.0
    return np.array([accel, omega])


def gym_cut_in(out: Path, overrides: dict | None) -> dict:
    """A Gymnasium loop in which cut_in_policy drives the other vehicle; plot_run figure."""
    import gymnasium

    import aidm.gym  # noqa: F401  (registers the ids; import aidm does too)
    from aidm.viz import plot_run

    env = gymnasium.make("aidm/Scenario-v0", scenario_path="cut_in", overrides=overrides)
    obs, info = env.reset(options={"repetition": 0})
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(cut_in_policy(obs, info["t"]))
        done = terminated or truncated
    trace = env.unwrapped.trace()
    p = env.unwrapped.driver.params
    path = out / "gym_cut_in.png"
    title = (f"aidm/Scenario-v0 (cut_in start): a policy cuts in and brakes · outcome {info['outcome']}, "
             f"brake RT {info['brake_rt'] if info['brake_rt'] is None else round(info['brake_rt'], 2)} s, "
             f"min distance {info['min_distance']:.1f} m")
    plot_run(trace, path, road=env.unwrapped.scenario.road, log10_rate=p.accumulator.log10_rate,
             evidence_threshold=p.accumulator.threshold, title=title, dpi=70)
    return {"figure": str(path), "outcome": info["outcome"], "brake_rt": info["brake_rt"], "steer_rt": info["steer_rt"],
            "min_distance": info["min_distance"], "collided": info["collided"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/integration_figures"),
                    help="folder of the figures (docs/figures: the ones the docs show)")
    ap.add_argument("--quick", action="store_true", help="tiny driver: check that the script runs")
    ap.add_argument("--only", choices=("highway", "gym"), default=None)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    overrides = TINY if args.quick else None
    if args.only in (None, "gym"):
        print("gym cut-in:", gym_cut_in(args.out, overrides), flush=True)
    if args.only in (None, "highway"):
        print("highway-env braking:", highway_braking(args.out, overrides), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
