"""Linear regrasp policies learned with episodic REPS (seed 001 §IV, seed 000 §2.2).

A policy maps ``(x, y, z, α, β, γ) = W φ`` (seed 000 eq. 1), ``W`` 6 × 5, φ the 5 largest
PCA components of the ST-HMP features of the failed grasp (whitened). With ``bias`` the map
is affine, ``W [φ; 1]`` (36 weights): the features are zero-mean, so only a constant input
can say "turn the hand by 45°", which the box needs and its touch cannot tell
(``docs/regrasp-rounds.md``, round 5). The seed explores with
a Gaussian N(μ, Σ) over θ, W's 30 weights; ``exploration="action"`` adds Gaussian noise to
the adjustment instead (contextual REPS). The adjustment is made in that grasp's hand frame
(:func:`~envs.regrasp_world.compose_adjustment`). Rewards (seed 001 §V-B): 0 the regrasp is
predicted to fail, 0.5 predicted to hold but dropped while shaking, 1 held.
:class:`MixtureRegraspPolicy` (``reps.modes > 1``) holds several such maps and draws one per
regrasp, for objects with more than one way out of a failed grasp.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import torch

from envs.regrasp_world import compose_adjustment
from gps.reps import (
    reps_linear_gaussian_update,
    reps_mixture_update,
    reps_update,
    value_features,
)
from regrasp.config import EXPLORATIONS, REPSRunConfig

__all__ = ["EXPLORATIONS", "Batch", "GraspOutcome", "LinearRegraspPolicy",
           "MixtureRegraspPolicy", "RegraspPolicy", "SearchState", "initial_policy",
           "learn_policy", "policy_from_state_dict", "regrasp_reward"]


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
    """A linear (affine with ``bias``) map W from features to a 6-DoF adjustment, and its noise.

    ``exploration="parameter"`` (the seed's): a Gaussian over θ, W's 6·m weights; each
    regrasp draws θ ~ N(μ, Σ) and adjusts by ``W_θ u``. ``"action"``: each regrasp adjusts by
    ``W u + ε``, ε ~ N(0, Σ) (6-D), and the update is the weighted regression of
    :func:`~gps.reps.reps_linear_gaussian_update`. Both start with the same adjustment spread
    for whitened features. The inputs u are the n features φ, and a constant 1 after them
    with ``bias`` (m = n + 1).

    Attributes:
        mean: μ, row-major ``W`` (6·m,).
        cov: Σ, (6·m, 6·m) over the weights or (6, 6) over the adjustment.
        exploration: ``"parameter"`` or ``"action"``.
        bias: The last column of ``W`` multiplies a constant 1 (an affine policy).
    """

    mean: np.ndarray
    cov: np.ndarray
    exploration: str = "parameter"
    bias: bool = False

    def __post_init__(self) -> None:
        if self.exploration not in EXPLORATIONS:
            raise ValueError(f"exploration must be one of {EXPLORATIONS}, "
                             f"got {self.exploration!r}")

    @classmethod
    def initial(cls, components: int, init_std: tuple[float, ...],
                exploration: str = "parameter", bias: bool = False) -> LinearRegraspPolicy:
        """W = 0 and a diagonal Σ.

        Σ gives each of output k's weights the std ``init_std[k]`` (the bias weight too, its
        input 1 being as large as a whitened feature), or the adjustment the std
        ``√n · init_std[k]`` of n unit-variance features, with or without the bias.
        """
        std = np.asarray(init_std, dtype=np.float64)
        m = components + int(bias)
        if exploration == "action":
            return cls(np.zeros(6 * m), np.diag(components * std**2), exploration, bias)
        return cls(np.zeros(6 * m), np.diag(np.repeat(std, m)**2), exploration, bias)

    def state_dict(self) -> dict[str, Any]:
        """Plain tensors and a string (``torch.load(weights_only=True)`` safe)."""
        return {"mean": torch.from_numpy(self.mean), "cov": torch.from_numpy(self.cov),
                "exploration": self.exploration, "bias": self.bias}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> LinearRegraspPolicy:
        """Rebuild what :meth:`state_dict` saved.

        Files without ``exploration`` predate it and explored in the parameters; files
        without ``bias`` are linear.
        """
        return cls(state["mean"].numpy(), state["cov"].numpy(),
                   state.get("exploration", "parameter"), bool(state.get("bias", False)))

    @property
    def W(self) -> np.ndarray:
        """The mean map (6, m): n feature columns, then the bias column with ``bias``."""
        return self.mean.reshape(6, -1)

    @property
    def components(self) -> int:
        """n, the features the policy reads."""
        return self.W.shape[1] - int(self.bias)

    def inputs(self, phi: np.ndarray) -> np.ndarray:
        """The inputs u (..., m): φ's first n features (..., ≥ n), then a 1 with ``bias``."""
        u = np.asarray(phi, dtype=np.float64)[..., :self.components]
        if self.bias:
            u = np.concatenate([u, np.ones((*u.shape[:-1], 1))], axis=-1)
        return u

    def act(self, phi: np.ndarray) -> np.ndarray:
        """The mean adjustments (..., 6) for features φ (..., ≥ n)."""
        return self.inputs(phi) @ self.W.T

    def explore(self, phi: np.ndarray, rng: np.random.Generator
                ) -> tuple[np.ndarray, np.ndarray]:
        """A sampled adjustment (6,) for features φ (≥ n,), and the sample the update uses.

        The sample is the drawn weights θ (6·m,), or the adjustment itself.
        """
        u = self.inputs(phi)
        if self.exploration == "action":
            a = self.W @ u + rng.multivariate_normal(np.zeros(6), self.cov)
            return a, a
        theta = rng.multivariate_normal(self.mean, self.cov)
        return theta.reshape(6, -1) @ u, theta

    def updated(self, samples: np.ndarray, phis: np.ndarray, rewards: np.ndarray,
                epsilon: float, ridge: np.ndarray, baseline: np.ndarray | None = None,
                mean_prior: float = 0.0) -> LinearRegraspPolicy:
        """The REPS update from ``explore``'s samples (N, ·), features (N, n), rewards (N,).

        ``ridge`` (Σ's size) floors Σ's diagonal; ``baseline`` holds the value features of
        the samples' contexts (:func:`~gps.reps.reps_weights`), None for the plain weights;
        ``mean_prior`` (``exploration="action"`` only) weighs this map as the regression's
        prior (``reps.mean_prior``).
        """
        if self.exploration == "action":
            W, cov, _ = reps_linear_gaussian_update(self.inputs(phis), samples, rewards,
                                                    epsilon, ridge, features=baseline,
                                                    previous=self.W, prior_weight=mean_prior)
            return LinearRegraspPolicy(W.ravel(), cov, "action", self.bias)
        if mean_prior:
            raise ValueError("mean_prior is a prior on the action map's regression; a "
                             "parameter-exploring policy has none")
        mean, cov, _ = reps_update(samples, rewards, epsilon, ridge, features=baseline)
        return LinearRegraspPolicy(mean, cov, "parameter", self.bias)


