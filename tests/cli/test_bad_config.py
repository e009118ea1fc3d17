"""Bad configs and values: one line naming the key or file, exit 2, nothing written."""

import pytest


def test_malformed_yaml(refused, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects: [cube\nstage1: {")
    refused("train", bad, "--out", tmp_path / "run", match="bad.yaml is not valid YAML at line")


def test_unknown_config_lists_only_training_configs(refused):
    line = refused("train", "cubee", match="'cubee' is neither a file nor a shipped train config")
    assert "'quickstart'" in line and "generalization" not in line and "regrasp" not in line


def test_unknown_key_and_bad_override(refused):
    refused("train", "quickstart", "--set", "stage1.iteratons=3", match="stage1.iteratons")
    refused("train", "quickstart", "--set", "stage1.iterations", match="KEY=VALUE")
    refused("train", "quickstart", "--set", "objects=[cube", match="is not a YAML value")


@pytest.mark.parametrize("override,key", [
    ("evaluation.trials=0", "evaluation.trials must be >= 1"),
    ("evaluation.trials=-3", "evaluation.trials must be >= 1"),
    ("placement.jitter=.nan", "'placement.jitter'"),
    ("placement.region=[.nan, 0.01]", "'placement.region[0]'"),
    ("world.object_mass=.nan", "'world.object_mass'"),
    ("world.object_mass=-1", "world.object_mass must be positive"),
    ("policy.learning_rate=.nan", "'policy.learning_rate'"),
    ("policy.learning_rate=0", "policy.learning_rate must be > 0"),
    ("policy.pretrain_random_shapes=-1", "policy.pretrain_random_shapes must be >= 0"),
    ("policy.pretrain_object_scale=[0.1, 0.2]", "policy.pretrain_object_scale must be 0.2"),
    ("seed=-1", "seed must be in [0, 2**32)"),
    ("seed=100000000000000000000000", "seed must be in [0, 2**32)"),
    ("seed=1e23", "must be an integer, got '1e23'"),
])
def test_values_are_checked_when_the_config_loads(refused, tmp_path, override, key):
    refused("train", "quickstart", "--set", override, "--out", tmp_path / "run", match=key)


def test_seed_flag_is_checked(refused, tmp_path):
    refused("train", "quickstart", "--seed", "-1", "--out", tmp_path / "run",
            match="seed must be in [0, 2**32)")


def test_out_that_is_a_file(refused, tmp_path):
    file = tmp_path / "taken"
    file.write_text("x")
    refused("train", "quickstart", "--out", file, match="is a file, not a run directory")


def test_position_out_of_reach_is_refused_before_training(refused, tmp_path):
    refused("train", "quickstart", "--set", "positions=[[0.95, -0.5]]", "--out",
            tmp_path / "run", match="out of the arm's reach")
    refused("train", "quickstart", "--set", "positions=[[0.68, -0.86]]", "--out",
            tmp_path / "run", match="off the table")


def test_a_bad_set_key_is_blamed_on_the_command_line_not_the_file(refused):
    line = refused("train", "quickstart", "--set", "stage1.iterationz=3",
                   match="unknown config key 'stage1.iterationz'")
    assert "--set" in line and "in /" not in line.split("(over")[0]
