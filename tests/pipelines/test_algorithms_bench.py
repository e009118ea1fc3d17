"""``gps bench algorithms``: which stages each algorithm runs, the table's figures."""

import json
from types import SimpleNamespace

import pytest

from pipelines.baselines.algorithms import algorithm_overrides, summarise, write_algorithms
from pipelines.baselines.efficiency import baseline_name, preset_hyperparameters
from pipelines.visuomotor.evaluate import evaluate_policy
from pipelines.visuomotor.train import train


@pytest.mark.parametrize("algorithm, stage1", [
    ("traj_opt", "traj_opt"), ("pilqr", "pilqr"), ("mdgps", "traj_opt"),
    ("badmm", "traj_opt"), ("pigps", "traj_opt"), ("mdgps_pilqr", "pilqr")])
def test_a_global_policy_algorithm_starts_from_its_trajectory_only_counterpart(algorithm,
                                                                                stage1):
    assert algorithm_overrides(algorithm, pretrain_seed=3) == [
        f"stage1.algorithm={stage1}", f"stage2.algorithm={algorithm}",
        "policy.pretrain_seed=3"]


def test_the_summary_averages_the_seeds_that_reached_the_level(tmp_path):
    def run(method, seed, curve, final, policy="cnn"):
        return {"method": method, "task": "cylinder", "seed": seed,
                "curve": [(100 * r, v) for r, v in curve],
                "rollouts_to_level": next((r for r, v in curve if v >= 0.9), None),
                "rollouts": curve[-1][0], "final_policy": policy, "final_success": final,
                "train_s": 10.0 * (seed + 1)}
    results = [run("mdgps", 0, [(20, 0.3), (40, 0.95)], 1.0),
               run("mdgps", 1, [(20, 0.9), (40, 1.0)], 0.5),
               run("traj_opt", 0, [(20, 0.2), (40, 0.5)], 0.4, "local controllers"),
               run("traj_opt", 1, [(20, 0.1), (40, 0.6)], 0.6, "local controllers")]
    rows = {r["method"]: r for r in write_algorithms(results, tmp_path)}
    assert rows["mdgps"]["rollouts_to_level"] == 30 and rows["mdgps"]["reached"] == 2
    assert rows["mdgps"]["final_success"] == 0.75 and rows["mdgps"]["train_s"] == 15.0
    assert rows["traj_opt"]["rollouts_to_level"] is None and rows["traj_opt"]["reached"] == 0
    table = (tmp_path / "algorithms.md").read_text()
    assert ("| cylinder | traj_opt | 2 | never (0/2) | 40 | 55% | 50 % [40, 60] (local "
            "controllers) | — | not resolved | 15 s |") in table
    assert "| cylinder | mdgps | 2 | 30 | 40 | 98% | 75 % [50, 100] | — | best | 15 s |" in table
    assert rows["mdgps"]["final_estimate"]["low"] == 0.5
    assert len((tmp_path / "algorithms.csv").read_text().splitlines()) == 1 + 8
    assert (tmp_path / "algorithms.png").stat().st_size > 1000
    one_reached = summarise([results[0], run("mdgps", 1, [(20, 0.1), (40, 0.2)], 0.0)])
    assert one_reached[0]["reached"] == 1 and one_reached[0]["rollouts_to_level"] == 40


def test_zoo_presets_are_rl_zoos_reacher_settings():
    ppo, n_envs = preset_hyperparameters("ppo", "zoo")
    assert n_envs == 8 and ppo["learning_rate"] == 3e-5 and ppo["n_epochs"] == 20
    assert ppo["clip_range"](1.0) == 0.4 and ppo["clip_range"](0.5) == 0.2
    sac, n_envs = preset_hyperparameters("sac", "zoo")
    assert n_envs == 1 and sac["train_freq"] == sac["gradient_steps"] == 8
    assert preset_hyperparameters("sac", "default") == ({}, 1)
    with pytest.raises(ValueError, match="unknown preset 'tuned'"):
        preset_hyperparameters("ppo", "tuned")


