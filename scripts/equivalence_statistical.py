"""Issue 5 equivalence, statistical form: optimised hot path against a baseline.

The baseline is ``AIDM_REFERENCE_PATHS=1`` (the plain formulas, ~20x slower: about 3.5 h for
the whole comparison on 2 cores) or, with ``--baseline-tree PATH``, the code of another source
tree (a ``git worktree`` of the commit before the optimisations), whose own scripts are run
with ``PYTHONPATH=PATH/src``. Baseline tables already in <out>/reference/ are reused (the grid
is resumable), so a baseline run kept from earlier can be copied there.

The strict check (``scripts/equivalence.py``: one seed per case, every true state within 1e-9)
fails wherever a late near-tie of the CEM argmin flips on a rounding-level difference. The
issue's fallback compares the distributions instead: the front-to-rear grid with 8 seeds per
condition and the three lateral-incursion variants with 16 seeds, run both ways with the same
seeds, then

- outcome shares: for every outcome class, an exact McNemar test (two-sided binomial test on
  the discordant pairs) over all paired runs of the scenario;
- response times (front-to-rear brake onset; lateral-incursion brake and steer RT): a Wilcoxon
  signed-rank test on the paired differences (runs where both have a value), and per condition
  the difference of the medians.

    python scripts/equivalence_statistical.py --workers 2 --out results/equivalence_stat
    python scripts/equivalence_statistical.py --out results/equivalence_stat --compare-only

Runs ``front_to_rear_grid.py`` and ``scenario_acceptance.py`` (optimised first, then reference)
into <out>/{optimised,reference}/ (the grid is resumable), then writes
<out>/equivalence_statistical.md and exits 1 when any test rejects at --alpha (0.05).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _run(mode: str, out: Path, workers: int, f2r_seeds: int, lateral_seeds: int, baseline_tree: Path | None = None) -> None:
    env = dict(os.environ)
    env.pop("AIDM_REFERENCE_PATHS", None)
    scripts = HERE
    if mode == "reference" and baseline_tree is None:
        env["AIDM_REFERENCE_PATHS"] = "1"
    elif mode == "reference":
        scripts = baseline_tree / "scripts"
        env["PYTHONPATH"] = os.pathsep.join([str(baseline_tree / "src")] + [x for x in [env.get("PYTHONPATH")] if x])
    target = out / mode
    grid = [sys.executable, str(scripts / "front_to_rear_grid.py"), "--seeds", str(f2r_seeds), "--workers", str(workers),
            "--out", str(target)]
    subprocess.run(grid, check=True, env=env)
    if not (target / "lateral.csv").exists():
        lateral = [sys.executable, str(scripts / "scenario_acceptance.py"), "--block", "lateral", "--seeds", str(lateral_seeds),
                   "--workers", str(workers), "--out", str(target)]
        subprocess.run(lateral, check=True, env=env)


def _num(x):
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(v) else v


def _paired(rows_a, rows_b, key):
    a = {key(r): r for r in rows_a}
    b = {key(r): r for r in rows_b}
    common = sorted(set(a) & set(b))
    return [(a[k], b[k]) for k in common]


def mcnemar_by_class(pairs, field):
    """{class: (n optimised, n reference, discordant a-only, b-only, exact McNemar p)}."""
    from scipy.stats import binomtest

    classes = sorted({p[0][field] for p in pairs} | {p[1][field] for p in pairs})
    out = {}
    for c in classes:
        only_a = sum(1 for a, b in pairs if a[field] == c and b[field] != c)
        only_b = sum(1 for a, b in pairs if a[field] != c and b[field] == c)
        n_a = sum(1 for a, _ in pairs if a[field] == c)
        n_b = sum(1 for _, b in pairs if b[field] == c)
        p = 1.0 if only_a + only_b == 0 else binomtest(only_a, only_a + only_b, 0.5).pvalue
        out[c] = (n_a, n_b, only_a, only_b, p)
    return out


def wilcoxon_paired(pairs, field):
    """(n pairs with both values, n non-zero differences, max |difference|, p) for ``field``."""
    from scipy.stats import wilcoxon

    d = [(_num(a[field]), _num(b[field])) for a, b in pairs]
    both = [(x, y) for x, y in d if x is not None and y is not None]
    diffs = [x - y for x, y in both]
    nonzero = [x for x in diffs if abs(x) > 1e-12]
    p = 1.0 if not nonzero else float(wilcoxon(diffs, zero_method="zsplit").pvalue)
    return len(both), len(nonzero), max((abs(x) for x in diffs), default=0.0), p


def median_differences(pairs, cond, field):
    """Per condition: (condition, median optimised, median reference)."""
    import statistics

    groups: dict = {}
    for a, b in pairs:
        groups.setdefault(cond(a), ([], []))
        for side, r in ((0, a), (1, b)):
            v = _num(r[field])
            if v is not None:
                groups[cond(a)][side].append(v)
    return [(c, statistics.median(x) if x else None, statistics.median(y) if y else None) for c, (x, y) in sorted(groups.items())]


def compare(out: Path, alpha: float, baseline: str = "AIDM_REFERENCE_PATHS=1") -> int:
    read = lambda p: list(csv.DictReader(open(p)))  # noqa: E731
    lines = [f"# Statistical equivalence: optimised vs {baseline}", "",
             "Columns headed 'reference' are the baseline.", ""]
    rejected = []
    blocks = [
        ("front-to-rear", "front_to_rear_runs_full.csv", lambda r: (float(r["speed"]), float(r["gap"]), int(r["seed"])),
         lambda r: f"{float(r['speed']):g} m/s {float(r['gap']):g} s", ["brake_onset", "perception_delay", "first_replan_after_onset"]),
        ("lateral incursion", "lateral.csv", lambda r: (r["kw_variant"], int(r["repetition"])), lambda r: r["kw_variant"],
         ["brake_rt", "steer_rt"]),
    ]
    for title, name, key, cond, fields in blocks:
        pairs = _paired(read(out / "optimised" / name), read(out / "reference" / name), key)
        identical = sum(1 for a, b in pairs if a["outcome"] == b["outcome"] and all(a[f] == b[f] for f in fields))
        lines += [f"## {title}: {len(pairs)} paired runs (same seeds); {identical} identical in outcome and every "
                  f"response time", "", "| outcome | optimised | reference | only optimised | only reference | exact McNemar p |",
                  "|---|---|---|---|---|---|"]
        for c, (na, nb, oa, ob, p) in mcnemar_by_class(pairs, "outcome").items():
            lines.append(f"| {c} | {na} | {nb} | {oa} | {ob} | {p:.3g} |")
            if p < alpha:
                rejected.append(f"{title} outcome {c}")
        lines += ["", "| response | pairs with both | non-zero differences | max abs difference [s] | Wilcoxon signed-rank p |",
                  "|---|---|---|---|---|"]
        for f in fields:
            n, nz, mx, p = wilcoxon_paired(pairs, f)
            lines.append(f"| {f} | {n} | {nz} | {mx:.3g} | {p:.3g} |")
            if p < alpha:
                rejected.append(f"{title} {f}")
        med = median_differences(pairs, cond, fields[0])
        worst = max((abs(x - y) for _, x, y in med if x is not None and y is not None), default=0.0)
        same = sum(1 for _, x, y in med if x == y)
        lines += ["", f"Median {fields[0]} per condition: equal in {same} of {len(med)} conditions; largest difference "
                  f"{worst:.3g} s.", ""]
    lines.append(f"**{'No test rejects' if not rejected else 'Rejected: ' + ', '.join(rejected)}** at alpha = {alpha}.")
    text = "\n".join(lines) + "\n"
    (out / "equivalence_statistical.md").write_text(text)
    print(text)
    return 1 if rejected else 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--f2r-seeds", type=int, default=8)
    ap.add_argument("--lateral-seeds", type=int, default=16)
    ap.add_argument("--out", default="results/equivalence_stat")
    ap.add_argument("--alpha", type=float, default=0.05)
    ap.add_argument("--baseline-tree", type=Path, default=None,
                    help="source tree (git worktree) whose code is the baseline, instead of AIDM_REFERENCE_PATHS=1")
    ap.add_argument("--baseline-label", default=None, help="how the report names the baseline")
    ap.add_argument("--compare-only", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    tree = args.baseline_tree.resolve() if args.baseline_tree else None
    if not args.compare_only:
        for mode in ("optimised", "reference"):
            _run(mode, out, args.workers, args.f2r_seeds, args.lateral_seeds, tree)
    label = args.baseline_label or (f"the code of {tree}" if tree else "AIDM_REFERENCE_PATHS=1")
    sys.exit(compare(out, args.alpha, label))


if __name__ == "__main__":
    main()
