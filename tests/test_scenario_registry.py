"""The scenario-kind registry (aidm.scenario_kinds; issue 15, item 1).

- The tables generated from the built-in kinds are today's: the summary schema column by column
  (name and Arrow type), the units, the measurement fields, the metric keys and labels, the
  spec's builder names, the scenario variants.
- ``register`` refuses a duplicate name, a field whose type (or unit) clashes with another
  kind's or a common field of the same name, the store's own columns, the description columns,
  a metric key another kind has, a name or prefix another kind recognises, a second fallback;
  ``summarise`` refuses a measurement the kind did not declare.
- A toy kind declared and registered in this module alone (a straight road with a stationary
  obstacle in the ego lane at a near or far distance; one field, one metric, its own report
  rows and figure) runs through ``aidm run`` (in this process, ``--jobs 0``: a kind registered
  at run time is known only to the process that registered it), its field is in the stored
  summary rows, and ``aidm report`` shows its metric, its section and its figure.
- The layers: nothing below the registry imports it at module level (``aidm.analysis.summaries``
  is the row's dispatcher; ``aidm.analysis.statistics`` imports it on use), and the kind modules
  import neither the experiment layer nor the plotting code (figures are named as strings).
"""

from __future__ import annotations

import ast
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from conftest import tiny_overrides_toml
from aidm import scenario_kinds as K
from aidm.analysis import statistics as S
from aidm.analysis import summaries
from aidm.experiments import store

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "aidm"

# ----------------------------------------------------------------------------- today's tables

SCHEMA_BEFORE = [
    ("run_key", pa.string()), ("spec", pa.string()), ("scenario", pa.string()), ("scenario_variant", pa.string()),
    ("speed", pa.float64()), ("gap", pa.float64()), ("variant", pa.string()), ("param_set", pa.string()),
    ("repetition", pa.int64()), ("seed", pa.int64()), ("status", pa.string()), ("error", pa.string()),
    ("outcome", pa.string()), ("brake_rt", pa.float64()), ("steer_rt", pa.float64()), ("brake_onset", pa.float64()),
    ("perception_delay", pa.float64()), ("detection_prediction", pa.float64()), ("first_replan_after_onset", pa.float64()),
    ("min_acceleration", pa.float64()), ("brake_rt_fit", pa.float64()), ("decel_slope", pa.float64()),
    ("inverse_ttc_at_brake", pa.float64()), ("collided", pa.bool_()), ("departed", pa.bool_()), ("wall_s", pa.float64()),
    ("version", pa.string()), ("run_id", pa.string()), ("model_fingerprint", pa.string()), ("config_json", pa.string()),
]
"""The hand-written SUMMARY_SCHEMA of aidm.experiments.store before the registry."""
UNITS_BEFORE = {
    "speed": "m/s", "gap": "s", "brake_rt": "s", "steer_rt": "s", "brake_onset": "s", "perception_delay": "s",
    "detection_prediction": "s", "first_replan_after_onset": "s", "min_acceleration": "m/s^2", "brake_rt_fit": "s",
    "decel_slope": "m/s^2", "inverse_ttc_at_brake": "1/s", "wall_s": "s",
}
METRICS_BEFORE = {
    "I_rt": ("I_Δ: brake RT vs time gap", "s"),
    "I_decel": ("I_a: min. acceleration vs inverse TTC", "m/s²"),
    "I_decel_slope": ("I_a (fitted slope) vs inverse TTC", "m/s²"),
    "JSD_lateral": ("D_JS lateral-incursion outcomes", "bits"),
    "W_lateral": ("W lateral-incursion RTs", "s"),
    "JSD_intersection": ("D_JS intersection outcomes", "bits"),
    "W_intersection": ("W intersection RTs", "s"),
}


