"""The closed loop: world + driver -> Trace."""

from aidm.sim.run import run
from aidm.sim.trace import Trace

__all__ = ["run", "Trace"]
