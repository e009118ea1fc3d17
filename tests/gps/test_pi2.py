"""The PI2 kernels against analytics: cost-to-go, the temperature's KL, the update's direction."""

import numpy as np
import pytest

from gps.controllers import LinearGaussianController
from gps.controllers.initializers import InitLQRConfig, init_lqr
from gps.cost.quadratic import QuadraticCost, quadratic_cost_at
from gps.dynamics.linear_gaussian import fit_dynamics
from gps.point_mass import PointMassAgent, PointMassConfig
from gps.traj_opt import (
    PI2Config,
    TrajOptConfig,
    cost_to_go,
    optimize_trajectory,
    pi2_temperature,
    pi2_update,
)
from gps.traj_opt.pi2 import weights_kl
from gps.traj_opt.pilqr import pilqr_step


def _dual(S, eta, eps):
    return eta * eps + eta * np.log(np.mean(np.exp(-(S - S.min()) / eta)))


def test_cost_to_go_sums_the_remaining_costs():
    costs = np.random.default_rng(0).normal(size=(3, 5))
    expected = np.array([[costs[i, t:].sum() for t in range(5)] for i in range(3)])
    np.testing.assert_allclose(cost_to_go(costs), expected, rtol=1e-12)


@pytest.mark.parametrize("eps", [0.05, 0.3, 1.0, 2.0])
def test_temperature_spends_the_kl_bound_and_minimises_the_dual(eps):
    config = PI2Config()
    S = np.random.default_rng(1).gamma(2.0, size=30)
    eta, w = pi2_temperature(S, eps, config)
    assert weights_kl(w) == pytest.approx(eps, rel=config.kl_tolerance)
    np.testing.assert_allclose(w.sum(), 1.0)
    assert np.argmax(w) == np.argmin(S)  # the cheapest sample weighs most
    # g′(η) = ε − KL(w(η) ‖ uniform) = 0: η is the dual's minimiser
    assert _dual(S, eta, eps) <= min(_dual(S, 1.05 * eta, eps), _dual(S, eta / 1.05, eps))


def test_inactive_bound_and_tied_costs():
    config = PI2Config(min_temperature=1e-2)
    S = np.array([0.0, 1.0, 2.0, 3.0])
    eta, w = pi2_temperature(S, np.log(4.0) + 1.0, config)  # above any KL of 4 weights
    assert eta == pytest.approx(1e-2 * 3.0)  # min_temperature is on S scaled to [0, 1]
    eta, w = pi2_temperature(np.full(5, 3.0), 0.5, config)
    np.testing.assert_allclose(w, np.full(5, 0.2))
    assert eta == np.inf


def test_update_moves_the_mean_toward_lower_cost():
    rng = np.random.default_rng(2)
    actions = rng.standard_normal((200, 1, 1))
    costs = (actions[:, :, 0] - 1.0) ** 2  # minimum at a = 1
    result = pi2_update(actions, costs, np.ones((1, 1, 1)), 0.5, PI2Config(covariance_damping=0))
    assert 0.2 < result.mean[0, 0] < 1.0
    _, w = pi2_temperature(costs[:, 0], 0.5, PI2Config())
    np.testing.assert_allclose(result.mean[0], w @ actions[:, 0], rtol=1e-3)
    assert result.kl[0] == pytest.approx(0.5, rel=1e-3)
    assert result.covariance[0, 0, 0] < 1.0  # the cheap samples lie close together


def test_pilqr_step_lowers_the_residual_cost_through_the_feed_forward_terms():
    agent = PointMassAgent(PointMassConfig(starts=((1.0, 0.0),), targets=((0.0, 0.0),), T=10))
    controller = init_lqr(agent.initial_state(0), agent.T, agent.dU, InitLQRConfig())
    rng = np.random.default_rng(3)
    samples = [agent.sample(controller, 0, rng) for _ in range(40)]
    X, U = np.stack([s.X for s in samples]), np.stack([s.U for s in samples])
    dynamics = fit_dynamics(X, U, None)
    T, D = agent.T, agent.dX + agent.dU
    model = QuadraticCost(np.broadcast_to(np.eye(D), (T, D, D)).copy(), np.zeros((T, D)),
                          np.zeros(T))
    noise = U - controller.mean_actions(X)
    # the model misses a cost that rises with the first action's noise
    costs = quadratic_cost_at(model, X, U) + 10.0 * noise[:, :, 0]
    result = pilqr_step(dynamics, model, controller, controller, X, U, costs, eps=5.0, eta=1.0,
                        pi2_eps=0.5, traj_opt=TrajOptConfig(), pi2=PI2Config())
    lqr_only = pilqr_step(dynamics, model, controller, controller, X, U,
                          quadratic_cost_at(model, X, U), eps=5.0, eta=1.0, pi2_eps=0.5,
                          traj_opt=TrajOptConfig(), pi2=PI2Config())
    shift = result.controller.k - lqr_only.controller.k
    assert np.all(shift[:, 0] < 0)
    np.testing.assert_allclose(result.controller.K, lqr_only.controller.K)
    np.testing.assert_allclose(lqr_only.pi2_kl, 0.0, atol=1e-12)  # no residual: uniform


