"""The allocation methods by name, as a vehicle file or a scenario gives them."""

from __future__ import annotations

from ..errors import ConfigError
from .direct import Direct
from .strategies import QP, Clipped, Scaled, Strategy

#: The registry: a method's name in the vehicle file -> its class.
METHODS: dict[str, type[Strategy]] = {cls.name: cls for cls in (Scaled, Clipped, QP, Direct)}


def strategy_class(name: str) -> type[Strategy]:
    try:
        return METHODS[name]
    except KeyError:
        raise ConfigError(
            f"unknown allocation method {name!r}; known methods: {', '.join(METHODS)}", key="allocation.method"
        ) from None
