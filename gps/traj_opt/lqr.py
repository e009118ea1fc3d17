"""LQR on linear-Gaussian dynamics: backward pass (optionally KL-regularised) and forward pass."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

from gps.controllers.linear_gaussian import LinearGaussianController
from gps.cost.quadratic import QuadraticCost
from gps.dynamics.linear_gaussian import LinearGaussianDynamics
from gps.utils.checks import require_finite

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
                  kl_cost: QuadraticCost | None = None, max_ent: float | np.ndarray = 0.0,
                  initial_delta: float = 1e-4, max_eta: float = 1e16) -> BackwardPassResult:
    """Dynamic programming for the (KL-regularised) LQR problem.

    Without ``kl_cost`` this is the plain finite-horizon LQR of ``cost``. With it, the cost
    optimised is ``(C + η·PKL) / (η + max_ent)`` (MDGPS C-step, Montgomery & Levine 2016,
    eq. (5)), where ``PKL`` is :func:`gps.traj_opt.kl.policy_kl_cost` of the reference. At each
    step ``K = −Quu⁻¹Qux``, ``k = −Quu⁻¹qu``, covariance ``Quu⁻¹``. If ``Quu`` is not positive
    definite, η is raised by δ (from ``initial_delta``, doubling) and the pass redone.

    ``max_ent`` may vary over time, ``w_t = η + max_ent_t``: the pass then minimises
    ``Σ_t E[ℓ_t] − w_t H(p(u_t|x_t))`` exactly, each step's cost divided by its own ``w_t`` and
    the value passed back from step t+1 rescaled by ``w_{t+1}/w_t`` (BADMM's C-step, whose
    ``ν_t·KL(p ‖ π̄)`` term puts ``ν_t`` beside η; Levine et al. 2016, Appendix A).

    The final step's action changes no later state, so its cost may leave it free: where
    ``Quu`` of step T-1 is only positive semi-definite (e.g. R = 0 at the final step) and the
    cost is bounded below, the final action is the minimum-norm minimiser
    ``u = −Quu⁺(Qux x + qu)``, as in the textbook finite-horizon LQR whose last stage has a
    state cost only; see :func:`_free_final_step` for its covariance.

    Args:
        dynamics: Fitted dynamics (steps t < T-1 are used).
        cost: Quadratic cost model, ``Cm`` (T, D, D), ``cv`` (T, D), D = dX + dU.
        eta: Dual variable of the KL constraint, >= 0.
        kl_cost: Quadratic model of the KL to the reference controller, or None.
        max_ent: Weight of the entropy term added to η in the denominator, a scalar or one
            per step, shape (T,).
        initial_delta: First increment of η after a failed Cholesky factorisation.
        max_eta: η beyond which the repair gives up.

    Returns:
        The controller and the η used.

    Raises:
        NotPositiveDefiniteError: ``Quu`` is not PD and there is no KL term to raise, or η
            would pass ``max_eta``.
        NonFiniteError: The dynamics, the cost, the KL model or η hold a NaN or an infinity.
    """
    require_finite("eta", eta, None)
    _require_finite_cost("cost", cost)
    if kl_cost is not None:
        _require_finite_cost("kl_cost", kl_cost)
    delta = initial_delta
    while True:
        (Cm, cv, cc), value_scale = _objective(cost, eta, kl_cost, max_ent)
        try:
            return BackwardPassResult(_riccati(dynamics, Cm, cv, cc, value_scale), eta)
        except NotPositiveDefiniteError as err:
            if kl_cost is None:
                raise NotPositiveDefiniteError(f"{err}; the cost has no KL term whose η could "
                                               "repair it (is the cost Hessian PSD?)") from err
            if eta + delta > max_eta:
                raise NotPositiveDefiniteError(f"{err} even with η = {eta:.3g}: giving up past "
                                               f"{max_eta:.0e}") from err
            eta, delta = eta + delta, 2.0 * delta


def _require_finite_cost(name: str, cost: QuadraticCost) -> None:
    for field, value in zip(QuadraticCost._fields, cost, strict=True):
        require_finite(f"{name}.{field}", value)


def _objective(cost: QuadraticCost, eta: float, kl_cost: QuadraticCost | None,
               max_ent: float | np.ndarray) -> tuple[QuadraticCost, np.ndarray | None]:
    """The cost each step optimises, and the factor ``w_{t+1}/w_t`` on the value passed back.

    The factor is None where every step has the same denominator.
    """
    if kl_cost is None:
        return cost, None
    weight = eta + np.asarray(max_ent, dtype=float)
    if weight.ndim == 0:
        scale = 1.0 / float(weight)
        return QuadraticCost(*((c + eta * p) * scale
                               for c, p in zip(cost, kl_cost, strict=True))), None
    T = cost.cc.shape[0]
    if weight.shape != (T,):
        raise ValueError(f"max_ent must be a scalar or have shape (T,) = ({T},), "
                         f"got {weight.shape}")
    Cm, cv, cc = ((c + eta * p) for c, p in zip(cost, kl_cost, strict=True))
    return (QuadraticCost(Cm / weight[:, None, None], cv / weight[:, None], cc / weight),
            weight[1:] / weight[:-1])


def _riccati(dynamics: LinearGaussianDynamics, Cm: np.ndarray, cv: np.ndarray,
             cc: np.ndarray, value_scale: np.ndarray | None = None
             ) -> LinearGaussianController:
    """The Riccati recursion in homogeneous coordinates ``z = [1, x]``, ``zu = [1, x, u]``.

    Folding the linear and constant terms into one matrix per step (``½ zuᵀ C̃ zu`` with
    ``C̃ = [[2cc, cvᵀ], [cv, Cm]]``, value ``½ zᵀ Ṽ z``, dynamics ``z′ = F̃ zu``) leaves three
    small matrix products, one Cholesky and one solve per step. ``value_scale[t-1]``, if
    given, multiplies the value of step t before it enters step t-1's Q (shape (T-1,)).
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
    free_final: tuple[np.ndarray, np.ndarray] | None = None
    for t in range(T - 1, -1, -1):
        L, info = potrf(Q[n:, n:], lower=1, clean=1)
        if info == 0:
            G, _ = potrs(L, Q[n:, :n], lower=1)
            chol_Quu[t] = L
        elif t == T - 1:
            G, free_final = _free_final_step(Q, n)
            chol_Quu[t] = np.eye(dU)
        else:
            raise NotPositiveDefiniteError(f"Quu is not positive definite at step {t}")
        gains[t] = -G
        if t > 0:
            V = Q[:n, :n] - dot(Q[:n, n:], G)
            V = 0.5 * (V + V.T)
            if value_scale is not None:
                V = value_scale[t - 1] * V
            Q = C[t - 1] + dot(dot(Ft[t - 1], V), F[t - 1])
    Quu = chol_Quu @ np.swapaxes(chol_Quu, 1, 2)
    inv_chol = np.linalg.inv(chol_Quu)
    pol_covar = np.swapaxes(inv_chol, 1, 2) @ inv_chol
    if free_final is not None:
        w, basis = free_final
        # Directions the final cost leaves free get the variance the controller has one step
        # earlier: any value is optimal there, and this keeps the exploration noise level.
        free_var = float(np.trace(pol_covar[T - 2])) / dU if T > 1 else 1.0
        var = np.where(w > 0, 1.0 / np.where(w > 0, w, 1.0), free_var)
        pol_covar[T - 1] = (basis * var) @ basis.T
        Quu[T - 1] = (basis / var) @ basis.T
    return LinearGaussianController(gains[:, :, 1:].copy(), gains[:, :, 0].copy(), pol_covar,
                                    inv_pol_covar=Quu)