@dataclass
class MixtureRegraspPolicy:
    """A mixture of action-exploring linear (or affine) regrasp policies (``reps.modes``).

    Each regrasp draws mode k with probability ``weights[k]``, then its adjustment
    ``Wₖ u + ε``, ε ~ N(0, Σ) (the modes share Σ); the update
    (:func:`~gps.reps.reps_mixture_update`) refits the mixture to the REPS-weighted
    adjustments by EM. A failed box grasp near its diagonal is recovered by a 45° turn either
    way; one Gaussian rewarded on both sides averages the turns to none (``docs/regrasp-rounds.md``,
    round 5), a mode can keep one (round 6: the box's modes learned −46°, though that did not
    recover more grasps). The mean policy (:meth:`act`, what is distilled) is the most
    probable mode's map: the mixture's mean would be that average again.

    Attributes:
        modes: The modes, each ``exploration="action"``, all with the same inputs and Σ.
        weights: Mode probabilities (K,), summing to 1.
    """

    modes: list[LinearRegraspPolicy]
    weights: np.ndarray

    def __post_init__(self) -> None:
        first = self.modes[0]
        if any(m.exploration != "action" or m.bias != first.bias or m.W.shape != first.W.shape
               or not np.array_equal(m.cov, first.cov) for m in self.modes):
            raise ValueError("a mixture's modes must all explore in the action and share "
                             "their inputs and covariance")
        if len(self.weights) != len(self.modes):
            raise ValueError(f"{len(self.modes)} modes but {len(self.weights)} weights")

    @classmethod
    def initial(cls, modes: int, components: int, init_std: tuple[float, ...],
                bias: bool, rng: np.random.Generator) -> MixtureRegraspPolicy:
        """Equal weights and modes that start apart, with the action spread Σ₀ of one policy.

        Σ₀ is :meth:`LinearRegraspPolicy.initial`'s. Identical modes would see alike samples
        and stay alike. An affine mode's constant starts at an adjustment drawn from N(0, Σ₀),
        as k-means starts its centres at data points, and its feature weights at 0; a linear
        mode's weights are drawn with std ``init_std[k]`` each (output k).
        """
        base = LinearRegraspPolicy.initial(components, init_std, "action", bias)
        m = base.W.shape[1]
        means = []
        for _ in range(modes):
            if bias:
                W = np.zeros((6, m))
                W[:, -1] = rng.multivariate_normal(np.zeros(6), base.cov)
            else:
                W = rng.normal(0.0, np.asarray(init_std, dtype=np.float64)[:, None], (6, m))
            means.append(W.ravel())
        return cls([LinearRegraspPolicy(mean, base.cov.copy(), "action", bias)
                    for mean in means], np.full(modes, 1.0 / modes))

    @property
    def exploration(self) -> str:
        """Always ``"action"``."""
        return "action"

    @property
    def bias(self) -> bool:
        """Whether the modes are affine."""
        return self.modes[0].bias

    @property
    def components(self) -> int:
        """n, the features the policy reads."""
        return self.modes[0].components

    @property
    def likeliest(self) -> LinearRegraspPolicy:
        """The most probable mode."""
        return self.modes[int(np.argmax(self.weights))]

    @property
    def W(self) -> np.ndarray:
        """The most probable mode's map (6, m)."""
        return self.likeliest.W

    def inputs(self, phi: np.ndarray) -> np.ndarray:
        """The inputs u (..., m), as :meth:`LinearRegraspPolicy.inputs`."""
        return self.modes[0].inputs(phi)

    def act(self, phi: np.ndarray) -> np.ndarray:
        """The most probable mode's mean adjustments (..., 6)."""
        return self.likeliest.act(phi)

    def explore(self, phi: np.ndarray, rng: np.random.Generator
                ) -> tuple[np.ndarray, np.ndarray]:
        """A sampled adjustment (6,), twice (the update refits the modes to the actions)."""
        k = int(rng.choice(len(self.modes), p=self.weights))
        return self.modes[k].explore(phi, rng)

    def updated(self, samples: np.ndarray, phis: np.ndarray, rewards: np.ndarray,
                epsilon: float, ridge: np.ndarray, baseline: np.ndarray | None = None,
                mean_prior: float = 0.0) -> MixtureRegraspPolicy:
        """The REPS update from ``explore``'s actions (N, 6), features (N, n), rewards (N,).

        ``baseline`` as in :meth:`LinearRegraspPolicy.updated`; a mixture's EM takes no
        ``mean_prior``.
        """
        if mean_prior:
            raise ValueError("mean_prior is a prior on one map's regression; a mixture's EM "
                             "takes none (reps.modes=1)")
        Ws, cov, weights, _ = reps_mixture_update(
            self.inputs(phis), samples, rewards, epsilon, [m.W for m in self.modes],
            self.modes[0].cov, self.weights, ridge, features=baseline)
        return MixtureRegraspPolicy([LinearRegraspPolicy(W.ravel(), cov.copy(), "action",
                                                         self.bias) for W in Ws], weights)

    def state_dict(self) -> dict[str, Any]:
        """Plain tensors and a string (``torch.load(weights_only=True)`` safe)."""
        return {"mean": torch.from_numpy(np.stack([m.mean for m in self.modes])),
                "cov": torch.from_numpy(np.stack([m.cov for m in self.modes])),
                "mode_weights": torch.from_numpy(np.asarray(self.weights, dtype=np.float64)),
                "exploration": "action", "bias": self.bias}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> MixtureRegraspPolicy:
        """Rebuild what :meth:`state_dict` saved."""
        bias = bool(state["bias"])
        return cls([LinearRegraspPolicy(mean, cov, "action", bias)
                    for mean, cov in zip(state["mean"].numpy(), state["cov"].numpy(),
                                         strict=True)], state["mode_weights"].numpy())


