"""The interface between the GPS core and whatever produces samples (a simulator, a robot)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from gps.sample import Sample

__all__ = ["Agent", "BatchAgent", "Policy", "sample_all"]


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
    state_columns: np.ndarray | None
    """The observation entry of each state entry (dX,), where the observation holds the state
    up to a shift that does not depend on it (so ``∂o/∂x`` selects these columns); None where
    the observation is not such a copy. The Jacobian policy linearisation needs it."""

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


@runtime_checkable
class BatchAgent(Agent, Protocol):
    """An agent that can roll out many requests at once (e.g. in parallel workers)."""

    def sample_batch(self, requests: list[tuple[Policy, int]], seeds: list[int],
                     noisy: bool = True) -> list[Sample]:
        """Roll out ``policy`` from ``condition`` for each ``(policy, condition)`` request.

        Request ``i`` draws its noise from ``np.random.default_rng(seeds[i])``, so the
        samples equal those of :func:`sample_all` on a plain agent, however the batch is
        split across workers.
        """
        ...


def sample_all(agent: Agent, requests: list[tuple[Policy, int]], seeds: list[int],
               noisy: bool = True) -> list[Sample]:
    """The samples of ``requests``, one generator per request seeded by ``seeds``.

    Uses the agent's ``sample_batch`` when it has one (parallel sampling), else samples the
    requests one by one in order; both give the same samples.
    """
    if len(requests) != len(seeds):
        raise ValueError(f"{len(requests)} requests but {len(seeds)} seeds")
    if isinstance(agent, BatchAgent):
        return agent.sample_batch(requests, seeds, noisy)
    return [agent.sample(policy, m, np.random.default_rng(seed), noisy)
            for (policy, m), seed in zip(requests, seeds, strict=True)]
