"""Shared fixtures for the mechanism tests (tests/test_mechanisms_*.py, tests/test_fastmath.py).

JAX compilation is the dominant cost of these tests, so every compiled object (the tiny
driver, the pragmatic value, the tournament) is built once per session and reused; shapes are
kept small. ``import aidm`` switches JAX to float64.
"""

from __future__ import annotations

import inspect

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import aidm  # noqa: F401  (enables float64)
from aidm.agent.bundle import numeric
from aidm.agent.presets import resolve
from aidm.world.scenarios_lib import front_to_rear

DT = 0.2

# The tiny driver of the brief: every shape small, so one compilation is affordable.
TINY_OVERRIDES = {
    "belief": {"n_particles": 8},
    "planner": {"n_policies": 10, "iterations_extend": 2, "iterations_replan": 3},
    "prediction": {"horizon": 8, "n_norm": 4, "norm_horizon": 4},
}


def tiny_overrides_toml() -> str:
    """``TINY_OVERRIDES`` as a spec's ``[overrides]`` table of dotted keys."""
    lines = [f'"{section}.{name}" = {value}' for section, values in TINY_OVERRIDES.items() for name, value in values.items()]
    return "[overrides]\n" + "\n".join(lines) + "\n"


def tiny_driver_toml() -> str:
    """``TINY_OVERRIDES`` as a ``--config`` file's ``[driver.<section>]`` tables."""
    return "".join(f"[driver.{section}]\n" + "".join(f"{name} = {value}\n" for name, value in values.items()) + "\n"
                   for section, values in TINY_OVERRIDES.items())


def tiny_params(log10_rate: float = -5.95, variant: str = "full", preset: str = "published"):
    sc = front_to_rear(15.0, 1.5)
    over = {**TINY_OVERRIDES, "accumulator": {"log10_rate": log10_rate}}
    return resolve(preset, variant, overrides=over, scenario_overrides=sc.driver_overrides)


def strong_state(state):
    """Give the driver's initial state the dtypes (not weak-typed) that ``Driver.step`` returns.

    ``Driver.init`` builds ``applied_accel`` and ``neutral_count`` as weak-typed scalars while
    ``step`` returns strongly typed ones, so the compiled step is traced twice (see the strict
    xfail ``test_driver_state_types_stable_across_steps``). Normalising here keeps the tests
    to one compilation; it changes no value.
    """
    return state._replace(
        applied_accel=jnp.asarray(state.applied_accel, dtype=jnp.float64),
        neutral_count=jnp.asarray(state.neutral_count, dtype=jnp.int64),
    )


@pytest.fixture(scope="session")
def f2r():
    """Front-to-rear scenario, 15 m/s, 1.5 s gap (lead centre at 26.7 m)."""
    return front_to_rear(15.0, 1.5)


@pytest.fixture(scope="session")
def published():
    return resolve("published")


@pytest.fixture(scope="session")
def documented():
    return resolve("documented")


@pytest.fixture(scope="session")
def num_published(published):
    return numeric(published)


def build_pragmatic(params, road, dt: float = DT):
    """``jax.jit(pragmatic)`` for ``params``; robust to ``make_pragmatic`` gaining arguments.

    Arguments are matched by name: the known switches of ``PreferenceParams``, a whole
    ``params``/``preferences`` object, or any same-named field of ``PreferenceParams``.
    """
    from aidm.agent.preferences import make_pragmatic

    pr = params.preferences
    known = {
        "dt": dt,
        "road": road,
        "one_sided": pr.inverse_tau_one_sided,
        "effort_total": pr.effort_total_acceleration,
        "bookkeeping": pr.lane_change_bookkeeping,
        "heading_penalty": pr.heading_penalty,
        "running_min": pr.collision_running_min,
        "severity_form": pr.severity_form,
        "aborted_min_steps": pr.aborted_min_steps,
        "linger_free_steps": pr.linger_free_steps,
        "conflict_combination": pr.others_conflict_combination,
        "safety_combination": pr.others_safety_combination,
        "params": params,
        "preferences": pr,
    }
    kwargs = {}
    for name, prm in inspect.signature(make_pragmatic).parameters.items():
        if name in known:
            kwargs[name] = known[name]
        elif hasattr(pr, name):
            kwargs[name] = getattr(pr, name)
        elif prm.default is inspect.Parameter.empty:
            raise TypeError(f"conftest.build_pragmatic cannot supply make_pragmatic({name}=...)")
    return jax.jit(make_pragmatic(**kwargs))


def make_ctx(ego0, ov_obs, ego_noise, desired_speed, epistemic=0.0):
    """The per-step context that ``pragmatic(num, ctx, policies)`` reads."""
    return {
        "ego0": jnp.asarray(ego0, dtype=jnp.float64),
        "ov_obs": jnp.asarray(ov_obs, dtype=jnp.float64),
        "ego_noise": jnp.asarray(ego_noise, dtype=jnp.float64),
        "desired_speed": jnp.asarray(desired_speed, dtype=jnp.float64),
        "epistemic": jnp.asarray(epistemic, dtype=jnp.float64),
    }


@pytest.fixture(scope="session")
def pragmatic_published(published, f2r):
    return build_pragmatic(published, f2r.road)


@pytest.fixture(scope="session")
def tiny_driver(f2r):
    """Tiny published driver on the front-to-rear road (compiled once per session).

    ``log10_rate`` is a float parameter (a traced/host value, not part of the compile key),
    so drivers that differ only in it share this compilation.
    """
    from aidm.agent.driver import Driver

    return Driver(tiny_params(), f2r.road, f2r.other_norms, f2r.dt)


def first_observation(scenario):
    from aidm.world.world import World

    w = World(scenario)
    s = w.reset()
    return w, s, np.concatenate([s.ego, s.other])


@pytest.fixture(scope="session")
def tools():
    """Helper functions for the test modules (as a fixture: no ``import conftest`` needed)."""
    from types import SimpleNamespace

    return SimpleNamespace(
        tiny_params=tiny_params,
        strong_state=strong_state,
        build_pragmatic=build_pragmatic,
        make_ctx=make_ctx,
        first_observation=first_observation,
        TINY_OVERRIDES=TINY_OVERRIDES,
        DT=DT,
    )
