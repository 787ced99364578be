"""Split a parameter model into a static part (shapes, switches) and a numeric pytree.

Compiled functions close over the static part (ints, bools, strings: they change array shapes
or program structure) and take every float as a traced argument, so changing a float (a
speed, a noise scale, lambda) never triggers a recompilation.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from pydantic import BaseModel


@jax.tree_util.register_pytree_node_class
class Bundle(dict):
    """A dict with attribute access that JAX treats as a pytree."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None

    def tree_flatten(self):
        keys = tuple(sorted(self))
        return tuple(self[k] for k in keys), keys

    @classmethod
    def tree_unflatten(cls, keys, values):
        return cls(zip(keys, values))


def numeric(model: BaseModel) -> Bundle:
    """Nested Bundle of every float field as a float64 scalar."""
    out = Bundle()
    for name in type(model).model_fields:
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            out[name] = numeric(value)
        elif isinstance(value, float) and not isinstance(value, bool):
            out[name] = jnp.asarray(value, dtype=jnp.float64)
    return out


def static_key(model: BaseModel, exclude: tuple[str, ...] = ()) -> tuple[tuple[str, Any], ...]:
    """Hashable description of every non-float field (the compile-cache key), leaving out the
    top-level sections named in ``exclude``."""
    items: list[tuple[str, Any]] = []
    for name in type(model).model_fields:
        if name in exclude:
            continue
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            items += [(f"{name}.{k}", v) for k, v in static_key(value)]
        elif not isinstance(value, float) or isinstance(value, bool):
            items.append((name, value))
    return tuple(items)
