"""aidm — the active-inference driver model of Schumann et al. (Nat. Commun. 2026).

Layers (each depends only on the ones listed before it): ``aidm.world`` (generative process),
``aidm.agent`` (generative model and driver), ``aidm.sim`` (closed loop), ``aidm.viz``,
``aidm.cli``. The public driver API for other simulators is exported here (``aidm.api``:
``HumanDriver``, ``VehicleState``, ``Action``, ``RoadDescription``, ``Explanation``,
``InputError``; imported on first use). Float64 is switched on for JAX on import because the expected-free-energy terms
span eight orders of magnitude (costs 1e5, tie-breaking speed terms 1e-3).
"""

import os

import jax

jax.config.update("jax_enable_x64", True)
# Persistent compilation cache: the driver's step compiles once per static configuration
# (tens of seconds); later processes load it from disk. AIDM_JAX_CACHE="" switches it off.
_cache = os.environ.get("AIDM_JAX_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "aidm", "jax"))
if _cache:
    jax.config.update("jax_compilation_cache_dir", _cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

__version__ = "0.1.0"

# With Gymnasium installed (the `integrations` extra), register the aidm/... environment ids
# (entry points as strings: the environments load on gymnasium.make).
from aidm._gym_registration import register_if_installed as _register_gym  # noqa: E402

_register_gym()

_API = ("Action", "Explanation", "HumanDriver", "InputError", "RoadDescription", "VehicleState")
__all__ = list(_API) + ["__version__"]


def __getattr__(name):
    # The driver API is imported on first use, so `import aidm` stays light (the agent, and
    # JAX's compilation of it, load only when a driver is made).
    if name in _API:
        from aidm import api

        return getattr(api, name)
    raise AttributeError(f"module 'aidm' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API))
