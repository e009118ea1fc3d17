"""The visuomotor pipeline end to end on a tiny config: outputs, resume, config errors."""

import json

import numpy as np
import pytest
import torch

from gps.algorithms.base import GPSAlgorithm
from gps.utils.config import ConfigError
from pipelines.visuomotor.config import load_run_config
from pipelines.visuomotor.policy import load_policy
from pipelines.visuomotor.rundir import RunDirError
from pipelines.visuomotor.train import train


def test_run_directory_holds_config_metrics_curve_and_policy(tmp_path, tiny_config):
    out = tmp_path / "run"
    policy_path = train(tiny_config(), out, progress=False)
    assert {"config.yaml", "metrics.jsonl", "checkpoint.pt", "policy.pt", "evaluation.json",
            "learning_curve.png"} <= {p.name for p in out.iterdir()}
    lines = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["stage"] for r in lines] == ["stage1"] * 2 + ["stage2"] * 2
    assert all(r["sampling_s"] > 0 and r["traj_opt_s"] > 0 for r in lines)
    assert all(r["policy_training_s"] > 0 for r in lines if r["stage"] == "stage2")
    policy, config = load_policy(policy_path)
    assert config == tiny_config()
    obs = np.random.default_rng(0).uniform(0, 1, (2, 1, policy.dO))
    mu, sigma = policy.prob(obs)
    assert mu.shape == (2, 1, 7) and np.all(np.isfinite(mu))
    phases = json.loads((out / "timings.json").read_text())
    assert set(phases) == {"stage1_s", "stage2_s", "evaluation_s", "total_s"}  # no regressor
    stage_s = {s: sum(r["wall_s"] for r in lines if r["stage"] == s) for s in ("stage1", "stage2")}
    assert phases["stage1_s"] >= stage_s["stage1"] and phases["stage2_s"] >= stage_s["stage2"]
    assert phases["total_s"] >= sum(v for k, v in phases.items() if k != "total_s") - 0.05
    with pytest.raises(RunDirError, match="already holds a run"):
        train(tiny_config(), out, progress=False)


def _dies_at_call(n: int, original):
    """``original`` wrapped to raise KeyboardInterrupt (a kill) on its ``n``-th call."""
    calls = {"n": 0}

    def wrapped(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == n:
            raise KeyboardInterrupt
        return original(*args, **kwargs)
    return wrapped


def _replace_killed_midway(n: int):
    """``os.replace`` that, on its ``n``-th checkpoint write, dies with the temporary file left
    behind, as a SIGKILL between writing and renaming would."""
    import os
    import shutil
    calls = {"n": 0}
    original = os.replace

    def replace(src, dst):
        if str(dst).endswith("checkpoint.pt"):
            calls["n"] += 1
            if calls["n"] == n:
                shutil.copy(src, str(src) + ".stray.tmp")
                raise KeyboardInterrupt
        return original(src, dst)
    return replace


@pytest.mark.parametrize("kill", ["in_iteration", "after_checkpoint", "during_checkpoint"])
def test_killed_and_resumed_run_ends_with_the_same_policy(tmp_path, monkeypatch, tiny_run,
                                                          tiny_config, kill):
    """Killed in stage 2's first iteration, between the checkpoint and the metrics, or while
    the checkpoint is written: the resumed run ends with the uninterrupted run's policy,
    metrics that match its checkpoint line for line, and no temporary files."""
    import gps.utils.io
    import pipelines.visuomotor.train as train_module
    if kill == "in_iteration":  # stage 1 done (2 iterations), stage 2 one iteration in
        monkeypatch.setattr(GPSAlgorithm, "iteration", _dies_at_call(4, GPSAlgorithm.iteration))
    elif kill == "after_checkpoint":  # third checkpoint written, its metrics line not
        monkeypatch.setattr(train_module, "_write_metrics",
                            _dies_at_call(3, train_module._write_metrics))
    else:
        monkeypatch.setattr(gps.utils.io.os, "replace", _replace_killed_midway(3))
    out = tmp_path / "killed"
    with pytest.raises(KeyboardInterrupt):
        train(tiny_config(), out, progress=False)
    monkeypatch.undo()
    if kill == "during_checkpoint":
        assert list(out.glob(".*.tmp")), "the kill left no temporary file to clean up"
    resumed = train(tiny_config(), out, resume=True, progress=False)

    a = torch.load(tiny_run / "policy.pt", weights_only=True)["policy"]["network"]
    b = torch.load(resumed, weights_only=True)["policy"]["network"]
    assert a.keys() == b.keys()
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, msg=key)
    metrics = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    reference = [json.loads(line) for line in (tiny_run / "metrics.jsonl").read_text()
                 .splitlines()]
    assert [(m["stage"], m["iteration"], m["cost"]) for m in metrics] == \
        [(m["stage"], m["iteration"], m["cost"]) for m in reference]
    assert not list(out.glob(".*.tmp")) and not list(out.glob("*.tmp"))


