"""Environments by name, for the trainer and `jaxplan.make`: the ball world's scenarios, and gymnax's envs by
`gymnax:<id>`."""

from __future__ import annotations

from typing import Any

from jaxplan.compat import gymnax as gymnax_compat
from jaxplan.world import registry


def make(name: str, **overrides: Any) -> tuple[Any, Any]:
    """The environment called `name` and its params, with their fields overridden: a registered scenario
    (`jaxplan.world.registry.make`), or `gymnax:<id>`, a gymnax environment whose overrides are fields of
    its params (`jaxplan.compat.gymnax`). ValueError for an unknown name, an unknown field or a value out
    of range."""
    if gymnax_compat.is_gymnax_name(name):
        return gymnax_compat.make(name, **overrides)
    return registry.make(name, **overrides)
