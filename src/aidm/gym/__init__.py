"""Gymnasium environments in which an agent drives the *other* vehicle and the aidm driver
reacts (the automated vehicle under test, or an adversary, against a human-like driver).

Importing this module registers (``gymnasium.make``):

- ``aidm/FrontToRear-v0``: the agent is the lead vehicle ahead of the driver (kwargs
  ``speed=15.0`` m/s, ``gap=1.5`` s, as ``aidm simulate front-to-rear``);
- ``aidm/LateralIncursion-v0``: the agent is the oncoming vehicle (``variant="medium"``:
  the scenario's start and road);
- ``aidm/Intersection-v0``: the agent is the turning vehicle (``variant="rs"``, ``speed=15.5``);
- ``aidm/Scenario-v0``: any scenario TOML file (``scenario_path=``, or a shipped name).

Common kwargs: ``preset``, ``driver_variant``, ``config``, ``overrides`` (the driver, as
``aidm.HumanDriver``), ``reward_fn``, ``terminate_on_collision``, ``n_steps``. See
``AIDMEnv`` and docs/driver_api.md. Needs the optional dependencies:
``pip install -e '.[integrations]'``.
"""

try:
    import gymnasium  # noqa: F401
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("aidm.gym needs gymnasium, an optional dependency: pip install -e '.[integrations]'") from e

from aidm.gym.envs import (
    ENV_IDS,
    OBSERVATION_NAMES,
    AIDMEnv,
    ScriptedPolicy,
    default_reward,
    observation_names,
    register_envs,
)

register_envs()

__all__ = ["AIDMEnv", "ENV_IDS", "OBSERVATION_NAMES", "ScriptedPolicy", "default_reward", "observation_names", "register_envs"]
