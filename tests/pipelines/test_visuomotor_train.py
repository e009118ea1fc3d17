"""The visuomotor pipeline end to end on a tiny config: outputs, resume, config errors."""

import json

import numpy as np
import pytest
import torch

from gps.algorithms.base import GPSAlgorithm
from gps.utils.config import ConfigError
from gps_cli.train import load_run_config
from pipelines.visuomotor.policy import load_policy
from pipelines.visuomotor.train import train

TINY = [
    "objects=[cylinder]",
    "world.episode_steps=12",
    "world.close_seconds=0.2",
    "world.retract_seconds=0.3",
    "world.camera.width=32",
    "world.camera.height=32",
    "policy.network.image_size=32",
    "policy.pretrained_conv=false",
    "policy.iterations=15",
    "stage1.iterations=2",
    "stage1.samples_per_iteration=3",
    "stage1.target_success=null",
    "stage2.iterations=2",
    "stage2.samples_per_iteration=3",
    "evaluation.trials=1",
]


def _tiny():
    return load_run_config("quickstart", TINY)[0]


def test_run_directory_holds_config_metrics_curve_and_policy(tmp_path):
    out = tmp_path / "run"
    policy_path = train(_tiny(), out, progress=False)
    assert {"config.yaml", "metrics.jsonl", "checkpoint.pt", "policy.pt", "evaluation.json",
            "learning_curve.png"} <= {p.name for p in out.iterdir()}
    lines = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["stage"] for r in lines] == ["stage1"] * 2 + ["stage2"] * 2
    assert all(r["sampling_s"] > 0 and r["traj_opt_s"] > 0 for r in lines)
    assert all(r["policy_training_s"] > 0 for r in lines if r["stage"] == "stage2")
    policy, config = load_policy(policy_path)
    assert config == _tiny()
    obs = np.random.default_rng(0).uniform(0, 1, (2, 1, policy.dO))
    mu, sigma = policy.prob(obs)
    assert mu.shape == (2, 1, 7) and np.all(np.isfinite(mu))
    with pytest.raises(FileExistsError):
        train(_tiny(), out, progress=False)


def test_killed_and_resumed_run_ends_with_the_same_policy(tmp_path, monkeypatch):
    reference = train(_tiny(), tmp_path / "whole", progress=False)

    original = GPSAlgorithm.iteration
    calls = {"n": 0}

    def dies_in_stage_two(self):
        calls["n"] += 1
        if calls["n"] == 4:  # stage 1 done, stage 2 one iteration in: killed mid-run
            raise KeyboardInterrupt
        return original(self)

    monkeypatch.setattr(GPSAlgorithm, "iteration", dies_in_stage_two)
    with pytest.raises(KeyboardInterrupt):
        train(_tiny(), tmp_path / "killed", progress=False)
    monkeypatch.setattr(GPSAlgorithm, "iteration", original)
    resumed = train(_tiny(), tmp_path / "killed", resume=True, progress=False)

    a = torch.load(reference, weights_only=True)["policy"]["network"]
    b = torch.load(resumed, weights_only=True)["policy"]["network"]
    assert a.keys() == b.keys()
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, msg=key)


def test_config_errors_name_the_key_and_file():
    with pytest.raises(ConfigError, match=r"stage1\.iteratons.*quickstart\.yaml"):
        load_run_config("quickstart", ["stage1.iteratons=3"])
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        load_run_config("quickstart", ["stage1.iterations"])
    with pytest.raises(FileNotFoundError, match="shipped"):
        load_run_config("no_such_config")
    with pytest.raises(ConfigError, match="badmmm.*mdgps"):
        load_run_config("quickstart", ["stage1.algorithm=badmmm"])
    with pytest.raises(ConfigError, match="samples_per_iteration"):
        load_run_config("quickstart", ["stage2.samples_per_iteration=-4"])
