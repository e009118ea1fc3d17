"""Run directories: a failed start restarts, a resume needs a checkpoint and names what differs."""

import pytest
import yaml

from gps.utils.config import to_dict
from pipelines.visuomotor.config import RunConfig
from pipelines.visuomotor.rundir import RunDirError, config_differences, prepare_run_dir


def test_a_start_that_wrote_no_checkpoint_can_start_again(tmp_path):
    out = tmp_path / "run"
    assert prepare_run_dir(out, RunConfig(seed=1), resume=False) is False
    (out / ".checkpoint.pt.abc.tmp").write_bytes(b"half")
    assert prepare_run_dir(out, RunConfig(seed=2), resume=False) is False
    assert yaml.safe_load((out / "config.yaml").read_text())["seed"] == 2
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))


def test_resume_without_checkpoint_and_start_over_a_run_are_refused(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(RunDirError, match="holds no checkpoint"):
        prepare_run_dir(out, RunConfig(), resume=True)
    prepare_run_dir(out, RunConfig(), resume=False)
    (out / "checkpoint.pt").write_bytes(b"x")
    with pytest.raises(RunDirError, match="already holds a run"):
        prepare_run_dir(out, RunConfig(), resume=False)
    file = tmp_path / "file"
    file.write_text("x")
    with pytest.raises(RunDirError, match="is a file"):
        prepare_run_dir(file, RunConfig(), resume=False)


def test_resume_names_the_keys_that_differ_and_allows_execution_settings(tmp_path):
    out = tmp_path / "run"
    prepare_run_dir(out, RunConfig(), resume=False)
    (out / "checkpoint.pt").write_bytes(b"x")
    with pytest.raises(RunDirError, match=r"in seed, stage2\.iterations;"):
        prepare_run_dir(out, RunConfig(seed=3, stage2=RunConfig().stage2.__class__(
            algorithm="mdgps", iterations=9)), resume=True)
    assert prepare_run_dir(out, RunConfig(sampling_workers=2, torch_threads=1), resume=True)


def test_config_differences_walks_nested_sections():
    a = to_dict(RunConfig())
    b = to_dict(RunConfig(seed=4))
    b["world"]["camera"]["width"] = 32
    assert config_differences(a, b) == ["seed", "world.camera.width"]


def test_a_run_saved_before_a_setting_existed_resumes_with_its_default(tmp_path):
    out = tmp_path / "run"
    prepare_run_dir(out, RunConfig(), resume=False)
    (out / "checkpoint.pt").write_bytes(b"x")
    saved = yaml.safe_load((out / "config.yaml").read_text())
    del saved["policy"]["pretrain_random_shapes"]  # as written by an older version
    saved["policy"]["no_longer_a_setting"] = 1
    (out / "config.yaml").write_text(yaml.safe_dump(saved))
    with pytest.raises(RunDirError, match="no_longer_a_setting"):
        prepare_run_dir(out, RunConfig(), resume=True)
    del saved["policy"]["no_longer_a_setting"]
    (out / "config.yaml").write_text(yaml.safe_dump(saved))
    assert prepare_run_dir(out, RunConfig(), resume=True)
    with pytest.raises(RunDirError, match="policy.pretrain_random_shapes"):
        prepare_run_dir(out, RunConfig(policy=RunConfig().policy.__class__(
            pretrain_random_shapes=3)), resume=True)
