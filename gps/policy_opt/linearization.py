"""Local linear-Gaussian approximation of the global policy along its samples."""

from __future__ import annotations

import numpy as np

from gps.controllers.linear_gaussian import LinearGaussianController
from gps.dynamics.linear_gaussian import fit_linear_gaussian
from gps.dynamics.prior import GMMPrior

__all__ = ["jacobian_linearization", "linearize_policy", "policy_points"]


def policy_points(X: np.ndarray, policy_mu: np.ndarray) -> np.ndarray:
    """Joint points ``[x_t, μ(o_t)]`` for the policy prior, shape (N, T, dX + dU)."""
    return np.concatenate([X, policy_mu], axis=2)


def linearize_policy(X: np.ndarray, policy_mu: np.ndarray, policy_covar: np.ndarray,
                     prior: GMMPrior | None = None,
                     regularization: float = 1e-6) -> LinearGaussianController:
    """Fit ``π(u | x_t) ≈ N(K̄_t x + k̄_t, S̄_t)`` to the policy's mean actions on samples.

    The regression is the same per-step Gaussian fit as the dynamics, with the GMM policy
    prior of the GPS code base; the policy's own noise covariance is added to the residual.

    Args:
        X: Sample states, shape (N, T, dX).
        policy_mu: The policy's mean actions at the samples' observations, shape (N, T, dU).
        policy_covar: The policy's noise covariance, shape (T, dU, dU) or (dU, dU).
        prior: A fitted prior over :func:`policy_points`, or None.
        regularization: Added to the diagonal of the state covariance.

    Returns:
        The linearisation as a controller (the C-step's reference in MDGPS).
    """
    terms = prior.evaluate(policy_points(X, policy_mu)) if prior is not None else None
    K, k, residual = fit_linear_gaussian(X, policy_mu, terms, regularization)
    return LinearGaussianController(K, k, residual + policy_covar)


def jacobian_linearization(X: np.ndarray, policy_mu: np.ndarray, jacobian: np.ndarray,
                           policy_covar: np.ndarray) -> LinearGaussianController:
    """``π(u | x_t) ≈ N(K̄_t x + k̄_t, S̄_t)`` from the policy's own derivatives on samples.

    The first-order expansion of the policy mean in the state: ``K̄_t`` is the mean over the
    samples of ``∂μ/∂x`` at step t, ``k̄_t`` the mean of ``μ − K̄_t x``, and ``S̄_t`` the
    policy's noise plus the covariance of ``μ − K̄_t x`` over the samples: the part of the
    policy's behaviour that its other inputs (an image, a planner's error) and not the state
    decide. Unlike the regression of :func:`linearize_policy`, it cannot attribute that part
    to state directions the few samples happen to span, so it holds off the samples as on
    them (the local expansion iLQG makes of the dynamics, Li & Todorov 2004, applied to the
    policy that MDGPS's C-step stays close to, Montgomery & Levine 2016 eq. (5)).

    Args:
        X: Sample states, shape (N, T, dX).
        policy_mu: The policy's mean actions at the samples, shape (N, T, dU).
        jacobian: ``∂μ/∂x`` at the samples, shape (N, T, dU, dX).
        policy_covar: The policy's noise covariance, shape (T, dU, dU) or (dU, dU).

    Returns:
        The linearisation as a controller.
    """
    K = jacobian.mean(axis=0)
    offsets = policy_mu - np.einsum("tux,ntx->ntu", K, X)
    k = offsets.mean(axis=0)
    spread = offsets - k
    residual = np.einsum("ntu,ntv->tuv", spread, spread) / len(X)
    return LinearGaussianController(K, k, residual + np.broadcast_to(policy_covar, residual.shape))
