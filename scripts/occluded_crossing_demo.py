"""The occluded-crossing demonstration (issue 25; docs/scenarios.md, "Occluded crossing").

The full model against ``no-epistemic``, ``--seeds`` repetitions (default 32) in each variant
(``present``, ``absent``): 4 x 32 = 128 runs of ``aidm.sim.run`` (repetition r of variant v is
the run ``aidm simulate occluded-crossing-<scenario variant> --variant v --seed r`` makes).

    python scripts/occluded_crossing_demo.py run [--seeds 32] [--out results/occluded_crossing]
    python scripts/occluded_crossing_demo.py report [--out ...] [--figure docs/figures/occluded_crossing.png]
        [--table docs/validation/occluded_crossing.json]

``run`` writes one JSON per run (the kind's ``details`` plus the ego's t, x, y, v) and skips runs
already written (resumable). ``report`` prints and writes the statistics (``speed_after_sight`` recomputed from the stored
speeds at the kind's ``RECOVERY_DELAY``; ``never_saw``: runs in which the hidden region never
came into sight, the ego having stopped short of it): per variant and model
the mean +- SD of every measurement, the two-sample tests (Welch's t and Mann-Whitney U, two
sided) of the full model against no-epistemic on the minimum speed before the occluder and on
the lateral offsets, the collision shares in ``present``, and the figure: speed and lateral
offset against the distance to the occluder's rear end, mean +- SD over the seeds, both models.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

MODELS = ("full", "no-epistemic")
VARIANTS = ("absent", "present")
GRID = np.arange(-75.0, 25.01, 1.0)
"""m: distances of the ego centre past the occluder's rear end at which the figure's means are taken."""


def _run_one(variant: str, model: str, rep: int, out: Path) -> None:
    from aidm.agent.presets import resolve
    from aidm.scenario_kinds.occluded_crossing import details
    from aidm.sim.run import run
    from aidm.world.occluded_crossing import occluded_crossing

    path = out / f"{variant}-{model}-{rep:03d}.json"
    if path.exists():
        return
    sc = occluded_crossing(variant)
    params = resolve("published", model, scenario_overrides=sc.driver_overrides)
    t0 = time.perf_counter()
    tr = run(sc, params, repetition=rep, variant=model)
    rec = {"variant": variant, "model": model, "repetition": rep, "seed": tr.meta["seed"], "wall_s": time.perf_counter() - t0,
           **details(tr, sc), "t": tr.t.tolist(), "x": tr.ego[:, 0].tolist(), "y": tr.ego[:, 1].tolist(),
           "v": tr.ego[:, 4].tolist(), "a": tr.action[:, 0].tolist(), "replanned": np.asarray(tr.replanned).tolist(),
           "epistemic": tr.components_executed[:, 7].tolist(), "pragmatic": tr.components_executed[:, :7].sum(axis=1).tolist()}
    path.write_text(json.dumps(rec))
    print(f"{path.name}: {rec['wall_s']:.1f} s, min speed {rec['min_speed_before']:.2f} m/s, "
          f"pedestrian {rec['pedestrian_outcome']}, {rec['n_replans']} re-plans", flush=True)


def run_all(seeds: int, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for rep in range(seeds):
        for variant in VARIANTS:
            for model in MODELS:
                _run_one(variant, model, rep, out)


def _load(out: Path) -> list[dict]:
    """The run records, with ``speed_after_sight`` recomputed from the stored speeds at the
    kind's current ``RECOVERY_DELAY`` and ``final_speed`` / ``never_saw`` added."""
    from aidm.scenario_kinds.occluded_crossing import RECOVERY_DELAY

    recs = [json.loads(p.read_text()) for p in sorted(out.glob("*.json"))]
    for r in recs:
        t, v = np.asarray(r["t"]), np.asarray(r["v"])
        tv = r["first_visible_time"]
        later = np.flatnonzero(t >= tv + RECOVERY_DELAY - 1e-9) if tv is not None else np.array([], int)
        r["speed_after_sight"] = float(v[later[0]]) if later.size else None
        r["final_speed"] = float(v[-1])
        r["never_saw"] = tv is None
    return recs


def _mean_sd(values) -> dict:
    vals = np.array([v for v in values if v is not None], dtype=float)
    return {"n": int(vals.size), "mean": float(vals.mean()) if vals.size else None,
            "sd": float(vals.std(ddof=1)) if vals.size > 1 else None}


def _tests(a, b) -> dict:
    from scipy import stats

    a = np.array([v for v in a if v is not None], dtype=float)
    b = np.array([v for v in b if v is not None], dtype=float)
    if a.size < 2 or b.size < 2:
        return {"welch_p": None, "mannwhitney_p": None}
    if np.allclose(a, a[0]) and np.allclose(b, b[0]) and np.isclose(a[0], b[0]):
        return {"welch_t": 0.0, "welch_p": 1.0, "mannwhitney_p": 1.0, "difference": 0.0}
    t = stats.ttest_ind(a, b, equal_var=False)
    u = stats.mannwhitneyu(a, b, alternative="two-sided")
    return {"welch_t": float(t.statistic), "welch_p": float(t.pvalue), "mannwhitney_p": float(u.pvalue),
            "difference": float(a.mean() - b.mean())}


