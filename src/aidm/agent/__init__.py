"""The generative model and the driver (perception, belief, prediction, preferences, planning,
evidence accumulation). Knows nothing of which scenario it is in: a scenario hands it a road
description and the other vehicle's norms."""