def test_generated_schema_is_todays_column_by_column():
    schema = store.summary_schema()
    assert [(f.name, f.type) for f in schema] == SCHEMA_BEFORE
    assert schema.equals(pa.schema(SCHEMA_BEFORE))
    assert store.SUMMARY_SCHEMA.equals(pa.schema(SCHEMA_BEFORE))
    assert store.SUMMARY_COLUMNS == tuple(n for n, _ in SCHEMA_BEFORE)
    assert store.UNITS == UNITS_BEFORE and list(store.UNITS) == list(UNITS_BEFORE)  # the metadata's key order too
    assert summaries.MEASUREMENT_FIELDS == (
        "scenario", "scenario_variant", "speed", "gap", "outcome", "brake_rt", "steer_rt", "brake_onset", "perception_delay",
        "detection_prediction", "first_replan_after_onset", "min_acceleration", "brake_rt_fit", "decel_slope",
        "inverse_ttc_at_brake", "collided", "departed")
    assert {f.name for f in store.BOOKKEEPING_FIELDS} == K.RESERVED


def test_registry_tables_of_the_builtin_kinds():
    assert K.names() == ("front-to-rear", "lateral-incursion", "intersection", "benign", "blocked-escape", "cut-in-with-lead", "custom",
                         "occluded-crossing")
    assert summaries.SCENARIO_KINDS == K.names()
    assert dict(K.METRICS) == METRICS_BEFORE and list(K.METRICS) == list(METRICS_BEFORE)
    assert dict(K.PAPER_FULL_MODEL) == {"I_rt": (0.02, 0.01), "I_decel": (0.50, 0.06), "W_lateral": (0.46, None),
                                        "JSD_intersection": (0.02, None), "W_intersection": (0.38, None)}
    assert K.scenario_variants() == {"lateral-incursion": ("steep", "medium", "shallow"), "intersection": ("rs", "rns"),
                                     "blocked-escape": ("none", "alongside", "approaching"),
                                     "occluded-crossing": ("present", "absent")}
    from aidm.world import scenarios_lib

    assert K.builders() == scenarios_lib.SCENARIOS  # the world's table of the paper's builders agrees
    from aidm.experiments.gsa import METRIC_SCENARIO

    assert dict(METRIC_SCENARIO) == {"I_rt": "front-to-rear", "I_decel": "front-to-rear", "I_decel_slope": "front-to-rear",
                                     "W_lateral": "lateral-incursion", "JSD_intersection": "intersection",
                                     "W_intersection": "intersection"}


def test_recognition_from_the_scenario_name():
    for name, kind, variant in (("front-to-rear", "front-to-rear", None), ("lateral-incursion-steep", "lateral-incursion", "steep"),
                                ("intersection-rns", "intersection", "rns"), ("benign", "benign", None),
                                ("cut-in", "custom", None), ("front-to-rear-2", "custom", None)):
        k = K.kind_of(name)
        assert k.name == kind and summaries.scenario_kind(SimpleNamespace(name=name)) == kind
        assert summaries.describe_scenario(SimpleNamespace(name=name, condition={}))["scenario_variant"] == variant
    rebuilt = K.build_from_name("intersection-rns", {"speed": 16.33}, n_steps=1)
    assert rebuilt.name == "intersection-rns" and rebuilt.ego.v == 16.33 and rebuilt.n_steps == 1
    with pytest.raises(ValueError, match="no builder"):
        K.build_from_name("cut-in")
    with pytest.raises(ValueError, match="unknown lateral-incursion variant 'sideways'"):
        K.build_from_name("lateral-incursion-sideways")


# ----------------------------------------------------------------------------- refusals


def _measure_nothing(trace, scenario):
    return {}


def _kind(name="toy-refused", **kw):
    kw.setdefault("names", (name,))
    return K.ScenarioKind(name=name, description="a kind the registry must refuse", measure=_measure_nothing, **kw)


