"""The C-step: KL-constrained trajectory optimisation with a log-space search over η."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from gps.controllers.linear_gaussian import LinearGaussianController
from gps.cost.quadratic import QuadraticCost
from gps.dynamics.linear_gaussian import LinearGaussianDynamics
from gps.traj_opt.kl import kl_divergence, policy_kl_cost
from gps.traj_opt.lqr import backward_pass, forward_pass
from gps.utils.checks import require_finite

__all__ = ["TrajOptConfig", "TrajOptResult", "optimize_trajectory"]


@dataclasses.dataclass(frozen=True)
class TrajOptConfig:
    """Settings of the η search (the KL constraint's dual variable, Levine & Abbeel 2014)."""

    min_eta: float = 1e-8
    """Lower end of the η bracket; KL below the bound there means the constraint is inactive."""
    max_eta: float = 1e16
    """Upper end of the η bracket (and of the non-PD repair)."""
    kl_tolerance: float = 0.1
    """Stop when |KL − ε| < kl_tolerance·ε."""
    max_iterations: int = 50
    """Most backward passes in one search."""
    initial_delta: float = 1e-4
    """First increment of η when Quu is not positive definite (doubled on each retry)."""

    def __post_init__(self) -> None:
        if not 0 < self.min_eta < self.max_eta:
            raise ValueError(f"TrajOptConfig needs 0 < min_eta < max_eta, got "
                             f"{self.min_eta}, {self.max_eta}")
        if not 0 < self.kl_tolerance < 1:
            raise ValueError(f"TrajOptConfig.kl_tolerance must be in (0, 1), "
                             f"got {self.kl_tolerance}")
        if self.max_iterations < 1:
            raise ValueError(f"TrajOptConfig.max_iterations must be >= 1, "
                             f"got {self.max_iterations}")
        if self.initial_delta <= 0:
            raise ValueError("TrajOptConfig.initial_delta must be > 0")


class TrajOptResult(NamedTuple):
    """Outcome of :func:`optimize_trajectory`.

    Attributes:
        controller: The new local controller.
        eta: The final η (warm start of the next search).
        kl: Its KL divergence to the reference, summed over steps.
        mu: Trajectory means under the dynamics, shape (T, dX + dU).
        sigma: Trajectory covariances, shape (T, dX + dU, dX + dU).
        converged: |KL − ε| within tolerance, or the constraint inactive (KL < ε with η
            within a factor 10 of min_eta).
    """

    controller: LinearGaussianController
    eta: float
    kl: float
    mu: np.ndarray
    sigma: np.ndarray
    converged: bool


def optimize_trajectory(dynamics: LinearGaussianDynamics, cost: QuadraticCost,
                        reference: LinearGaussianController, eps: float, eta: float,
                        config: TrajOptConfig,
                        entropy_weight: np.ndarray | None = None) -> TrajOptResult:
    """Minimise the expected cost subject to ``KL(p ‖ reference) ≤ eps`` (dual search on η).

    The reference is whatever the caller constrains to (the previous controller, or the
    linearised global policy in MDGPS); this function does not know which.

    Args:
        dynamics: Fitted dynamics.
        cost: Quadratic cost model around the samples.
        reference: Reference linear-Gaussian controller.
        eps: KL bound, summed over steps.
        eta: Warm start for η.
        config: Search settings.
        entropy_weight: Per-step weights (T,) added to ``η`` in the denominator: the weights
            of further KL terms that ``cost`` holds the cross-entropy part of (BADMM's
            ``ν_t·KL(p ‖ π̄)``), whose entropy part the backward pass must count.

    Returns:
        The result of the last backward pass of the search.

    Raises:
        NonFiniteError: ``eps`` or ``eta`` is not finite, or the cost holds a NaN or an
            infinity (the dynamics and the reference are finite by construction).
        ValueError: ``eps`` is not positive.
    """
    require_finite("KL bound eps", eps, None)
    require_finite("eta", eta, None)
    if eps <= 0:
        raise ValueError(f"the KL bound eps must be > 0, got {eps}")
    kl_cost = policy_kl_cost(reference)
    eta_min, eta_max = config.min_eta, config.max_eta
    eta = float(np.clip(eta, eta_min, eta_max))
    max_ent = 0.0 if entropy_weight is None else entropy_weight
    for _ in range(config.max_iterations):
        controller, eta = backward_pass(dynamics, cost, eta, kl_cost, max_ent,
                                        config.initial_delta, config.max_eta)
        mu, sigma = forward_pass(controller, dynamics)
        kl = float(kl_divergence(mu, sigma, controller, reference).sum())
        # The geometric steps only approach min_eta; within a factor 10 of it the KL term is
        # negligible next to the cost, so KL < ε there means the constraint is inactive.
        inactive = kl < eps and eta <= 10.0 * config.min_eta
        if abs(kl - eps) < config.kl_tolerance * eps or inactive:
            return TrajOptResult(controller, eta, kl, mu, sigma, True)
        if kl < eps:
            eta_max = eta
            eta = max(np.sqrt(eta_min * eta_max), 0.1 * eta_max)
        else:
            eta_min = eta
            eta = min(np.sqrt(eta_min * eta_max), 10.0 * eta_min)
    return TrajOptResult(controller, eta, kl, mu, sigma, False)
