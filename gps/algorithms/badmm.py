"""BADMM guided policy search: Lagrange multipliers drive the policy and the trajectories to agree.

Levine, Finn, Darrell & Abbeel 2016, "End-to-end training of deep visuomotor policies",
JMLR 17, §4 and Appendix A.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from gps.agent import Agent
from gps.algorithms.base import ConditionFit, CStepResult
from gps.algorithms.config import AlgorithmConfig, PolicySettings
from gps.algorithms.global_policy import GlobalPolicyAlgorithm
from gps.algorithms.registry import register_algorithm
from gps.controllers.linear_gaussian import LinearGaussianController
from gps.cost.base import Cost
from gps.cost.quadratic import QuadraticCost
from gps.policy_opt.base import PolicyOpt
from gps.sample import SampleList
from gps.traj_opt.kl import policy_kl_cost, sample_kl_divergence
from gps.traj_opt.optimizer import optimize_trajectory

__all__ = ["BADMM", "BADMMSettings", "augmented_cost"]


@dataclasses.dataclass(frozen=True)
class BADMMSettings(PolicySettings):
    """BADMM's own settings (Levine et al. 2016, Appendix A)."""

    initial_policy_weight: float = 0.01
    """ν_t at the start: the weight of ``KL(p ‖ π_θ)`` in the C-step."""
    dual_rate: float = 0.1
    """α of the dual step ``λ_t ← λ_t + α·ν_t·Σ_p⁻¹(E_p[u_t] − E_π[u_t])``."""
    weight_increase: float = 2.0
    """Factor on ν_t where its step's KL(p ‖ π) is above ``mean + upper·std`` over steps."""
    weight_decrease: float = 0.5
    """Factor on ν_t where its step's KL(p ‖ π) is below ``mean − lower·std``."""
    upper: float = 0.5
    """Standard deviations above the mean KL that raise ν_t."""
    lower: float = 1.0
    """Standard deviations below the mean KL that lower ν_t."""
    max_policy_weight: float = 1e4
    """Upper bound of ν_t."""

    def __post_init__(self) -> None:
        if not (self.initial_policy_weight > 0 and self.dual_rate >= 0
                and self.max_policy_weight >= self.initial_policy_weight):
            raise ValueError("BADMMSettings needs initial_policy_weight > 0, dual_rate >= 0 "
                             "and max_policy_weight >= initial_policy_weight")
        if not (self.weight_increase >= 1 and 0 < self.weight_decrease <= 1):
            raise ValueError("BADMMSettings needs weight_increase >= 1 and "
                             "0 < weight_decrease <= 1")


def augmented_cost(cost: QuadraticCost, policy: LinearGaussianController, nu: np.ndarray,
                   lagrange: np.ndarray) -> QuadraticCost:
    """The C-step's cost ``c(x, u) + λ_tᵀu + ν_t·(−log π̄(u|x))`` (Levine et al. 2016, App. A).

    Only the cross-entropy part of ``ν_t·KL(p ‖ π̄)`` is a cost; its entropy part
    ``−ν_t H(p)`` is the backward pass's: pass ``ν`` as ``entropy_weight`` to
    :func:`gps.traj_opt.optimize_trajectory`, which then divides step t by ``η + ν_t`` and
    rescales the value passed back by ``(η + ν_{t+1})/(η + ν_t)``.

    Args:
        cost: The quadratic model of the task cost, T steps.
        policy: The policy's linearisation ``π̄``.
        nu: ν_t, shape (T,).
        lagrange: λ_t, shape (T, dU).
    """
    dX = policy.dX
    kl = policy_kl_cost(policy)
    cv = cost.cv + nu[:, None] * kl.cv
    cv[:, dX:] += lagrange
    return QuadraticCost(cost.Cm + nu[:, None, None] * kl.Cm, cv, cost.cc + nu * kl.cc)