@pytest.mark.parametrize("kind, message", [
    (lambda: _kind("front-to-rear", names=("x-front",)), "scenario kind 'front-to-rear' is already registered"),
    (lambda: _kind(fields=(K.Field("brake_onset", str, None, "clashes in type"),)),
     "field 'brake_onset' is declared as str [-], but scenario kind 'front-to-rear' declares it as float [s]"),
    (lambda: _kind(fields=(K.Field("brake_onset", float, "ms", "clashes in unit"),)),
     "field 'brake_onset' is declared as float [ms], but scenario kind 'front-to-rear' declares it as float [s]"),
    (lambda: _kind(fields=(K.Field("outcome", float, None, "clashes with a common field"),)),
     "field 'outcome' is declared as float [-], but the common fields declare it as str [-]"),
    (lambda: _kind(fields=(K.Field("seed", int, None, "the store's"),)), "field 'seed' is a column of the results store itself"),
    (lambda: _kind(fields=(K.Field("speed", float, "m/s", "a description column"),)), "field 'speed' is a description column"),
    (lambda: _kind(metrics=(K.Metric("I_rt", "again", "s"),), compute_metrics=lambda rows, **kw: {}),
     "metric 'I_rt' is already declared by scenario kind 'front-to-rear'"),
    (lambda: _kind(names=(), prefixes=("intersection-",)), "prefix 'intersection-' already recognised by scenario kind 'intersection'"),
    (lambda: _kind(names=("benign",)), "scenario name(s) benign already recognised by scenario kind 'benign'"),
    (lambda: _kind(names=(), fallback=True), "scenario kind 'custom' is already the fallback"),
])
def test_register_refuses_clashes_with_a_clear_error(kind, message):
    before = K.names()
    with pytest.raises(K.RegistryError) as err:
        K.register(kind())
    assert message in str(err.value), str(err.value)
    assert K.names() == before  # nothing half-registered


@pytest.mark.parametrize("build, message", [
    (lambda: K.Field("min gap", float, "m", "not an identifier"), "must be an identifier"),
    (lambda: K.Field("gap_list", list, None, "not a column type"), "type must be one of float, int, str, bool"),
    (lambda: _kind(metrics=(K.Metric("toy_m", "m", "s"),)), "declares metrics but no compute_metrics"),
    (lambda: _kind(variants={"a": {}}), "declares variants but no builder"),
    (lambda: _kind(names=()), "needs names or prefixes"),
    (lambda: _kind(fields=(K.Field("a", float, None, "x"), K.Field("a", float, None, "y"))), "field 'a' declared twice"),
    (lambda: K.Descriptive("x", "%", "mean", "outcome"), "statistic must be 'share' or 'median'"),
])
def test_malformed_declarations_are_refused(build, message):
    with pytest.raises(K.RegistryError, match=message):
        build()


def _fake_trace(collided=False, departed=False):
    return SimpleNamespace(collided=np.array([False, collided]), departed=np.array([False, departed]))


@pytest.fixture
def register_temporarily():
    """Register kinds for one test and remove them afterwards, whatever happens."""
    added: list[str] = []

    def add(kind):
        K.register(kind)
        added.append(kind.name)
        return kind

    yield add
    for name in added:
        if name in K.names():
            K.unregister(name)


def test_summarise_refuses_undeclared_fields_and_stores_declared_types(register_temporarily):
    register_temporarily(K.ScenarioKind(
        name="toy-typed", description="typed values", names=("toy-typed",),
        fields=(K.Field("toy_count", int, None, "a count"), K.Field("toy_value", float, "m", "a length")),
        measure=lambda trace, sc: {"toy_count": np.int64(3), "toy_value": float("nan"), "outcome": "none", "collided": np.bool_(True)}))
    row = summaries.summarise(_fake_trace(), SimpleNamespace(name="toy-typed", condition={"speed": np.float32(2.5)}))
    assert row["toy_count"] == 3 and type(row["toy_count"]) is int
    assert row["toy_value"] is None  # NaN is stored as null
    assert row["collided"] is True and row["departed"] is False  # the kind's value; the trace's flag
    assert row["speed"] == 2.5 and row["brake_onset"] is None and row["scenario"] == "toy-typed"
    assert list(row) == list(summaries.MEASUREMENT_FIELDS) and "toy_value" in store.SUMMARY_COLUMNS

    register_temporarily(K.ScenarioKind(name="toy-sloppy", description="returns a field it does not declare",
                                        names=("toy-sloppy",), measure=lambda trace, sc: {"mystery": 1.0}))
    with pytest.raises(ValueError, match="scenario kind 'toy-sloppy': measure\\(\\) returned undeclared field\\(s\\) mystery"):
        summaries.summarise(_fake_trace(), SimpleNamespace(name="toy-sloppy"))


