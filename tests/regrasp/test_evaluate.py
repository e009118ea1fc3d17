"""How an individual policy acts in the evaluation: sampled (the seed's) or by its mean."""

import numpy as np
import pytest

from regrasp.evaluate import individual_adjustments
from regrasp.policy import LinearRegraspPolicy, MixtureRegraspPolicy


def _policy(rng, cov_std=0.01):
    return LinearRegraspPolicy(rng.normal(size=30), np.diag(np.full(6, cov_std**2)), "action")


def test_the_mean_is_the_map_and_draws_nothing():
    rng = np.random.default_rng(0)
    policy, phi = _policy(rng), rng.normal(size=(40, 20))
    state = rng.bit_generator.state
    np.testing.assert_allclose(individual_adjustments(policy, phi, "mean", rng),
                               phi[:, :5] @ policy.W.T, rtol=1e-12)
    assert rng.bit_generator.state == state


def test_samples_are_the_policys_draws_in_order_with_its_spread():
    policy, phi = _policy(np.random.default_rng(1)), np.random.default_rng(2).normal(size=(4000, 5))
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    drawn = individual_adjustments(policy, phi, "sample", a)
    np.testing.assert_allclose(drawn[:3], [policy.explore(f, b)[0] for f in phi[:3]])
    noise = drawn - phi @ policy.W.T
    np.testing.assert_allclose(noise.std(axis=0), 0.01, rtol=0.05)  # Σ's std, not zero


def test_a_mixtures_mean_is_its_likeliest_mode():
    rng = np.random.default_rng(4)
    cov = np.diag(np.full(6, 1e-4))
    modes = [LinearRegraspPolicy(rng.normal(size=30), cov, "action") for _ in range(2)]
    mixture = MixtureRegraspPolicy(modes, np.array([0.3, 0.7]))
    phi = rng.normal(size=(10, 5))
    np.testing.assert_allclose(individual_adjustments(mixture, phi, "mean", rng),
                               phi @ modes[1].W.T)


def test_an_unknown_act_is_refused_by_name():
    with pytest.raises(ValueError, match="act must be one of .*'greedy'"):
        individual_adjustments(_policy(np.random.default_rng(5)), np.zeros((2, 5)), "greedy",
                               np.random.default_rng(0))
