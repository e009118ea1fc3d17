"""A 2-D point mass reaching to targets: the tiny agent the tests and benchmarks use."""

from __future__ import annotations

import dataclasses

import numpy as np

from gps.agent import Policy
from gps.sample import Sample

__all__ = ["PointMassAgent", "PointMassConfig"]


@dataclasses.dataclass(frozen=True)
class PointMassConfig:
    """A unit point mass pushed by a force; the state is ``[p − target, v]``."""

    starts: tuple[tuple[float, float], ...] = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0))
    """Initial position of each condition."""
    targets: tuple[tuple[float, float], ...] = ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    """Target position of each condition."""
    T: int = 40
    """Steps per episode."""
    dt: float = 0.05
    """Control period, seconds."""
    success_radius: float = 0.1
    """A sample succeeds if it ends within this distance of the target."""

    def __post_init__(self) -> None:
        if len(self.starts) != len(self.targets) or not self.starts:
            raise ValueError("PointMassConfig.starts and targets need the same, non-zero length")
        if self.T < 2:
            raise ValueError(f"PointMassConfig.T must be >= 2, got {self.T}")
        if self.dt <= 0 or self.success_radius <= 0:
            raise ValueError("PointMassConfig.dt and success_radius must be > 0")


class PointMassAgent:
    """``v′ = v + dt·u``, ``p′ = p + dt·v′``; observations equal the state (dX = dO = 4, dU = 2).

    The state starts with the position difference to the target, so
    :class:`gps.cost.EndEffectorCost` with ``start=0, size=2`` is the reaching cost.
    """

    dX = 4
    dU = 2
    dO = 4
    state_columns: np.ndarray | None = np.arange(4)

    def __init__(self, config: PointMassConfig):
        """Build the agent from ``config``."""
        self.config = config
        self.T = config.T
        self.conditions = len(config.starts)
        dt = config.dt
        self._A = np.block([[np.eye(2), dt * np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
        self._B = np.vstack([dt**2 * np.eye(2), dt * np.eye(2)])

    def initial_state(self, condition: int) -> np.ndarray:
        """The state ``[p0 − target, 0]`` of ``condition``, shape (4,)."""
        start = np.asarray(self.config.starts[condition], dtype=float)
        target = np.asarray(self.config.targets[condition], dtype=float)
        return np.concatenate([start - target, np.zeros(2)])

    def sample(self, policy: Policy, condition: int, rng: np.random.Generator,
               noisy: bool = True) -> Sample:
        """Roll out ``policy``; see :meth:`gps.agent.Agent.sample`."""
        T = self.T
        noise = rng.standard_normal((T, self.dU)) if noisy else np.zeros((T, self.dU))
        X = np.zeros((T, self.dX))
        U = np.zeros((T, self.dU))
        x = self.initial_state(condition)
        for t in range(T):
            X[t] = x
            U[t] = policy.act(x, x, t, noise[t])
            x = self._A @ x + self._B @ U[t]
        success = bool(np.linalg.norm(X[-1, :2]) < self.config.success_radius)
        return Sample(X, U, X.copy(), success)
