"""SUMO scenarios for ``aidm.integrations.sumo``: the shipped networks and routes, and the
checks of a user's ``.sumocfg``.

Shipped as plain SUMO XML in ``aidm/data/sumo`` (no binary network files): the networks as
node and edge files (``two_lane``: a straight two-lane road, 1000 m; ``motorway``: a straight
three-lane motorway, 3000 m in two collinear edges), built into ``.net.xml`` with SUMO's
``netconvert`` at run time, and the route files:

- ``front-to-rear`` (``front_to_rear.rou.xml``): the paper's front-to-rear conflict; a SUMO
  lead brakes like aidm's lead (``aidm.brake.*`` params: ``BrakingSchedule``), the aidm
  vehicle follows it in lane 0; ``speed`` [m/s] and ``gap`` [s, bumper to bumper] set
  ``departSpeed`` / ``departPos`` (positions are front bumpers). The driver expects the lead
  to keep its lane (``aidm.norms = own-lane``) and takes the scenario's driver override, as
  ``aidm simulate front-to-rear`` does; its seed is the one ``aidm simulate front-to-rear
  --seed r`` uses (``aidm.seeding.run_seed``), so the two runs are comparable.
- ``dense-motorway`` (``dense_motorway.rou.xml``): 36 SUMO vehicles and 3 aidm vehicles (one
  per lane) at t = 0, a 1800 veh/h inflow, and random braking events of the aidm vehicles'
  SUMO leaders (``RandomBraking``); SUMO's ``--seed`` and the events' seed follow ``seed``.

Data-driven options read from the route files (any scenario, also a user's): a vType's
``<param key="aidm.norms" value="own-lane"/>`` and ``aidm.road.<section>.<field>`` (driver
overrides the road applies), a vehicle's ``aidm.brake.t_start`` / ``jerk`` / ``decel``
(a scripted braking SUMO vehicle).

``setup(target, folder, ...)`` returns a ``SumoSetup``: everything ``AIDMSumo`` needs. Bad
input raises ``InputError`` naming the field (``scenario``, ``config``, ``net-file``,
``route-files``, ``aidm-type``, ``step-length``) before anything is written outside
``folder`` (a temporary folder the caller owns).
"""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from aidm.api import InputError
from aidm.integrations.sumo import PERIOD, BrakingSchedule, RandomBraking, sumo_binary
from aidm.world.geometry import VEHICLE_LENGTH

__all__ = ["SCENARIOS", "SumoSetup", "build_network", "check_sumocfg", "setup"]

SCENARIOS = ("front-to-rear", "dense-motorway")
FRONT_TO_REAR_EGO_FRONT = 10.0
"""m: the aidm vehicle's front bumper at departure (lane position on the two-lane road)."""


@dataclass
class SumoSetup:
    """A checked scenario: the ``.sumocfg`` to run and the integration's options."""

    name: str
    sumocfg: Path
    step_length: float
    aidm_type: str
    duration: float  # s of simulated time the scenario runs by default
    scripts: dict[str, BrakingSchedule] = field(default_factory=dict)
    road_overrides: dict[str, Any] = field(default_factory=dict)
    norms: str = "any-lane"
    seeds: dict[str, int] = field(default_factory=dict)
    seed_of: Any = None
    random_braking: RandomBraking | None = None
    condition: dict[str, Any] = field(default_factory=dict)
    lateral_resolution_given: bool = False
    sumo_seed: int = 0

    @property
    def default_steps(self) -> int:
        """SUMO steps for ``duration`` of driver time (vehicles enter on SUMO's first step: one driver call per period from then on)."""
        return int(round(self.duration / self.step_length))


def _data(name: str) -> Path:
    return Path(str(resources.files("aidm") / "data" / "sumo" / name))


