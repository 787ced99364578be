"""Issue 3 acceptance checks from the CSVs that ``scenario_acceptance.py`` writes.

    python scripts/acceptance_report.py results/accept_0f31 [more result folders ...]

Reads ``lateral.csv``, ``lateral-x10.csv``, ``intersection.csv`` and ``benign.csv`` from each
folder (whichever exist) and prints, per folder, every acceptance item of issue 3 with the
measured value, the criterion and a verdict (markdown). Nothing is computed that the CSVs do not
hold; an item whose runs are missing says so.

Criteria (issue 3; the choices where the issue is not numeric are ours and printed with them):
- lateral incursion, full model: steep passed-left share >= 0.9 and no collision; shallow
  passed-right share >= 0.8 and collision share <= 0.15; medium collision share in [0.6, 0.95];
  median brake and steer RT inside the human [p0, p100] range of
  ``data/human/odli_human_rt_percentiles.csv``;
- policies-x10: the medium collision share over the repetitions present in both files falls by
  at least a quarter relative to the full model;
- intersection: RS collision share <= 0.15; RNS collision share "clearly higher", read as at
  least 0.25 above RS (ours); the RNS median brake and steer RTs below the RS ones;
- benign: every full-model run keeps |v - v0| <= 1 m/s and |y - y_lane| <= (w - d)/2, the
  lateral norm's normal band of the ego lane (w the shipped benign road's lane width, d the
  car width: 0.965 m); the no-norms runs are described (how far they deviate), not judged.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from aidm.analysis.human import rt_percentiles
from aidm.world.scenarios_lib import build
from aidm.world.vehicle import VehicleParams


def _benign_lane_band() -> float:
    """Half-width (w - d) / 2 of the normal band of the shipped benign road's ego lane [m].
    The CSV's ``max_abs_y`` is measured from y = 0, so the ego lane must be centred there."""
    sc = build("benign")
    if sc.ego.y != 0.0:
        raise SystemExit(f"error: the benign ego lane is at y = {sc.ego.y} m, but max_abs_y is measured from y = 0")
    return (sc.road.lane_width - VehicleParams().width) / 2


def _rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _f(x: str) -> float | None:
    return float(x) if x not in ("", "None", "nan") else None


def _share(rows, outcome) -> float:
    return sum(r["outcome"] == outcome for r in rows) / len(rows) if rows else float("nan")


def _median(rows, col) -> float | None:
    vals = [v for v in (_f(r.get(col, "")) for r in rows) if v is not None]
    return float(np.median(vals)) if vals else None


def _ok(flag: bool) -> str:
    return "met" if flag else "**not met**"


def lateral(rows: list[dict], x10: list[dict]) -> list[str]:
    out = []
    human = rt_percentiles("lateral-incursion")
    by = {v: [r for r in rows if r["kw_variant"] == v] for v in ("steep", "medium", "shallow")}
    if not rows:
        return ["- lateral incursion: no runs"]
    s = by["steep"]
    left, coll = _share(s, "passed_left"), _share(s, "collision")
    out.append(f"- steep (n={len(s)}): passed left {left:.2f}, collisions {coll:.2f} "
               f"(>= 0.90, 0): {_ok(left >= 0.9 and coll == 0)}")
    m = by["medium"]
    coll_m = _share(m, "collision")
    out.append(f"- medium (n={len(m)}): collisions {coll_m:.2f} (0.60-0.95): {_ok(0.6 <= coll_m <= 0.95)}")
    sh = by["shallow"]
    right, coll = _share(sh, "passed_right"), _share(sh, "collision")
    out.append(f"- shallow (n={len(sh)}): passed right {right:.2f}, collisions {coll:.2f} "
               f"(>= 0.80, <= 0.15): {_ok(right >= 0.8 and coll <= 0.15)}")
    for v, rs in by.items():
        for resp in ("brake", "steer"):
            med, h = _median(rs, f"{resp}_rt"), human[(v, resp)]
            inside = med is not None and h.values[0] <= med <= h.values[-1]
            shown = "none" if med is None else f"{med:.2f}"
            out.append(f"- {v} median {resp} RT {shown} s (human {h.values[0]:.2f}-{h.values[-1]:.2f}, "
                       f"median {h.median:.2f}): {_ok(inside)}")
    if x10:
        reps = {r["repetition"] for r in x10} & {r["repetition"] for r in m}
        full = [r for r in m if r["repetition"] in reps]
        ten = [r for r in x10 if r["repetition"] in reps]
        cf, ct = _share(full, "collision"), _share(ten, "collision")
        fall = (cf - ct) / cf if cf > 0 else float("nan")
        out.append(f"- policies-x10, medium, {len(reps)} shared repetitions: collisions {cf:.2f} -> {ct:.2f} "
                   f"(fall {fall:.0%}, >= 25 %): {_ok(fall >= 0.25)}")
    else:
        out.append("- policies-x10: no runs")
    return out


