import io

import numpy as np
import pytest
import torch

from gps.controllers import LinearGaussianController
from gps.policy_opt import (
    TorchPolicyOpt,
    TorchPolicyOptConfig,
    jacobian_linearization,
    linearize_policy,
    mlp,
)

N, T, dO, dU = 6, 10, 3, 2


def _data(rng):
    obs = rng.standard_normal((N, T, dO)) * np.array([1.0, 10.0, 0.1]) + 5.0
    W = rng.standard_normal((dU, dO))
    mu = obs @ W.T
    return obs, mu


def _opt(iterations=300, seed=0, **kwargs):
    config = TorchPolicyOptConfig(iterations=iterations, seed=seed, **kwargs)
    return TorchPolicyOpt(config, dO, dU, lambda i, o: mlp(i, o, hidden=(32,)))


def test_update_fits_targets_and_sets_covariance_from_mean_precision():
    rng = np.random.default_rng(0)
    obs, mu = _data(rng)
    prec = np.broadcast_to(np.array([[4.0, 1.0], [1.0, 2.0]]), (N, T, dU, dU))
    opt = _opt(iterations=1500, learning_rate=3e-3)
    before = np.abs(opt.policy.mean(obs) - mu).mean()
    opt.update(obs, mu, prec, np.ones((N, T)))
    after = np.abs(opt.policy.mean(obs) - mu).mean()
    assert after < 0.1 * before
    np.testing.assert_allclose(opt.policy.pol_covar, np.linalg.inv(prec[0, 0]), rtol=1e-10)
    _, sigma = opt.policy.prob(obs)
    assert sigma.shape == (N, T, dU, dU)
    assert not np.allclose(opt.policy.pol_covar, np.diag(np.sqrt(np.diag(prec[0, 0]))))


