"""Optional validation-based early stopping of TorchPolicyOpt (default off)."""

import numpy as np
import pytest

from gps.policy_opt import TorchPolicyOpt, TorchPolicyOptConfig, mlp


def _noisy_regression(rng, n=60):
    obs = rng.standard_normal((n, 1, 3))
    mu = np.sin(obs @ np.array([[1.0], [-2.0], [0.5]])) + 0.5 * rng.standard_normal((n, 1, 1))
    return obs, mu, np.ones((n, 1, 1, 1)), np.ones((n, 1))


def _opt(**kwargs):
    config = TorchPolicyOptConfig(iterations=1500, learning_rate=1e-2, batch_size=32, **kwargs)
    return TorchPolicyOpt(config, 3, 1, lambda i, o: mlp(i, o, hidden=(48, 48)))


def test_stops_early_and_keeps_the_best_validation_weights():
    data = _noisy_regression(np.random.default_rng(0))
    opt = _opt(validation_fraction=0.3, patience=300, validation_interval=25)
    opt.update(*data)
    assert opt.steps_taken < 1500  # an overfitting net: the validation loss turns up
    losses = opt.validation_losses
    assert len(losses) >= 2 and min(losses) < losses[-1]
    assert opt.steps_taken - 25 * (int(np.argmin(losses)) + 1) >= 300


def test_default_is_unchanged():
    data = _noisy_regression(np.random.default_rng(1))
    a, b = _opt(), _opt(validation_fraction=0.0, patience=50)
    a.update(*data)
    b.update(*data)
    assert a.steps_taken == 1500 and a.validation_losses == []
    np.testing.assert_array_equal(a.policy.mean(data[0]), b.policy.mean(data[0]))


def test_rejects_bad_settings():
    with pytest.raises(ValueError):
        TorchPolicyOptConfig(validation_fraction=1.0)
    with pytest.raises(ValueError):
        TorchPolicyOptConfig(patience=-1)
