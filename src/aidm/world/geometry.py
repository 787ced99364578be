"""The shared geometry of the paper's vehicles and lanes: one definition, imported everywhere.

Plain floats (no JAX, no pydantic), so that every layer can import them without cost:

- ``VEHICLE_LENGTH`` = 4.2 m and ``VEHICLE_WIDTH`` = 1.72 m: the body of both vehicles
  (Paper Table 1; the defaults of ``aidm.world.vehicle.VehicleParams``, the norms' body
  corners, the collision boxes, the figures' boxes); in the released code the front-to-rear
  lead starts ``VEHICLE_LENGTH`` plus the time gap's distance ahead (bumper-to-bumper gap =
  centre distance - 4.2 m), and a TTC trigger counts that centre distance as contact;
- ``LANE_WIDTH`` = 3.65 m: the lane width w (Paper Table 1; ``StraightRoad.lane_width``);
- ``HALF_LANE_WIDTH`` = w / 2 = 1.825 m: the lane line between a lane centred at y = 0 and its
  neighbour at y = w (the front-to-rear lane change, the intersection's escape lane, the
  incursion's unit of ``rel_target``), and the right road edge of the default road.

A scenario may still use other values (a road's ``lane_width``, ``vehicle.length`` of the
driver parameters); these are the paper's, used as defaults and by the measurements.
"""

from __future__ import annotations

VEHICLE_LENGTH = 4.2
"""m: vehicle length of both vehicles (Paper Table 1)."""
VEHICLE_WIDTH = 1.72
"""m: vehicle width d of both vehicles (Paper Table 1)."""
LANE_WIDTH = 3.65
"""m: lane width w (Paper Table 1)."""
HALF_LANE_WIDTH = LANE_WIDTH / 2
"""m: w / 2 = 1.825 m, the lane line between lanes centred at y = 0 and y = w."""

__all__ = ["HALF_LANE_WIDTH", "LANE_WIDTH", "VEHICLE_LENGTH", "VEHICLE_WIDTH"]
