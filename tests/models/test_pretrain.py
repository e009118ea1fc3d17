import numpy as np
import pytest
import torch

from envs.config import CameraConfig
from gps_cli.main import main
from models.cnn_policy import CNNPolicy, CNNPolicyConfig
from pipelines.pretrain import regressor as pretrain
from pipelines.pretrain.data import DistanceDataConfig

DATA = DistanceDataConfig(images=16, chunk_size=16, camera=CameraConfig(width=32, height=32),
                          seed=2)


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GPS_GRASP_CACHE", str(tmp_path / "cache"))


def test_load_or_train_caches_the_regressor(monkeypatch):
    setting = pretrain.Pretraining(DATA, epochs=1, seed=0)
    timings = {}
    model = pretrain.load_or_train_regressor(setting, progress=False, timings=timings)
    assert set(timings) == {"dataset_s", "regressor_s"} and min(timings.values()) > 0
    path = pretrain.pretrained_conv_path(setting)
    assert path.exists() and "cache" in str(path)

    def no_training(*args, **kwargs):
        raise AssertionError("trained again instead of loading the cached regressor")

    monkeypatch.setattr(pretrain, "train_distance_regressor", no_training)
    timings = {}
    cached = pretrain.load_or_train_regressor(setting, progress=False, timings=timings)
    assert timings == {}  # loaded: nothing was rendered or trained
    image = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        torch.testing.assert_close(cached(image), model(image), rtol=0, atol=0)
    assert pretrain.pretrained_conv_path(pretrain.Pretraining(DATA, epochs=2, seed=0)) != path
    assert pretrain.pretrained_conv_path(pretrain.Pretraining(DATA, 1, 0, patience=3)) != path
    policy = CNNPolicy(CNNPolicyConfig(image_size=32))
    policy.load_conv_from(cached)
    torch.testing.assert_close(policy.feature_points(image), model.trunk(image))


def test_load_regressor_reads_weights_only(tmp_path):
    path = tmp_path / "evil.pt"
    torch.save({"trunk.conv1.weight": torch.zeros(1), "payload": object()}, path)
    with pytest.raises(Exception, match="[Ww]eights only"):
        pretrain.load_regressor(path)


@pytest.mark.parametrize("targets,outputs", [("gripper_object", 18), ("object", 9),
                                             ("object_relative", 27)])
def test_cli_trains_saves_and_reports(tmp_path, capsys, targets, outputs):
    out = tmp_path / "regressor.pt"
    sets = ["policy.pretrain_images=16", "policy.pretrain_epochs=1", "world.camera.width=32",
            "world.camera.height=32", f"policy.pretrain_targets={targets}"]
    assert main(["pretrain", "quickstart", *[a for s in sets for a in ("--set", s)],
                 "--seed", "2", "--out", str(out), "--no-progress"]) == 0
    report = capsys.readouterr().out
    assert "validation" in report and "held-out" in report and str(out) in report
    model = pretrain.load_regressor(out)
    assert model.target_mean.shape == (outputs,) and float(model.target_std.min()) > 0


def test_regression_targets_are_the_labels_parts():
    labels = np.arange(36.0).reshape(2, 18)
    np.testing.assert_array_equal(pretrain.regression_targets(labels, "object"), labels[:, 9:])
    rel = pretrain.regression_targets(labels, "object_relative")
    np.testing.assert_array_equal(rel[:, 9:18], labels[:, 9:] - labels[:, :9])
    np.testing.assert_array_equal(rel[:, 18:], labels[:, :9])
    with pytest.raises(ValueError, match="'depth'"):
        pretrain.regression_targets(labels, "depth")


class _Constant(torch.nn.Module):
    """A 'regressor' that always answers the same 9 object numbers."""

    def __init__(self, points: np.ndarray):
        super().__init__()
        self.points = torch.as_tensor(points, dtype=torch.float32)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.points.expand(image.shape[0], -1)


def test_localisation_errors_measure_the_estimate_against_the_true_posture():
    from envs.config import ConditionConfig, WorldConfig
    from envs.world import GraspWorld

    world = WorldConfig(robot_visual="none", camera=CameraConfig(width=32, height=32))
    sim = GraspWorld(world, [ConditionConfig("cube", position=(0.68, -0.50))])
    centre_posture = sim.target_points.copy()
    sim.close()
    model = _Constant(centre_posture)
    still = pretrain.localisation_errors(model, world, ["cube"], "object", (0.0, 0.0), trials=2)
    np.testing.assert_allclose(still["cube"], 0.0, atol=1e-6)
    moved = pretrain.localisation_errors(model, world, ["cube"], "object", (0.04, 0.0),
                                         trials=6, seed=3)
    # the object moves along x only, so each error is the placement's |dx|, up to 2 cm
    dx = np.abs(np.random.default_rng(3).uniform(-0.5, 0.5, (6, 2))[:, 0] * 0.04)
    np.testing.assert_allclose(moved["cube"], dx, atol=1e-5)