def test_precision_weights_the_loss():
    rng = np.random.default_rng(1)
    obs, _ = _data(rng)
    targets = np.zeros((N, T, dU))
    targets[..., 0], targets[..., 1] = 1.0, -1.0
    # Contradicting targets on half the samples; their precision decides who wins.
    targets[: N // 2] *= -1
    prec = np.broadcast_to(np.eye(dU), (N, T, dU, dU)).copy()
    prec[N // 2:] *= 100.0
    opt = _opt(iterations=800)
    opt.update(obs, targets, prec, np.ones((N, T)))
    np.testing.assert_allclose(opt.policy.mean(obs).mean(axis=(0, 1)), [1.0, -1.0], atol=0.2)


def test_normalisation_frozen_constant_ignored_and_excluded():
    rng = np.random.default_rng(2)
    obs, mu = _data(rng)
    obs[..., 2] = 7.0  # constant in training: its test-time value must not matter
    opt = _opt(iterations=5, excluded_obs_indices=(1,))
    opt.update(obs, mu, np.broadcast_to(np.eye(dU), (N, T, dU, dU)), np.ones((N, T)))
    mean, std = opt.policy.obs_mean.copy(), opt.policy.obs_std.copy()
    assert mean[1] == 0.0 and std[1] == 1.0
    moved = obs.copy()
    moved[..., 2] = 7.005  # 5 units of a 1e-3 floor
    np.testing.assert_array_equal(opt.policy.mean(moved), opt.policy.mean(obs))
    moved[..., 0] += 0.5  # a column that varied in training still acts
    assert not np.allclose(opt.policy.mean(moved), opt.policy.mean(obs))
    opt.update(obs * 3, mu, np.broadcast_to(np.eye(dU), (N, T, dU, dU)), np.ones((N, T)))
    np.testing.assert_array_equal(opt.policy.obs_mean, mean)


def test_saved_and_reloaded_policy_acts_identically():
    rng = np.random.default_rng(3)
    obs, mu = _data(rng)
    opt = _opt(iterations=50)
    opt.update(obs, mu, np.broadcast_to(np.eye(dU), (N, T, dU, dU)), np.ones((N, T)))
    buffer = io.BytesIO()
    torch.save(opt.policy.state_dict(), buffer)
    fresh = _opt(iterations=1, seed=99).policy
    assert not np.allclose(fresh.mean(obs), opt.policy.mean(obs))
    buffer.seek(0)
    fresh.load_state_dict(torch.load(buffer))
    np.testing.assert_array_equal(fresh.mean(obs), opt.policy.mean(obs))
    noise = rng.standard_normal(dU)
    np.testing.assert_array_equal(fresh.act(obs[0, 0], obs[0, 0], 0, noise),
                                  opt.policy.act(obs[0, 0], obs[0, 0], 0, noise))


def test_same_seed_same_policy():
    rng = np.random.default_rng(4)
    obs, mu = _data(rng)
    outs = []
    for _ in range(2):
        opt = _opt(iterations=30)
        opt.update(obs, mu, np.broadcast_to(np.eye(dU), (N, T, dU, dU)), np.ones((N, T)))
        outs.append(opt.policy.mean(obs))
    np.testing.assert_array_equal(*outs)


def test_wrong_shapes_fail_clearly():
    opt = _opt()
    with pytest.raises(ValueError, match="target_prec"):
        opt.update(np.zeros((N, T, dO)), np.zeros((N, T, dU)), np.zeros((N, T, dU)),
                   np.ones((N, T)))
    with pytest.raises(ValueError, match="iterations"):
        TorchPolicyOptConfig(iterations=0)


def test_linearize_policy_recovers_linear_policy():
    rng = np.random.default_rng(5)
    dX = 3
    K = rng.standard_normal((dU, dX))
    X = rng.standard_normal((20, T, dX))
    mu = X @ K.T + 0.5
    covar = 0.2 * np.eye(dU)
    lin = linearize_policy(X, mu, covar)
    assert isinstance(lin, LinearGaussianController)
    np.testing.assert_allclose(lin.K, np.broadcast_to(K, (T, dU, dX)), atol=1e-4)
    np.testing.assert_allclose(lin.k, 0.5, atol=1e-4)
    np.testing.assert_allclose(lin.pol_covar, np.broadcast_to(covar, (T, dU, dU)), atol=1e-4)


def test_mean_jacobian_matches_central_differences():
    """``∂μ/∂o`` in chosen columns, through the normalisation, against central differences."""
    torch.manual_seed(0)
    from gps.policy_opt import TorchPolicy

    policy = TorchPolicy(mlp(dO, dU, hidden=(16,)), dO, dU)
    policy.obs_mean, policy.obs_std = np.array([1.0, -2.0, 0.5]), np.array([2.0, 0.5, 3.0])
    obs = np.random.default_rng(1).standard_normal((2, 4, dO))
    columns = np.array([2, 0])
    mu, jac = policy.mean_jacobian(obs, columns, batch=3)
    np.testing.assert_allclose(mu, policy.mean(obs), atol=1e-6)
    h = 1e-2
    for j, c in enumerate(columns):
        step = np.zeros(dO)
        step[c] = h
        numeric = (policy.mean(obs + step) - policy.mean(obs - step)) / (2 * h)
        np.testing.assert_allclose(jac[..., j], numeric, atol=2e-3)


def test_jacobian_linearization_holds_off_the_samples_where_regression_overfits():
    """A policy ``μ = W x + h`` whose offset ``h`` comes from an input outside the state (an
    image, a planner's error), 5 samples of a 12-dimensional state: the regression explains
    ``h`` by state directions the samples span and misses on new samples; the Jacobian
    expansion keeps ``K̄ = W`` and puts ``h``'s spread into the covariance."""
    rng = np.random.default_rng(3)
    dX, n = 12, 5
    W = rng.standard_normal((dU, dX))

    def draw(count):
        X = rng.standard_normal((count, T, dX))
        hidden = rng.standard_normal((count, 1, dU)) * np.array([1.0, 0.5])
        return X, X @ W.T + hidden

    X, mu = draw(n)
    covar = 0.1 * np.eye(dU)
    jac = jacobian_linearization(X, mu, np.broadcast_to(W, (n, T, dU, dX)), covar)
    np.testing.assert_allclose(jac.K, np.broadcast_to(W, (T, dU, dX)), atol=1e-12)
    offsets = (mu - X @ W.T)[:, 0]
    np.testing.assert_allclose(jac.pol_covar[0], covar + np.cov(offsets.T, bias=True),
                               atol=1e-12)
    reg = linearize_policy(X, mu, covar)

    def miss(lin, X, mu):
        return np.abs(lin.mean_actions(X) - mu).mean()

    assert miss(reg, X, mu) < 0.2 * miss(jac, X, mu)  # the regression fits its own samples
    X_new, mu_new = draw(200)
    assert miss(jac, X_new, mu_new) < 0.5 * miss(reg, X_new, mu_new)


def test_observation_shift_teaches_the_policy_to_ignore_a_direction():
    """An image feature and a posture that always agree in the samples: the target 3·p can be
    read from either. Shifting the posture in every batch leaves only the feature readable, so
    a wrong posture no longer moves the action; without the shift it does."""
    from gps.policy_opt import ObservationShift

    rng = np.random.default_rng(0)
    N, T = 40, 10
    p = rng.uniform(-1, 1, (N, T, 1))
    obs = np.concatenate([p, p], axis=2)  # [image feature, posture]
    target = 3.0 * p
    prec = np.broadcast_to(np.eye(1), (N, T, 1, 1)).copy()
    wt = np.ones((N, T))
    wrong_posture = np.array([[[0.0, 1.0]]])  # the object at 0, the posture off by 1
    moved = {}
    for name, shift in (("plain", None), ("shifted", ObservationShift(
            np.array([[0.0, 1.0]]), np.array([1.5])))):
        opt = TorchPolicyOpt(TorchPolicyOptConfig(iterations=600, batch_size=64, seed=1), 2, 1,
                             shift=shift)
        opt.update(obs, target, prec, wt)
        moved[name] = float(np.abs(opt.policy.mean(wrong_posture)).max())
    assert moved["shifted"] < 0.3 and moved["plain"] > 0.5, moved


class _EncodedNet(torch.nn.Module):
    """A frozen random encoder of the first 4 inputs, the last 2 passed through, an MLP head."""

    def __init__(self, frozen):
        super().__init__()
        self.enc = torch.nn.Linear(4, 3)
        self.enc.requires_grad_(False)
        self.dec = torch.nn.Sequential(torch.nn.Linear(5, 16), torch.nn.Tanh(),
                                       torch.nn.Linear(16, 1))
        self.frozen_encoder, self.passthrough = frozen, 2
        self.encoded_rows = 0

    def encode(self, x):
        self.encoded_rows += len(x)
        return torch.cat([torch.tanh(self.enc(x[:, :4])), x[:, 4:]], dim=1)

    def decode(self, z):
        return self.dec(z)

    def forward(self, x):
        return self.decode(torch.cat([torch.tanh(self.enc(x[:, :4])), x[:, 4:]], dim=1))


def test_frozen_encoder_is_encoded_once_and_trains_the_same_head():
    from gps.policy_opt import ObservationShift

    rng = np.random.default_rng(2)
    obs = rng.standard_normal((6, 5, 6))
    target = np.sin(obs[..., :1]) + obs[..., 5:]
    prec = np.broadcast_to(np.eye(1), (6, 5, 1, 1)).copy()
    shift = ObservationShift(np.array([[0, 0, 0, 0, 1.0, -1.0]]), np.array([0.3]))
    heads = {}
    for frozen in (True, False):
        def factory(dO, dU, frozen=frozen):
            torch.manual_seed(5)
            return _EncodedNet(frozen)
        opt = TorchPolicyOpt(TorchPolicyOptConfig(iterations=200, batch_size=8, seed=3), 6, 1,
                             factory, shift=shift)
        opt.update(obs, target, prec, np.ones((6, 5)))
        heads[frozen] = opt.policy.network
    assert heads[True].encoded_rows == 30 and heads[False].encoded_rows == 0
    for a, b in zip(heads[True].dec.parameters(), heads[False].dec.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)

