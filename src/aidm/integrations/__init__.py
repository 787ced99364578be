"""Adapters that put the aidm driver into other simulators (optional dependencies:
``pip install -e '.[integrations]'``).

- ``aidm.integrations.highway_env``: ``AIDMVehicle``, a highway-env vehicle driven by an
  ``aidm.HumanDriver``.

The Gymnasium environments in which an agent drives against the aidm driver are ``aidm.gym``.
"""
