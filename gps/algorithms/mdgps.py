"""Mirror-descent GPS (Montgomery & Levine 2016): C-step toward the global policy, then S-step."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from gps.agent import Agent, Policy
from gps.algorithms.base import GPSAlgorithm
from gps.algorithms.config import AlgorithmConfig
from gps.algorithms.registry import register_algorithm
from gps.controllers.linear_gaussian import LinearGaussianController
from gps.cost.base import Cost
from gps.dynamics.prior import GMMPrior
from gps.policy_opt.base import PolicyOpt
from gps.policy_opt.linearization import linearize_policy, policy_points
from gps.sample import SampleList

__all__ = ["MDGPS"]


@register_algorithm("mdgps")
class MDGPS(GPSAlgorithm):
    """MDGPS: each C-step is KL-constrained to the linearised global policy.

    Iteration 0 first fits the global policy to the initial controllers, so that its
    linearisation is a meaningful reference.
    """

    def __init__(self, agent: Agent, cost: Cost, config: AlgorithmConfig,
                 initial_controllers: Sequence[LinearGaussianController],
                 policy_opt: PolicyOpt):
        """As :class:`GPSAlgorithm`, plus the global policy's optimiser (S-step)."""
        super().__init__(agent, cost, config, initial_controllers)
        self.policy_opt = policy_opt
        self.policy_prior = GMMPrior(config.policy_prior) if config.policy_prior else None

    def _sampling_policy(self, m: int) -> Policy:
        if self.config.sample_on_policy and self.iteration_count > 0:
            return self.policy_opt.policy
        return self.controllers[m]

    def _references(self, samples: Sequence[SampleList]) -> list[LinearGaussianController]:
        if self.iteration_count == 0:
            with self._timed("policy_training"):
                self._after_c_step(samples)
        fits = [self.policy_opt.policy.prob(s.obs) for s in samples]
        if self.policy_prior is not None:
            self.policy_prior.update(np.concatenate(
                [policy_points(s.X, mu) for s, (mu, _) in zip(samples, fits, strict=True)]))
        return [linearize_policy(s.X, mu, sigma.mean(axis=0), self.policy_prior)
                for s, (mu, sigma) in zip(samples, fits, strict=True)]

    def state_dict(self) -> dict[str, Any]:
        """The base state plus the global policy's optimiser and the policy prior."""
        return {**super().state_dict(), "policy_opt": self.policy_opt.state_dict(),
                "policy_prior": (self.policy_prior.state_dict()
                                 if self.policy_prior is not None else None)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""
        super().load_state_dict(state)
        self.policy_opt.load_state_dict(state["policy_opt"])
        if self.policy_prior is not None:
            self.policy_prior.load_state_dict(state["policy_prior"])

    def _after_c_step(self, samples: Sequence[SampleList]) -> None:
        """S-step: train the global policy toward every local controller on its samples."""
        obs = np.concatenate([s.obs for s in samples])
        target_mu = np.concatenate([c.mean_actions(s.X)
                                    for c, s in zip(self.controllers, samples, strict=True)])
        target_prec = np.concatenate([np.broadcast_to(c.inv_pol_covar, (len(s),
                                                                        *c.inv_pol_covar.shape))
                                      for c, s in zip(self.controllers, samples, strict=True)])
        self.policy_opt.update(obs, target_mu, target_prec, np.ones(target_mu.shape[:2]))
