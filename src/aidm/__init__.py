"""aidm — the active-inference driver model of Schumann et al. (Nat. Commun. 2026).

Layers (each depends only on the ones listed before it): ``aidm.world`` (generative process),
``aidm.agent`` (generative model and driver), ``aidm.sim`` (closed loop), ``aidm.viz``,
``aidm.cli``. Float64 is switched on for JAX on import because the expected-free-energy terms
span eight orders of magnitude (costs 1e5, tie-breaking speed terms 1e-3).
"""

import jax

jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"