def test_config_errors_name_the_key_and_file():
    with pytest.raises(ConfigError, match=r"stage1\.iteratons.*quickstart\.yaml"):
        load_run_config("quickstart", ["stage1.iteratons=3"])
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        load_run_config("quickstart", ["stage1.iterations"])
    with pytest.raises(ConfigError, match="shipped"):
        load_run_config("no_such_config")
    with pytest.raises(ConfigError, match="badmmm.*mdgps"):
        load_run_config("quickstart", ["stage1.algorithm=badmmm"])
    with pytest.raises(ConfigError, match="samples_per_iteration"):
        load_run_config("quickstart", ["stage2.samples_per_iteration=-4"])


@pytest.mark.integration
def test_parallel_sampling_workers_train_the_same_policy(tmp_path, tiny_run, tiny_config):
    parallel = train(tiny_config("sampling_workers=2"), tmp_path / "parallel", progress=False)
    a = torch.load(tiny_run / "policy.pt", weights_only=True)["policy"]["network"]
    b = torch.load(parallel, weights_only=True)["policy"]["network"]
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, msg=key)
    metrics = [json.loads(line) for line in (tmp_path / "parallel" / "metrics.jsonl")
               .read_text().splitlines()]
    reference = [json.loads(line) for line in (tiny_run / "metrics.jsonl").read_text()
                 .splitlines()]
    assert [m["cost"] for m in metrics] == [m["cost"] for m in reference]


def test_policy_success_is_logged_per_stage_two_iteration(tmp_path, tiny_config, capsys):
    out = tmp_path / "run"
    train(tiny_config("evaluation.policy_trials=2"), out, progress=False)
    lines = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert all("policy_success" not in r for r in lines if r["stage"] == "stage1")
    stage2 = [r for r in lines if r["stage"] == "stage2"]
    assert all(len(r["policy_success"]) == 1 and r["policy_success"][0] in (0.0, 0.5, 1.0)
               for r in stage2)
    log = capsys.readouterr().out
    assert log.count("stage2 iteration") == 2 and "| policy cylinder" in log


def test_tensorboard_holds_every_iterations_scalars(tmp_path, tiny_config):
    """The event files read back give the metrics.jsonl values, one global step per iteration."""
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out = tmp_path / "run"
    train(tiny_config(f"tensorboard={tmp_path / 'tb'}"), out, progress=False)
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    events = EventAccumulator(str(tmp_path / "tb" / "run")).Reload()
    cost = events.Scalars("stage2/cost/cylinder")
    assert [e.step for e in cost] == [2, 3]
    np.testing.assert_allclose([e.value for e in cost],
                               [r["cost"][0] for r in records[2:]], rtol=1e-6)
    success = events.Scalars("stage1/success/mean")
    assert [e.step for e in success] == [0, 1]
    assert [e.value for e in success] == [r["success"][0] for r in records[:2]]
    assert "stage2/time/policy_training" in events.Tags()["scalars"]


@pytest.mark.parametrize("train_vision", [False, True])
def test_train_vision_decides_whether_the_s_step_moves_the_pretrained_conv_layers(
        tiny_config, monkeypatch, train_vision):
    """Beltran-Hernandez et al. fine-tune the pretrained conv layers; off, they stay as
    pretrained while the fully connected layers train."""
    from envs.agent import GraspAgent
    from envs.world import GraspWorld
    from models.distance_regressor import DistanceRegressor
    from pipelines.visuomotor import train as train_module

    config = tiny_config("policy.pretrained_conv=true", "policy.network.object_points=false",
                         f"policy.train_vision={str(train_vision).lower()}")
    torch.manual_seed(0)
    regressor = DistanceRegressor()  # a real (untrained) regressor, no data set
    monkeypatch.setattr(train_module, "pretrained_regressor", lambda *a, **k: regressor)
    world = GraspWorld(config.world, config.conditions())
    try:
        agent = GraspAgent(world, images=True, observe_posture=True)
        opt = train_module.make_policy_opt(config, agent)
        cnn = opt.policy.network.cnn
        conv = [p.detach().clone() for p in cnn.trunk.parameters()]
        head = [p.detach().clone() for p in cnn.head.parameters()]
        rng = np.random.default_rng(0)
        obs = rng.uniform(0, 1, (2, 3, agent.dO)).astype(np.float32)
        prec = np.broadcast_to(np.eye(7), (2, 3, 7, 7)).copy()
        opt.update(obs, rng.standard_normal((2, 3, 7)), prec, np.ones((2, 3)))
    finally:
        world.close()
    moved = [not torch.equal(a, b) for a, b in zip(conv, cnn.trunk.parameters(), strict=True)]
    assert any(moved) == train_vision
    assert all(not torch.equal(a, b) for a, b in zip(head, cnn.head.parameters(), strict=True))
