"""The predictor on a synthetic data set (collection is too slow for a unit test: ~1 s a grasp).

Stable grasps press both pads near their centres and keep the load through the lift; unstable
ones touch one pad's edge and the load fades as the object slips, as in the simulator.
"""

import numpy as np

from regrasp.data import GraspDataset
from regrasp.predictor import FeatureExtractor, cross_validate, modality_features
from regrasp.sthmp import STHMPConfig


def _synthetic(n=80, T=32, seed=0):
    rng = np.random.default_rng(seed)
    y = rng.random(n) < 0.5
    tactile = np.zeros((n, T, 7, 8), dtype=np.float32)
    for i in range(n):
        r, c = (rng.integers(2, 5), rng.integers(1, 3)) if y[i] else (rng.integers(0, 7), 0)
        fade = np.ones(T) if y[i] else np.linspace(1, 0.2, T)
        force = rng.uniform(5, 10)
        tactile[i, :, r, c] = force * fade
        if y[i]:
            tactile[i, :, r, 7 - c] = force
        tactile[i] += rng.random((T, 7, 8)).astype(np.float32) * 0.3
    other = rng.normal(size=(n, T, 12)).astype(np.float32)
    return GraspDataset(tactile, other[..., :2], other[..., 2:8], other[..., 6:12],
                        np.zeros((n, 6)), y, y)


def test_predictor_beats_chance_on_synthetic_grasps():
    data = _synthetic()
    cfg = STHMPConfig(atoms=20, ksvd_iterations=3, training_patches=2000)
    fx = FeatureExtractor.fit(data, cfg, seed=0)
    feats = modality_features(fx, data)
    assert feats["tactile"].shape == (80, 2 * 20 * 14 * 31)
    acc = cross_validate(feats["tactile"], data.success)
    assert acc > 0.8
    noise = cross_validate(feats["fingers"], data.success)  # pure noise: near chance
    assert noise < acc - 0.15
