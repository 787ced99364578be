"""Index layout of a particle and of the driver's physical observation (both length 12).

``ego x, y, theta, delta, v`` (0-4) then ``OV x, y, theta, delta, v, a, omega`` (5-11). The
world's observation uses the same layout, so a particle and an observation can be passed to
the same observation function. The gaze states of the released code are omitted (inert in all
published runs, docs/model.md §0.2).
"""

EGO = slice(0, 5)
OV = slice(5, 12)
OV_STATE = slice(5, 10)
OV_CTRL = slice(10, 12)
DIM = 12
EGO_X, EGO_Y, EGO_TH, EGO_DE, EGO_V = range(5)
OV_X, OV_Y, OV_TH, OV_DE, OV_V, OV_A, OV_W = range(5, 12)
