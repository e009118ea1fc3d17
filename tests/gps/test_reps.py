import numpy as np
import pytest

from gps.reps import (
    contextual_reps_dual,
    reps_dual,
    reps_linear_gaussian_update,
    reps_mixture_update,
    reps_update,
    reps_weights,
    value_features,
)


def _gauss_kl(mu1, S1, mu0, S0):
    """KL(N1 || N0)."""
    d = mu1.size
    iS0 = np.linalg.inv(S0)
    diff = mu0 - mu1
    return 0.5 * (np.trace(iS0 @ S1) + diff @ iS0 @ diff - d
                  + np.log(np.linalg.det(S0) / np.linalg.det(S1)))


def test_dual_gradient_matches_finite_differences():
    R = np.random.default_rng(0).normal(size=50)
    for eta in (0.05, 0.5, 3.0):
        g, dg = reps_dual(eta, R, 0.7)
        h = 1e-6 * eta
        fd = (reps_dual(eta + h, R, 0.7)[0] - reps_dual(eta - h, R, 0.7)[0]) / (2 * h)
        assert dg == pytest.approx(fd, rel=1e-5, abs=1e-7)


def test_weight_kl_matches_epsilon():
    R = np.random.default_rng(1).normal(size=2000)
    for eps in (0.1, 0.5, 1.0):
        d, _ = reps_weights(R, eps)
        kl = float(np.sum(d * np.log(d * R.size + 1e-300)))  # KL(p || uniform) over samples
        assert kl == pytest.approx(eps, rel=0.02)


def test_gaussian_update_kl_near_epsilon():
    rng = np.random.default_rng(2)
    mu0, S0 = np.zeros(2), np.eye(2)
    theta = rng.multivariate_normal(mu0, S0, size=20000)
    R = -np.sum((theta - [1.0, -0.5]) ** 2, axis=1)
    mu, S, _ = reps_update(theta, R, 0.5, ridge=0.0)
    assert _gauss_kl(mu, S, mu0, S0) == pytest.approx(0.5, rel=0.2)


def test_solves_quadratic_bandit():
    rng = np.random.default_rng(3)
    target = np.array([0.7, -1.2, 0.3])
    mu, S = np.zeros(3), np.eye(3)
    for _ in range(30):
        theta = rng.multivariate_normal(mu, S, size=100)
        mu, S, _ = reps_update(theta, -np.sum((theta - target) ** 2, axis=1), 1.0, ridge=1e-8)
    assert np.linalg.norm(mu - target) < 0.05


def test_ties_give_uniform_weights_and_keep_mean():
    theta = np.random.default_rng(4).normal(size=(10, 30))
    d, _ = reps_weights(np.full(10, 0.5), 1.0)
    np.testing.assert_allclose(d, 0.1)
    mu, S, _ = reps_update(theta, np.full(10, 0.5), 1.0)
    np.testing.assert_allclose(mu, theta.mean(axis=0))
    np.linalg.cholesky(S)  # rank-deficient batch (10 < 30) stays positive definite


def test_discrete_rewards_rank_deficient():
    rng = np.random.default_rng(5)
    theta = rng.normal(size=(20, 30))
    R = rng.choice([0.0, 0.5, 1.0], size=20)
    mu, S, eta = reps_update(theta, R, 1.0, ridge=1e-4)
    np.linalg.cholesky(S)
    assert np.all(np.isfinite(mu)) and eta > 0
    with pytest.raises(ValueError):
        reps_weights(R, 0.0)


def test_linear_gaussian_update_is_the_weighted_least_squares_fit():
    rng = np.random.default_rng(4)
    S, A, R = rng.normal(size=(80, 3)), rng.normal(size=(80, 2)), rng.normal(size=80)
    W, cov, _ = reps_linear_gaussian_update(S, A, R, 0.8, ridge=0.0, regularization=0.0)
    d, _ = reps_weights(R, 0.8)
    w = np.sqrt(d)[:, None]
    ref = np.linalg.lstsq(S * w, A * w, rcond=None)[0].T  # another way: scaled rows
    np.testing.assert_allclose(W, ref, atol=1e-10)
    res = A - S @ ref.T
    np.testing.assert_allclose(cov, (d[:, None] * res).T @ res / (1 - d @ d), atol=1e-10)


