"""Algorithms by name: ``algorithm: mdgps`` in a config picks the class registered as mdgps."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from gps.utils.config import ConfigError

__all__ = ["algorithm_names", "make_algorithm", "register_algorithm"]

_REGISTRY: dict[str, type] = {}
C = TypeVar("C", bound=type)


def register_algorithm(name: str) -> Callable[[C], C]:
    """Class decorator registering an algorithm under ``name`` (a new variant is one module)."""
    def decorate(cls: C) -> C:
        if name in _REGISTRY:
            raise ValueError(f"algorithm {name!r} is already registered by "
                             f"{_REGISTRY[name].__qualname__}")
        _REGISTRY[name] = cls
        return cls
    return decorate


def algorithm_names() -> list[str]:
    """Names of the registered algorithms, sorted."""
    return sorted(_REGISTRY)


def make_algorithm(name: str, *args: Any, **kwargs: Any) -> Any:
    """Construct the algorithm registered as ``name`` with the given arguments.

    Raises:
        ConfigError: No algorithm has that name; the message lists the known ones.
    """
    if name not in _REGISTRY:
        raise ConfigError(f"unknown algorithm {name!r}; known algorithms: {algorithm_names()}")
    return _REGISTRY[name](*args, **kwargs)
