"""Algorithms by name: ``algorithm: mdgps`` in a config picks the class registered as mdgps.

Every module of the :mod:`gps.algorithms` package is imported on the first lookup, so a new
algorithm is one module with a ``@register_algorithm`` class and nothing else to edit.
"""

from __future__ import annotations

import importlib
import pkgutil
import warnings
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

from gps.utils.config import ConfigError

if TYPE_CHECKING:
    from gps.agent import Agent
    from gps.algorithms.base import GPSAlgorithm
    from gps.algorithms.config import AlgorithmConfig
    from gps.controllers.linear_gaussian import LinearGaussianController
    from gps.cost.base import Cost
    from gps.policy_opt.base import PolicyOpt

__all__ = ["algorithm_class", "algorithm_names", "make_algorithm", "register_algorithm",
           "settings_type"]

_REGISTRY: dict[str, type] = {}
_discovered = False
_BROKEN: dict[str, str] = {}
C = TypeVar("C", bound=type)


def register_algorithm(name: str) -> Callable[[C], C]:
    """Class decorator registering an algorithm under ``name``.

    The class takes the common constructor of :class:`gps.algorithms.base.GPSAlgorithm` and
    names its settings dataclass in its ``Settings`` attribute.
    """
    def decorate(cls: C) -> C:
        if name in _REGISTRY and _REGISTRY[name] is not cls:
            raise ValueError(f"algorithm {name!r} is already registered by "
                             f"{_REGISTRY[name].__qualname__}")
        _REGISTRY[name] = cls
        return cls
    return decorate


def _discover() -> None:
    """Import every module of :mod:`gps.algorithms` once (their decorators register them).

    A module that fails to import is remembered with its error and skipped with a warning
    naming it, so the other algorithms stay usable; looking up a name nobody registered then
    names the broken modules too.
    """
    global _discovered
    if _discovered:
        return
    package = importlib.import_module("gps.algorithms")
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        module = f"{package.__name__}.{info.name}"
        try:
            importlib.import_module(module)
        except Exception as err:  # a broken user module must not hide the others
            _BROKEN[module] = f"{type(err).__name__}: {err}"
            warnings.warn(f"algorithm module {module} failed to import and is skipped "
                          f"({_BROKEN[module]})", RuntimeWarning, stacklevel=3)
    _discovered = True


def algorithm_names() -> list[str]:
    """Names of the registered algorithms, sorted."""
    _discover()
    return sorted(_REGISTRY)


def algorithm_class(name: str) -> Any:
    """The class registered as ``name``.

    Raises:
        ConfigError: No algorithm has that name; the message lists the known ones and the
            modules that failed to import.
    """
    _discover()
    if name not in _REGISTRY:
        broken = "".join(f"; {module} failed to import ({error})"
                         for module, error in _BROKEN.items())
        raise ConfigError(f"unknown algorithm {name!r}; known algorithms: "
                          f"{algorithm_names()}{broken}")
    return _REGISTRY[name]


def settings_type(name: str) -> type:
    """The settings dataclass of the algorithm registered as ``name``.

    Raises:
        ConfigError: No algorithm has that name; the message lists the known ones.
    """
    return algorithm_class(name).Settings


def make_algorithm(name: str, agent: Agent, cost: Cost, config: AlgorithmConfig,
                   initial_controllers: Sequence[LinearGaussianController],
                   policy_opt: PolicyOpt | None = None) -> GPSAlgorithm:
    """Construct the algorithm registered as ``name``; every algorithm takes these arguments.

    Args:
        name: Registered name.
        agent: The task.
        cost: Its cost.
        config: Shared settings, with ``config.settings`` the algorithm's own (or None).
        initial_controllers: One controller per condition.
        policy_opt: The global policy's optimiser, or None for an algorithm without one.

    Raises:
        ConfigError: No algorithm has that name; the message lists the known ones.
    """
    return algorithm_class(name)(agent, cost, config, initial_controllers,
                                  policy_opt)
