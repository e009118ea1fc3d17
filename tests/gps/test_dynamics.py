import numpy as np
import pytest

from gps.dynamics import (
    DynamicsConfig,
    GaussianMixture,
    GMMPrior,
    GMMPriorConfig,
    dynamics_points,
    fit_dynamics,
)
from gps.utils.config import ConfigError, from_dict

T, dX, dU = 12, 4, 2


def _rollouts(A, B, n, rng, noise=0.01):
    X = np.zeros((n, T, dX))
    U = rng.standard_normal((n, T, dU))
    X[:, 0] = rng.standard_normal((n, dX))
    for t in range(T - 1):
        X[:, t + 1] = X[:, t] @ A.T + U[:, t] @ B.T + noise * rng.standard_normal((n, dX))
    return X, U


def _system(rng):
    A = np.eye(dX) + 0.2 * rng.standard_normal((dX, dX))
    return A, rng.standard_normal((dX, dU))


def test_fit_recovers_known_linear_system():
    rng = np.random.default_rng(0)
    A, B = _system(rng)
    X, U = _rollouts(A, B, 40, rng)
    dyn = fit_dynamics(X, U, None, DynamicsConfig(prior=None))
    np.testing.assert_allclose(dyn.Fm[:-1], np.broadcast_to(np.hstack([A, B]), dyn.Fm[:-1].shape),
                               atol=0.02)
    np.testing.assert_allclose(dyn.fv[:-1], 0, atol=0.02)
    np.testing.assert_allclose(dyn.dyn_covar[:-1], np.broadcast_to(1e-4 * np.eye(dX),
                                                                   (T - 1, dX, dX)), atol=1e-4)
    assert np.all(dyn.Fm[-1] == 0)
    np.testing.assert_allclose(dyn.x0mu, X[:, 0].mean(0))


def test_prior_makes_few_sample_fit_better():
    rng = np.random.default_rng(1)
    A, B = _system(rng)
    prior = GMMPrior(GMMPriorConfig(max_samples=40, min_samples_per_cluster=40))
    for _ in range(3):  # earlier iterations' samples
        prior.update(dynamics_points(*_rollouts(A, B, 10, rng)))
    X, U = _rollouts(A, B, 3, rng)  # fewer samples than dX + dU: plain regression is ill-posed
    truth = np.hstack([A, B])
    plain = fit_dynamics(X, U, None, DynamicsConfig(prior=None))
    with_prior = fit_dynamics(X, U, prior)
    plain_error = np.abs(plain.Fm[:-1] - truth).mean()
    prior_error = np.abs(with_prior.Fm[:-1] - truth).mean()
    assert prior_error < 0.05 < plain_error
    assert prior_error < plain_error / 5


def test_prior_buffer_is_bounded_and_em_warm_starts():
    rng = np.random.default_rng(2)
    A, B = _system(rng)
    prior = GMMPrior(GMMPriorConfig(max_samples=8, min_samples_per_cluster=10, max_clusters=4))
    for _ in range(4):
        prior.update(dynamics_points(*_rollouts(A, B, 5, rng)))
    assert prior._buffer.shape[0] == 8
    assert prior.mixture.K == 4
    assert prior.last_em_iterations <= prior.config.warm_start_iterations


def test_gmm_finds_separated_clusters():
    rng = np.random.default_rng(3)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    points = np.concatenate([c + 0.5 * rng.standard_normal((200, 2)) for c in centres])
    gmm = GaussianMixture()
    gmm.fit(points, 3, rng, 100, 1e-8)
    found = gmm.means[np.argsort(gmm.means[:, 0] + 2 * gmm.means[:, 1])]
    np.testing.assert_allclose(found, centres, atol=0.15)
    np.testing.assert_allclose(np.exp(gmm.log_weights), 1 / 3, atol=0.01)
    resp = gmm.responsibilities(centres)
    assert np.all(resp.max(axis=1) > 0.999)


def test_same_seed_same_prior():
    rng = np.random.default_rng(4)
    A, B = _system(rng)
    points = dynamics_points(*_rollouts(A, B, 10, rng))
    priors = [GMMPrior(GMMPriorConfig(min_samples_per_cluster=20)) for _ in range(2)]
    for p in priors:
        p.update(points)
    a, b = (p.evaluate(points) for p in priors)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("data, key", [({"prior": {"max_clusters": 1}}, "max_clusters"),
                                       ({"prior": {"strength": -1.0}}, "strength"),
                                       ({"regularization": -1.0}, "regularization")])
def test_bad_dynamics_config_names_field(data, key):
    with pytest.raises(ConfigError, match=key):
        from_dict(DynamicsConfig, data)


def test_unknown_dynamics_key_is_an_error():
    with pytest.raises(ConfigError, match="prior.max_cluster"):
        from_dict(DynamicsConfig, {"prior": {"max_cluster": 3}}, source="run.yaml")


def _random_mixture(rng, K=5, D=13):
    gmm = GaussianMixture()
    H = rng.standard_normal((K, D, D))
    gmm._set_parameters(rng.standard_normal((K, D)) * 3,
                        H @ np.swapaxes(H, 1, 2) / D + 1e-3 * np.eye(D),
                        np.log(rng.dirichlet(np.ones(K))))
    return gmm


def test_log_joint_matches_direct_gaussian_density():
    from scipy.stats import multivariate_normal

    rng = np.random.default_rng(5)
    gmm = _random_mixture(rng)
    points = rng.standard_normal((600, 13)) * 3  # > one chunk of the whitening products
    direct = np.stack([w + multivariate_normal(mu, cov).logpdf(points) for w, mu, cov
                       in zip(gmm.log_weights, gmm.means, gmm.covars, strict=True)], axis=1)
    np.testing.assert_allclose(gmm.log_joint(points), direct, rtol=1e-10)
    resp = np.exp(direct - direct.max(axis=1, keepdims=True))
    np.testing.assert_allclose(gmm.responsibilities(points), resp / resp.sum(1, keepdims=True),
                               rtol=1e-9, atol=1e-300)


def test_moments_are_those_of_the_reweighted_mixture():
    rng = np.random.default_rng(6)
    gmm = _random_mixture(rng)
    weights = rng.dirichlet(np.ones(gmm.K), size=3)
    mu, sigma = gmm.moments(weights)
    for w, m, s in zip(weights, mu, sigma, strict=True):
        expected_mu = w @ gmm.means
        d = gmm.means - expected_mu
        expected = np.einsum("k,kij->ij", w, gmm.covars + d[:, :, None] * d[:, None, :])
        np.testing.assert_allclose(m, expected_mu, rtol=1e-12)
        np.testing.assert_allclose(s, expected, rtol=1e-10, atol=1e-12)


def test_prior_state_round_trip():
    rng = np.random.default_rng(7)
    A, B = _system(rng)
    config = GMMPriorConfig(min_samples_per_cluster=20)
    prior, restored = GMMPrior(config), GMMPrior(config)
    prior.update(dynamics_points(*_rollouts(A, B, 10, rng)))
    restored.load_state_dict(prior.state_dict())
    points = dynamics_points(*_rollouts(A, B, 4, rng))
    for x, y in zip(prior.evaluate(points), restored.evaluate(points), strict=True):
        np.testing.assert_array_equal(x, y)
    prior.update(points)
    restored.update(points)
    np.testing.assert_array_equal(prior.mixture.covars, restored.mixture.covars)