@register_algorithm("badmm")
class BADMM(GlobalPolicyAlgorithm):
    """BADMM GPS: the augmented Lagrangian of ``E_π[u_t] = E_p[u_t]`` split into two steps.

    Levine et al. 2016, §4 and Appendix A. With multipliers ``λ_t`` (dU,) on the action
    means and weights ``ν_t`` on the KL between the two distributions, one iteration is

    1. C-step: ``min_p E_p[c(x, u) + λ_tᵀu_t] + ν_t KL(p ‖ π̄)`` subject to
       ``KL(p ‖ p_prev) ≤ ε`` (LQR on the fitted dynamics; ``π̄`` the policy's linearisation;
       :func:`augmented_cost`, each step divided by ``η + ν_t``);
    2. S-step: ``min_θ Σ_t ν_t KL(π_θ ‖ p) − λ_tᵀE_π[u_t]``, i.e. the supervised fit to
       ``K x + k + (ν_t Σ_p⁻¹)⁻¹ λ_t`` with precision ``Σ_p⁻¹`` and weight ``ν_t``;
    3. dual step: ``λ_t ← λ_t + α ν_t Σ_p⁻¹ (E_p[u_t] − E_π[u_t])`` on the samples' states,
       then ``ν_t`` raised or lowered where ``KL_t(p ‖ π)`` stands out from the other steps'.

    The policy is first fitted to the initial controllers (iteration 0), as in MDGPS. One
    inner iteration per sampling iteration.
    """

    Settings: ClassVar[type] = BADMMSettings
    settings: BADMMSettings

    def __init__(self, agent: Agent, cost: Cost, config: AlgorithmConfig,
                 initial_controllers: Sequence[LinearGaussianController],
                 policy_opt: PolicyOpt | None = None):
        """As :class:`GPSAlgorithm`, plus the multipliers ``λ`` and weights ``ν``."""
        super().__init__(agent, cost, config, initial_controllers, policy_opt)
        M, T, dU = agent.conditions, agent.T, agent.dU
        self.lagrange = np.zeros((M, T, dU))
        """λ_t per condition, shape (M, T, dU)."""
        self.policy_weight = np.full((M, T), self.settings.initial_policy_weight)
        """ν_t per condition, shape (M, T)."""
        self.disagreement = np.zeros(M)
        """Mean ‖E_p[u|x] − E_π[u|o]‖ on the latest samples after the S-step, shape (M,)."""
        self._linearizations: list[LinearGaussianController] = []

    def _references(self, samples: Sequence[SampleList]) -> list[LinearGaussianController]:
        """The trust region's reference: the controllers that produced the samples."""
        if self.iteration_count == 0:
            with self._timed("policy_training"):
                self._train_policy(samples)
        self._linearizations = self._linearize_policy(samples)
        return list(self.controllers)

    def _c_step(self, m: int, samples: SampleList, fit: ConditionFit,
                reference: LinearGaussianController, eps: float) -> CStepResult:
        nu = self.policy_weight[m]
        augmented = augmented_cost(fit.cost, self._linearizations[m], nu, self.lagrange[m])
        result = optimize_trajectory(fit.dynamics, augmented, reference, eps, self.eta[m],
                                     self.config.traj_opt, entropy_weight=nu)
        return CStepResult(result.controller, result.eta, result.kl)

    def _after_c_step(self, samples: Sequence[SampleList]) -> None:
        """S-step toward the shifted controller means, then the dual step on λ and ν."""
        shifts = [np.linalg.solve(c.inv_pol_covar,
                                  (self.lagrange[m] / self.policy_weight[m][:, None])[..., None]
                                  )[..., 0] for m, c in enumerate(self.controllers)]
        targets = [c.mean_actions(s.X) + shift
                   for c, s, shift in zip(self.controllers, samples, shifts, strict=True)]
        weights = [np.broadcast_to(self.policy_weight[m], (len(s), self.agent.T))
                   for m, s in enumerate(samples)]
        self._train_policy(samples, targets, weights)
        linearizations = self._linearize_policy(samples)
        for m, (c, s) in enumerate(zip(self.controllers, samples, strict=True)):
            self._dual_step(m, c, s, linearizations[m])

    def _dual_step(self, m: int, controller: LinearGaussianController, samples: SampleList,
                   policy: LinearGaussianController) -> None:
        """``λ_t += α ν_t Σ_p⁻¹ mean_i(E_p[u|x_i] − E_π[u|o_i])``, then adapt ``ν_t``."""
        s = self.settings
        traj_mu = controller.mean_actions(samples.X)
        policy_mu, _ = self.policy_opt.policy.prob(samples.obs)
        gap = (traj_mu - policy_mu).mean(axis=0)  # (T, dU)
        self.disagreement[m] = float(np.linalg.norm(traj_mu - policy_mu, axis=2).mean())
        step = np.einsum("tij,tj->ti", controller.inv_pol_covar, gap)
        self.lagrange[m] += s.dual_rate * self.policy_weight[m][:, None] * step
        kl = sample_kl_divergence(controller, policy, samples.X)
        mean, std = kl.mean(), kl.std()
        nu = self.policy_weight[m]
        nu = np.where(kl > mean + s.upper * std, nu * s.weight_increase, nu)
        nu = np.where(kl < mean - s.lower * std, nu * s.weight_decrease, nu)
        self.policy_weight[m] = np.clip(nu, 1e-8, s.max_policy_weight)

    def state_dict(self) -> dict[str, Any]:
        """The base state plus λ and ν."""
        return {**super().state_dict(), "lagrange": self.lagrange.copy(),
                "policy_weight": self.policy_weight.copy()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""
        super().load_state_dict(state)
        self.lagrange = np.array(state["lagrange"], dtype=float)
        self.policy_weight = np.array(state["policy_weight"], dtype=float)

