"""Beltran-Hernandez et al.'s test experiments: posture errors, paired trials, tables, backends."""

import csv
import json

import numpy as np
import pytest

from envs.agent import GraspAgent
from envs.config import ConditionConfig, PlacementConfig, WorldConfig
from envs.scripted import ScriptedPolicy
from envs.world import GraspWorld
from gps_cli.main import main
from pipelines.evaluation import (
    Table,
    generalization_job,
    generalization_table,
    load_policy_ref,
    robustness_job,
    robustness_tables,
)
from pipelines.evaluation.robustness import posture_error
from pipelines.sweep.backends import Job, JobError, LocalBackend, RayBackend, make_backend
from pipelines.visuomotor.evaluate import evaluate_policy


def scripted(world):
    """The scripted IK grasp as a policy that trusts the grasp posture it is given."""
    return ScriptedPolicy(world, true_posture=False)


def test_posture_error_moves_the_posture_not_the_object():
    # A policy that follows the posture blindly holds the cube at no error and misses it at
    # 3 cm: the error reaches the posture the policy sees, and the object stays put.
    errors = [(0.0, 0.0, 0.0), posture_error("x", 3.0), posture_error("y", 3.0)]
    world = GraspWorld(WorldConfig(), [ConditionConfig("cube", posture_error=e) for e in errors])
    try:
        jitter = PlacementConfig(region=(0.0, 0.0), jitter=0.002).without_error()
        results = evaluate_policy(scripted(world), GraspAgent(world, images=False),
                                  trials=2, placement=jitter, seed=3, progress=False)
        object_xy = [world.conditions[m].config.position for m in range(3)]
        targets = [world.conditions[m].planned for m in range(3)]
    finally:
        world.close()
    assert [c["success_rate"] for c in results["conditions"]] == [1.0, 0.0, 0.0]
    assert object_xy[0] == object_xy[1] == object_xy[2]
    np.testing.assert_allclose(targets[1][0::3] - targets[0][0::3], 0.03, atol=1e-9)
    np.testing.assert_allclose(targets[2][1::3] - targets[0][1::3], 0.03, atol=1e-9)
    offsets = [[t["offset"] for t in c["trials"]] for c in results["conditions"]]
    assert offsets[0] == offsets[1] == offsets[2]  # paired trials across errors
    assert len({tuple(o) for o in offsets[0]}) == 2  # the placements do vary


def test_posture_error_units_and_bad_axis():
    assert posture_error("x", 1.0) == (0.01, 0.0, 0.0)
    assert posture_error("y", 0.5) == (0.0, 0.005, 0.0)
    assert posture_error("yaw", 90.0)[2] == pytest.approx(np.pi / 2)
    with pytest.raises(ValueError, match="'z'"):
        posture_error("z", 1.0)


def test_table_mean_row_and_formats(tmp_path):
    table = Table("t", "object", ["a", "b"], ["p", "q"], np.array([[1.0, 0.2], [0.6, 0.4]]),
                  trials=5).with_mean_row()
    np.testing.assert_allclose(table.values[-1], [0.8, 0.3])
    md = table.markdown()
    assert "| a | 5/5 | 1/5 |" in md and "| **mean** | 80 % | 30 % |" in md
    table.write(tmp_path / "t")
    rows = list(csv.reader((tmp_path / "t.csv").open()))
    assert rows[0] == ["object", "p", "q"] and rows[-1] == ["mean", "0.8000", "0.3000"]


def test_generalization_cli_writes_tables_that_match_the_trials(tiny_run, tmp_path):
    out = tmp_path / "eval"
    assert main(["eval", "generalization", str(tiny_run), str(tiny_run), "--objects",
                 "cylinder", "cube", "--trials", "2", "--out", str(out)]) == 0
    results = json.loads((out / "generalization.json").read_text())
    assert [c["object"] for c in results[0]["conditions"]] == ["cylinder", "cube"]
    rows = list(csv.reader((out / "generalization.csv").open()))
    assert rows[0] == ["object", "cylinder", "cylinder"]  # policy labels: training objects
    for i in range(2):
        trials = results[0]["conditions"][i]["trials"]
        assert float(rows[1 + i][1]) == pytest.approx(np.mean([t["success"] for t in trials]))
    assert results[0]["conditions"] == results[1]["conditions"]  # same seed, same outcome
    assert (out / "generalization.png").stat().st_size > 1000


