"""Mirror-descent GPS (Montgomery & Levine 2016): C-step toward the global policy, then S-step."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import ClassVar, Literal

import numpy as np

from gps.agent import Policy
from gps.algorithms.base import ConditionFit, expected_total_cost
from gps.algorithms.config import PolicySettings
from gps.algorithms.global_policy import GlobalPolicyAlgorithm
from gps.algorithms.registry import register_algorithm
from gps.controllers.linear_gaussian import LinearGaussianController
from gps.sample import SampleList
from gps.traj_opt.step_size import adapt_step_multiplier

__all__ = ["MDGPS", "MDGPSSettings"]


@dataclasses.dataclass(frozen=True)
class MDGPSSettings(PolicySettings):
    """MDGPS's own settings."""

    sample_on_policy: bool = False
    """After iteration 0, sample the global policy instead of the local controllers.

    The C-step stays KL-close to the policy's linearisation on those samples and the step size
    compares its expected costs (Montgomery & Levine 2016, Algorithm 2, on-policy variant)."""
    step_rule: Literal["laplace", "mc", "fixed"] = "fixed"
    """How the KL step adapts from the second iteration on. ``fixed`` (default): the step
    stays at ``step.initial_step_mult``, mirror descent with a constant step (as PIGPS).
    ``laplace``: per condition, the improvement the last C-step predicted against the one the
    linearised policy shows under the new samples' fit (Montgomery & Levine 2016 §4.3).
    ``mc``: one multiplier for every condition, from the predicted improvement against the
    change of the samples' own mean cost, averaged over the conditions (the ``mc`` rule of
    the GPS code base). Both adaptive rules charge the step with what the S-step loses in
    following the local controllers when the policy cannot act as they do (a CNN that
    must find the object in its image, controllers that know where it is): a smaller step
    cannot recover that loss, it only binds the controllers closer to the policy."""


@register_algorithm("mdgps")
class MDGPS(GlobalPolicyAlgorithm):
    """MDGPS: each C-step is KL-constrained to the linearised global policy.

    Montgomery & Levine 2016, "Guided policy search via approximate mirror descent", eq. (5):
    ``min_p E_p[c] s.t. KL(p ‖ π̄) ≤ ε``, then the S-step
    ``min_θ Σ KL(π_θ ‖ p)`` on the samples. Iteration 0 first fits the global policy to the
    initial controllers, so that its linearisation is a meaningful reference.
    """

    Settings: ClassVar[type] = MDGPSSettings
    settings: MDGPSSettings

    def _adapted_steps(self, references: Sequence[LinearGaussianController],
                       fits: Sequence[ConditionFit]) -> np.ndarray:
        if self.settings.step_rule == "laplace":
            return super()._adapted_steps(references, fits)
        if self.settings.step_rule == "fixed":
            return np.full(len(fits), self.config.step.initial_step_mult)
        previous = np.mean([f.sample_costs.sum(axis=1).mean() for _, f in self._previous])
        predicted = np.mean([expected_total_cost(c, f) for c, (_, f)
                             in zip(self.controllers, self._previous, strict=True)])
        actual = np.mean([f.sample_costs.sum(axis=1).mean() for f in fits])
        step = adapt_step_multiplier(float(np.mean(self.step_mult)), float(previous),
                                     float(predicted), float(actual), self.config.step)
        return np.full(len(fits), step)

    def _on_policy(self) -> bool:
        """True when this iteration's samples come from the global policy."""
        return self.settings.sample_on_policy and self.iteration_count > 0

    def _sampling_policy(self, m: int) -> Policy:
        if self._on_policy():
            return self.policy_opt.policy
        return self.controllers[m]

    def _sampled_from(self, m: int, reference: LinearGaussianController
                      ) -> LinearGaussianController:
        """On-policy, the policy's linearisation (the reference); else the local controller."""
        return reference if self._on_policy() else self.controllers[m]

    def _references(self, samples: Sequence[SampleList]) -> list[LinearGaussianController]:
        if self.iteration_count == 0:
            with self._timed("policy_training"):
                self._after_c_step(samples)
        return self._linearize_policy(samples)

    def _after_c_step(self, samples: Sequence[SampleList]) -> None:
        """S-step: train the global policy toward every local controller on its samples."""
        self._train_policy(samples)
