"""``aidm sumo``: aidm-driven vehicles in an Eclipse SUMO simulation (``aidm.integrations.sumo``).

``aidm sumo SCENARIO|CONFIG.sumocfg [--gui] [--steps N] [--aidm-type TYPE] [--out DIR]``
runs a shipped scenario (``front-to-rear``, ``dense-motorway``) or a user's SUMO
configuration, and writes, atomically at the end, into ``DIR``:
``<name>_<vehicle>.parquet`` per aidm vehicle (the Parquet trace of ``aidm simulate``; DuckDB
and ``aidm.sim.trace.read_parquet`` read it, ``aidm animate`` too with ``--particles``), ``<name>.fcd.xml`` and
``<name>.collisions.xml`` (SUMO's own floating-car-data and collision outputs) and
``<name>.json`` (the record: options, collisions by cause, teleports, hand-backs, wall times).
Bad input (unknown scenario, missing or malformed network / route file, unknown vehicle
type, a step length the driver cannot use, bad driver configuration) prints one line
``error: <field>: <problem>`` and exits with code 2, writing nothing.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table

from aidm.api import InputError as ApiInputError
from aidm.cli.common import SET_HELP, ConfigError, InputError, config_input, fail, fmt


def sumo_command(
    target: str = typer.Argument(..., help="shipped scenario (front-to-rear, dense-motorway) or a SUMO .sumocfg file"),
    gui: bool = typer.Option(False, "--gui", help="watch in sumo-gui (runs SUMO as its own process through TraCI)"),
    steps: Optional[int] = typer.Option(None, help="SUMO steps to simulate (default: the scenario's duration: 12 s front-to-rear, 60 s dense-motorway, the .sumocfg's end)"),
    aidm_type: str = typer.Option("aidm", "--aidm-type", help="the vType id whose vehicles aidm drives"),
    out: Path = typer.Option(Path("results/sumo"), help="output folder"),
    seed: int = typer.Option(0, min=0, help="repetition number: the drivers' seeds (front-to-rear: those of aidm simulate front-to-rear --seed), SUMO's --seed and the random braking events"),
    speed: Optional[float] = typer.Option(None, help="front-to-rear: initial speed of both vehicles, m/s (default 15)"),
    gap: Optional[float] = typer.Option(None, help="front-to-rear: bumper-to-bumper time gap, s (default 1.5)"),
    slots: int = typer.Option(3, help="K: vehicles each driver perceives (leader, left and right neighbours, then the nearest)"),
    backend: str = typer.Option("libsumo", help="libsumo (in-process, fast) or traci (a SUMO process)"),
    on_unsupported: str = typer.Option("error", "--on-unsupported", help="an aidm vehicle on a non-straight lane: error, or handback to SUMO's model"),
    variant: Optional[str] = typer.Option(None, help="ablation variant (default: full)"),
    preset: Optional[str] = typer.Option(None, help="parameter preset: published or documented (default: published)"),
    config: Optional[Path] = typer.Option(None, help="TOML file with driver.<section> overrides and variants.<name> tables (see aidm config show)"),
    set_: Optional[list[str]] = typer.Option(None, "--set", help=SET_HELP),
    particles: bool = typer.Option(False, "--particles", help="also store the predicted particles and plans per step (aidm animate reads them)"),
) -> None:
    """Drive SUMO vehicles with aidm drivers; writes <out>/<name>_<vehicle>.parquet, <name>.fcd.xml, <name>.collisions.xml, <name>.json."""
    from aidm.config import load_config, resolve_config

    work = Path(tempfile.mkdtemp(prefix="aidm-sumo-"))
    try:
        try:
            from aidm.integrations.sumo import AIDMSumo
            from aidm.integrations.sumo_scenarios import setup

            if out.exists() and not out.is_dir():
                raise InputError("out", f"{out} exists and is not a folder")
            if steps is not None and steps < 1:
                raise InputError("steps", f"must be >= 1, got {steps}")
            cfg = load_config(config_input(config, set_))
            preset_, variant_, _ = resolve_config(preset, variant, cfg, None)
            s = setup(target, work, aidm_type=aidm_type, seed=seed, variant=variant_, speed=speed, gap=gap)
            driver = {"preset": preset_, "variant": variant_, "config": {"driver": cfg["driver"], "variants": cfg["variants"]}}
            fcd, coll = work / "fcd.xml", work / "collisions.xml"
            args = ["-c", str(s.sumocfg), "--fcd-output", str(fcd), "--collision-output", str(coll), "--seed", str(int(seed) % 2**31)]
            if gui:
                args += ["--start", "true", "--quit-on-end", "true"]
            sim = AIDMSumo(args, aidm_type=s.aidm_type, backend=backend, gui=gui, step_length=s.step_length, slots=slots, norms=s.norms,
                           driver=driver, road_overrides=s.road_overrides, seed_of=s.seed_of, scripts=s.scripts,
                           random_braking=s.random_braking, on_unsupported=on_unsupported, particles=particles,
                           lateral_resolution_given=s.lateral_resolution_given, label=s.name)
            n_steps = s.default_steps if steps is None else int(steps)
            sim.start()
        except (InputError, ConfigError) as e:
            raise fail(e)
        except ApiInputError as e:  # the library's own (aidm.api) input errors
            raise fail(InputError(e.field, e.problem))
        except ImportError as e:
            raise fail(InputError("sumo", f"the SUMO extra is not installed: pip install -e '.[sumo]' ({e})"))
        console = Console()
        t0 = time.perf_counter()
        try:
            with Console(stderr=True).status(f"SUMO {s.name}: {n_steps} steps of {s.step_length:g} s (the first driver step compiles)"):
                sim.run(steps=n_steps)
        finally:
            sim.close()
        wall = time.perf_counter() - t0
        _write(console, sim, s, out, work, target, seed, n_steps, wall, slots, fcd, coll, particles)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _write(console, sim, s, out: Path, work: Path, target: str, seed: int, n_steps: int, wall: float, slots: int, fcd: Path, coll: Path,
           particles: bool) -> None:
    from aidm.io import default_file_mode, json_safe

    traces = sim.traces()
    cond = "".join(f"_{k[0]}{v:g}" for k, v in s.condition.items() if k != "seed")
    name = f"sumo_{s.name}{cond}_r{seed}"
    ftr = s.name == "front-to-rear"
    summaries = {}
    for vid, tr in traces.items():
        if ftr:
            from aidm.analysis.front_to_rear import summary

            summaries[vid] = summary(tr)
        else:
            summaries[vid] = {"driver_calls": len(tr.t), "collided": bool(tr.collided.any()), "departed": bool(tr.departed.any()),
                              "min_accel": float(tr.action[:, 0].min()), "mean_speed": float(tr.ego[:, 4].mean())}
    aidm_ids = set(sim.all_vehicles())
    causes = Counter(c["cause"] for c in sim.collisions)
    record = {
        "scenario": s.name, "target": target, "condition": s.condition, "repetition": seed, "sumo_steps": n_steps,
        "step_length": s.step_length, "slots": slots, "norms": s.norms, "backend": sim.backend,
        "aidm_vehicles": sorted(aidm_ids), "sumo_vehicles": len(sim.sumo_vehicles_seen - aidm_ids),
        "seeds": {vid: veh.driver.seed for vid, veh in sim.all_vehicles().items()},
        "summary": summaries, "collisions": sim.collisions, "collisions_by_cause": dict(causes),
        "teleports": sim.teleports, "aidm_teleports": [t for t in sim.teleports if t["aidm"]], "handbacks": sim.handbacks,
        "random_braking_events": list(s.random_braking.events) if s.random_braking is not None else [],
        "wall": {**sim.wall, "total_s": wall},
        "files": {"traces": {vid: f"{name}_{vid}.parquet" for vid in traces}, "fcd": f"{name}.fcd.xml", "collisions": f"{name}.collisions.xml"},
    }
    staging = Path(tempfile.mkdtemp(dir=work, prefix="out-"))
    files = []
    for vid, tr in traces.items():
        p = staging / f"{name}_{vid}.parquet"
        tr.to_parquet(p, particles=particles)
        files.append(p)
    for src, suffix in ((fcd, ".fcd.xml"), (coll, ".collisions.xml")):
        if src.exists():
            dst = staging / f"{name}{suffix}"
            shutil.move(str(src), dst)
            files.append(dst)
    (staging / f"{name}.json").write_text(json.dumps(json_safe(record), indent=2))
    files.append(staging / f"{name}.json")
    out.mkdir(parents=True, exist_ok=True)
    mode = default_file_mode()
    for p in files:
        os.chmod(p, mode)
        shutil.move(str(p), out / p.name)

    table = Table(title=f"SUMO {s.name} {s.condition or ''} repetition {seed}: {len(traces)} aidm vehicle(s), "
                        f"{record['sumo_vehicles']} SUMO vehicle(s)")
    table.add_column("vehicle")
    cols = ("outcome", "brake_onset", "min_acceleration") if ftr else ("driver_calls", "collided", "min_accel", "mean_speed")
    for c in cols:
        table.add_column(c)
    for vid, m in summaries.items():
        table.add_row(vid, *(fmt(m[c]) for c in cols))
    console.print(table)
    console.print(f"collisions involving aidm vehicles: {len(sim.collisions)} {dict(causes) or ''}; teleports of aidm vehicles: "
                  f"{len(record['aidm_teleports'])}; hand-backs: {len(sim.handbacks)}; wall {wall:.1f} s")
    for p in files:
        console.print(f"wrote {out / p.name}")
