"""Interfaces of the global policy and of its supervised optimiser (the S-step)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

__all__ = ["GlobalPolicy", "PolicyOpt"]


class GlobalPolicy(Protocol):
    """A stochastic policy ``π(u | o) = N(μ(o), Σ)`` that can act and be linearised."""

    pol_covar: np.ndarray
    """The action noise covariance Σ (dU, dU)."""

    def act(self, x: np.ndarray, obs: np.ndarray, t: int, noise: np.ndarray) -> np.ndarray:
        """Action for observation ``obs`` (dO,) plus ``chol(Σ) @ noise``; ``x`` is unused."""
        ...

    def prob(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means (N, T, dU) and covariances (N, T, dU, dU) for observations (N, T, dO)."""
        ...

    def mean_jacobian(self, obs: np.ndarray, columns: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Means (N, T, dU) and ``∂μ/∂o[columns]`` (N, T, dU, C) for observations (N, T, dO)."""
        ...


class PolicyOpt(Protocol):
    """Supervised training of a global policy from per-sample targets and precisions."""

    @property
    def policy(self) -> GlobalPolicy:
        """The policy being trained."""
        ...

    def update(self, obs: np.ndarray, target_mu: np.ndarray, target_prec: np.ndarray,
               target_wt: np.ndarray) -> None:
        """Train the policy on targets (the GPS S-step; REPS distillation uses identity precision).

        Args:
            obs: Observations, shape (N, T, dO).
            target_mu: Target mean actions, shape (N, T, dU).
            target_prec: Target precisions, shape (N, T, dU, dU).
            target_wt: Per-sample, per-step weights, shape (N, T).
        """
        ...

    def state_dict(self) -> dict[str, Any]:
        """Everything training changed (weights, optimiser, normalisation, RNG): checkpoints."""
        ...

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""
        ...
