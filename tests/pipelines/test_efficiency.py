"""The sample-efficiency benchmark: GPS's step count, the baselines' curves, the ratio."""

import json

import numpy as np
import pytest

from gps.utils.config import to_dict
from pipelines.baselines import baseline_job, gps_curve, steps_to, write_efficiency
from pipelines.visuomotor.config import load_run_config


def test_gps_curve_counts_every_rollout_step(tiny_run):
    curve = gps_curve(tiny_run)
    records = [json.loads(line) for line in (tiny_run / "metrics.jsonl").read_text()
               .splitlines()]
    assert len(curve) == len(records) == 4
    # tiny config: 3 rollouts of 12 steps per iteration in both stages
    assert [s for s, _ in curve] == [36, 72, 108, 144]
    assert [v for _, v in curve] == [float(np.mean(r["success"])) for r in records]


def test_steps_to_and_the_ratio_to_gps(tmp_path):
    assert steps_to([(10, 0.2), (20, 0.95), (30, 1.0)], 0.9) == 20
    assert steps_to([(10, 0.2)], 0.9) is None
    results = [{"method": "GPS", "seed": 0, "curve": [(1000, 0.5), (2000, 0.9)]},
               {"method": "GPS", "seed": 1, "curve": [(1000, 0.95)]},
               {"method": "PPO", "seed": 0, "curve": [(5000, 0.1), (15000, 0.92)]},
               {"method": "PPO", "seed": 1, "curve": [(5000, 0.1), (30000, 0.91)]},
               {"method": "SAC", "seed": 0, "curve": [(5000, 0.1), (30000, 0.5)]}]
    summary = write_efficiency(results, tmp_path)
    assert summary["methods"]["GPS"]["steps_to_level"] == [2000, 1000]
    assert summary["methods"]["PPO"]["ratio_to_gps"] == pytest.approx(22500 / 1500, abs=0.01)
    assert "did not reach 90% within 30000 steps" in summary["methods"]["SAC"]["ratio_to_gps"]
    assert (tmp_path / "efficiency.png").stat().st_size > 1000
    rows = (tmp_path / "efficiency.csv").read_text().splitlines()
    assert rows[0] == "method,seed,env_steps,success" and len(rows) == 1 + 9


@pytest.mark.integration
@pytest.mark.parametrize("algorithm", ["ppo", "sac"])
def test_a_baseline_trains_on_the_runs_task(algorithm, tiny_overrides, tiny_run, tmp_path):
    pytest.importorskip("stable_baselines3")
    config = load_run_config("quickstart", tiny_overrides)[0]
    # PPO: two whole rollouts of 256 steps; SAC: 140 gradient steps after its 100 random ones
    budget, kwargs = (512, {"n_steps": 256}) if algorithm == "ppo" else (240, {})
    result = baseline_job(algorithm, to_dict(config), budget=budget, seed=0, window=48,
                          hyperparameters=kwargs)
    # the task's 12-step episodes (config.world), every one counted
    assert result["env_steps"] == budget and result["episodes"] == budget // 12
    steps = [s for s, _ in result["curve"]]
    assert steps == list(range(48, budget + 1, 48))
    assert all(0.0 <= v <= 1.0 for _, v in result["curve"])
    # the gripper's end distance per window: same windows, metres within the arm's reach
    assert [s for s, _ in result["distance"]] == steps
    assert all(0.0 < d < 1.2 for _, d in result["distance"])
    again = baseline_job(algorithm, to_dict(config), budget=budget, seed=0, window=48,
                         hyperparameters=kwargs, tensorboard=str(tmp_path))
    assert again["curve"] == result["curve"]  # same seed, same result, logged or not
    # one protocol: the final model is scored on the placements GPS's final policy was
    gps_trials = json.loads((tiny_run / "evaluation.json").read_text())["conditions"][0]["trials"]
    trials = result["evaluation"]["conditions"][0]["trials"]
    assert [(t["offset"], t["posture_error"]) for t in trials] == [
        (t["offset"], t["posture_error"]) for t in gps_trials]
    assert again["evaluation"] == result["evaluation"]  # deterministic actions
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(tmp_path / f"{algorithm.upper()}-seed0_1")).Reload()
    assert "success/window" in events.Tags()["scalars"]  # beside SB3's own scalars


