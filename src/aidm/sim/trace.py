"""Per-step record of one run, and its Parquet form.

Arrays are indexed by step k = 0 .. T-1 at time t_k = k dt (state *at* t_k, the action the
driver chose at t_k and applied over [t_k, t_k + dt]). Parquet: one row per step, named
columns, units in the schema metadata; the predicted particle sets are optional (one row per
step holding a list column).
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from aidm.agent.preferences import COMPONENTS

STATE_NAMES = ("x", "y", "theta", "delta", "v")
UNITS = {
    "t": "s", "x": "m", "y": "m", "theta": "rad", "delta": "rad", "v": "m/s", "a": "m/s^2",
    "omega": "rad/s", "surprise": "nats", "evidence": "-", "component": "nats (log-preference, summed over H, mean over N)",
}


@dataclass
class Trace:
    """One closed-loop run. Shapes: T steps, H horizon, N particles."""

    t: np.ndarray  # (T,)
    ego: np.ndarray  # (T, 5) true ego state at t_k
    other: np.ndarray  # (T, 7) true OV state (with its backward-looking a, omega)
    action: np.ndarray  # (T, 2) executed a, omega over [t_k, t_k + dt]
    surprise: np.ndarray  # (T,)
    evidence: np.ndarray  # (T,) after accumulation, before reset
    replanned: np.ndarray  # (T,) bool
    components_reference: np.ndarray  # (T, 8)
    components_executed: np.ndarray  # (T, 8)
    belief_mean: np.ndarray  # (T, 12)
    belief_sd: np.ndarray  # (T, 12)
    collided: np.ndarray  # (T,) bool, boxes overlap at t_k
    departed: np.ndarray  # (T,) bool, ego body across a road edge at t_k
    predicted_ov_xy: np.ndarray  # (T, H, N, 2)
    planned_ego: np.ndarray  # (T, H, 5)
    belief_particles: np.ndarray | None = None  # (T, N, 12), optional
    meta: dict[str, Any] = field(default_factory=dict)
    timing: dict[str, list[float]] = field(default_factory=dict)
    others: np.ndarray | None = None  # (T, K, 7) every other vehicle (Scenario.others; ``other`` is others[:, 0])

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else float(self.meta.get("dt", 0.2))

    def columns(self) -> dict[str, np.ndarray]:
        cols: dict[str, np.ndarray] = {"t": self.t}
        for i, n in enumerate(STATE_NAMES):
            cols[f"ego_{n}"] = self.ego[:, i]
        for i, n in enumerate(STATE_NAMES + ("a", "omega")):
            cols[f"other_{n}"] = self.other[:, i]
        if self.others is not None:
            for k in range(1, self.others.shape[1]):  # vehicle 0 is other_*
                for i, n in enumerate(STATE_NAMES + ("a", "omega")):
                    cols[f"other{k}_{n}"] = self.others[:, k, i]
        cols["ego_a"] = self.action[:, 0]
        cols["ego_omega"] = self.action[:, 1]
        cols["surprise"] = self.surprise
        cols["evidence"] = self.evidence
        cols["replanned"] = self.replanned
        cols["collided"] = self.collided
        cols["departed"] = self.departed
        for i, c in enumerate(COMPONENTS):
            cols[f"pragmatic_ref_{c}"] = self.components_reference[:, i]
            cols[f"pragmatic_{c}"] = self.components_executed[:, i]
        names = [f"ego_{n}" for n in STATE_NAMES] + [f"other_{n}" for n in STATE_NAMES + ("a", "omega")]
        for i, n in enumerate(names):
            cols[f"belief_mean_{n}"] = self.belief_mean[:, i]
            cols[f"belief_sd_{n}"] = self.belief_sd[:, i]
        return cols

    def to_parquet(self, path: str | os.PathLike, particles: bool = False, plan: bool = False) -> Path:
        """Write atomically (temporary file in the same folder, then rename).

        ``particles``: also the predicted OV particles (T, H, N, 2), the planned ego
        trajectories (T, H, 5) and the belief particles where held (metadata
        ``aidm.particle_shape`` = [H, N, 2]); large (N x H points per step). ``plan``: the
        planned ego trajectories alone (metadata ``aidm.plan_shape`` = [H, 5]; 5 H numbers per
        step), enough for ``aidm animate`` to draw the plan. Without either the file holds the
        columns of ``columns()`` only (what a sweep stores)."""
        cols = self.columns()
        table = pa.table({k: pa.array(np.asarray(v)) for k, v in cols.items()})
        if particles:
            flat = self.predicted_ov_xy.reshape(len(self.t), -1)
            table = table.append_column("predicted_ov_xy", pa.array(list(flat), type=pa.list_(pa.float64())))
        if particles or plan:
            table = table.append_column("planned_ego", pa.array(list(self.planned_ego.reshape(len(self.t), -1)), type=pa.list_(pa.float64())))
        if particles and self.belief_particles is not None:
            table = table.append_column("belief_particles", pa.array(list(self.belief_particles.reshape(len(self.t), -1)), type=pa.list_(pa.float64())))
        units = {k: _unit_of(k) for k in table.column_names}
        md = {b"aidm.units": json.dumps(units).encode(), b"aidm.meta": json.dumps(self.meta, default=str).encode()}
        if particles:
            md[b"aidm.particle_shape"] = json.dumps(list(self.predicted_ov_xy.shape[1:])).encode()
        if particles or plan:
            md[b"aidm.plan_shape"] = json.dumps(list(self.planned_ego.shape[1:])).encode()
        table = table.replace_schema_metadata(md)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".parquet")
        os.close(fd)
        try:
            pq.write_table(table, tmp)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual mode
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path


def _unit_of(col: str) -> str:
    if col.startswith("pragmatic"):
        return UNITS["component"]
    for key in ("omega", "theta", "delta", "x", "y", "v", "a"):
        if col.endswith("_" + key):
            return UNITS[key]
    return UNITS.get(col, "-")


def read_parquet(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Columns and metadata of a trace file."""
    table = pq.read_table(path)
    md = table.schema.metadata or {}
    meta = json.loads(md.get(b"aidm.meta", b"{}"))
    meta["units"] = json.loads(md.get(b"aidm.units", b"{}"))
    return {c: table.column(c).to_numpy(zero_copy_only=False) for c in table.column_names}, meta


