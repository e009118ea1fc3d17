"""What the algorithms with a global policy share: its linearisation and its S-step."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from gps.agent import Agent
from gps.algorithms.base import GPSAlgorithm
from gps.algorithms.config import AlgorithmConfig, PolicySettings
from gps.controllers.linear_gaussian import LinearGaussianController
from gps.cost.base import Cost
from gps.dynamics.prior import GMMPrior
from gps.policy_opt.base import PolicyOpt
from gps.policy_opt.linearization import jacobian_linearization, linearize_policy, policy_points
from gps.sample import SampleList

__all__ = ["GlobalPolicyAlgorithm"]


class GlobalPolicyAlgorithm(GPSAlgorithm):
    """A GPS algorithm that trains a global policy (``policy_opt``) from its local controllers.

    Registers nothing itself; MDGPS, BADMM and their variants build on it.
    """

    Settings: ClassVar[type] = PolicySettings
    requires_policy: ClassVar[bool] = True
    warm_start: ClassVar[str] = "traj_opt"
    """The trajectory-only algorithm whose local controllers it starts from when a run's
    stage 1 pretrains them (``gps bench algorithms``)."""
    policy_opt: PolicyOpt

    def __init__(self, agent: Agent, cost: Cost, config: AlgorithmConfig,
                 initial_controllers: Sequence[LinearGaussianController],
                 policy_opt: PolicyOpt | None = None):
        """As :class:`GPSAlgorithm`; ``policy_opt`` is required."""
        super().__init__(agent, cost, config, initial_controllers, policy_opt)
        # one prior per condition, as the GPS code base: a shared buffer of the last
        # max_samples samples would never hold the early conditions' samples
        prior = self.settings.policy_prior
        regression = self.settings.linearization == "regression"
        self.policy_priors = [GMMPrior(prior) if prior and regression else None
                              for _ in range(agent.conditions)]
        if not regression and getattr(agent, "state_columns", None) is None:
            raise ValueError(f"linearization 'jacobian' needs an agent whose observation "
                             f"carries its state (state_columns); {type(agent).__name__} has "
                             f"none: use linearization 'regression'")

    def _linearize_policy(self, samples: Sequence[SampleList]) -> list[LinearGaussianController]:
        """The global policy's linear-Gaussian fit ``(K̄, k̄, S̄)`` along each condition's samples.

        By the settings' ``linearization``: its Jacobian in the observed state
        (:func:`jacobian_linearization`), or the regression, which updates each condition's
        policy prior with the samples first.
        """
        policy = self.policy_opt.policy
        if self.settings.linearization == "jacobian":
            columns = self.agent.state_columns
            assert columns is not None
            return [jacobian_linearization(s.X, *policy.mean_jacobian(s.obs, columns),
                                           policy.pol_covar) for s in samples]
        linearizations = []
        for s, prior in zip(samples, self.policy_priors, strict=True):
            mu, sigma = policy.prob(s.obs)
            if prior is not None:
                prior.update(policy_points(s.X, mu))
            linearizations.append(linearize_policy(s.X, mu, sigma.mean(axis=0), prior))
        return linearizations

    def _train_policy(self, samples: Sequence[SampleList],
                      target_mu: Sequence[np.ndarray] | None = None,
                      target_wt: Sequence[np.ndarray] | None = None) -> None:
        """S-step: fit the global policy to the local controllers on their samples' states.

        Args:
            samples: Each condition's samples.
            target_mu: Per condition, target mean actions (N, T, dU); default the controllers'
                means ``K x + k`` at the samples' states.
            target_wt: Per condition, weights (N, T); default ones.
        """
        pairs = list(zip(self.controllers, samples, strict=True))
        obs = np.concatenate([s.obs for s in samples])
        mu = np.concatenate(target_mu if target_mu is not None
                            else [c.mean_actions(s.X) for c, s in pairs])
        prec = np.concatenate([np.broadcast_to(c.inv_pol_covar, (len(s), *c.inv_pol_covar.shape))
                               for c, s in pairs])
        wt = (np.concatenate(target_wt) if target_wt is not None
              else np.ones(mu.shape[:2]))
        self.policy_opt.update(obs, mu, prec, wt)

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
