"""Eclipse SUMO integration (``aidm.integrations.sumo``, ``aidm sumo``), against the real
``sumo`` of the ``eclipse-sumo`` wheel (extra ``sumo``; CI installs it): no mocks.

The runs use the tiny driver (tests/conftest.py) with K = 3 slots and the front-to-rear
road's lane norm on lane 0, so they share one compilation (cached on disk). Frame and slot
logic are checked as pure functions first.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("libsumo")
pytest.importorskip("traci")

from typer.testing import CliRunner  # noqa: E402

from conftest import TINY_OVERRIDES  # noqa: E402
from aidm import InputError, VehicleState  # noqa: E402
from aidm.integrations import sumo as S  # noqa: E402
from aidm.integrations.sumo_scenarios import build_network, setup  # noqa: E402
from aidm.sim.trace import from_columns, read_parquet  # noqa: E402

# the front-to-rear scenario's options, so that every run shares its compilation
AIDM_PARAMS = '<param key="aidm.norms" value="own-lane"/><param key="aidm.road.prediction.w_sd_model" value="0.0045"/>'
TINY_SETS = [f"{section}.{name}={value}" for section, values in TINY_OVERRIDES.items() for name, value in values.items()]
runner = CliRunner()


def _cli(*args):
    from aidm.cli.main import app

    return runner.invoke(app, ["sumo", *args, *sum((["--set", s] for s in TINY_SETS), [])])


# ----------------------------------------------------------------------------- pure parts


@pytest.mark.parametrize("phi_deg", [0.0, 30.0, 135.0, -90.0])
def test_frame_round_trip_and_conventions(phi_deg):
    """SUMO front bumper + angle (deg clockwise from north) <-> driver centre + heading, on an
    edge pointing at phi (math angle); lane 0 centred on y = 0, lane 1 at y = w to the left."""
    phi = math.radians(phi_deg)
    u = np.array([math.cos(phi), math.sin(phi)])
    n = np.array([-u[1], u[0]])
    o = np.array([100.0, -50.0])
    w = 3.65
    shapes = [[tuple(o + i * w * n), tuple(o + 500 * u + i * w * n)] for i in range(2)]
    f = S.EdgeFrame.from_lanes("e", shapes, [w, w])
    # a vehicle on lane 1, 20 m along, driving along the edge: SUMO angle = 90 - phi
    centre = o + 20 * u + w * n
    front = centre + 2.1 * u
    x, y, th = f.to_driver(tuple(front), 90.0 - phi_deg, 4.2)
    assert (x, y, th) == pytest.approx((20.0, w, 0.0), abs=1e-9)
    fx, fy, ang = f.to_sumo(x, y, 0.1, 4.2)
    x2, y2, th2 = f.to_driver((fx, fy), ang, 4.2)
    assert (x2, y2, th2) == pytest.approx((x, y, 0.1), abs=1e-9)


def test_curved_or_uneven_edge_is_unsupported():
    with pytest.raises(S.UnsupportedRoadError, match="not straight"):
        S.EdgeFrame.from_lanes("c", [[(0, 0), (50, 0), (100, 5)]], [3.2])
    with pytest.raises(S.UnsupportedRoadError, match="different widths"):
        S.EdgeFrame.from_lanes("w", [[(0, 0), (100, 0)], [(0, 3.2), (100, 3.2)]], [3.2, 3.5])


def test_slots_leader_left_right_then_nearest():
    ego = VehicleState(x=0.0, y=3.65, heading=0.0, speed=20.0)  # middle lane of three
    mk = lambda vid, x, lane: S.Seen(vid, x, lane * 3.65, 0.0, 20.0, 0.0, 4.2, 1.72)  # noqa: E731
    seen = [mk("lead", 30, 1), mk("lead2", 60, 1), mk("left", 2, 2), mk("leftfar", 40, 2), mk("right", 15, 0), mk("behind", -20, 0)]
    picks = S.select_slots(ego, 4.2, 1.72, seen, 3.65, 3, 4)
    assert [p.id for p in picks] == ["lead", "left", "right", "leftfar"]  # then the nearest left: 40 m < 60 m
    assert [p and p.id for p in S.select_slots(ego, 4.2, 1.72, seen[2:], 3.65, 3, 3)] == [None, "left", "right"]
    assert [p.id for p in S.select_slots(ego, 4.2, 1.72, seen, 3.65, 3, 2)] == ["lead", "left"]


def test_braking_schedule_is_the_front_to_rear_lead():
    b = S.BrakingSchedule()
    assert [b.accel(t) for t in (0.0, 0.4, 0.6, 0.7, 0.8, 1.0, 5.0)] == pytest.approx([0, 0, -2, -2, -4, -6, -6])


def test_step_length_must_divide_the_period():
    for bad in (0.3, 0.15, 1.0, 0.0):
        with pytest.raises(InputError, match="step-length"):
            S.AIDMSumo([], step_length=bad)


# ----------------------------------------------------------------------------- bad input (CLI)


def _user_case(tmp_path: Path, *, routes: str | None = None, step: str = "0.2", net: bool = True) -> Path:
    if net:
        build_network("two_lane", tmp_path)
    (tmp_path / "r.rou.xml").write_text(routes if routes is not None else textwrap.dedent(f"""\
        <routes>
          <vType id="aidm" length="4.2" width="1.72" minGap="0">{AIDM_PARAMS}</vType>
          <route id="r" edges="road"/>
          <vehicle id="ego" type="aidm" route="r" depart="0" departPos="10" departSpeed="10" departLane="0" insertionChecks="none"/>
        </routes>"""))
    cfg = tmp_path / "u.sumocfg"
    cfg.write_text(f"""<configuration><input><net-file value="two_lane.net.xml"/><route-files value="r.rou.xml"/></input>
        <time><begin value="0"/><end value="5"/><step-length value="{step}"/></time></configuration>""")
    return cfg


@pytest.mark.parametrize("case, field", [
    ("unknown-scenario", "scenario"), ("missing-net", "net-file"), ("malformed-routes", "route-files"),
    ("unknown-type", "aidm-type"), ("bad-step", "step-length"),
])
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, case, field):
    out = tmp_path / "out"
    if case == "unknown-scenario":
        target = "no-such-scenario"
    elif case == "missing-net":
        target = str(_user_case(tmp_path, net=False))
    elif case == "malformed-routes":
        target = str(_user_case(tmp_path, routes="<routes><vType id='aidm'</routes>"))
    else:
        target = str(_user_case(tmp_path, step="0.3" if case == "bad-step" else "0.2"))
    extra = ["--aidm-type", "nobody"] if case == "unknown-type" else []
    res = _cli(target, "--out", str(out), *extra)
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip() and "arrow" not in ln.lower()]
    assert len(lines) == 1 and lines[0].startswith(f"error: {field}: "), res.output
    assert not out.exists()


# ----------------------------------------------------------------------------- real SUMO runs


def _cli_process(*args, cwd=None):
    """``aidm sumo ...`` in its own process: libsumo runs one simulation per process
    (``aidm.integrations.sumo._LIBSUMO_STARTED``)."""
    cmd = [sys.executable, "-m", "aidm.cli", "sumo", *args, *sum((["--set", s] for s in TINY_SETS), [])]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=1200)


@pytest.fixture(scope="module")
def f2r_run(tmp_path_factory):
    """``aidm sumo front-to-rear`` (tiny driver, libsumo), 10 driver steps through the lead's onset."""
    out = tmp_path_factory.mktemp("f2r")
    res = _cli_process("front-to-rear", "--steps", "10", "--out", str(out))
    assert res.returncode == 0, res.stdout + res.stderr
    return out


