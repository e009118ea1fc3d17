"""The PILQR step: KL-constrained LQR for the modelled cost, then PI2 on the residual.

Chebotar, Hausman, Zhang, Sukhatme, Schaal & Levine 2017, "Combining model-based and
model-free updates for trajectory-centric reinforcement learning", ICML: the LQR step
on the fitted linear-Gaussian dynamics optimises the part of the cost its quadratic model
captures, ``ĉ(x, u)``; PI2 then optimises the residual ``c̃_it = c_it − ĉ(x_it, u_it)`` of the
samples (what the model gets wrong: the non-quadratic terms, the sparse final outcome),
through the new controller's feed-forward terms and covariance. PI2's temperature is the one
that spends its KL bound on the *total* cost-to-go; applied to the residual's cost-to-go, it
makes the PI2 correction vanish as the residual does, so PI2 acts only where the LQR model is
wrong.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from gps.controllers.linear_gaussian import LinearGaussianController
from gps.cost.quadratic import QuadraticCost, quadratic_cost_at
from gps.dynamics.linear_gaussian import LinearGaussianDynamics
from gps.traj_opt.optimizer import TrajOptConfig, optimize_trajectory
from gps.traj_opt.pi2 import PI2Config, pi2_update

__all__ = ["PILQRResult", "pilqr_step"]


class PILQRResult(NamedTuple):
    """Outcome of :func:`pilqr_step`.

    Attributes:
        controller: The LQR controller with PI2's feed-forward terms and covariance.
        eta: The LQR step's η (warm start of the next).
        kl: The LQR step's KL to its reference, summed over steps.
        pi2_kl: The PI2 weights' KL per step, shape (T,) (at most the bound where the
            residual is no more spread than the total cost; the smaller, the more of the
            cost the LQR model explains).
    """

    controller: LinearGaussianController
    eta: float
    kl: float
    pi2_kl: np.ndarray


def pilqr_step(dynamics: LinearGaussianDynamics, cost: QuadraticCost,
               reference: LinearGaussianController, sampled_from: LinearGaussianController,
               X: np.ndarray, U: np.ndarray, sample_costs: np.ndarray, eps: float, eta: float,
               pi2_eps: float, traj_opt: TrajOptConfig, pi2: PI2Config) -> PILQRResult:
    """One PILQR C-step.

    1. LQR: ``p̂ = argmin E_p[ĉ] s.t. KL(p ‖ reference) ≤ eps`` on the fitted dynamics
       (:func:`gps.traj_opt.optimize_trajectory`).
    2. The samples, drawn from ``sampled_from = N(K x + k, L Lᵀ)``, are moved onto ``p̂``
       with their standard-normal noise ``ξ_it = L_t⁻¹(u_it − K_t x_it − k_t)`` recoloured by
       ``p̂``'s factor: ``u′_it = K̂_t x_it + k̂_t + L̂_t ξ_it``, so their feed-forward part is
       ``k̂_t + L̂_t ξ_it`` and their spread is ``p̂``'s, not the old controller's.
    3. PI2 on those feed-forward parts with the temperature of the total costs' cost-to-go
       at the bound ``pi2_eps`` per step and the weights of the residual costs
       ``c_it − ĉ(x_it, u_it)`` (:func:`gps.traj_opt.pi2.pi2_update` with
       ``temperature_costs``); the gains stay ``K̂``. A zero residual gives uniform
       weights: the sample mean of ``p̂``'s own actions.

    Args:
        dynamics: Fitted dynamics.
        cost: Quadratic cost model around the samples (``ĉ``).
        reference: The controller the LQR step is KL-constrained to.
        sampled_from: The controller the samples were drawn from.
        X: Sample states, shape (N, T, dX).
        U: Sample actions, shape (N, T, dU).
        sample_costs: The samples' true costs, shape (N, T).
        eps: KL bound of the LQR step, summed over steps.
        eta: Warm start of the LQR step's η.
        pi2_eps: KL bound of the PI2 step, per time step.
        traj_opt: The LQR step's η search.
        pi2: PI2 settings.
    """
    lqr = optimize_trajectory(dynamics, cost, reference, eps, eta, traj_opt)
    residual = sample_costs - quadratic_cost_at(cost, X, U)
    new = lqr.controller
    xi = np.linalg.solve(sampled_from.chol_pol_covar,
                         (U - sampled_from.mean_actions(X))[..., None])
    feed_forward = new.k + (new.chol_pol_covar @ xi)[..., 0]
    update = pi2_update(feed_forward, residual, new.pol_covar, pi2_eps, pi2,
                        temperature_costs=sample_costs)
    controller = LinearGaussianController(new.K.copy(), update.mean, update.covariance)
    return PILQRResult(controller, lqr.eta, lqr.kl, update.kl)