def _pilqr_problem(N, covariance_scale=1.0, seed=4):
    """Point-mass samples of a controller whose covariance is ``covariance_scale`` times the
    initial one, the initial controller as the LQR step's reference, an identity cost model."""
    agent = PointMassAgent(PointMassConfig(starts=((1.0, 0.0),), targets=((0.0, 0.0),), T=6))
    reference = init_lqr(agent.initial_state(0), agent.T, agent.dU, InitLQRConfig())
    sampled_from = LinearGaussianController(reference.K, reference.k,
                                            covariance_scale * reference.pol_covar)
    rng = np.random.default_rng(seed)
    samples = [agent.sample(sampled_from, 0, rng) for _ in range(N)]
    X, U = np.stack([s.X for s in samples]), np.stack([s.U for s in samples])
    T, D = agent.T, agent.dX + agent.dU
    model = QuadraticCost(np.broadcast_to(np.eye(D), (T, D, D)).copy(), np.zeros((T, D)),
                          np.zeros(T))
    xi = np.linalg.solve(sampled_from.chol_pol_covar,
                         (U - sampled_from.mean_actions(X))[..., None])[..., 0]
    return fit_dynamics(X, U, None), model, reference, sampled_from, X, U, xi


def _pilqr(problem, costs):
    dynamics, model, reference, sampled_from, X, U, _ = problem
    return pilqr_step(dynamics, model, reference, sampled_from, X, U, costs, eps=2.0, eta=1.0,
                      pi2_eps=0.5, traj_opt=TrajOptConfig(), pi2=PI2Config())


def test_pilqr_correction_vanishes_with_the_residual():
    problem = _pilqr_problem(N=200)
    dynamics, model, reference, _, X, U, xi = problem
    lqr = optimize_trajectory(dynamics, model, reference, 2.0, 1.0, TrajOptConfig()).controller
    # uniform weights over the samples moved onto the LQR controller: no PI2 correction
    uniform = lqr.k + np.einsum("tij,tj->ti", lqr.chol_pol_covar, xi.mean(axis=0))
    modelled = quadratic_cost_at(model, X, U)
    corrections = []
    for scale in (1e-6, 1e-2, 1.0):
        result = _pilqr(problem, modelled + scale * 30.0 * xi[:, :, 0])
        corrections.append(np.abs(result.controller.k - uniform).max())
    assert corrections[0] < 1e-4 * corrections[2], corrections
    assert corrections[0] < corrections[1] < corrections[2], corrections
    assert corrections[2] > 0.1  # a residual as large as the cost moves the mean


def test_pilqr_covariance_is_the_lqr_one_at_zero_residual():
    # samples drawn with 4x the reference's covariance: their noise, recoloured by the new
    # LQR controller, has its covariance (up to sampling error), not the old one
    problem = _pilqr_problem(N=2000, covariance_scale=4.0)
    dynamics, model, reference, sampled_from, X, U, _ = problem
    lqr = optimize_trajectory(dynamics, model, reference, 2.0, 1.0, TrajOptConfig()).controller
    result = _pilqr(problem, quadratic_cost_at(model, X, U))
    np.testing.assert_allclose(result.controller.pol_covar, lqr.pol_covar, rtol=0.05,
                               atol=0.05 * np.abs(lqr.pol_covar).max())
    assert not np.allclose(sampled_from.pol_covar, lqr.pol_covar, rtol=0.3)


def test_pilqr_keeps_its_kl_bound_when_the_residual_dwarfs_the_cost():
    # a cost model far off on the samples (1000x the curvature that the costs have): the
    # residual spreads far more than the cost. At the total cost's temperature alone its
    # weights would fall on one sample (KL log N = 3.9 nats).
    problem = _pilqr_problem(N=50)
    dynamics, model, reference, sampled_from, X, U, xi = problem
    far_off = QuadraticCost(1e3 * model.Cm, model.cv, model.cc)
    costs = 1e-3 * quadratic_cost_at(far_off, X, U) + 0.01 * xi[:, :, 0]
    result = pilqr_step(dynamics, far_off, reference, sampled_from, X, U, costs,
                        eps=2.0, eta=1.0, pi2_eps=0.5, traj_opt=TrajOptConfig(),
                        pi2=PI2Config())
    assert result.pi2_kl.max() <= 0.5 * 1.01  # the temperature search's tolerance
    assert result.pi2_kl.max() > 0.4  # still a step: the bound is spent, not avoided
