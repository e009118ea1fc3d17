import numpy as np

from envs.regrasp_world import compose_adjustment
from regrasp.probe import (
    ORACLE_SUBSETS,
    error_r2,
    least_squares_policy,
    nonlinear_readout,
    partial_undo,
    r2_score,
    undo_adjustment,
)


def test_undo_adjustment_returns_every_grasp_to_nominal():
    offsets = np.random.default_rng(0).normal(0.0, [0.01] * 3 + [0.17, 0.17, 1.0], (50, 6))
    np.testing.assert_allclose(compose_adjustment(offsets, undo_adjustment(offsets)), 0.0,
                               atol=1e-12)


def test_r2_sees_an_error_the_features_carry_and_not_one_they_do_not():
    rng = np.random.default_rng(1)
    offsets = rng.normal(0.0, [0.01] * 3 + [0.17, 0.17, 1.0], (400, 6))
    target = undo_adjustment(offsets)
    # features: the hand-frame x error (scaled, noisy) and pure noise
    phi = np.column_stack([target[:, 0] / 0.01 + 0.3 * rng.normal(size=400),
                           rng.normal(size=(400, 4))])
    r2 = error_r2(phi, offsets)
    assert r2[0] > 0.85 and np.all(r2[1:] < 0.05)
    W = least_squares_policy(phi, offsets)
    assert W.shape == (6, 5) and abs(W[0, 0] - 0.01 / 1.09) < 1e-3  # 1/(1 + 0.3²) shrinkage


def test_partial_undo_fixes_only_the_chosen_errors():
    rng = np.random.default_rng(4)
    offsets = rng.normal(0.0, [0.01, 0.01, 0.01, 0.17, 0.17, 1.0], (20, 6))
    np.testing.assert_allclose(partial_undo(offsets, ORACLE_SUBSETS["all six"]),
                               undo_adjustment(offsets), atol=0)
    # the position part alone returns the gripper to the nominal point, keeping its rotation
    moved = compose_adjustment(offsets, partial_undo(offsets, ORACLE_SUBSETS["x, y, z"]))
    np.testing.assert_allclose(moved[:, :3], 0.0, atol=1e-12)
    np.testing.assert_allclose(moved[:, 3:], offsets[:, 3:], atol=1e-12)
    only_x = partial_undo(offsets, ORACLE_SUBSETS["x"])
    assert np.all(only_x[:, 1:] == 0) and np.all(only_x[:, 0] != 0)


def test_nonlinear_readout_reads_a_saturating_sensor_out_of_fold():
    """Trees read a monotone but saturating reading of x that a linear map reads poorly, and
    nothing from noise: an in-fold fit would score the noise columns well above zero."""
    rng = np.random.default_rng(5)
    offsets = rng.normal(0.0, [0.01] * 3 + [0.17, 0.17, 1.0], (300, 6))
    x = undo_adjustment(offsets)[:, 0]
    inputs = np.column_stack([np.tanh(x / 0.003) ** 3, rng.normal(size=(300, 3))])
    pred = nonlinear_readout(inputs, offsets)
    r2 = r2_score(pred, offsets)
    assert r2[0] > 0.95 > error_r2(inputs, offsets)[0] + 0.1  # linear: 0.83
    assert np.all(r2[1:] < 0.05)
