"""A trained object's file: policy, learning curve and batch size come back as saved."""

import numpy as np
from test_combined import _CFG
from test_predictor import _synthetic

from regrasp.config import RegraspConfig, REPSRunConfig
from regrasp.model import GraspModel
from regrasp.policy import LinearRegraspPolicy
from regrasp.train import TrainedObject, load_curve, load_trained, save_trained


def test_trained_file_gives_back_its_policy_curve_and_regrasps_per_update(tmp_path):
    model = GraspModel.fit(_synthetic(n=60, seed=0), _CFG, components=20)
    policy = LinearRegraspPolicy(np.random.default_rng(0).normal(0, 0.01, 30),
                                 np.eye(6) * 1e-6, "action")
    config = RegraspConfig(features=_CFG, reps=REPSRunConfig(samples_per_update=7))
    path = tmp_path / "cylinder.pt"
    save_trained(TrainedObject("cylinder", model, policy, [0.1, 0.4, 0.45], 3.0), path, config)
    # the curve's x axis (`gps regrasp curves`) is update × this file's own batch size,
    # not the batch size of the config the command runs with
    assert load_curve(path) == ([0.1, 0.4, 0.45], 7)
    again = load_trained(path, RegraspConfig(features=_CFG))
    np.testing.assert_array_equal(again.policy.W, policy.W)
    assert again.curve == [0.1, 0.4, 0.45] and again.name == "cylinder"
