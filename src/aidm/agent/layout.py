"""Index layout of a particle and of the driver's physical observation (both length 12).

``ego x, y, theta, delta, v`` (0-4) then ``OV x, y, theta, delta, v, a, omega`` (5-11). The
world's observation uses the same layout, so a particle and an observation can be passed to
the same observation function. The gaze states of the released code are omitted (inert in all
published runs, docs/model.md §0.2).

With K other vehicles (``aidm.agent.driver.Driver(..., n_others=K)``) every slot k has its own
12-vector in this layout: the shared ego part and other vehicle k (observations (K, 12),
belief particles K x (N, 12)).
"""

EGO = slice(0, 5)
OV = slice(5, 12)
OV_STATE = slice(5, 10)
OV_CTRL = slice(10, 12)
DIM = 12
EGO_X, EGO_Y, EGO_TH, EGO_DE, EGO_V = range(5)
OV_X, OV_Y, OV_TH, OV_DE, OV_V, OV_A, OV_W = range(5, 12)
MAX_OTHERS = 8
"""Most other-vehicle slots a driver is built with (each slot adds one belief filter and one
prediction tournament per step; docs/model.md §6.5)."""


def per_vehicle(x) -> tuple:
    """``x`` as a tuple with one entry per other-vehicle slot: a tuple or list as it is, any
    other value (one vehicle's array or dict) as a 1-tuple."""
    return tuple(x) if isinstance(x, (tuple, list)) else (x,)