def build_network(name: str, folder: Path) -> Path:
    """``folder/<name>.net.xml`` from the shipped ``<name>.nod.xml`` and ``<name>.edg.xml`` by
    ``netconvert``."""
    out = Path(folder) / f"{name}.net.xml"
    cmd = [sumo_binary("netconvert"), "--node-files", str(_data(f"{name}.nod.xml")), "--edge-files", str(_data(f"{name}.edg.xml")),
           "--output-file", str(out), "--no-turnarounds", "true", "--no-warnings", "true"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0 or not out.exists():
        raise InputError("net-file", f"netconvert could not build {name}: {' '.join(res.stderr.split())[:300]}")
    return out


def _write_cfg(folder: Path, net: Path, routes: list[Path], step_length: float, end: float, seed: int) -> Path:
    cfg = ET.Element("configuration")
    inp = ET.SubElement(cfg, "input")
    ET.SubElement(inp, "net-file", value=net.name)
    ET.SubElement(inp, "route-files", value=",".join(r.name for r in routes))
    tm = ET.SubElement(cfg, "time")
    ET.SubElement(tm, "begin", value="0")
    ET.SubElement(tm, "end", value=f"{end:g}")
    ET.SubElement(tm, "step-length", value=f"{step_length:g}")
    ET.SubElement(ET.SubElement(cfg, "random_number"), "seed", value=str(int(seed) % (2**31)))
    path = folder / "run.sumocfg"
    ET.ElementTree(cfg).write(path, encoding="unicode")
    return path


def setup(target: str, folder: Path, *, aidm_type: str = "aidm", seed: int = 0, variant: str = "full", speed: float | None = None,
          gap: float | None = None) -> SumoSetup:
    """A shipped scenario (``SCENARIOS``; its files are written to ``folder``) or a user's
    ``.sumocfg`` (checked, run where it is)."""
    from aidm.seeding import run_seed

    folder = Path(folder)
    if target == "front-to-rear":
        v = 15.0 if speed is None else float(speed)
        g = 1.5 if gap is None else float(gap)
        if not v > 0:
            raise InputError("speed", f"must be > 0 m/s, got {v:g}")
        if not g > 0:
            raise InputError("gap", f"must be > 0 s, got {g:g}")
        net = build_network("two_lane", folder)
        tree = ET.parse(_data("front_to_rear.rou.xml"))
        for veh in tree.getroot().iter("vehicle"):
            veh.set("departSpeed", f"{v:.6g}")
            if veh.get("id") == "lead":
                veh.set("departPos", f"{FRONT_TO_REAR_EGO_FRONT + v * g + VEHICLE_LENGTH:.6g}")
            else:
                veh.set("departPos", f"{FRONT_TO_REAR_EGO_FRONT:.6g}")
        routes = folder / "front_to_rear.rou.xml"
        tree.write(routes, encoding="unicode")
        condition = {"speed": v, "gap": g}
        cfg = _write_cfg(folder, net, [routes], PERIOD, 13.0, seed)
        s = check_sumocfg(cfg, aidm_type)
        s.name, s.duration, s.condition = "front-to-rear", 12.0, condition
        s.seed_of = lambda vid: run_seed("front-to-rear", condition, variant, seed)
        return s
    if target == "dense-motorway":
        if speed is not None or gap is not None:
            raise InputError("speed" if speed is not None else "gap", "applies to front-to-rear only")
        net = build_network("motorway", folder)
        routes = folder / "dense_motorway.rou.xml"
        routes.write_text(_data("dense_motorway.rou.xml").read_text())
        cfg = _write_cfg(folder, net, [routes], PERIOD, 61.0, seed)
        s = check_sumocfg(cfg, aidm_type)
        s.name, s.duration, s.condition = "dense-motorway", 60.0, {"seed": seed}
        s.seed_of = lambda vid: run_seed("sumo:dense-motorway", {"vehicle": vid}, variant, seed)
        s.random_braking = RandomBraking(seed=seed)
        s.sumo_seed = seed
        return s
    path = Path(target)
    if not (target.endswith(".sumocfg") or path.is_file()):
        raise InputError("scenario", f"unknown SUMO scenario {target!r}; choose {', '.join(SCENARIOS)} or a .sumocfg file")
    if speed is not None or gap is not None:
        raise InputError("speed" if speed is not None else "gap", "applies to the front-to-rear scenario only")
    s = check_sumocfg(path, aidm_type)
    s.seed_of = lambda vid: run_seed(f"sumo:{path.stem}", {"vehicle": vid}, variant, seed)
    return s


def _parse(path: Path, field_name: str, root_tag: str | tuple[str, ...]) -> ET.Element:
    if not path.is_file():
        raise InputError(field_name, f"{path} does not exist")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise InputError(field_name, f"{path} is not well-formed XML ({e})") from None
    tags = (root_tag,) if isinstance(root_tag, str) else root_tag
    if root.tag not in tags:
        raise InputError(field_name, f"{path} is a <{root.tag}> file, expected <{tags[0]}>")
    return root


def _option(cfg: ET.Element, name: str) -> str | None:
    for el in cfg.iter(name):
        return el.get("value")
    return None


def check_sumocfg(path: Path, aidm_type: str) -> SumoSetup:
    """Check a ``.sumocfg`` and the files it names (module doc) and read the aidm options of
    its route files."""
    path = Path(path)
    cfg = _parse(path, "config", "configuration")
    base = path.parent
    net_value = _option(cfg, "net-file")
    if not net_value:
        raise InputError("net-file", f"{path} names no net-file")
    net = _parse(base / net_value, "net-file", "net")
    if net.find("edge") is None:
        raise InputError("net-file", f"{base / net_value} has no edges")
    route_value = _option(cfg, "route-files")
    if not route_value:
        raise InputError("route-files", f"{path} names no route-files")
    files = [base / r.strip() for r in route_value.split(",") if r.strip()]
    extra = _option(cfg, "additional-files")
    roots = [(_parse(f, "route-files", ("routes", "additional")), f) for f in files]
    roots += [(_parse(base / a.strip(), "additional-files", ("additional", "routes")), base / a.strip())
              for a in (extra or "").split(",") if a.strip()]
    step = _option(cfg, "step-length")
    try:
        step_length = PERIOD if step is None else float(step)
    except ValueError:
        raise InputError("step-length", f"{step!r} is not a number of seconds") from None
    n = PERIOD / step_length if step_length > 0 else 0.0
    if not (step_length > 0 and abs(n - round(n)) < 1e-6 and round(n) >= 1):
        raise InputError("step-length", f"{step_length:g} s: SUMO's step must be the driver's period {PERIOD:g} s divided by a "
                                        "whole number (0.2, 0.1, 0.05, ...)")
    vtypes: dict[str, ET.Element] = {}
    scripts: dict[str, BrakingSchedule] = {}
    for root, _ in roots:
        for vt in root.iter("vType"):
            vtypes[vt.get("id")] = vt
        for veh in root.iter("vehicle"):
            params = {p.get("key"): p.get("value") for p in veh.findall("param")}
            if any(k.startswith("aidm.brake.") for k in params):
                try:
                    scripts[veh.get("id")] = BrakingSchedule(**{k[len("aidm.brake."):]: float(v) for k, v in params.items()
                                                                if k.startswith("aidm.brake.")})
                except (TypeError, ValueError) as e:
                    raise InputError("route-files", f"vehicle {veh.get('id')!r}: bad aidm.brake params ({e})") from None
    if aidm_type not in vtypes:
        raise InputError("aidm-type", f"no vType {aidm_type!r} in {', '.join(str(f) for _, f in roots)} "
                                      f"(vTypes there: {', '.join(sorted(vtypes)) or 'none'})")
    params = {p.get("key"): p.get("value") for p in vtypes[aidm_type].findall("param")}
    norms = params.get("aidm.norms", "any-lane")
    if norms not in ("any-lane", "own-lane"):
        raise InputError("route-files", f"vType {aidm_type!r}: aidm.norms must be any-lane or own-lane, got {norms!r}")
    overrides: dict[str, Any] = {}
    for k, v in params.items():
        if k.startswith("aidm.road."):
            section, _, name = k[len("aidm.road."):].partition(".")
            try:
                value: Any = float(v)
            except ValueError:
                value = v
            overrides.setdefault(section, {})[name] = value
    return SumoSetup(name=path.stem, sumocfg=path, step_length=step_length, aidm_type=aidm_type,
                     duration=float(_option(cfg, "end") or 60.0), scripts=scripts, road_overrides=overrides, norms=norms,
                     lateral_resolution_given=_option(cfg, "lateral-resolution") is not None)
