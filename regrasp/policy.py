"""Linear regrasp policies learned with episodic REPS (seed 001 §IV, seed 000 §2.2).

A policy is a Gaussian N(μ, Σ) over θ, the 30 weights of ``W`` (6 × 5) in
``(x, y, z, α, β, γ) = W φ`` (seed 000 eq. 1), φ the 5 largest PCA components of the ST-HMP
features of the failed grasp (whitened), the adjustment made in that grasp's hand frame
(:func:`~envs.regrasp_world.compose_adjustment`). Rewards (seed 001 §V-B): 0 the regrasp is
predicted to fail, 0.5 predicted to hold but dropped while shaking, 1 held.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from envs.regrasp_world import compose_adjustment
from gps.reps import reps_update
from regrasp.config import REPSRunConfig

__all__ = ["GraspOutcome", "LinearRegraspPolicy", "learn_policy", "regrasp_reward"]


class GraspOutcome(NamedTuple):
    """What the learner sees of one (re)grasp."""

    phi: np.ndarray
    """Policy features (n,) of the grasp's sensing window."""
    predicted_success: bool
    """The stability predictor's verdict."""
    held: bool
    """Still in the hand after the shaking."""


def regrasp_reward(outcome: GraspOutcome) -> float:
    """0 predicted fail, 0.5 predicted success but dropped, 1 held (seed 001 §V-B)."""
    if not outcome.predicted_success:
        return 0.0
    return 1.0 if outcome.held else 0.5


@dataclass
class LinearRegraspPolicy:
    """Gaussian over the weights of a linear map from features (n,) to a 6-DoF adjustment.

    Attributes:
        mean: μ (6·n,), row-major ``W``.
        cov: Σ (6·n, 6·n).
    """

    mean: np.ndarray
    cov: np.ndarray

    @classmethod
    def initial(cls, components: int, init_std: tuple[float, ...]) -> LinearRegraspPolicy:
        """Zero mean and a diagonal covariance with ``init_std[k]`` for output k's weights."""
        std = np.repeat(np.asarray(init_std, dtype=np.float64), components)
        return cls(np.zeros(6 * components), np.diag(std**2))

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """θ ~ N(μ, Σ), (6·n,)."""
        return rng.multivariate_normal(self.mean, self.cov)

    @staticmethod
    def adjustment(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """``W φ`` (6,) for weights θ (6·n,) and features φ (n,)."""
        return theta.reshape(6, -1) @ phi


def learn_policy(grasp: Callable[[np.ndarray, bool], list[GraspOutcome]],
                 random_grasps: Callable[[int], np.ndarray], config: REPSRunConfig,
                 rng: np.random.Generator,
                 progress: Callable[[int, float], None] | None = None,
                 start: tuple[LinearRegraspPolicy, list[float]] | None = None,
                 checkpoint: Callable[[LinearRegraspPolicy, list[float]], None] | None = None,
                 ) -> tuple[LinearRegraspPolicy, list[float]]:
    """Learn one object's regrasp policy (seed 001 §V-B-1 procedure).

    A random grasp predicted to fail is followed by up to ``max_regrasps`` regrasps, each with
    a fresh θ from the policy, the adjustment (from the previous grasp's features) made in the
    previous grasp's hand frame; regrasping stops at a reward of 1. Every ``samples_per_update``
    regrasps the policy takes a REPS step. Grasps are batched (the chains advance one regrasp
    at a time together), so ``grasp`` can run them in parallel.

    Args:
        grasp: Runs grasps at offsets (n, 6) and reports their outcomes, in order; its flag
            says the grasps are regrasps (for initial grasps only the verdict is used).
        random_grasps: Draws ``n`` random initial grasp offsets (n, 6).
        config: REPS settings.
        rng: Policy-sampling generator.
        progress: Called after each update with its index and mean reward.
        start: The policy and curve of updates already made (a resumed run goes on from
            update ``len(curve)``).
        checkpoint: Called with the policy and curve after each update (with the
            generators' states saved beside them, a run killed later resumes exactly).

    Returns:
        The final policy and the mean reward of each batch (the learning curve).
    """
    policy = LinearRegraspPolicy.initial(config.components, config.init_std)
    ridge = config.min_std**2 * np.diag(policy.cov)
    N = config.samples_per_update
    curve: list[float] = []
    if start is not None:
        policy, curve = LinearRegraspPolicy(start[0].mean.copy(), start[0].cov.copy()), \
            list(start[1])
    for update in range(len(curve), config.updates):
        thetas: list[np.ndarray] = []
        rewards: list[float] = []
        while len(rewards) < N:
            offsets = random_grasps(max(N - len(rewards), 4))
            chains = [(o, out) for o, out in zip(offsets, grasp(offsets, False), strict=True)
                      if not out.predicted_success]
            for _ in range(config.max_regrasps):
                chains = chains[:N - len(rewards)]
                if not chains:
                    break
                batch = [policy.sample(rng) for _ in chains]
                moved = compose_adjustment(
                    np.array([o for o, _ in chains]),
                    np.array([policy.adjustment(theta, out.phi)
                              for (_, out), theta in zip(chains, batch, strict=True)]))
                results = grasp(moved, True)
                thetas += batch
                rewards += [regrasp_reward(r) for r in results]
                chains = [(o, r) for o, r in zip(moved, results, strict=True)
                          if regrasp_reward(r) < 1.0]
        R = np.array(rewards)
        curve.append(float(R.mean()))
        policy.mean, policy.cov, _ = reps_update(np.array(thetas), R, config.epsilon, ridge)
        if checkpoint is not None:
            checkpoint(policy, curve)
        if progress is not None:
            progress(update, curve[-1])
    return policy, curve
