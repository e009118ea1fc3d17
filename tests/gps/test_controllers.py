import numpy as np
import pytest

from gps.controllers import LinearGaussianController
from gps.controllers.initializers import InitLQRConfig, InitPDConfig, init_lqr, init_pd

T, dX, dU = 6, 5, 2


def _random_controller(rng):
    L = np.tril(rng.standard_normal((T, dU, dU))) + 2 * np.eye(dU)
    return LinearGaussianController(rng.standard_normal((T, dU, dX)),
                                    rng.standard_normal((T, dU)), L @ L.transpose(0, 2, 1))


def test_covariance_cholesky_and_inverse_are_consistent():
    c = _random_controller(np.random.default_rng(0))
    np.testing.assert_allclose(c.chol_pol_covar @ c.chol_pol_covar.transpose(0, 2, 1),
                               c.pol_covar, atol=1e-12)
    assert np.allclose(np.triu(c.chol_pol_covar, 1), 0)
    np.testing.assert_allclose(c.pol_covar @ c.inv_pol_covar,
                               np.broadcast_to(np.eye(dU), (T, dU, dU)), atol=1e-10)
    with pytest.raises(ValueError):
        c.pol_covar[0, 0, 0] = 5.0  # read-only: cannot drift out of sync


def test_act_draws_from_the_gaussian():
    rng = np.random.default_rng(1)
    c = _random_controller(rng)
    x = rng.standard_normal(dX)
    draws = np.stack([c.act(x, x, 2, rng.standard_normal(dU)) for _ in range(20000)])
    np.testing.assert_allclose(draws.mean(0), c.K[2] @ x + c.k[2], atol=0.06)
    np.testing.assert_allclose(np.cov(draws.T), c.pol_covar[2], rtol=0.05, atol=0.05)
    np.testing.assert_allclose(c.act(x, x, 2, np.zeros(dU)), c.mean_actions(
        np.broadcast_to(x, (T, dX)))[2])


def test_bad_shapes_and_non_pd_covariance_fail():
    with pytest.raises(ValueError, match="k must have shape"):
        LinearGaussianController(np.zeros((T, dU, dX)), np.zeros((T, dX)),
                                 np.tile(np.eye(dU), (T, 1, 1)))
    with pytest.raises(ValueError, match="positive definite"):
        LinearGaussianController(np.zeros((T, dU, dX)), np.zeros((T, dU)),
                                 -np.tile(np.eye(dU), (T, 1, 1)))


def test_init_lqr_holds_initial_state_with_bounded_variance():
    x0 = np.array([0.3, -0.2, 0.0, 0.0, 1.0])
    config = InitLQRConfig(init_var=0.5)
    c = init_lqr(x0, T, dU, config)
    assert c.K.shape == (T, dU, dX)
    # The guessed model is at rest at x0, so the mean action there is ~zero ...
    np.testing.assert_allclose(c.act(x0, x0, 0, np.zeros(dU)), 0, atol=1e-12)
    # ... and moving away is pushed back.
    assert np.all(np.diag(c.K[0][:, :dU]) < 0)
    assert np.all(np.linalg.eigvalsh(c.pol_covar) <= config.init_var + 1e-12)
    with pytest.raises(ValueError, match="init_var"):
        InitLQRConfig(init_var=0.0)


def test_init_pd_is_a_pd_law():
    x0 = np.array([0.3, -0.2, 0.0, 0.0, 1.0])
    c = init_pd(x0, T, dU, InitPDConfig(pos_gain=2.0, vel_gain=0.5, init_var=0.1))
    x = x0.copy()
    x[0] += 1.0
    x[2] = 1.0
    np.testing.assert_allclose(c.act(x, x, 3, np.zeros(dU)), [-2.0 - 0.5, 0.0])
    np.testing.assert_allclose(c.pol_covar, 0.1 * np.broadcast_to(np.eye(dU), (T, dU, dU)))
    with pytest.raises(ValueError, match="positions"):
        init_pd(np.zeros(3), T, dU, InitPDConfig())