@pytest.mark.integration
@pytest.mark.parametrize("algorithm", ["ppo", "sac"])
def test_a_killed_baseline_resumes_from_its_checkpoint(algorithm, tiny_overrides, tmp_path):
    pytest.importorskip("stable_baselines3")
    import torch

    config = to_dict(load_run_config("quickstart", tiny_overrides)[0])
    # PPO: rollouts of 96 steps; SAC: gradient steps from step 100 on
    budget, kwargs = (480, {"n_steps": 96, "batch_size": 32}) if algorithm == "ppo" else (240, {})
    first = budget // 2 if algorithm == "sac" else 288
    ckpt = tmp_path / "run.checkpoint.pt"
    # a run "killed" after `first` steps: its last checkpoint is at `first`
    part = baseline_job(algorithm, config, budget=first, seed=0, window=48,
                        hyperparameters=kwargs, checkpoint=str(ckpt), checkpoint_every=48)
    state = torch.load(ckpt, weights_only=True)  # data only, no pickled code
    assert state["num_timesteps"] == first
    if algorithm == "sac":
        assert state["replay_buffer"]["actions"].shape[0] == first
    # mark the saved progress: a resume that retrains from step 0 would not carry the mark
    state["extra"]["curve"] = [(s, 0.125) for s, _ in state["extra"]["curve"]]
    torch.save(state, ckpt)
    backup = tmp_path / "copy.pt"
    backup.write_bytes(ckpt.read_bytes())
    resumed = baseline_job(algorithm, config, budget=budget, seed=0, window=48,
                           hyperparameters=kwargs, checkpoint=str(ckpt), checkpoint_every=48)
    steps = [s for s, _ in resumed["curve"]]
    assert steps == list(range(48, budget + 1, 48)) and resumed["env_steps"] == budget
    n_part = len(part["curve"])
    assert [v for _, v in resumed["curve"][:n_part]] == [0.125] * n_part
    assert torch.load(ckpt, weights_only=True)["num_timesteps"] == budget
    # two resumes from one checkpoint are the same run (the environments and samplers are
    # reseeded with the steps done), and the continuation trained on
    again = baseline_job(algorithm, config, budget=budget, seed=0, window=48,
                         hyperparameters=kwargs, checkpoint=str(backup), checkpoint_every=48)
    assert again["curve"] == resumed["curve"] and again["distance"] == resumed["distance"]
    restarted = torch.load(backup, weights_only=True)["parameters"]["policy"]
    final = torch.load(ckpt, weights_only=True)["parameters"]["policy"]
    assert all(torch.equal(restarted[k], final[k]) for k in final)
    saved = state["parameters"]["policy"]
    assert any(not torch.equal(saved[k], final[k]) for k in final)  # it did train on


@pytest.mark.integration
def test_run_baselines_trains_the_missing_ones_and_clears_their_checkpoints(tiny_overrides,
                                                                            tmp_path):
    pytest.importorskip("stable_baselines3")
    from pipelines.baselines.efficiency import run_baselines
    from pipelines.sweep.backends import LocalBackend

    config = to_dict(load_run_config("quickstart", tiny_overrides)[0])
    (tmp_path / "sac-seed0-120.json").write_text('{"kept": true}')
    jobs = {f"sac-seed{s}-120": {"algorithm": "sac", "run_config": config, "budget": 120,
                                 "seed": s, "window": 48} for s in (0, 1)}
    run_baselines(LocalBackend(workers=1), tmp_path, jobs)
    assert json.loads((tmp_path / "sac-seed0-120.json").read_text()) == {"kept": True}
    trained = json.loads((tmp_path / "sac-seed1-120.json").read_text())
    assert trained["seed"] == 1 and trained["env_steps"] == 120
    assert not list(tmp_path.glob("*.checkpoint.pt"))


def test_the_mean_curve_interpolates_each_seed_on_the_union_of_their_steps():
    from pipelines.baselines.efficiency import mean_curve

    grid, mean = mean_curve([[(10, 0.0), (30, 1.0)], [(20, 0.5)]])
    assert grid.tolist() == [10, 20, 30]
    # first: 0, 0.5, 1 (linear); second: held at 0.5 at both ends
    assert mean.tolist() == [0.25, 0.5, 0.75]
