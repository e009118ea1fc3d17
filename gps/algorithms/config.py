"""Settings shared by every GPS algorithm, and the empty settings of one that needs none."""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

from gps.dynamics.linear_gaussian import DynamicsConfig
from gps.dynamics.prior import GMMPriorConfig
from gps.traj_opt.optimizer import TrajOptConfig
from gps.traj_opt.step_size import StepSizeConfig

__all__ = ["AlgorithmConfig", "NoSettings", "PolicySettings"]


@dataclasses.dataclass(frozen=True)
class NoSettings:
    """Settings of an algorithm that has none of its own."""


@dataclasses.dataclass(frozen=True)
class PolicySettings:
    """Settings of every algorithm with a global policy: how its linearisation is made."""

    linearization: Literal["jacobian", "regression"] = "regression"
    """How the global policy is linearised along its samples
    (:mod:`gps.policy_opt.linearization`): ``regression``, the per-step Gaussian fit with a
    GMM prior of the GPS code base (Levine & Abbeel 2014); or ``jacobian``, the first-order
    expansion of its mean in the state it observes, with the spread the state does not
    explain (inputs outside the state, such as the image and a planner's error) as
    covariance, which needs an agent whose observation carries its state
    (``Agent.state_columns``)."""
    policy_prior: GMMPriorConfig | None = dataclasses.field(
        default_factory=lambda: GMMPriorConfig(min_samples_per_cluster=20))
    """GMM prior of the ``regression`` linearisation (one per condition); None: plain
    regression."""


@dataclasses.dataclass(frozen=True)
class AlgorithmConfig:
    """What every algorithm reads, plus ``settings``: the chosen algorithm's own dataclass.

    The algorithm itself is chosen by name (see the registry); its class names the type of
    its settings (``Settings``), and ``settings`` must be an instance of it or None (its
    defaults).
    """

    samples_per_condition: int = 5
    """Rollouts per condition and iteration."""
    step: StepSizeConfig = dataclasses.field(default_factory=StepSizeConfig)
    """KL step size and its adaptation bounds."""
    dynamics: DynamicsConfig = dataclasses.field(default_factory=DynamicsConfig)
    """Dynamics fit and its GMM prior (one prior per condition)."""
    traj_opt: TrajOptConfig = dataclasses.field(default_factory=TrajOptConfig)
    """η search of the LQR C-step."""
    settings: Any = None
    """The algorithm's own settings (an instance of its ``Settings``); None: its defaults."""
    seed: int = 0
    """Seed of the sampling noise."""

    def __post_init__(self) -> None:
        if self.samples_per_condition < 1:
            raise ValueError(f"AlgorithmConfig.samples_per_condition must be >= 1, "
                             f"got {self.samples_per_condition}")
        if self.settings is not None and not dataclasses.is_dataclass(self.settings):
            raise ValueError(f"AlgorithmConfig.settings must be a settings dataclass or None, "
                             f"got {self.settings!r}")
