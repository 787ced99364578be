"""Registration of the ``aidm/...`` Gymnasium environment ids (``aidm.gym``).

Light on purpose: it names the entry points as strings, so registering imports Gymnasium
only, not the driver. ``import aidm`` calls ``register()`` when Gymnasium is installed (so
``gymnasium.make("aidm/FrontToRear-v0")`` works after ``import aidm``); ``import aidm.gym``
calls it too.
"""

from __future__ import annotations

ENTRY_POINTS = {
    "aidm/FrontToRear-v0": "aidm.gym.envs:front_to_rear_env",
    "aidm/LateralIncursion-v0": "aidm.gym.envs:lateral_incursion_env",
    "aidm/Intersection-v0": "aidm.gym.envs:intersection_env",
    "aidm/Scenario-v0": "aidm.gym.envs:scenario_env",
}


def register() -> None:
    """Register the ids with Gymnasium (idempotent)."""
    import gymnasium

    for env_id, entry_point in ENTRY_POINTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)


def register_if_installed() -> None:
    from importlib.util import find_spec

    try:
        if find_spec("gymnasium") is not None:
            register()
    except Exception:  # a missing or broken Gymnasium must not break `import aidm`
        pass