def test_front_to_rear_outputs_and_frames(f2r_run):
    files = sorted(p.name for p in f2r_run.iterdir())
    name = "sumo_front-to-rear_s15_g1.5_r0"
    assert files == sorted([f"{name}_ego.parquet", f"{name}.fcd.xml", f"{name}.collisions.xml", f"{name}.json"])
    cols, meta = read_parquet(f2r_run / f"{name}_ego.parquet")
    tr = from_columns(cols, meta)  # the aidm simulate format: the analysis reads it
    assert len(tr.t) == 10 and tr.t[1] == pytest.approx(0.2)
    # driver frame: ego centre at 10 - 2.1 m on y = 0, lead centre 15 * 1.5 + 4.2 ahead of it
    assert tr.ego[0, :2] == pytest.approx([7.9, 0.0])
    assert tr.other[0, 0] - tr.ego[0, 0] == pytest.approx(15 * 1.5 + 4.2)
    # the SUMO lead brakes like aidm's: -2 m/s^2 produced the state at 0.8 s, then -4, -6
    k = list(np.round(tr.t, 6)).index(0.8)
    assert tr.other[k:k + 3, 5] == pytest.approx([-2.0, -4.0, -6.0])
    assert tr.other[k, 0] - tr.other[k - 1, 0] == pytest.approx(0.2 * (15.0 + 14.6) / 2)  # ballistic update
    assert np.isnan(cols["other1_x"]).all() and np.isnan(cols["other2_x"]).all()  # nobody beside it
    rec = json.loads((f2r_run / f"{name}.json").read_text())
    assert rec["aidm_vehicles"] == ["ego"] and rec["teleports"] == [] and rec["collisions"] == []
    assert rec["seeds"]["ego"] == __import__("aidm.seeding", fromlist=["run_seed"]).run_seed("front-to-rear", {"speed": 15.0, "gap": 1.5}, "full", 0)
    fcd = (f2r_run / f"{name}.fcd.xml").read_text()
    assert 'id="ego"' in fcd and 'id="lead"' in fcd