def test_unregistered_kinds_leave_todays_tables(register_temporarily):
    register_temporarily(K.ScenarioKind(name="toy-extra", description="x", names=("toy-extra",), measure=_measure_nothing,
                                        fields=(K.Field("toy_extra", float, "s", "x"),)))
    assert "toy_extra" in store.summary_columns()
    K.unregister("toy-extra")
    assert [(f.name, f.type) for f in store.summary_schema()] == SCHEMA_BEFORE
    with pytest.raises(KeyError, match="no scenario kind 'toy-extra' is registered"):
        K.unregister("toy-extra")


# ----------------------------------------------------------------------------- the toy kind, end to end


def obstacle(variant: str = "far", *, speed: float = 10.0, n_steps: int = 15, dt: float = 0.2):
    """A straight two-lane road with a stationary vehicle in the ego lane, ``near`` (25 m
    ahead, centre to centre) or ``far`` (45 m)."""
    from aidm.world.geometry import LANE_WIDTH
    from aidm.world.norms import LaneNorm
    from aidm.world.road import Lane, StraightRoad
    from aidm.world.scenario import Scenario, VehicleInit
    from aidm.world.scripts import ConstantScript

    distance = {"near": 25.0, "far": 45.0}[variant]
    road = StraightRoad(lanes=(Lane(centre_y=0.0, direction=1), Lane(centre_y=LANE_WIDTH, direction=1)))
    return Scenario(name=f"toy-obstacle-{variant}", dt=dt, n_steps=n_steps, road=road, ego=VehicleInit(v=speed),
                    other=VehicleInit(x=distance, v=0.0), other_script=ConstantScript(), other_norms=(LaneNorm(),),
                    onset_time=0.0, condition={"speed": speed})


def toy_measure(trace, scenario):
    from aidm.world.geometry import VEHICLE_LENGTH

    gap = trace.other[:, 0] - trace.ego[:, 0] - VEHICLE_LENGTH
    return {"toy_min_gap": float(np.min(gap)), "outcome": "collision" if bool(np.any(trace.collided)) else "stopped_short"}


TOY_METRIC = K.Metric("toy_gap", "toy: mean minimum gap to the obstacle", "m", human="none (a toy)")


def toy_metrics(rows, *, rng, n_samples):
    gaps = [r["toy_min_gap"] for r in S.ok_rows(rows, "toy-obstacle") if r.get("toy_min_gap") is not None]
    if not gaps:
        return {"toy_gap": S.missing_metric("toy_gap", TOY_METRIC.label, TOY_METRIC.unit, 0, "no toy runs")}
    return {"toy_gap": S.MetricResult(key="toy_gap", label=TOY_METRIC.label, unit=TOY_METRIC.unit, mean=float(np.mean(gaps)),
                                      sd=float(np.std(gaps)), n=len(gaps))}


def toy_figures(rows, metrics, variant):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 2))
    FigureCanvasAgg(fig)
    fig.add_subplot().bar(range(len(rows)), [r.get("toy_min_gap") or 0.0 for r in rows])
    return [(fig, "toy obstacle gaps", "toy: minimum gap per run")]


