"""LQR on linear-Gaussian dynamics: backward pass (optionally KL-regularised) and forward pass."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

from gps.controllers.linear_gaussian import LinearGaussianController
from gps.cost.quadratic import QuadraticCost
from gps.dynamics.linear_gaussian import LinearGaussianDynamics

__all__ = ["BackwardPassResult", "NotPositiveDefiniteError", "backward_pass", "forward_pass"]


class NotPositiveDefiniteError(np.linalg.LinAlgError):
    """``Quu`` was not positive definite and raising η could not (or may not) repair it."""


class BackwardPassResult(NamedTuple):
    """Result of :func:`backward_pass`.

    Attributes:
        controller: The optimal linear-Gaussian controller (covariance ``Quu⁻¹``).
        eta: The η actually used (raised above the requested one if ``Quu`` was not PD).
    """

    controller: LinearGaussianController
    eta: float


def backward_pass(dynamics: LinearGaussianDynamics, cost: QuadraticCost, eta: float = 0.0,
                  kl_cost: QuadraticCost | None = None, max_ent: float = 0.0,
                  initial_delta: float = 1e-4, max_eta: float = 1e16) -> BackwardPassResult:
    """Dynamic programming for the (KL-regularised) LQR problem.

    Without ``kl_cost`` this is the plain finite-horizon LQR of ``cost``. With it, the cost
    optimised is ``(C + η·PKL) / (η + max_ent)`` (MDGPS C-step, Montgomery & Levine 2016,
    eq. (5)), where ``PKL`` is :func:`gps.traj_opt.kl.policy_kl_cost` of the reference. At each
    step ``K = −Quu⁻¹Qux``, ``k = −Quu⁻¹qu``, covariance ``Quu⁻¹``. If ``Quu`` is not positive
    definite, η is raised by δ (from ``initial_delta``, doubling) and the pass redone.

    Args:
        dynamics: Fitted dynamics (steps t < T-1 are used).
        cost: Quadratic cost model, ``Cm`` (T, D, D), ``cv`` (T, D), D = dX + dU.
        eta: Dual variable of the KL constraint, >= 0.
        kl_cost: Quadratic model of the KL to the reference controller, or None.
        max_ent: Weight of the entropy term added to η in the denominator.
        initial_delta: First increment of η after a failed Cholesky factorisation.
        max_eta: η beyond which the repair gives up.

    Returns:
        The controller and the η used.

    Raises:
        NotPositiveDefiniteError: ``Quu`` is not PD and there is no KL term to raise, or η
            would pass ``max_eta``.
    """
    delta = initial_delta
    while True:
        Cm, cv, cc = _objective(cost, eta, kl_cost, max_ent)
        try:
            return BackwardPassResult(_riccati(dynamics, Cm, cv, cc), eta)
        except NotPositiveDefiniteError as err:
            if kl_cost is None:
                raise NotPositiveDefiniteError(f"{err}; the cost has no KL term whose η could "
                                               "repair it (is the cost Hessian PSD?)") from err
            if eta + delta > max_eta:
                raise NotPositiveDefiniteError(f"{err} even with η = {eta:.3g}: giving up past "
                                               f"{max_eta:.0e}") from err
            eta, delta = eta + delta, 2.0 * delta


def _objective(cost: QuadraticCost, eta: float, kl_cost: QuadraticCost | None,
               max_ent: float) -> QuadraticCost:
    if kl_cost is None:
        return cost
    scale = 1.0 / (eta + max_ent)
    return QuadraticCost(*((c + eta * p) * scale for c, p in zip(cost, kl_cost, strict=True)))


def _riccati(dynamics: LinearGaussianDynamics, Cm: np.ndarray, cv: np.ndarray,
             cc: np.ndarray) -> LinearGaussianController:
    """The Riccati recursion in homogeneous coordinates ``z = [1, x]``, ``zu = [1, x, u]``.

    Folding the linear and constant terms into one matrix per step (``½ zuᵀ C̃ zu`` with
    ``C̃ = [[2cc, cvᵀ], [cv, Cm]]``, value ``½ zᵀ Ṽ z``, dynamics ``z′ = F̃ zu``) leaves three
    small matrix products, one Cholesky and one solve per step.
    """
    T, dX, dXU = dynamics.Fm.shape
    dU = dXU - dX
    n = dX + 1
    C = np.empty((T, dXU + 1, dXU + 1))
    C[:, 0, 0] = 2.0 * cc
    C[:, 0, 1:] = cv
    C[:, 1:, 0] = cv
    C[:, 1:, 1:] = Cm
    F, Ft = dynamics.homogeneous
    gains = np.empty((T, dU, n))
    chol_Quu = np.empty((T, dU, dU))
    potrf, potrs, dot = lapack.dpotrf, lapack.dpotrs, np.dot  # bound once: ~2 µs a step saved
    Q = C[T - 1]
    for t in range(T - 1, -1, -1):
        L, info = potrf(Q[n:, n:], lower=1, clean=1)
        if info != 0:
            raise NotPositiveDefiniteError(f"Quu is not positive definite at step {t}")
        G, _ = potrs(L, Q[n:, :n], lower=1)
        gains[t] = -G
        chol_Quu[t] = L
        if t > 0:
            V = Q[:n, :n] - dot(Q[:n, n:], G)
            V = 0.5 * (V + V.T)
            Q = C[t - 1] + dot(dot(Ft[t - 1], V), F[t - 1])
    Quu = chol_Quu @ np.swapaxes(chol_Quu, 1, 2)
    inv_chol = np.linalg.inv(chol_Quu)
    pol_covar = np.swapaxes(inv_chol, 1, 2) @ inv_chol
    return LinearGaussianController(gains[:, :, 1:].copy(), gains[:, :, 0].copy(), pol_covar,
                                    inv_pol_covar=Quu)


def forward_pass(controller: LinearGaussianController,
                 dynamics: LinearGaussianDynamics) -> tuple[np.ndarray, np.ndarray]:
    """Trajectory distribution of ``controller`` under ``dynamics``.

    Returns:
        ``(mu, sigma)``: means (T, dX + dU) and covariances (T, dX + dU, dX + dU) of
        ``[x_t; u_t]``.
    """
    T, dX, dXU = dynamics.Fm.shape
    K, k = controller.K, controller.k
    mu = np.zeros((T, dXU))
    sigma = np.zeros((T, dXU, dXU))
    mu_x, sigma_x = dynamics.x0mu, dynamics.x0sigma
    for t in range(T):
        KS = K[t] @ sigma_x
        mu[t, :dX] = mu_x
        mu[t, dX:] = K[t] @ mu_x + k[t]
        sigma[t, :dX, :dX] = sigma_x
        sigma[t, dX:, :dX] = KS
        sigma[t, :dX, dX:] = KS.T
        sigma[t, dX:, dX:] = KS @ K[t].T + controller.pol_covar[t]
        if t < T - 1:
            mu_x = dynamics.Fm[t] @ mu[t] + dynamics.fv[t]
            sigma_x = dynamics.Fm[t] @ sigma[t] @ dynamics.Fm[t].T + dynamics.dyn_covar[t]
    return mu, sigma
