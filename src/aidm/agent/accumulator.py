"""Evidence accumulation (docs/model.md §6): E_t = E_{t-1} + lambda * surprise_t; re-plan at E >= 1, reset to 0.

Surprise is minus the sum of the seven pragmatic components of the plan being followed (the
extended reference plan); the epistemic component is excluded (docs/model.md §6.1). These run on the
host: the decision to re-plan selects which compiled function runs next, instead of a batched
``cond`` that would evaluate both branches.
"""

from __future__ import annotations

HOST_SIDE_SECTIONS = ("accumulator",)
"""Parameter sections read only here, on the host: they do not change any compiled function,
so the compile-cache key leaves them out (no-evidence-accumulation shares the full model's
compilation)."""


def surprise(components) -> float:
    """Surprise [nats] from the 8 components (speed .. collision_safety, epistemic)."""
    return float(-sum(float(c) for c in components[:7]))


def accumulate(evidence: float, surprise_value: float, log10_rate: float) -> float:
    return evidence + (10.0**log10_rate) * surprise_value


def must_replan(evidence: float, threshold: float, enabled: bool) -> bool:
    """Without evidence accumulation the driver re-plans at every step (the paper's ablation)."""
    return (not enabled) or evidence >= threshold
