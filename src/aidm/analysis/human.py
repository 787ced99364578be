"""The human reference data of the paper, shipped with the package (``aidm/data/human``).

Every CSV there starts with ``#`` comment lines saying where its numbers come from; they are
kept verbatim as ``provenance`` on whatever this module returns, and the folder's README is
available as ``readme()``. Files are read through ``importlib.resources`` (they work from a
wheel or a zip as well as from a source checkout), with the same ``comment='#'`` rule as
pandas: a line starting with ``#`` is a comment.

Missing numbers are never invented. Where the paper's comparison needs a human number that
the data do not hold, the function returns a value whose ``counts``/``value`` is ``None`` and
whose ``reason`` says why (``MISSING`` lists them all):

- the lateral-incursion outcome counts are not data: the shipped
  ``odli_human_outcome_bounds.csv`` is an envelope inferred from the paper's qualitative
  statements (``lateral_incursion_outcome_bounds``, flagged ``is_data = False``);
- the intersection split of the avoided trials into steering and braking;
- the coefficients of the two front-to-rear lines as published: the shipped lines are
  *back-calculated* (medium / medium-low confidence), which ``HumanLine.confidence`` and
  ``HumanLine.provenance`` say;
- the number of responders behind each RT percentile set (``RTPercentiles.n_responders`` is
  ``None``; the number of participants of the variant is given).

The ``pseudo_sample`` of an RT percentile set is how the fit statistics turn five
percentiles into a sample (the per-trial RTs are not shipped); see its docstring.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

PACKAGE_DIR = ("data", "human")
PERCENTILE_COLUMNS = ("p0", "p25", "p50", "p75", "p100")
PERCENTILE_PROBS = (0.0, 0.25, 0.5, 0.75, 1.0)

MISSING: dict[str, str] = {
    "lateral_incursion_outcome_counts": (
        "The human outcome counts of the lateral-incursion study (Johnson et al. 2025) are not "
        "published in the paper or its Source Data; the shipped shares are an envelope inferred "
        "from qualitative statements, not data. D_JS for this scenario cannot be computed."
    ),
    "intersection_avoidance_split": (
        "The human split of the avoided intersection trials into steering and braking is not "
        "available (only collided / avoided of 26 first exposures)."
    ),
    "front_to_rear_line_coefficients": (
        "The published coefficients of the two front-to-rear human lines are not stated in any "
        "source; the shipped lines are back-calculated from the paper's Source Data fit table."
    ),
    "rt_percentile_responders": (
        "The number of responders behind each human RT percentile set is not given; the "
        "number of participants of the variant is used."
    ),
}


@dataclass(frozen=True)
class Table:
    """One shipped CSV: ``rows`` as dicts of strings, the ``#`` lines as ``provenance``."""

    name: str
    columns: tuple[str, ...]
    rows: tuple[dict[str, str], ...]
    provenance: tuple[str, ...]


def _resource(name: str):
    return resources.files("aidm").joinpath(*PACKAGE_DIR, name)


@lru_cache(maxsize=None)
def load_table(name: str) -> Table:
    """Read ``aidm/data/human/<name>`` (comment lines kept as provenance, without the ``#``)."""
    text = _resource(name).read_text(encoding="utf-8")
    comments, body = [], []
    for line in text.splitlines():
        if line.lstrip().startswith("#"):
            comments.append(line.lstrip()[1:].strip())
        elif line.strip():
            body.append(line)
    reader = csv.DictReader(io.StringIO("\n".join(body)))
    rows = tuple(dict(r) for r in reader)
    return Table(name=name, columns=tuple(reader.fieldnames or ()), rows=rows, provenance=tuple(comments))


def readme() -> str:
    """The provenance note shipped beside the data (``data/human/README.md``)."""
    return _resource("README.md").read_text(encoding="utf-8")


def files() -> list[str]:
    """Names of the shipped CSV files."""
    return sorted(p.name for p in resources.files("aidm").joinpath(*PACKAGE_DIR).iterdir() if p.name.endswith(".csv"))


def _participants(text: str) -> tuple[int, int]:
    """'26' -> (26, 26); '21-22' -> (21, 22)."""
    lo, _, hi = text.partition("-")
    return int(lo), int(hi or lo)


# --- front-to-rear lines ------------------------------------------------------------------