def _free_final_step(Q: np.ndarray, n: int) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Gains of a final step whose ``Quu`` is positive semi-definite but singular.

    The minimum-norm minimiser of ``½uᵀQuu u + uᵀ(Qux x + qu)`` is ``u = −Quu⁺(Qux x + qu)``;
    it exists only if ``[qu, Qux]`` lies in the range of ``Quu`` (else the cost is unbounded
    below in u).

    Returns:
        ``G = Quu⁺[qu, Qux]`` (dU, dX + 1), and ``(w, basis)``: ``Quu``'s eigenvalues, with
        those in its null space set to 0, and eigenvectors.

    Raises:
        NotPositiveDefiniteError: ``Quu`` has a negative eigenvalue, or the cost is linear in
            a direction ``Quu`` leaves free.
    """
    Quu, Qux = Q[n:, n:], Q[n:, :n]
    w, basis = np.linalg.eigh(0.5 * (Quu + Quu.T))
    tol = 1e-10 * max(1.0, float(np.abs(w).max()))
    if w.min() < -tol:
        raise NotPositiveDefiniteError(f"Quu is indefinite at the final step (eigenvalue "
                                       f"{w.min():.3g})")
    free = w <= tol
    along = basis.T @ Qux
    if np.abs(along[free]).max(initial=0.0) > tol * max(1.0, float(np.abs(Qux).max())):
        raise NotPositiveDefiniteError("the final step's cost is linear in an action direction "
                                       "with no quadratic term (unbounded below)")
    w = np.where(free, 0.0, w)
    G = basis @ (np.where(free, 0.0, 1.0 / np.where(free, 1.0, w))[:, None] * along)
    return G, (w, basis)


def forward_pass(controller: LinearGaussianController,
                 dynamics: LinearGaussianDynamics) -> tuple[np.ndarray, np.ndarray]:
    """Trajectory distribution of ``controller`` under ``dynamics``.

    The state covariance is propagated through the closed loop,
    ``Σx′ = (A + BK) Σx (A + BK)ᵀ + B S Bᵀ + W`` with ``Fm = [A B]``, and symmetrised at
    every step. Pushing the joint ``[x; u]`` covariance through ``Fm`` instead adds terms of
    size ``|A|²|Σx|`` that cancel to the much smaller closed-loop term under strong feedback,
    and the rounding left over (asymmetric, not PSD) grows step by step on long horizons.

    Returns:
        ``(mu, sigma)``: means (T, dX + dU) and covariances (T, dX + dU, dX + dU) of
        ``[x_t; u_t]``.

    Raises:
        NonFiniteError: The controller or the dynamics hold a NaN or an infinity.
    """
    require_finite("controller.K", controller.K)
    require_finite("controller.k", controller.k)
    T, dX, dXU = dynamics.Fm.shape
    K, k, S = controller.K, controller.k, controller.pol_covar
    mu = np.zeros((T, dXU))
    sigma = np.zeros((T, dXU, dXU))
    mu_x, sigma_x = dynamics.x0mu, 0.5 * (dynamics.x0sigma + dynamics.x0sigma.T)
    for t in range(T):
        KS = K[t] @ sigma_x
        mu[t, :dX] = mu_x
        mu[t, dX:] = K[t] @ mu_x + k[t]
        sigma[t, :dX, :dX] = sigma_x
        sigma[t, dX:, :dX] = KS
        sigma[t, :dX, dX:] = KS.T
        sigma_u = KS @ K[t].T + S[t]
        sigma[t, dX:, dX:] = 0.5 * (sigma_u + sigma_u.T)
        if t < T - 1:
            A, B = dynamics.Fm[t, :, :dX], dynamics.Fm[t, :, dX:]
            closed = A + B @ K[t]
            mu_x = dynamics.Fm[t] @ mu[t] + dynamics.fv[t]
            sigma_x = closed @ sigma_x @ closed.T + B @ S[t] @ B.T + dynamics.dyn_covar[t]
            sigma_x = 0.5 * (sigma_x + sigma_x.T)
    return mu, sigma