TOY = K.ScenarioKind(
    name="toy-obstacle", description="a stationary obstacle ahead in the ego lane", prefixes=("toy-obstacle-",),
    builder=obstacle, variants={"near": {"variant": "near"}, "far": {"variant": "far"}}, default_variant="far",
    measure=toy_measure, fields=(K.Field("toy_min_gap", float, "m", "minimum bumper-to-bumper distance to the obstacle"),),
    outcomes=("collision", "stopped_short"), metrics=(TOY_METRIC,), compute_metrics=toy_metrics,
    report_title="Toy obstacle",
    report_rows=lambda: [K.Descriptive("median minimum gap (toy)", "m", "median", "toy_min_gap", what="toy runs")],
    figures=toy_figures, module=__name__,
)

TINY_SPEC = """
name = "toy"
n_steps = 15
""" + tiny_overrides_toml() + """

[[blocks]]
scenario = "toy-obstacle"
[blocks.grid]
variant = ["near", "far"]
"""


def test_a_toy_kind_runs_through_aidm_run_into_the_store_and_the_report(tmp_path, register_temporarily):
    from aidm.cli import app

    register_temporarily(TOY)
    spec = tmp_path / "toy.toml"
    spec.write_text(TINY_SPEC)
    results, report = tmp_path / "results", tmp_path / "report.html"
    runner = CliRunner()
    done = runner.invoke(app, ["run", str(spec), "--results", str(results), "--jobs", "0"])
    assert done.exit_code == 0, done.output + str(done.exception)

    files = sorted((results / "summaries").glob("*.parquet"))
    assert len(files) == 2
    rows = [pq.read_table(f).to_pylist()[0] for f in files]
    assert {r["scenario"] for r in rows} == {"toy-obstacle"} and {r["scenario_variant"] for r in rows} == {"near", "far"}
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    gaps = {r["scenario_variant"]: r["toy_min_gap"] for r in rows}
    assert all(isinstance(g, float) and math.isfinite(g) for g in gaps.values()) and gaps["near"] < gaps["far"]
    assert all(r["speed"] == 10.0 and r["brake_onset"] is None for r in rows)
    table = pq.read_table(files[0])
    assert table.schema.field("toy_min_gap").type == pa.float64()
    assert b'"toy_min_gap": "m"' in table.schema.metadata[b"aidm.units"]

    shown = runner.invoke(app, ["report", "--results", str(results), "--out", str(report)])
    assert shown.exit_code == 0, shown.output + str(shown.exception)
    text = report.read_text(encoding="utf-8")
    assert TOY_METRIC.label in text and "none (a toy)" in text  # the metric's row in the fit table
    assert "Toy obstacle" in text and "median minimum gap (toy)" in text  # its section of descriptive rows
    assert 'alt="toy obstacle gaps"' in text  # its figure
    assert "toy-obstacle" in text  # the run counts
    # without --out the report goes into the results folder, where `aidm reproduce` puts it
    default = runner.invoke(app, ["report", "--results", str(results)])
    assert default.exit_code == 0, default.output + str(default.exception)
    assert (results / "report.html").is_file() and "Toy obstacle" in (results / "report.html").read_text(encoding="utf-8")


# ----------------------------------------------------------------------------- layers


def _imports(path: Path, module_level_only: bool) -> set[str]:
    tree = ast.parse(path.read_text())
    nodes = tree.body if module_level_only else list(ast.walk(tree))
    out = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def test_layers_around_the_registry():
    below = [p for d in ("world", "agent", "sim") for p in (SRC / d).rglob("*.py")]
    below += [p for p in (SRC / "analysis").glob("*.py") if p.name != "summaries.py"]
    for path in below:
        assert not any(m.startswith("aidm.scenario_kinds") for m in _imports(path, module_level_only=True)), path
    for path in (SRC / "world").rglob("*.py"):  # the world knows nothing of the registry, not even on use
        assert not any(m.startswith("aidm.scenario_kinds") for m in _imports(path, module_level_only=False)), path
    for path in (SRC / "scenario_kinds").glob("*.py"):
        above = [m for m in _imports(path, module_level_only=False)
                 if m.startswith(("aidm.experiments", "aidm.viz", "aidm.cli", "aidm.gym", "aidm.integrations"))]
        assert not above, (path, above)
