"""The global policy, its supervised optimiser (S-step) and its linearisation."""

from gps.policy_opt.base import GlobalPolicy, PolicyOpt
from gps.policy_opt.linearization import jacobian_linearization, linearize_policy, policy_points
from gps.policy_opt.torch_policy import (
    NetworkFactory,
    ObservationShift,
    TorchPolicy,
    TorchPolicyOpt,
    TorchPolicyOptConfig,
    mlp,
)

__all__ = ["GlobalPolicy", "NetworkFactory", "ObservationShift", "PolicyOpt", "TorchPolicy",
           "TorchPolicyOpt", "TorchPolicyOptConfig", "jacobian_linearization", "linearize_policy",
           "mlp", "policy_points"]
