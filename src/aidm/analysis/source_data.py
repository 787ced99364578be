"""The paper's Source Data shipped with the package (``aidm/data/source_data``, README there).

Two kinds of files, both the released model's own output:

- ``fig6_points(setting, outcome)``: the per-run points behind the paper's Fig. 6
  front-to-rear panels (setting 7 = full model, 5 = without epistemic value; one file per
  outcome class). ``Fig6Points`` holds (n,) arrays ``gap`` [s] (the measured initial time gap
  ``tgp``), ``rt`` [s after the lead's onset], ``inverse_ttc`` [1/s], ``a_min`` [m/s^2] and
  ``speed`` [m/s].
- ``deposit_rewards(exp)``: the per-step expected-free-energy components and evidence of the
  two deposited front-to-rear example runs (experiment 22: 15 m/s, 3.0 s gap; experiment 4:
  25 m/s, 1.0 s gap; numbering of ``aidm/data/targets/front_to_rear_baseline.csv``).
  ``DepositRewards`` holds per row (R,) arrays; every value is already multiplied by the
  accumulation rate lambda. A repeated time marks a re-plan: that row is the new plan's, with
  evidence 0, and the row before it is the extended plan whose evidence crossed 1.

``deposit_targets(name)`` reads the deposit's per-condition target tables (``aidm/data/targets``),
which the scenario kinds' report rows and figures compare with.

Files are read through ``importlib.resources`` (they work from a wheel as from a checkout).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import numpy as np

FIG6_SETTINGS = {7: "full", 5: "no-epistemic"}
"""Model settings with a Fig. 6 extraction: the deposit's number -> our variant name."""
FIG6_FILES = {(7, "brake"), (7, "collision"), (5, "brake"), (5, "brake_steer")}
"""(setting, outcome) pairs that exist (the full model's brake_steer file is missing)."""
DEPOSIT_RUNS = {22: ("Exp_22-case=2", 15.0, 3.0), 4: ("Exp_4-case=14", 25.0, 1.0)}
"""Experiment number -> (file stem, speed [m/s], bumper-to-bumper gap [s]) of the two
deposited example runs with per-step components."""
REWARD_COMPONENTS = ("v_ego", "a_ego", "w_ego", "y_ego", "theta_ego", "gaze", "collision")
"""The deposit's pragmatic components, in the order of ``aidm.agent.preferences.COMPONENTS``
(speed, effort, steering, lateral, heading, gaze, collision_safety)."""


def deposit_targets(name: str) -> list[dict[str, str]]:
    """The rows of a per-condition target table of the deposit (``aidm/data/targets/<name>``,
    e.g. ``front_to_rear_baseline.csv``; ``#`` lines are comments), values as strings."""
    text = resources.files("aidm").joinpath("data", "targets", name).read_text(encoding="utf-8")
    return list(csv.DictReader(io.StringIO("\n".join(line for line in text.splitlines() if not line.startswith("#")))))


def _read(*parts: str) -> list[dict[str, str]]:
    node = resources.files("aidm").joinpath("data", "source_data", *parts)
    return list(csv.DictReader(io.StringIO(node.read_text(encoding="utf-8"))))


@dataclass(frozen=True)
class Fig6Points:
    """Per-run Fig. 6 points of one (setting, outcome) file; arrays (n,)."""

    setting: int
    outcome: str
    gap: np.ndarray
    rt: np.ndarray
    inverse_ttc: np.ndarray
    a_min: np.ndarray
    speed: np.ndarray

    def __len__(self) -> int:
        return int(self.gap.size)


@lru_cache(maxsize=None)
def fig6_points(setting: int, outcome: str) -> Fig6Points:
    """The deposit's Fig. 6 front-to-rear points of ``setting`` (7 or 5) and ``outcome``
    (``brake``, ``brake_steer``, ``collision``). Raises KeyError for a file the extraction
    does not have."""
    if (setting, outcome) not in FIG6_FILES:
        raise KeyError(f"the Source Data extraction has no Fig. 6 file for setting {setting}, outcome {outcome!r}; "
                       f"available: {sorted(FIG6_FILES)}")
    rows = _read("Figure_6-Source_data", "Rear", f"RT_over_Initial_time_gap_{setting}_{outcome}.csv")
    col = lambda k: np.array([float(r[k]) for r in rows])  # noqa: E731
    return Fig6Points(setting, outcome, col("tgp"), col("rt"), col("inv_ttc"), col("a_min"), col("vel"))


@dataclass(frozen=True)
class DepositRewards:
    """Per-step components of one deposited run; arrays (R,), R rows (a re-plan step has two
    rows, the extended plan's and the new plan's). All values are lambda-scaled."""

    exp: int
    speed: float
    gap: float
    t: np.ndarray
    components: np.ndarray  # (R, 7) in REWARD_COMPONENTS order
    epistemic: np.ndarray
    pragmatic: np.ndarray  # sum of the 7 components: the evidence increment of that row
    evidence: np.ndarray
    replan_row: np.ndarray  # bool: the new plan's row of a re-plan step (evidence reset to 0)

    @property
    def replan_times(self) -> np.ndarray:
        """Times of the re-plans [s]."""
        return self.t[self.replan_row]

    def increments(self) -> np.ndarray:
        """(T,) the evidence increment of the plan being followed at each step (the rows that
        are not a re-plan's new-plan row), lambda-scaled."""
        return self.pragmatic[~self.replan_row]

    def step_times(self) -> np.ndarray:
        """(T,) the times of ``increments``."""
        return self.t[~self.replan_row]


@lru_cache(maxsize=None)
def deposit_rewards(exp: int) -> DepositRewards:
    """The per-step components of deposited run ``exp`` (22 or 4; ``DEPOSIT_RUNS``)."""
    if exp not in DEPOSIT_RUNS:
        raise KeyError(f"no per-step components for experiment {exp}; available: {sorted(DEPOSIT_RUNS)}")
    stem, speed, gap = DEPOSIT_RUNS[exp]
    rows = _read("Figure_3-Source_data", "States", f"{stem}-Rewards.csv")
    t = np.round(np.array([float(r["t"]) for r in rows]), 6)
    repeat = np.zeros(t.size, dtype=bool)
    repeat[1:] = np.isclose(t[1:], t[:-1])
    return DepositRewards(
        exp=exp, speed=speed, gap=gap, t=t,
        components=np.array([[float(r[k]) for k in REWARD_COMPONENTS] for r in rows]),
        epistemic=np.array([float(r["Epistemic"]) for r in rows]),
        pragmatic=np.array([float(r["Pragmatic"]) for r in rows]),
        evidence=np.array([float(r["evidence"]) for r in rows]),
        replan_row=repeat,
    )