RegraspPolicy = LinearRegraspPolicy | MixtureRegraspPolicy
"""Either form of a learned regrasp policy."""


def policy_from_state_dict(state: dict[str, Any]) -> RegraspPolicy:
    """Rebuild either policy from its ``state_dict`` (a mixture's holds ``mode_weights``)."""
    if "mode_weights" in state:
        return MixtureRegraspPolicy.from_state_dict(state)
    return LinearRegraspPolicy.from_state_dict(state)


def initial_policy(config: REPSRunConfig, rng: np.random.Generator) -> RegraspPolicy:
    """The policy a search starts from: ``config.modes`` modes (one: linear, W = 0)."""
    if config.modes > 1:
        return MixtureRegraspPolicy.initial(config.modes, config.inputs, config.init_std,
                                            config.bias, rng)
    return LinearRegraspPolicy.initial(config.inputs, config.init_std, config.exploration,
                                       config.bias)


class Batch(NamedTuple):
    """One REPS update's regrasps, as the update reads them."""

    samples: np.ndarray
    """What ``explore`` drew (N, ·): the weights θ, or the adjustments."""
    phis: np.ndarray
    """Features of the grasps they adjusted (N, n)."""
    rewards: np.ndarray
    """Their rewards (N,)."""


class SearchState(NamedTuple):
    """Where a REPS search stands after an update: what a resumed search needs."""

    policy: RegraspPolicy
    """The policy after the last update."""
    curve: list[float]
    """Mean reward of each update's batch."""
    batches: tuple[Batch, ...] = ()
    """The last ``reps.reuse − 1`` batches (or fewer, early on), oldest first: the next fit
    reads them beside its own."""