def test_a_prior_on_the_old_map_is_the_weighted_fit_with_pseudo_rows_at_it():
    """prior_weight ρ: the fit equals least squares on the batch's rows √dᵢ sᵢ plus k rows
    √ρ eⱼ whose targets are √ρ W₀'s columns (computed another way); ρ → ∞ keeps W₀, and
    with W₀ the truth a prior fit lands nearer it than the plain fit over many batches."""
    rng = np.random.default_rng(8)
    S, A, R = rng.normal(size=(60, 4)), rng.normal(size=(60, 3)), rng.normal(size=60)
    W0 = rng.normal(size=(3, 4))
    W, cov, _ = reps_linear_gaussian_update(S, A, R, 0.8, ridge=0.0, regularization=0.0,
                                            previous=W0, prior_weight=0.7)
    d, _ = reps_weights(R, 0.8)
    rows = np.vstack([S * np.sqrt(d)[:, None], np.sqrt(0.7) * np.eye(4)])
    targets = np.vstack([A * np.sqrt(d)[:, None], np.sqrt(0.7) * W0.T])
    ref = np.linalg.lstsq(rows, targets, rcond=None)[0].T
    np.testing.assert_allclose(W, ref, atol=1e-10)
    res = A - S @ ref.T
    np.testing.assert_allclose(cov, (d[:, None] * res).T @ res / (1 - d @ d), atol=1e-10)
    held = reps_linear_gaussian_update(S, A, R, 0.8, previous=W0, prior_weight=1e9)[0]
    np.testing.assert_allclose(held, W0, atol=1e-6)

    truth, errors = -2 * np.eye(2, 6), {0.0: [], 2.0: []}
    for _ in range(50):  # 12 weights from 40 noisy samples per batch
        S = rng.normal(size=(40, 6))
        A = S @ truth.T + rng.normal(0, 1.0, (40, 2))
        for rho in errors:
            W = reps_linear_gaussian_update(S, A, np.zeros(40), 1.0, previous=truth,
                                            prior_weight=rho)[0]
            errors[rho].append(np.sum((W - truth)**2))
    assert np.mean(errors[2.0]) < 0.2 * np.mean(errors[0.0])
    with pytest.raises(ValueError, match="prior_weight"):
        reps_linear_gaussian_update(S, A, R[:40], 1.0, prior_weight=1.0)


def test_linear_gaussian_policy_learns_a_context_dependent_action():
    """Return is high when a ≈ −2 s; the learned map approaches W = −2 I."""
    rng = np.random.default_rng(5)
    W, cov = np.zeros((2, 2)), np.eye(2)
    for _ in range(25):
        S = rng.normal(size=(100, 2))
        A = S @ W.T + rng.multivariate_normal(np.zeros(2), cov, 100)
        R = -np.sum((A + 2 * S)**2, axis=1)
        W, cov, _ = reps_linear_gaussian_update(S, A, R, 1.0, ridge=1e-6)
    np.testing.assert_allclose(W, -2 * np.eye(2), atol=0.15)
    assert np.all(np.linalg.eigvalsh(cov) < 0.1)


def test_a_one_mode_mixture_update_is_the_linear_gaussian_update():
    rng = np.random.default_rng(6)
    S, A, R = rng.normal(size=(80, 3)), rng.normal(size=(80, 2)), rng.normal(size=80)
    W, cov, eta = reps_linear_gaussian_update(S, A, R, 0.8, ridge=1e-4)
    modes, cov_mix, p, eta_mix = reps_mixture_update(S, A, R, 0.8, [np.zeros((2, 3))],
                                                     np.eye(2), np.ones(1), ridge=1e-4)
    np.testing.assert_allclose(modes[0], W, atol=1e-12)
    np.testing.assert_allclose(cov_mix, cov, atol=1e-12)
    assert p == pytest.approx([1.0]) and eta_mix == eta