@dataclass(frozen=True)
class HumanLine:
    """y = intercept + slope * x on the support [x_min, x_max] (front-to-rear human lines).

    ``y_at_x_min_range`` / ``y_at_x_max_range`` are the feasible (lo, hi) ranges of the
    back-calculation; ``provenance`` holds the file's comment lines and its provenance column.
    """

    relation: str
    slope: float
    intercept: float
    x_min: float
    x_max: float
    x_definition: str
    x_unit: str
    y_definition: str
    y_unit: str
    source_study: str
    confidence: str
    y_at_x_min_range: tuple[float, float]
    y_at_x_max_range: tuple[float, float]
    provenance: tuple[str, ...] = field(default=())

    def __call__(self, x):
        """The line at x (array or scalar)."""
        return self.intercept + self.slope * np.asarray(x, dtype=float)

    @property
    def support(self) -> tuple[float, float]:
        return (self.x_min, self.x_max)


RT_VS_GAP = "brake_rt_vs_time_gap"
DECEL_VS_INVERSE_TTC = "decel_vs_inverse_ttc"


def front_to_rear_lines() -> dict[str, HumanLine]:
    """Both front-to-rear lines keyed by relation (``RT_VS_GAP``, ``DECEL_VS_INVERSE_TTC``)."""
    tab = load_table("front_to_rear_human_lines.csv")
    out = {}
    for r in tab.rows:
        f = lambda k: float(r[k])  # noqa: E731
        out[r["relation"]] = HumanLine(
            relation=r["relation"], slope=f("slope"), intercept=f("intercept"), x_min=f("x_min"), x_max=f("x_max"),
            x_definition=r["x_definition"], x_unit=r["x_unit"], y_definition=r["y_definition"], y_unit=r["y_unit"],
            source_study=r["source_study"], confidence=r["confidence"],
            y_at_x_min_range=(f("y_at_x_min_lo"), f("y_at_x_min_hi")),
            y_at_x_max_range=(f("y_at_x_max_lo"), f("y_at_x_max_hi")),
            provenance=tab.provenance + (f"provenance column: {r['provenance']}",),
        )
    return out


def rt_vs_gap_line() -> HumanLine:
    """Mean brake RT [s] vs initial bumper-to-bumper time gap [s] (Engström 2010), support 0.9-3.6 s."""
    return front_to_rear_lines()[RT_VS_GAP]


def decel_vs_inverse_ttc_line() -> HumanLine:
    """Minimum acceleration [m/s^2] vs inverse TTC at brake onset [1/s] (Markkula et al. 2016),
    support 0-1 1/s."""
    return front_to_rear_lines()[DECEL_VS_INVERSE_TTC]


# --- response-time percentiles ------------------------------------------------------------


@dataclass(frozen=True)
class RTPercentiles:
    """Human RT percentiles of one (scenario, variant, response) [s from the scenario onset]."""

    scenario: str
    variant: str
    response: str  # "brake" | "steer"
    probs: tuple[float, ...]
    values: tuple[float, ...]
    n_participants: tuple[int, int]  # (lo, hi) participants of the variant
    n_responders: int | None  # not given in the data (MISSING["rt_percentile_responders"])
    provenance: tuple[str, ...]

    @property
    def median(self) -> float:
        return float(np.interp(0.5, self.probs, self.values))

    def quantile(self, u) -> np.ndarray:
        """The piecewise-linear quantile function through the given percentiles."""
        return np.interp(np.asarray(u, dtype=float), self.probs, self.values)

    def pseudo_sample(self, n: int | None = None) -> np.ndarray:
        """(n,) a reconstructed sample of n trials: Q(i / (n - 1)), i = 0 .. n-1, with Q the
        piecewise-linear quantile function through the percentiles (n defaults to the lower
        participant count). Its numpy (type-7, linear) percentiles reproduce the given ones
        exactly when n - 1 is a multiple of 4 (n = 21) and to within the sample spacing
        otherwise; min and max are always exact. Our choice, because the per-trial RTs are not
        shipped: the fit statistics compare the model with this sample and resample it in the
        bootstrap like the human trials."""
        n = self.n_participants[0] if n is None else int(n)
        if n < 2:
            raise ValueError("a pseudo-sample needs n >= 2")
        return self.quantile(np.arange(n) / (n - 1))

    def box_stats(self, label: str | None = None) -> dict[str, Any]:
        """Stats for ``matplotlib.axes.Axes.bxp``: whiskers at p0 / p100, box p25-p75."""
        v = self.values
        return {"label": label or f"{self.variant} {self.response}", "whislo": v[0], "q1": v[1], "med": v[2],
                "q3": v[3], "whishi": v[4], "fliers": []}