def _fisher(a, b) -> float | None:
    """Two-sided Fisher exact test of two lists of flags."""
    from scipy import stats

    if not a or not b:
        return None
    table = [[sum(a), len(a) - sum(a)], [sum(b), len(b) - sum(b)]]
    return float(stats.fisher_exact(table).pvalue)


MEASURES = ("final_speed", "min_speed_before", "lateral_offset_at_occluder", "max_lateral_offset_before", "first_visible_time", "speed_at_sight",
            "speed_after_sight", "min_pedestrian_distance", "epistemic_share", "epistemic_gain", "pragmatic_gain", "n_replans")


def summarise(recs: list[dict]) -> dict:
    out: dict = {}
    for variant in VARIANTS:
        by = {m: [r for r in recs if r["variant"] == variant and r["model"] == m] for m in MODELS}
        block: dict = {"n_runs": {m: len(by[m]) for m in MODELS}, "measures": {}, "tests": {}}
        for key in MEASURES:
            block["measures"][key] = {m: _mean_sd(r[key] for r in by[m]) for m in MODELS}
        for key in ("min_speed_before", "lateral_offset_at_occluder", "max_lateral_offset_before", "speed_after_sight"):
            block["tests"][key] = _tests([r[key] for r in by["full"]], [r[key] for r in by["no-epistemic"]])
        outcomes = {m: {o: sum(r["pedestrian_outcome"] == o for r in by[m]) for o in ("collision", "stopped", "passed")} for m in MODELS}
        if variant == "present":
            block["pedestrian_outcomes"] = outcomes
            block["collision_fisher_p"] = _fisher([r["pedestrian_outcome"] == "collision" for r in by["full"]],
                                                  [r["pedestrian_outcome"] == "collision" for r in by["no-epistemic"]])
            block["collision_share"] = {m: (outcomes[m]["collision"] / len(by[m]) if by[m] else None) for m in MODELS}
        block["never_saw"] = {m: sum(r["never_saw"] for r in by[m]) for m in MODELS}
        block["never_saw_fisher_p"] = _fisher([r["never_saw"] for r in by["full"]], [r["never_saw"] for r in by["no-epistemic"]])
        block["identical_runs"] = sum(
            1 for a in by["full"] for b in by["no-epistemic"]
            if a["repetition"] == b["repetition"] and a["x"] == b["x"] and a["y"] == b["y"])
        out[variant] = block
    return out


def figure(recs: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from aidm.world.occluded_crossing import bus

    occ = bus()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    colours = {"full": "C0", "no-epistemic": "C3"}
    for j, variant in enumerate(VARIANTS):
        for m in MODELS:
            runs = [r for r in recs if r["variant"] == variant and r["model"] == m]
            if not runs:
                continue
            for i, key in enumerate(("v", "y")):
                curves = np.array([np.interp(GRID, np.asarray(r["x"]) - occ.x_min, r[key], left=np.nan, right=np.nan) for r in runs])
                mean, sd = np.nanmean(curves, axis=0), np.nanstd(curves, axis=0)
                ax = axes[i, j]
                ax.plot(GRID, mean, color=colours[m], label=f"{m} (n = {len(runs)})")
                ax.fill_between(GRID, mean - sd, mean + sd, color=colours[m], alpha=0.25)
        for i in range(2):
            axes[i, j].axvspan(0, occ.x_max - occ.x_min, color="0.85", zorder=0)
        axes[0, j].set_title(f"{variant}: pedestrian {'steps out' if variant == 'present' else 'not there'}")
        axes[1, j].set_xlabel("ego centre past the bus's rear end [m] (grey: alongside the bus)")
    axes[0, 0].set_ylabel("speed [m/s]")
    axes[1, 0].set_ylabel("lateral offset y [m] (left +)")
    axes[0, 0].legend(loc="lower left")
    fig.suptitle("Occluded crossing: full model vs no-epistemic, mean ± SD over seeds")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--seeds", type=int, default=32)
    r.add_argument("--out", type=Path, default=Path("results/occluded_crossing"))
    p = sub.add_parser("report")
    p.add_argument("--out", type=Path, default=Path("results/occluded_crossing"))
    p.add_argument("--figure", type=Path, default=None)
    p.add_argument("--table", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.cmd == "run":
        run_all(args.seeds, args.out)
        return 0
    recs = _load(args.out)
    summary = summarise(recs)
    text = json.dumps(summary, indent=1)
    print(text)
    if args.table:
        args.table.parent.mkdir(parents=True, exist_ok=True)
        args.table.write_text(text + "\n")
    if args.figure:
        figure(recs, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
