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
        # one prior per condition, as the GPS code base: a shared buffer of the last
        # max_samples samples would never hold the early conditions' samples
        prior = config.policy_prior
        self.policy_priors = [GMMPrior(prior) if prior else None
                              for _ in range(agent.conditions)]

    def _sampling_policy(self, m: int) -> Policy:
        if self.config.sample_on_policy and self.iteration_count > 0:
            return self.policy_opt.policy
        return self.controllers[m]

    def _references(self, samples: Sequence[SampleList]) -> list[LinearGaussianController]:
        if self.iteration_count == 0:
            with self._timed("policy_training"):
                self._after_c_step(samples)
        references = []
        for s, prior in zip(samples, self.policy_priors, strict=True):
            mu, sigma = self.policy_opt.policy.prob(s.obs)
            if prior is not None:
                prior.update(policy_points(s.X, mu))
            references.append(linearize_policy(s.X, mu, sigma.mean(axis=0), prior))
        return references

    def state_dict(self) -> dict[str, Any]:
        """The base state plus the global policy's optimiser and the policy priors."""
        return {**super().state_dict(), "policy_opt": self.policy_opt.state_dict(),
                "policy_priors": [p.state_dict() if p is not None else None
                                  for p in self.policy_priors]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""
        super().load_state_dict(state)
        self.policy_opt.load_state_dict(state["policy_opt"])
        for prior, prior_state in zip(self.policy_priors, state["policy_priors"], strict=True):
            if prior is not None:
                prior.load_state_dict(prior_state)

    def _after_c_step(self, samples: Sequence[SampleList]) -> None:
        """S-step: train the global policy toward every local controller on its samples."""
        obs = np.concatenate([s.obs for s in samples])
        target_mu = np.concatenate([c.mean_actions(s.X)
                                    for c, s in zip(self.controllers, samples, strict=True)])
        target_prec = np.concatenate([np.broadcast_to(c.inv_pol_covar, (len(s),
                                                                        *c.inv_pol_covar.shape))
                                      for c, s in zip(self.controllers, samples, strict=True)])
        self.policy_opt.update(obs, target_mu, target_prec, np.ones(target_mu.shape[:2]))