def _run(cfg: Path, steps: int = 10, **kw):
    """An in-process run over TraCI (a SUMO process per run; libsumo allows one per process)."""
    s = setup(str(cfg), cfg.parent)
    sim = S.AIDMSumo(["-c", str(s.sumocfg)], aidm_type="aidm", backend="traci", norms=s.norms, driver={"overrides": TINY_OVERRIDES},
                     road_overrides=s.road_overrides, seed_of=lambda vid: 7, scripts=s.scripts, label=f"t{id(cfg)}-{steps}", **kw)
    with sim:
        sim.run(steps=steps)
    return sim


def test_libsumo_and_traci_one_code_path(tmp_path):
    """The same user scenario through libsumo (``aidm sumo``, its own process) and TraCI (here):
    the same trace."""
    cfg = _user_case(tmp_path)
    res = _cli_process(str(cfg), "--steps", "10", "--out", str(tmp_path / "lib"), "--seed", "0")
    assert res.returncode == 0, res.stdout + res.stderr
    out = tmp_path / "tr"
    b = S.AIDMSumo(["-c", str(cfg)], backend="traci", norms="own-lane", driver={"overrides": TINY_OVERRIDES},
                   road_overrides={"prediction": {"w_sd_model": 0.0045}}, seed_of=setup(str(cfg), out.parent, seed=0).seed_of, label="traci-eq")
    with b:
        b.run(steps=10)
    cols, _ = read_parquet(tmp_path / "lib" / "sumo_u_r0_ego.parquet")
    ta, tb = from_columns(cols), b.traces()["ego"]
    np.testing.assert_allclose(ta.ego, tb.ego, atol=1e-9)
    np.testing.assert_allclose(ta.action, tb.action, atol=1e-9)
    assert b.explain("ego").step == len(tb.t) - 1
    with pytest.raises(InputError, match="not an aidm vehicle"):
        b.explain("nobody")