def _mode_count(policy: RegraspPolicy) -> int:
    return len(policy.modes) if isinstance(policy, MixtureRegraspPolicy) else 1


def learn_policy(grasp: Callable[[np.ndarray, bool], list[GraspOutcome]],
                 random_grasps: Callable[[int], np.ndarray], config: REPSRunConfig,
                 rng: np.random.Generator,
                 progress: Callable[[int, float], None] | None = None,
                 start: SearchState | None = None,
                 checkpoint: Callable[[SearchState], None] | None = None,
                 ) -> tuple[RegraspPolicy, list[float]]:
    """Learn one object's regrasp policy (seed 001 §V-B-1 procedure).

    A random grasp predicted to fail is followed by up to ``max_regrasps`` regrasps, each with
    a fresh θ from the policy, the adjustment (from the previous grasp's features) made in the
    previous grasp's hand frame; regrasping stops at a reward of 1. Every ``samples_per_update``
    regrasps the policy takes a REPS step, fitted on that batch and the ``reuse − 1`` before
    it, each regrasp weighed against the value baseline ``reps.baseline`` of its features.
    Grasps are batched (the chains advance one regrasp at a time together), so ``grasp`` can
    run them in parallel.

    Args:
        grasp: Runs grasps at offsets (n, 6) and reports their outcomes, in order; its flag
            says the grasps are regrasps (for initial grasps only the verdict is used).
        random_grasps: Draws ``n`` random initial grasp offsets (n, 6).
        config: REPS settings.
        rng: Policy-sampling generator.
        progress: Called after each update with its index and mean reward.
        start: The state after the updates already made (a resumed run goes on from update
            ``len(start.curve)``).
        checkpoint: Called with the state after each update (with the generators' states
            saved beside it, a run killed later resumes exactly).

    Returns:
        The final policy and the mean reward of each batch (the learning curve).

    Raises:
        ValueError: ``start`` was searched with another exploration, bias or mode count, or
            holds fewer batches than ``reps.reuse`` needs.
    """
    single = LinearRegraspPolicy.initial(config.inputs, config.init_std,
                                         config.exploration, config.bias)
    ridge = config.min_std**2 * np.diag(single.cov)
    keep = config.reuse - 1
    if start is not None:
        _check_resumable(start, config)
        policy, curve, batches = copy.deepcopy(start.policy), list(start.curve), start.batches
    else:
        policy, curve, batches = initial_policy(config, rng), [], ()
    batches = batches[-keep:] if keep else ()
    for update in range(len(curve), config.updates):
        batch = _regrasp_batch(policy, grasp, random_grasps, config, rng)
        curve.append(float(batch.rewards.mean()))
        fit = Batch(*(np.concatenate(parts) for parts in zip(*batches, batch, strict=True)))
        baseline = value_features(fit.phis[:, :config.inputs], config.baseline)
        policy = policy.updated(fit.samples, fit.phis, fit.rewards, config.epsilon, ridge,
                                baseline, config.mean_prior)
        batches = (*batches, batch)[-keep:] if keep else ()
        if checkpoint is not None:
            checkpoint(SearchState(policy, curve, batches))
        if progress is not None:
            progress(update, curve[-1])
    return policy, curve