def from_columns(cols: dict[str, np.ndarray], meta: dict[str, Any] | None = None) -> Trace:
    """The ``Trace`` of the columns of ``Trace.columns()`` (e.g. ``read_parquet``'s), for
    measuring a stored run again with the current analysis code. Predicted particles and
    planned trajectories are not in the columns: they come back as (T, 1, 1, 2) and (T, 1, 5)
    zeros unless the file holds them (``to_parquet(particles=True)``; then not restored)."""
    f = lambda name: np.asarray(cols[name], dtype=float)  # noqa: E731
    T = len(cols["t"])
    ego = np.stack([f(f"ego_{n}") for n in STATE_NAMES], axis=1)
    other = np.stack([f(f"other_{n}") for n in STATE_NAMES + ("a", "omega")], axis=1)
    action = np.stack([f("ego_a"), f("ego_omega")], axis=1)
    names = [f"ego_{n}" for n in STATE_NAMES] + [f"other_{n}" for n in STATE_NAMES + ("a", "omega")]
    return Trace(
        t=f("t"), ego=ego, other=other, action=action, surprise=f("surprise"), evidence=f("evidence"),
        replanned=np.asarray(cols["replanned"], dtype=bool),
        components_reference=np.stack([f(f"pragmatic_ref_{c}") for c in COMPONENTS], axis=1),
        components_executed=np.stack([f(f"pragmatic_{c}") for c in COMPONENTS], axis=1),
        belief_mean=np.stack([f(f"belief_mean_{n}") for n in names], axis=1),
        belief_sd=np.stack([f(f"belief_sd_{n}") for n in names], axis=1),
        collided=np.asarray(cols["collided"], dtype=bool), departed=np.asarray(cols["departed"], dtype=bool),
        predicted_ov_xy=np.zeros((T, 1, 1, 2)), planned_ego=np.zeros((T, 1, 5)),
        meta=dict(meta or {}),
    )