SCENARIO_FILES = {
    "lateral-incursion": "odli_human_rt_percentiles.csv",
    "intersection": "intersection_human_rt_percentiles.csv",
}


def rt_percentiles(scenario: str) -> dict[tuple[str, str], RTPercentiles]:
    """{(variant, response): RTPercentiles} for ``lateral-incursion`` (steep/medium/shallow) or
    ``intersection`` (RS/RNS; variants returned lower-case, rs/rns, like the scenario files)."""
    if scenario not in SCENARIO_FILES:
        raise KeyError(f"no human RT percentiles for scenario {scenario!r}; known: {sorted(SCENARIO_FILES)}")
    tab = load_table(SCENARIO_FILES[scenario])
    out = {}
    for r in tab.rows:
        variant = r["variant"].lower()
        out[(variant, r["response"])] = RTPercentiles(
            scenario=scenario, variant=variant, response=r["response"], probs=PERCENTILE_PROBS,
            values=tuple(float(r[c]) for c in PERCENTILE_COLUMNS),
            n_participants=_participants(r["n_participants_in_variant"]), n_responders=None,
            provenance=tab.provenance,
        )
    return out


# --- outcomes -----------------------------------------------------------------------------


@dataclass(frozen=True)
class HumanOutcomes:
    """Human outcome counts of one (scenario, variant); ``counts`` is None when there are no
    data, and ``reason`` then says why."""

    scenario: str
    variant: str
    counts: dict[str, int] | None
    n: int | None
    reason: str | None
    provenance: tuple[str, ...] = ()

    @property
    def available(self) -> bool:
        return self.counts is not None

    def shares(self) -> dict[str, float] | None:
        if self.counts is None:
            return None
        total = sum(self.counts.values())
        return {k: v / total for k, v in self.counts.items()}


INTERSECTION_CATEGORIES = ("collision", "avoided")
"""The human intersection data only split collided / avoided (MISSING["intersection_avoidance_split"])."""
LATERAL_CATEGORIES = ("passed_left", "passed_right", "collision")


def intersection_outcomes() -> dict[str, HumanOutcomes]:
    """{'rs' | 'rns': counts of ``collision`` and ``avoided`` among 26 first exposures}."""
    tab = load_table("intersection_human_outcomes.csv")
    out = {}
    for r in tab.rows:
        v = r["variant"].lower()
        out[v] = HumanOutcomes(
            scenario="intersection", variant=v,
            counts={"collision": int(r["n_collided"]), "avoided": int(r["n_avoided"])},
            n=int(r["n_participants"]), reason=None, provenance=tab.provenance + (r["note"],),
        )
    return out


def lateral_incursion_outcomes() -> dict[str, HumanOutcomes]:
    """{'steep' | 'medium' | 'shallow': counts None} with the reason (no human counts exist in
    the shipped data); the inferred envelope is ``lateral_incursion_outcome_bounds``."""
    tab = load_table("odli_human_outcome_bounds.csv")
    return {
        r["variant"]: HumanOutcomes(
            scenario="lateral-incursion", variant=r["variant"], counts=None, n=None,
            reason=MISSING["lateral_incursion_outcome_counts"], provenance=tab.provenance,
        )
        for r in tab.rows
    }


@dataclass(frozen=True)
class OutcomeBounds:
    """An inferred (min, max) envelope of outcome shares: NOT data (``is_data`` is False)."""

    variant: str
    shares: dict[str, tuple[float, float]]
    n_participants: tuple[int, int]
    confidence: str
    provenance: tuple[str, ...]
    is_data: bool = False


def lateral_incursion_outcome_bounds() -> dict[str, OutcomeBounds]:
    """The sanity envelope of ``odli_human_outcome_bounds.csv`` keyed like ``LATERAL_CATEGORIES``
    (toward the opposite lane = passed_left, toward the shoulder = passed_right)."""
    tab = load_table("odli_human_outcome_bounds.csv")
    names = {"passed_left": "toward_opposite_lane", "passed_right": "toward_shoulder", "collision": "collision"}
    return {
        r["variant"]: OutcomeBounds(
            variant=r["variant"],
            shares={k: (float(r[f"share_{c}_min"]), float(r[f"share_{c}_max"])) for k, c in names.items()},
            n_participants=_participants(r["n_participants"]), confidence=r["confidence"], provenance=tab.provenance,
        )
        for r in tab.rows
    }