def intersection(rows: list[dict]) -> list[str]:
    if not rows:
        return ["- intersection: no runs"]
    human = rt_percentiles("intersection")
    by = {v: [r for r in rows if r["kw_variant"] == v] for v in ("rs", "rns")}
    c_rs, c_rns = _share(by["rs"], "collision"), _share(by["rns"], "collision")
    out = [f"- RS (n={len(by['rs'])}): collisions {c_rs:.2f} (<= 0.15): {_ok(c_rs <= 0.15)}; outcomes "
           + ", ".join(f"{o} {_share(by['rs'], o):.2f}" for o in ("avoided_by_steering", "avoided_by_braking")),
           f"- RNS (n={len(by['rns'])}): collisions {c_rns:.2f} (>= RS + 0.25, ours; humans 0.58): "
           f"{_ok(c_rns >= c_rs + 0.25)}"]
    for resp in ("brake", "steer"):
        a, b = _median(by["rns"], f"{resp}_rt"), _median(by["rs"], f"{resp}_rt")
        h_rs, h_rns = human[("rs", resp)], human[("rns", resp)]
        shown = ", ".join("none" if x is None else f"{x:.2f}" for x in (a, b))
        out.append(f"- median {resp} RT RNS, RS: {shown} s (RNS shorter): "
                   f"{_ok(a is not None and b is not None and a < b)}; human medians {h_rns.median:.2f}, "
                   f"{h_rs.median:.2f} (ranges {h_rns.values[0]:.2f}-{h_rns.values[-1]:.2f}, "
                   f"{h_rs.values[0]:.2f}-{h_rs.values[-1]:.2f})")
    return out


def benign(rows: list[dict]) -> list[str]:
    if not rows:
        return ["- benign: no runs"]
    out = []
    band = _benign_lane_band()
    for var in ("full", "no-norms"):
        rs = [r for r in rows if r["variant"] == var]
        if not rs:
            continue
        dv = [float(r["max_abs_speed_change"]) for r in rs]
        dy = [float(r["max_abs_y"]) for r in rs]
        amin = [float(r["min_accel"]) for r in rs]
        rp = sum(bool(r["replan_times"].strip()) for r in rs)
        text = (f"- benign {var} (n={len(rs)}): max |dv| {min(dv):.2f}-{max(dv):.2f} m/s, max |y| "
                f"{min(dy):.3f}-{max(dy):.3f} m, min a {min(amin):.2f} m/s^2, runs that re-planned {rp}")
        if var == "full":
            met = max(dv) <= 1.0 and max(dy) <= band
            text += f" (|dv| <= 1, |y| <= {band:.3f}): {_ok(met)}"
        out.append(text)
    return out


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.split("\n\n")[1].strip(), file=sys.stderr)
        return 2
    for folder in map(Path, argv):
        if not folder.is_dir():
            print(f"error: {folder} is not a folder", file=sys.stderr)
            return 2
        print(f"## {folder}")
        lines = lateral(_rows(folder / "lateral.csv"), _rows(folder / "lateral-x10.csv"))
        lines += intersection(_rows(folder / "intersection.csv"))
        lines += benign(_rows(folder / "benign.csv"))
        print("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
