"""Trajectory optimisation: KL-constrained LQR, its η search, and step-size adaptation."""

from gps.traj_opt.kl import kl_divergence, policy_kl_cost
from gps.traj_opt.lqr import (
           BackwardPassResult,
           NotPositiveDefiniteError,
           backward_pass,
           forward_pass,
)
from gps.traj_opt.optimizer import TrajOptConfig, TrajOptResult, optimize_trajectory
from gps.traj_opt.step_size import StepSizeConfig, adapt_step_multiplier, kl_bound

__all__ = ["BackwardPassResult", "NotPositiveDefiniteError", "StepSizeConfig", "TrajOptConfig",
           "TrajOptResult", "adapt_step_multiplier", "backward_pass", "forward_pass",
           "kl_bound", "kl_divergence", "optimize_trajectory", "policy_kl_cost"]