def test_collision_reported_by_sumo_with_cause(tmp_path):
    routes = textwrap.dedent(f"""\
        <routes>
          <vType id="aidm" length="4.2" width="1.72" minGap="0">{AIDM_PARAMS}</vType>
          <vType id="car" length="4.2" width="1.72" minGap="0"/>
          <route id="r" edges="road"/>
          <vehicle id="stopped" type="car" route="r" depart="0" departPos="16" departSpeed="0" departLane="0" insertionChecks="none">
            <param key="aidm.brake.t_start" value="0"/><param key="aidm.brake.decel" value="-9"/></vehicle>
          <vehicle id="ego" type="aidm" route="r" depart="0" departPos="10" departSpeed="12" departLane="0" insertionChecks="none"/>
        </routes>""")
    sim = _run(_user_case(tmp_path, routes=routes), steps=6)
    assert sim.collisions, "SUMO reported no collision of a vehicle driving into a stopped one 1.8 m ahead"
    c = sim.collisions[0]
    assert (c["vehicle"], c["other"], c["role"], c["cause"]) == ("ego", "stopped", "collider", "rear-end")
    # SUMO reports the overlap on every step it lasts: one entry per collision, spanning them
    assert len(sim.collisions) == 1 and c["until"] >= c["time"] and c["steps"] >= 1
    assert sim.traces()["ego"].collided.any()


def test_unsupported_edge_error_or_handback(tmp_path):
    (tmp_path / "c.nod.xml").write_text('<nodes><node id="a" x="0" y="0"/><node id="b" x="60" y="0"/><node id="c" x="60" y="200"/></nodes>')
    (tmp_path / "c.edg.xml").write_text('<edges><edge id="ab" from="a" to="b" numLanes="2" width="3.65"/>'
                                        '<edge id="bc" from="b" to="c" numLanes="2" width="3.65"/></edges>')
    import subprocess

    subprocess.run([S.sumo_binary("netconvert"), "-n", str(tmp_path / "c.nod.xml"), "-e", str(tmp_path / "c.edg.xml"),
                    "-o", str(tmp_path / "two_lane.net.xml")], check=True, capture_output=True)
    routes = textwrap.dedent(f"""\
        <routes>
          <vType id="aidm" length="4.2" width="1.72" minGap="0">{AIDM_PARAMS}</vType>
          <route id="r" edges="ab bc"/>
          <vehicle id="ego" type="aidm" route="r" depart="0" departPos="30" departSpeed="10" departLane="0" insertionChecks="none"/>
        </routes>""")
    cfg = _user_case(tmp_path, routes=routes, net=False)
    with pytest.raises(S.UnsupportedRoadError, match="'ego'.*cannot describe"):
        _run(cfg, steps=30)
    sim = _run(cfg, steps=30, on_unsupported="handback")
    assert len(sim.handbacks) == 1 and sim.handbacks[0]["vehicle"] == "ego"


def test_dense_motorway_scenario_runs(tmp_path):
    """The shipped dense-motorway scenario (tiny driver, 5 steps): 3 aidm vehicles among >= 30
    SUMO vehicles, each driver perceiving its neighbours through the K = 3 slots."""
    res = _cli_process("dense-motorway", "--steps", "5", "--out", str(tmp_path))
    assert res.returncode == 0, res.stdout + res.stderr
    rec = json.loads((tmp_path / "sumo_dense-motorway_r0.json").read_text())
    assert rec["aidm_vehicles"] == ["aidm0", "aidm1", "aidm2"] and rec["sumo_vehicles"] >= 30
    assert rec["aidm_teleports"] == [] and rec["handbacks"] == []
    cols, _ = read_parquet(tmp_path / "sumo_dense-motorway_r0_aidm1.parquet")
    assert len(cols["t"]) == 5
    assert np.isfinite(cols["other_x"]).all() and np.isfinite(cols["other1_x"]).any()  # a leader and a left neighbour
