import numpy as np

from regrasp.config import REPSRunConfig
from regrasp.policy import GraspOutcome, LinearRegraspPolicy, learn_policy, regrasp_reward


def test_reward_levels():
    phi = np.zeros(5)
    assert regrasp_reward(GraspOutcome(phi, False, True)) == 0.0
    assert regrasp_reward(GraspOutcome(phi, True, False)) == 0.5
    assert regrasp_reward(GraspOutcome(phi, True, True)) == 1.0


def test_reps_learns_a_toy_regrasp():
    """Features reveal the grasp error; the grasp holds when the error is small."""
    rng = np.random.default_rng(0)
    scale = np.array([0.01, 0.01, 0.01, 0.2, 0.2, 0.5])

    def grasp(offsets, regrasp):
        out = []
        for offset in offsets:
            err = abs(offset[0] / scale[0])  # x decides; the other errors are harmless
            out.append(GraspOutcome((offset / scale)[:5], bool(err < 1.0), bool(err < 0.5)))
        return out

    def random_grasps(n):
        o = rng.normal(0, scale, size=(n, 6))
        o[:, 5] = 0.0
        return o

    init = (0.005, 0.005, 0.005, 0.01, 0.01, 0.01)
    cfg = REPSRunConfig(updates=6, samples_per_update=100, init_std=init)
    policy, curve = learn_policy(grasp, random_grasps, cfg, np.random.default_rng(1))
    assert len(curve) == 6
    assert np.mean(curve[-2:]) > curve[0] + 0.2
    W = policy.mean.reshape(6, 5)
    assert W[0, 0] < 0  # the learned map undoes the x error (its ideal is −scale[0])
    assert isinstance(policy, LinearRegraspPolicy)