def _check_resumable(start: SearchState, config: REPSRunConfig) -> None:
    """Refuse a start that the configured search could not have reached."""
    if start.policy.exploration != config.exploration:
        raise ValueError(f"cannot resume a {start.policy.exploration}-exploring search with "
                         f"reps.exploration={config.exploration!r}")
    if start.policy.bias != config.bias:
        raise ValueError(f"cannot resume a search with bias={start.policy.bias} with "
                         f"reps.bias={config.bias}")
    if _mode_count(start.policy) != config.modes:
        raise ValueError(f"cannot resume a search with {_mode_count(start.policy)} mode(s) "
                         f"with reps.modes={config.modes}")
    needed = min(config.reuse - 1, len(start.curve))
    if len(start.batches) < needed:
        raise ValueError(f"cannot resume with reps.reuse={config.reuse}: the next fit needs "
                         f"the last {needed} batch(es) and the saved search holds "
                         f"{len(start.batches)}")


def _regrasp_batch(policy: RegraspPolicy,
                   grasp: Callable[[np.ndarray, bool], list[GraspOutcome]],
                   random_grasps: Callable[[int], np.ndarray], config: REPSRunConfig,
                   rng: np.random.Generator) -> Batch:
    """``samples_per_update`` regrasps of fresh failed grasps by ``policy`` (chains of them)."""
    N = config.samples_per_update
    samples: list[np.ndarray] = []
    phis: list[np.ndarray] = []
    rewards: list[float] = []
    while len(rewards) < N:
        offsets = random_grasps(max(N - len(rewards), 4))
        chains = [(o, out) for o, out in zip(offsets, grasp(offsets, False), strict=True)
                  if not out.predicted_success]
        for _ in range(config.max_regrasps):
            chains = chains[:N - len(rewards)]
            if not chains:
                break
            drawn = [policy.explore(out.phi, rng) for _, out in chains]
            moved = compose_adjustment(np.array([o for o, _ in chains]),
                                       np.array([a for a, _ in drawn]))
            results = grasp(moved, True)
            samples += [x for _, x in drawn]
            phis += [out.phi for _, out in chains]
            rewards += [regrasp_reward(r) for r in results]
            chains = [(o, r) for o, r in zip(moved, results, strict=True)
                      if regrasp_reward(r) < 1.0]
    return Batch(np.array(samples), np.array(phis), np.array(rewards))
