"""Seeds derived from a run's identity, so any single run can be re-run alone.

A run is identified by its scenario name, its condition (e.g. ``{"speed": 15, "gap": 1.5}``),
its variant name and its repetition number. The identity is written as canonical JSON (sorted
keys, no whitespace, every number as a float so that ``15`` and ``15.0`` name the same
condition), hashed with SHA-256, and the digest seeds a ``numpy.random.SeedSequence`` whose
first 63 bits are the run's seed. The seed therefore does not depend on how many runs a sweep
has, on their order or on the number of workers.

The preset is deliberately not part of the identity: the ``published`` and ``documented``
presets of the same condition, variant and repetition draw the same random numbers (common
random numbers make the two presets directly comparable).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any, Mapping

import numpy as np


def _canonical(value: Any) -> Any:
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    raise TypeError(f"cannot use {type(value).__name__} in a run identity")


def run_identity(scenario_name: str, condition: Mapping[str, Any], variant: str, repetition: int) -> str:
    """Canonical JSON text of a run's identity (what ``run_seed`` hashes)."""
    if isinstance(repetition, bool) or int(repetition) != repetition or repetition < 0:
        raise ValueError(f"repetition must be a non-negative integer, got {repetition!r}")
    ident = {
        "scenario": str(scenario_name),
        "condition": _canonical(dict(condition)),
        "variant": str(variant),
        "repetition": int(repetition),
    }
    return json.dumps(ident, sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_seed(scenario_name: str, condition: Mapping[str, Any], variant: str, repetition: int) -> int:
    """Seed in [0, 2**63) of the run (scenario, condition, variant, repetition).

    Stable across processes, platforms and Python versions (SHA-256, not ``hash()``).
    """
    digest = hashlib.sha256(run_identity(scenario_name, condition, variant, repetition).encode()).digest()
    seq = np.random.SeedSequence(int.from_bytes(digest, "big"))
    return int(seq.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
