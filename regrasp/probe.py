"""Do the policy's features carry the grasp error? Ceilings for linear and other policies.

A regrasp policy can only undo what its features reveal. In simulation the error of every
grasp is known, so these checks bound what REPS can reach with a given feature set:

- :func:`error_r2`: cross-validated R² of a ridge map from the first ``k`` PCA features of
  the failed grasps to the adjustment that would undo each of them exactly
  (:func:`undo_adjustment`, in the hand frame the policies act in);
- :func:`least_squares_policy`: that map fitted on all failed grasps, a linear policy with
  privileged supervision (REPS sees rewards only), to be run in the simulator
  (``gps regrasp probe --simulate N``);
- :func:`partial_undo` over :data:`ORACLE_SUBSETS`: failed grasps regrasped with some
  components of their exact undo (``gps regrasp probe --oracle N``), which says which errors
  a policy must see to recover a grasp;
- :func:`nonlinear_readout`: the undo read out of any inputs (20 PCA features, other
  modalities) by gradient-boosted trees, out of fold (``gps regrasp probe --ceiling N``): what
  a policy of any form could know of the error from those sensors, against the linear
  5-input map the seed fixes.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation
from sklearn.ensemble import HistGradientBoostingRegressor
from sklearn.linear_model import Ridge
from sklearn.model_selection import KFold

from envs.regrasp_world import hand_position_error

__all__ = ["ORACLE_SUBSETS", "error_r2", "least_squares_policy", "nonlinear_readout",
           "partial_undo", "r2_score", "undo_adjustment"]

ORACLE_SUBSETS: dict[str, tuple[int, ...]] = {
    "x": (0,), "x, y": (0, 1), "x, y, z": (0, 1, 2), "x, y, z, yaw": (0, 1, 2, 5),
    "roll, pitch, yaw": (3, 4, 5), "all six": (0, 1, 2, 3, 4, 5)}
"""Components of the exact undo (x, y, z, roll, pitch, yaw; hand frame) that the oracle
regrasps apply."""

_ALPHA = 1.0
"""Ridge strength on whitened features (unit variance each, hundreds of samples)."""

_ROUNDS, _RATE = 200, 0.05
"""Boosting rounds and learning rate of :func:`nonlinear_readout` (sklearn's defaults
otherwise: 31 leaves, at least 20 grasps a leaf); a slow rate for a few hundred grasps."""


def undo_adjustment(offsets: np.ndarray) -> np.ndarray:
    """The hand-frame adjustments (N, 6) that bring grasps ``offsets`` (N, 6) to nominal."""
    offsets = np.asarray(offsets, dtype=np.float64).reshape(-1, 6)
    turn = Rotation.from_euler("xyz", offsets[:, 3:]).inv().as_euler("xyz")
    return np.concatenate([-hand_position_error(offsets), turn], axis=1)


def partial_undo(offsets: np.ndarray, dims: tuple[int, ...]) -> np.ndarray:
    """:func:`undo_adjustment` (N, 6) with every component outside ``dims`` set to zero."""
    undo = undo_adjustment(offsets)
    keep = np.zeros(6, dtype=bool)
    keep[list(dims)] = True
    return np.where(keep, undo, 0.0)


def least_squares_policy(phi: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Weights W (6, k) of the ridge fit ``W φ ≈ undo_adjustment(offset)``, no intercept."""
    fit = Ridge(alpha=_ALPHA, fit_intercept=False).fit(phi, undo_adjustment(offsets))
    return np.asarray(fit.coef_)


def error_r2(phi: np.ndarray, offsets: np.ndarray, folds: int = 5, seed: int = 0
             ) -> np.ndarray:
    """Out-of-fold R² (6,) of :func:`least_squares_policy` per adjustment dimension.

    The dimensions are x, y, z, roll, pitch, yaw; 0 means the features say nothing about
    that error.
    """
    pred = np.zeros((len(phi), 6))
    for train, test in KFold(folds, shuffle=True, random_state=seed).split(phi):
        pred[test] = phi[test] @ least_squares_policy(phi[train], offsets[train]).T
    return r2_score(pred, offsets)


def r2_score(pred: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """R² (6,) of predicted adjustments (N, 6) against :func:`undo_adjustment` of ``offsets``."""
    target = undo_adjustment(offsets)
    return np.asarray(1.0 - np.mean((pred - target)**2, axis=0) / np.var(target, axis=0))


def nonlinear_readout(inputs: np.ndarray, offsets: np.ndarray, folds: int = 5, seed: int = 0
                      ) -> np.ndarray:
    """Out-of-fold predictions (N, 6) of :func:`undo_adjustment` by gradient-boosted trees.

    One ``HistGradientBoostingRegressor`` per adjustment dimension, fitted on the other folds
    only, so a grasp's prediction never saw its own error. Run in the simulator, these
    adjustments tell whether a policy is limited by what its sensors carry or by its form:
    trees read thresholds and interactions that no linear map of the same inputs can.
    Features need no scaling (trees split on ranks).
    """
    inputs = np.asarray(inputs, dtype=np.float64)
    target = undo_adjustment(offsets)
    pred = np.zeros_like(target)
    for train, test in KFold(folds, shuffle=True, random_state=seed).split(inputs):
        for j in range(target.shape[1]):
            trees = HistGradientBoostingRegressor(max_iter=_ROUNDS, learning_rate=_RATE,
                                                  random_state=seed)
            pred[test, j] = trees.fit(inputs[train], target[train, j]).predict(inputs[test])
    return pred
