"""BADMM's C-step against the exact minimiser of its Lagrangian, found by direct minimisation."""

import numpy as np
import scipy.optimize
import torch

from gps.algorithms import AlgorithmConfig, make_algorithm
from gps.algorithms.base import ConditionFit
from gps.controllers import LinearGaussianController
from gps.cost import QuadraticCost
from gps.cost.quadratic import expected_cost
from gps.dynamics import LinearGaussianDynamics
from gps.point_mass import PointMassAgent, PointMassConfig
from gps.policy_opt import TorchPolicyOpt, TorchPolicyOptConfig, mlp
from gps.traj_opt import forward_pass, kl_divergence

T, dX, dU = 4, 4, 2


def _controller(rng, scale=1.0):
    K = 0.3 * rng.standard_normal((T, dU, dX))
    k = rng.standard_normal((T, dU))
    L = np.tril(0.2 * rng.standard_normal((T, dU, dU))) + scale * np.eye(dU)
    return LinearGaussianController(K, k, L @ np.swapaxes(L, 1, 2))


def _problem(seed=0):
    rng = np.random.default_rng(seed)
    Fm = np.zeros((T, dX, dX + dU))
    Fm[:-1, :, :dX] = np.eye(dX) + 0.2 * rng.standard_normal((T - 1, dX, dX))
    Fm[:-1, :, dX:] = rng.standard_normal((T - 1, dX, dU))
    covar = np.zeros((T, dX, dX))
    covar[:-1] = 0.01 * np.eye(dX)
    dynamics = LinearGaussianDynamics(Fm, 0.1 * rng.standard_normal((T, dX)), covar,
                                      rng.standard_normal(dX), 0.05 * np.eye(dX))
    H = rng.standard_normal((T, dX + dU, dX + dU))
    Cm = H @ np.swapaxes(H, 1, 2) / (dX + dU) + 0.1 * np.eye(dX + dU)
    cost = QuadraticCost(Cm, rng.standard_normal((T, dX + dU)), np.zeros(T))
    return dynamics, cost, _controller(rng), _controller(rng, 0.7), rng


def _lagrangian(p, dynamics, cost, policy, previous, nu, lagrange, eta):
    """``E_p[c + λᵀu] + Σ_t ν_t KL_t(p ‖ π̄) + η KL(p ‖ p_prev)``, from the forward pass."""
    mu, sigma = forward_pass(p, dynamics)
    task = expected_cost(cost, mu, sigma).sum() + np.sum(lagrange * mu[:, dX:])
    return (task + np.sum(nu * kl_divergence(mu, sigma, p, policy))
            + eta * kl_divergence(mu, sigma, p, previous).sum())


def _unpack(theta):
    K = theta[:T * dU * dX].reshape(T, dU, dX)
    k = theta[T * dU * dX:T * dU * (dX + 1)].reshape(T, dU)
    raw = theta[T * dU * (dX + 1):].reshape(T, 3)
    L = np.zeros((T, dU, dU))
    L[:, 0, 0], L[:, 1, 0], L[:, 1, 1] = np.exp(raw[:, 0]), raw[:, 1], np.exp(raw[:, 2])
    return LinearGaussianController(K, k, L @ np.swapaxes(L, 1, 2))


def _pack(p):
    L = p.chol_pol_covar
    return np.concatenate([p.K.ravel(), p.k.ravel(), np.stack(
        [np.log(L[:, 0, 0]), L[:, 1, 0], np.log(L[:, 1, 1])], axis=1).ravel()])


def test_badmm_c_step_is_the_exact_minimiser_of_its_lagrangian():
    torch.set_num_threads(1)
    dynamics, cost, policy, previous, rng = _problem()
    agent = PointMassAgent(PointMassConfig(starts=((1.0, 0.0),), targets=((0.0, 0.0),), T=T))
    policy_opt = TorchPolicyOpt(TorchPolicyOptConfig(iterations=1), agent.dO, agent.dU,
                                lambda dO, dU: mlp(dO, dU, hidden=(4,)))
    algorithm = make_algorithm("badmm", agent, None, AlgorithmConfig(), [previous], policy_opt)
    nu = np.array([0.5, 3.0, 20.0, 1.0])  # ν_t far apart, so that the rescaling matters
    lagrange = 0.5 * rng.standard_normal((T, dU))
    algorithm.policy_weight[0], algorithm.lagrange[0] = nu, lagrange
    algorithm._linearizations = [policy]
    fit = ConditionFit(dynamics, cost, np.zeros((1, T)))
    result = algorithm._c_step(0, None, fit, previous, eps=2.0)
    args = (dynamics, cost, policy, previous, nu, lagrange, result.eta)

    found = scipy.optimize.minimize(lambda th: _lagrangian(_unpack(th), *args), _pack(previous),
                                    method="BFGS", options={"gtol": 1e-9, "maxiter": 10000})
    best = _unpack(found.x)
    assert _lagrangian(result.controller, *args) <= found.fun + 1e-7
    np.testing.assert_allclose(result.controller.K, best.K, atol=1e-4)
    np.testing.assert_allclose(result.controller.k, best.k, atol=1e-4)
    np.testing.assert_allclose(result.controller.pol_covar, best.pol_covar, atol=1e-4)