@pytest.mark.integration
def test_backends_give_identical_results(tiny_run):
    ref = load_policy_ref(tiny_run)
    jobs = [Job(f"g{s}", generalization_job, {"ref": ref, "objects": ["sphere"], "trials": 2,
                                               "seed": s, "threads": 1}) for s in (0, 1)]
    local = LocalBackend(1).run(jobs)
    spawned = LocalBackend(2).run(jobs)
    assert local == spawned
    assert local[0]["conditions"][0]["trials"] != local[1]["conditions"][0]["trials"]
    table = generalization_table(local)
    assert table.values.shape == (2, 2)


@pytest.mark.integration
def test_ray_backend_runs_a_tiny_robustness_sweep(tiny_run):
    pytest.importorskip("ray")
    ref = load_policy_ref(tiny_run)
    jobs = [Job(axis, robustness_job, {"ref": ref, "objects": ["cube"], "axis": axis,
                                       "offsets": [0.0, 1.0], "trials": 1, "threads": 1})
            for axis in ("x", "yaw")]
    ray_results = RayBackend(workers=1).run(jobs)
    assert ray_results == LocalBackend(1).run(jobs)
    tables = robustness_tables(ray_results)
    assert set(tables) == {"x", "yaw"}
    assert tables["yaw"].columns == ["cylinder @ 0 deg", "cylinder @ 1 deg"]
    assert ray_results[1]["conditions"][1]["posture_error"][2] == pytest.approx(np.radians(1))


def test_a_failing_job_is_named_and_bad_backends_are_refused():
    with pytest.raises(JobError, match="job broken"):
        LocalBackend(1).run([Job("broken", generalization_job, {"ref": None, "objects": []})])
    with pytest.raises(ValueError, match="'slurm'"):
        make_backend("slurm")
    with pytest.raises(ValueError, match="workers"):
        make_backend("local", workers=0)


def test_eval_names_a_directory_without_a_policy(tmp_path, capsys):
    assert main(["eval", "generalization", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "policy.pt not found" in err[0] and "finished training run" in err[0]


def test_the_ceiling_is_the_scripted_grasp_from_the_true_posture():
    """A cube the gripper takes has ceiling 1 even where the planner's posture is 2 cm off; one
    too large for the gripper has ceiling 0 and is reported as ungraspable."""
    from pipelines.evaluation.object_set import set_summary

    world = GraspWorld(WorldConfig(), [ConditionConfig("cube"),
                                       ConditionConfig("cube", size=0.09)])
    try:
        placement = PlacementConfig(posture_error=(0.02, 0.02), posture_error_yaw=0.0)
        limits = evaluate_policy(ScriptedPolicy(world), GraspAgent(world, images=False), 2,
                                 placement, seed=0, progress=False)
    finally:
        world.close()
    assert [c["success_rate"] for c in limits["conditions"]] == [1.0, 0.0]
    result = {"policy": "p", "conditions": [
        {"object": "cube", "success_rate": 0.5, "ceiling": 1.0},
        {"object": "big_cube", "success_rate": 0.0, "ceiling": 0.0}]}
    summary = set_summary(result)
    assert summary["graspable"] == 1 and summary["ungraspable"] == ["big_cube"]
    assert summary["graspable_mean"] == 0.5 and summary["graspable_below_half"] == 0.0


def test_an_object_folder_is_evaluated_with_its_ceilings(tiny_run, tmp_path, capsys):
    import shutil

    import pybullet_data

    folder = tmp_path / "shapes"
    for i in range(3):
        shutil.copytree(f"{pybullet_data.getDataPath()}/random_urdfs/{i:03d}",
                        folder / f"{i:03d}")
    out = tmp_path / "eval"
    assert main(["eval", "generalization", str(tiny_run), "--objects", str(folder),
                 "--trials", "2", "--ceiling", "--workers", "2", "--out", str(out)]) == 0
    rows = list(csv.reader((out / "object_set.csv").open()))
    assert rows[0] == ["object", "cylinder", "ceiling"]
    assert [r[0].split("/")[-1] for r in rows[1:]] == ["000.urdf", "001.urdf", "002.urdf"]
    results = json.loads((out / "generalization.json").read_text())
    for row, condition in zip(rows[1:], results[0]["conditions"], strict=True):
        scripted = [t["scripted"] for t in condition["trials"]]
        assert float(row[2]) == pytest.approx(np.mean(scripted))
    assert (out / "object_set.png").stat().st_size > 1000
    assert "cylinder: 3 objects, mean success" in capsys.readouterr().out
