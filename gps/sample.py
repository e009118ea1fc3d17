"""Trajectory samples: one rollout of an agent, and a list of them stacked as arrays."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping, Sequence

import numpy as np

__all__ = ["Sample", "SampleList"]


@dataclasses.dataclass(frozen=True)
class Sample:
    """One rollout of ``T`` steps.

    Attributes:
        X: States, shape (T, dX).
        U: Actions, shape (T, dU).
        obs: Observations the policy saw, shape (T, dO).
        success: Task outcome reported by the agent (e.g. the grasp held); used by the
            final-step grasp cost of Beltran-Hernandez et al. eq. (2).
        extras: Per-rollout values of the agent that the algorithms do not use but a
            consumer of the rollouts may (the grasp agent: ``final_state``, the state after
            the last action, and ``target_points``, the true grasp posture; the model-free
            baselines turn them into transitions).
    """

    X: np.ndarray
    U: np.ndarray
    obs: np.ndarray
    success: bool = False
    extras: Mapping[str, np.ndarray] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        T = self.X.shape[0]
        for name in ("X", "U", "obs"):
            value = getattr(self, name)
            if value.ndim != 2 or value.shape[0] != T:
                raise ValueError(f"Sample.{name} must have shape (T={T}, d), got {value.shape}")

    @property
    def T(self) -> int:
        """Number of time steps."""
        return int(self.X.shape[0])


class SampleList(Sequence[Sample]):
    """Samples of one condition, with their fields stacked as (N, T, ...) arrays."""

    def __init__(self, samples: Sequence[Sample]):
        """Stack ``samples`` (at least one, all of the same shapes)."""
        if not samples:
            raise ValueError("SampleList needs at least one sample")
        self._samples = list(samples)
        self.X = np.stack([s.X for s in self._samples])
        """States, shape (N, T, dX)."""
        self.U = np.stack([s.U for s in self._samples])
        """Actions, shape (N, T, dU)."""
        self.obs = np.stack([s.obs for s in self._samples])
        """Observations, shape (N, T, dO)."""
        self.success = np.array([s.success for s in self._samples], dtype=bool)
        """Outcome flags, shape (N,)."""

    def __len__(self) -> int:
        return len(self._samples)

    def __getitem__(self, index):
        return self._samples[index]

    def __iter__(self) -> Iterator[Sample]:
        return iter(self._samples)