def test_mixture_modes_split_onto_two_solutions_a_gaussian_averages():
    """Returns peak at a = +1 and at a = −1 (no context): one Gaussian's REPS mean lands
    between them, where the return is low; two modes that start about one std apart (as
    drawn initial modes do) each move to one peak, and the mixture's return beats the single
    Gaussian's."""
    rng = np.random.default_rng(7)

    def ret(a):
        return np.exp(-(np.abs(a[:, 0]) - 1.0)**2 / 0.02)

    S = np.ones((400, 1))
    single = (np.zeros((1, 1)), np.eye(1))
    modes, cov, p = [np.full((1, 1), -0.5), np.full((1, 1), 0.4)], np.eye(1), np.full(2, 0.5)
    for _ in range(8):
        A = single[0][0] + rng.multivariate_normal(np.zeros(1), single[1], 400)
        single = reps_linear_gaussian_update(S, A, ret(A), 1.0, ridge=1e-6)[:2]
        k = rng.choice(2, 400, p=p)
        A = np.array([rng.normal(modes[j][0, 0], np.sqrt(cov[0, 0])) for j in k])
        modes, cov, p, _ = reps_mixture_update(S, A[:, None], ret(A[:, None]), 1.0, modes,
                                               cov, p, ridge=1e-6)
    means = sorted(m[0, 0] for m in modes)
    np.testing.assert_allclose(means, [-1.0, 1.0], atol=0.1)
    assert abs(single[0][0, 0]) < 0.5  # the single Gaussian did not commit to either peak
    draws = rng.normal(single[0][0, 0], np.sqrt(single[1][0, 0]), (2000, 1))
    mixture = np.concatenate([rng.normal(m[0, 0], np.sqrt(cov[0, 0]), (1000, 1))
                              for m in modes])
    assert ret(mixture).mean() > ret(draws).mean() + 0.3


def test_contextual_dual_gradient_matches_finite_differences():
    rng = np.random.default_rng(6)
    R, F = rng.normal(size=60), rng.normal(size=(60, 3))
    for eta, v in ((0.1, np.array([0.3, -0.2, 0.1])), (2.0, np.array([-1.0, 0.5, 2.0]))):
        _, dg, dv = contextual_reps_dual(eta, v, R, F, 0.7)
        h = 1e-6
        fd_eta = (contextual_reps_dual(eta + h, v, R, F, 0.7)[0]
                  - contextual_reps_dual(eta - h, v, R, F, 0.7)[0]) / (2 * h)
        fd_v = [(contextual_reps_dual(eta, v + h * e, R, F, 0.7)[0]
                 - contextual_reps_dual(eta, v - h * e, R, F, 0.7)[0]) / (2 * h)
                for e in np.eye(3)]
        assert dg == pytest.approx(fd_eta, rel=1e-5, abs=1e-7)
        np.testing.assert_allclose(dv, fd_v, rtol=1e-5, atol=1e-7)


def test_contextual_weights_keep_the_context_distribution_and_the_kl_bound():
    """The optimum's constraints: the weighted mean feature is the sampled one, KL(d‖u) = ε."""
    rng = np.random.default_rng(7)
    S = rng.normal(size=(400, 2))
    R = (np.abs(S[:, 0] + rng.normal(size=400)) < 0.5) * (1.0 - 0.3 * S[:, 1] ** 2)
    F = value_features(S, "quadratic")
    d, _ = reps_weights(R, 0.5, features=F)
    np.testing.assert_allclose(d @ F, F.mean(axis=0), atol=1e-4)
    assert float(np.sum(d * np.log(d * R.size))) == pytest.approx(0.5, rel=0.02)
    plain, _ = reps_weights(R, 0.5)
    assert np.abs(plain @ F - F.mean(axis=0)).max() > 0.05  # the plain weights move it


def test_contextual_weights_ignore_returns_the_context_explains():
    """Adding any V(s) in the baseline's span to the returns leaves the weights unchanged;
    the plain weights change."""
    rng = np.random.default_rng(8)
    S, R = rng.normal(size=(200, 3)), rng.choice([0.0, 0.5, 1.0], size=200)
    shifted = R + S @ [0.4, -0.2, 0.1] + 0.3 * S[:, 0] * S[:, 2] - 0.2 * S[:, 1] ** 2
    F = value_features(S, "quadratic")
    d, _ = reps_weights(R, 1.0, features=F)
    np.testing.assert_allclose(reps_weights(shifted, 1.0, features=F)[0], d, rtol=1e-3)
    plain = reps_weights(R, 1.0)[0]
    assert np.abs(reps_weights(shifted, 1.0)[0] / plain - 1).max() > 0.5


def test_value_features():
    S = np.arange(6.0).reshape(2, 3)
    assert value_features(S, "none") is None
    np.testing.assert_array_equal(value_features(S, "linear"), S)
    Q = value_features(S, "quadratic")
    assert Q.shape == (2, 3 + 6)
    np.testing.assert_array_equal(Q[1], [3, 4, 5, 9, 12, 15, 16, 20, 25])
    with pytest.raises(ValueError, match="'cubic'"):
        value_features(S, "cubic")
    with pytest.raises(ValueError, match="rows"):
        reps_weights(np.arange(3.0), 1.0, features=S)
