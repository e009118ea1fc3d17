"""The interface between the GPS core and whatever produces samples (a simulator, a robot)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from gps.sample import Sample

__all__ = ["Agent", "Policy"]


@runtime_checkable
class Policy(Protocol):
    """Anything that maps a state and an observation to an action (controllers, networks)."""

    def act(self, x: np.ndarray, obs: np.ndarray, t: int, noise: np.ndarray) -> np.ndarray:
        """Return the action at step ``t``.

        Args:
            x: State, shape (dX,).
            obs: Observation, shape (dO,).
            t: Time step in [0, T).
            noise: Standard normal draw, shape (dU,); zeros give the mean action.

        Returns:
            Action, shape (dU,).
        """
        ...


@runtime_checkable
class Agent(Protocol):
    """A task with ``conditions`` initial states (and targets) that rolls out policies."""

    dX: int
    dU: int
    dO: int
    T: int
    conditions: int

    def sample(self, policy: Policy, condition: int, rng: np.random.Generator,
               noisy: bool = True) -> Sample:
        """Roll out ``policy`` from ``condition`` for ``T`` steps.

        Args:
            policy: The policy to run.
            condition: Index in [0, conditions).
            rng: Source of the action noise (same generator state, same sample).
            noisy: False passes zero noise (the policy's mean action).

        Returns:
            The rollout, with the agent's outcome flag set.
        """
        ...