def test_a_trajectory_only_run_trains_no_cnn_and_evaluates_its_local_controllers(
        tmp_path, tiny_config):
    config = tiny_config("stage2.algorithm=traj_opt")
    assert train(config, tmp_path / "run", progress=False) is None
    run = tmp_path / "run"
    assert not (run / "policy.pt").exists()
    evaluation = json.loads((run / "evaluation.json").read_text())
    assert evaluation["policy"] == "local controllers"
    assert len(evaluation["conditions"][0]["trials"]) == config.evaluation.trials
    stages = [json.loads(line)["stage"] for line in (run / "metrics.jsonl").read_text()
              .splitlines()]
    assert stages == ["stage1"] * 2 + ["stage2"] * 2
    with pytest.raises(ValueError, match="2 policies for 1 conditions"):
        evaluate_policy([None, None], SimpleNamespace(nominal_conditions=["cylinder"]),
                        1, config.placement)  # type: ignore[list-item, arg-type]


def test_every_finished_baseline_of_the_setting_joins_at_its_own_budget(tmp_path):
    from pipelines.baselines.algorithms import _baseline_rows

    def write(algorithm, seed, budget, preset, curve):
        result = {"method": algorithm.upper(), "seed": seed, "preset": preset,
                  "reward": "shaped", "curve": curve, "env_steps": budget, "wall_s": 1.0}
        (tmp_path / baseline_name(algorithm, seed, budget, preset, "shaped")).write_text(
            json.dumps(result))
    write("ppo", 0, 240000, "zoo", [(5000, 0.0), (240000, 0.95)])
    write("sac", 0, 60000, "zoo", [(5000, 0.1), (60000, 0.4)])
    write("sac", 1, 60000, "default", [(5000, 0.1)])  # another preset: left out
    rows = _baseline_rows(tmp_path, "cylinder", "zoo", "shaped", T=100)
    assert [(r["method"], r["seed"]) for r in rows] == [
        ("PPO (zoo, shaped reward, 240k steps)", 0), ("SAC (zoo, shaped reward, 60k steps)", 0)]
    assert rows[0]["rollouts_to_level"] == 2400 and rows[0]["rollouts"] == 2400
    assert rows[1]["rollouts_to_level"] is None and rows[1]["final_success"] == 0.4


def test_each_hyperparameter_setting_is_its_own_result_and_row_label():
    from pipelines.baselines.efficiency import _merged, setting_label

    tuned = {"gradient_steps": 2, "policy_kwargs": {"n_critics": 2}}
    names = {baseline_name("rlpd", 0, 12000, "zoo", "shaped", h)
             for h in (None, tuned, {"gradient_steps": 4})}
    assert len(names) == 3
    assert baseline_name("rlpd", 0, 12000, "zoo", "shaped", tuned) == baseline_name(
        "rlpd", 0, 12000, "zoo", "shaped", {"policy_kwargs": {"n_critics": 2},
                                            "gradient_steps": 2})
    assert setting_label(tuned) == "gradient_steps=2 policy_kwargs.n_critics=2"
    preset = {"gradient_steps": 20, "policy_kwargs": {"net_arch": [256, 256], "n_critics": 10}}
    assert _merged(preset, tuned) == {"gradient_steps": 2, "policy_kwargs": {
        "net_arch": [256, 256], "n_critics": 2}}
    assert preset["policy_kwargs"]["n_critics"] == 10  # the preset is not changed


def test_rlpd_takes_the_stage1_rollouts_of_its_seeds_gps_run(tmp_path):
    from pipelines.baselines.algorithms import _prior

    run = tmp_path / "runs" / "cylinder" / "mdgps-seed1"
    run.mkdir(parents=True)
    (run / "stage1_rollouts.npz").write_bytes(b"")
    assert _prior(tmp_path, "cylinder", ["badmm", "mdgps"], 1) == str(
        run / "stage1_rollouts.npz")
    with pytest.raises(ValueError, match="rlpd seed 2 needs the GPS run"):
        _prior(tmp_path, "cylinder", ["badmm", "mdgps"], 2)
