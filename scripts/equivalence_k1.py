"""Issue 24 equivalence check: the K-slot driver with one other vehicle against the one-vehicle
driver it replaced, bit for bit.

Runs the 28 front-to-rear conditions, the three lateral-incursion variants and the two
intersection variants at one seed, records every array of the trace (true states, actions,
surprise, evidence, re-plan flags, both component sets, belief mean/sd, collision/departure
flags, predicted particles, planned ego, belief particles) and compares two recordings for
exact equality (``numpy.array_equal``: not a tolerance). Equal traces give equal summaries, since
every summary field is computed from the trace.

    # record the baseline from a tree (e.g. the untouched main) and the candidate from this one
    PYTHONPATH=/work/main/src python scripts/equivalence_k1.py record --out results/k1/reference
    PYTHONPATH=src python scripts/equivalence_k1.py record --out results/k1/candidate
    python scripts/equivalence_k1.py compare results/k1/reference results/k1/candidate

``--only NAME,...`` restricts the cases (names as printed, e.g. ``front-to-rear_speed15.0_gap1.5``);
``--priority`` runs the four quick-check cases first (front-to-rear 15 m/s 1.5 s and 25 m/s 1.0 s,
lateral incursion medium, intersection rns). ``compare`` exits 1 when any case present in both
recordings differs, and reports how many cases it compared.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

SPEEDS = (10.0, 15.0, 20.0, 25.0)
GAPS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
LATERAL = ("steep", "medium", "shallow")
INTERSECTION = ("rs", "rns")
PRIORITY = ("front-to-rear_speed15.0_gap1.5", "front-to-rear_speed25.0_gap1.0", "lateral-incursion_variantmedium",
            "intersection_variantrns")
FIELDS = ("t", "ego", "other", "action", "surprise", "evidence", "replanned", "components_reference",
          "components_executed", "belief_mean", "belief_sd", "collided", "departed", "predicted_ov_xy", "planned_ego",
          "belief_particles")


def cases():
    return ([("front-to-rear", {"speed": s, "gap": g}) for s in SPEEDS for g in GAPS]
            + [("lateral-incursion", {"variant": v}) for v in LATERAL]
            + [("intersection", {"variant": v}) for v in INTERSECTION])


def case_name(name, kw):
    return name + "_" + "_".join(f"{k}{v}" for k, v in kw.items())


def record(out: Path, seed: int, only: set[str] | None, priority: bool) -> None:
    import aidm
    from aidm.agent.presets import resolve
    from aidm.seeding import run_seed
    from aidm.sim import run
    from aidm.world.scenarios_lib import front_to_rear
    from aidm.world.scenarios_lib import build

    print(f"aidm from {aidm.__file__}", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    todo = [(n, kw) for n, kw in cases() if only is None or case_name(n, kw) in only]
    if priority:
        todo.sort(key=lambda c: case_name(*c) not in PRIORITY)
    for name, kw in todo:
        c = case_name(name, kw)
        path = out / f"{c}.npz"
        if path.exists():
            continue
        sc = front_to_rear(kw["speed"], kw["gap"]) if name == "front-to-rear" else build(name, **kw)
        params = resolve("published", "full", scenario_overrides=sc.driver_overrides)
        t0 = time.perf_counter()
        tr = run(sc, params, seed=run_seed(sc.name, dict(kw), "full", seed))
        arrays = {f: np.asarray(getattr(tr, f)) for f in FIELDS if getattr(tr, f) is not None}
        tmp = out / f".{c}.tmp.npz"
        np.savez(tmp, **arrays)
        tmp.replace(path)  # atomic: an interrupted recording never leaves half a file
        print(f"{c}: {time.perf_counter() - t0:.1f} s", flush=True)


def compare(a_dir: Path, b_dir: Path) -> int:
    n, bad = 0, []
    for name, kw in cases():
        c = case_name(name, kw)
        pa, pb = a_dir / f"{c}.npz", b_dir / f"{c}.npz"
        if not (pa.exists() and pb.exists()):
            continue
        n += 1
        a, b = np.load(pa), np.load(pb)
        diff = [f for f in FIELDS if (f in a) != (f in b) or (f in a and not np.array_equal(a[f], b[f], equal_nan=True))]
        if diff:
            bad.append(c)
        print(f"{c:40s} {'identical' if not diff else 'DIFFERS in ' + ', '.join(diff)}")
    print(f"{n - len(bad)}/{n} cases bit-identical (every trace array)")
    return 1 if bad or n == 0 else 0


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--only", default=None)
    r.add_argument("--priority", action="store_true")
    c = sub.add_parser("compare")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    args = ap.parse_args()
    if args.cmd == "record":
        record(args.out, args.seed, set(args.only.split(",")) if args.only else None, args.priority)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
