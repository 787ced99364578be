"""Figure of the other vehicle's scripted paths: the three lateral incursions and the two
intersection turns, against the paper's Source Data example runs.

    .venv/bin/python scripts/plot_scenario_paths.py [--out docs/figures/incursion_paths.png]

The world is stepped alone (zero ego action), so the paths are the scripts' own; the dots are
the published positions (the Fig. 4 and Fig. 5 Source Data runs,
``aidm.world.scenarios_lib.REFERENCE_PATHS``). Prints the largest position errors.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon as PolygonPatch  # noqa: E402

import aidm  # noqa: E402,F401
from aidm.world import scenarios_lib as L  # noqa: E402
from aidm.world.world import World  # noqa: E402

COLOURS = {"steep": "tab:red", "medium": "tab:purple", "shallow": "tab:green", "rs": "tab:blue", "rns": "tab:orange"}


def ov_path(sc):
    w = World(sc)
    s = w.reset()
    t, xy = [s.t], [s.other[:2].copy()]
    for _ in range(sc.n_steps - 1):
        s = w.step(s, np.zeros(2))
        t.append(s.t)
        xy.append(s.other[:2].copy())
    return np.array(t), np.array(xy)


def errors(name, t, xy):
    ref = np.array(L.REFERENCE_PATHS[name])
    k = np.round(ref[:, 0] / 0.2).astype(int)
    keep = k < len(t)
    d = xy[k[keep]] - ref[keep, 1:]
    return np.abs(d[:, 1]).max(), np.hypot(d[:, 0], d[:, 1]).max()


def main(out: Path) -> None:
    fig = plt.figure(figsize=(12, 8.5))
    gs = fig.add_gridspec(2, 2, height_ratios=[1, 1.25])
    ax_xy = fig.add_subplot(gs[0, :])
    ax_ty = fig.add_subplot(gs[1, 0])
    ax_ix = fig.add_subplot(gs[1, 1])

    # --- lateral incursion --------------------------------------------------------------
    road = L.lateral_incursion("medium").road
    for ax in (ax_xy, ax_ty):
        ax.axhspan(road.edge_right_y, -1.825, color="0.93", lw=0)
        ax.axhspan(1.5 * 3.65, road.edge_left_y, color="0.93", lw=0)
        for yy, style in ((road.edge_right_y, "-"), (road.edge_left_y, "-"), (-1.825, ":"), (1.825, "--"), (5.475, ":")):
            ax.axhline(yy, color="k" if style == "-" else "0.5", lw=1.2 if style == "-" else 0.8, ls=style)
    for v in ("steep", "medium", "shallow"):
        t, xy = ov_path(L.lateral_incursion(v))
        c = COLOURS[v]
        label = f"{v} (rel_target {L.INCURSION_VARIANTS[v]:+g})"
        ax_xy.plot(xy[:, 0], xy[:, 1], color=c, lw=1.6, label=label)
        ax_ty.plot(t, xy[:, 1], color=c, lw=1.6, label=label)
        yc = np.interp(5.56, t, xy[:, 1])
        xc = np.interp(5.56, t, xy[:, 0])
        ax_xy.plot([xc], [yc], marker="s", color=c, ms=6, mfc="none")
        if v in L.REFERENCE_PATHS:
            ref = np.array(L.REFERENCE_PATHS[v])
            ax_xy.plot(ref[:, 1], ref[:, 2], "o", color=c, ms=3.5, mfc="none", alpha=0.8)
            ax_ty.plot(ref[:, 0], ref[:, 2], "o", color=c, ms=3.5, mfc="none", alpha=0.8)
            dy, _ = errors(v, t, xy)
            print(f"{v}: max |y - Source Data| = {100 * dy:.1f} cm")
    ax_xy.plot([], [], "o", color="k", mfc="none", ms=3.5, label="Source Data (published example run)")
    ax_xy.plot([], [], "s", color="k", mfc="none", ms=6, label="OV at nominal contact (5.56 s)")
    ax_xy.set_xlim(-5, 210)
    ax_xy.set_ylim(-8, 7.5)
    ax_xy.set_xlabel("x [m]")
    ax_xy.set_ylabel("y [m]")
    ax_xy.set_title("Lateral incursion: oncoming vehicle path (ego lane y = 0, oncoming lane y = 3.65; grey: 1 m shoulders)")
    ax_xy.legend(loc="lower left", fontsize=8, ncol=2)
    ax_xy.plot([0], [0], marker=">", color="k", ms=8)
    ax_xy.annotate("ego start", (2.0, 0.3), fontsize=8)
    ax_ty.axvline(0.4, color="k", lw=0.8, ls="--")
    ax_ty.annotate("trigger\nTTC 5.15 s", (0.5, -7.5), fontsize=8)
    ax_ty.axvline(5.56, color="0.3", lw=0.8, ls=":")
    ax_ty.set_xlim(0, 11.8)
    ax_ty.set_ylim(-12.5, 6.5)
    ax_ty.set_xlabel("t [s]")
    ax_ty.set_ylabel("OV centre y [m]")
    ax_ty.set_title("Lateral incursion: y over time")
    ax_ty.legend(loc="lower left", fontsize=8)

    # --- intersection -------------------------------------------------------------------
    iroad = L.intersection_road()
    xr = (-25.0, 40.0)
    for r in iroad.paved_area():
        pts = r.outline(64, x_range=xr)
        ax_ix.add_patch(PolygonPatch(pts, closed=True, fc="0.88", ec="none", zorder=0))
    fil = iroad.paved[1].outline(64)[1:]  # the curb arc
    ax_ix.plot(fil[:, 0], fil[:, 1], color="k", lw=1.2)
    ax_ix.plot([xr[0], -5.475, -5.475], [-1.825, -1.825, -30], color="k", lw=1.2)
    ax_ix.plot([1.825, 1.825], [-13.825, -30], color="k", lw=1.2)
    ax_ix.plot([13.825, xr[1]], [-1.825, -1.825], color="k", lw=1.2)
    ax_ix.axhline(iroad.edge_left_y, color="k", lw=1.2)
    ax_ix.axhline(1.825, color="0.5", lw=0.8, ls="--")
    ax_ix.plot([-1.825, -1.825], [-1.825, -30], color="0.5", lw=0.8, ls="--")
    for name, c in (("approach", "tab:cyan"), ("turn", "tab:cyan"), ("exit", "tab:cyan")):
        pts = iroad.region(name).outline(64)
        ax_ix.add_patch(PolygonPatch(pts, closed=True, fc=c, ec="none", alpha=0.18, zorder=1))
    ax_ix.add_patch(PolygonPatch([[0, 0]], fc="tab:cyan", alpha=0.18, label="turning corridor (OV norm: normal)"))
    sl = iroad.stop_line("ov_stop")
    ax_ix.plot([sl.start[0], sl.end[0]], [sl.start[1], sl.end[1]], color="k", lw=3, solid_capstyle="butt", label="OV stop line")
    for v in ("rs", "rns"):
        sc = L.intersection(v, 15.5)
        t, xy = ov_path(sc)
        c = COLOURS[v]
        ax_ix.plot(xy[:, 0], xy[:, 1], color=c, lw=3.0 if v == "rs" else 1.4, alpha=0.6 if v == "rs" else 1.0, label=f"{v.upper()} OV path")
        ref = np.array(L.REFERENCE_PATHS[v])
        ax_ix.plot(ref[:, 1], ref[:, 2], "o", color=c, ms=3.5, mfc="none", alpha=0.8)
        _, de = errors(v, t, xy)
        print(f"{v}: max position error vs Source Data = {100 * de:.1f} cm")
    ax_ix.plot([], [], "o", color="k", mfc="none", ms=3.5, label="Source Data")
    ax_ix.annotate("ego lane (ego from x = -66.5 RS / -37.9 RNS at 15.5 m/s)", (-24, -1.2), fontsize=7)
    ax_ix.annotate("escape lane", (-24, 2.6), fontsize=8)
    ax_ix.annotate("12 m curb return", (8.5, -9.5), fontsize=8)
    ax_ix.set_xlim(*xr)
    ax_ix.set_ylim(-22, 7)
    ax_ix.set_aspect("equal")
    ax_ix.set_xlabel("x [m]")
    ax_ix.set_ylabel("y [m]")
    ax_ix.set_title("Intersection: right turn into path")
    ax_ix.legend(loc="lower right", fontsize=7)

    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    print(f"wrote {out}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "figures" / "incursion_paths.png")
    main(ap.parse_args().out)
