"""Bad object files and checkpoints: one line naming the file, exit 2, nothing written."""

import pytest
import torch


@pytest.mark.parametrize("name,content,match", [
    ("missing.obj", None, "not found"),
    ("empty.obj", b"", "is empty"),
    ("garbage.stl", bytes(range(256)) * 3, "garbage.stl"),
    ("faces.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 9\n", "bad face"),
    ("flat.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n", "degenerate"),
    ("broken.urdf", b"<robot name='x'><link", "is not valid XML"),
])
def test_bad_object_files(refused, tmp_path, name, content, match):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    line = refused("check-env", path, match=match)
    assert name in line


@pytest.mark.parametrize("size", ["nan", "inf", "-1", "big"])
def test_bad_object_size(capsys, size):
    from gps_cli.main import main

    with pytest.raises(SystemExit) as exit_info:
        main(["check-env", "cube", "--size", size])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--size" in err and "Traceback" not in err


@pytest.mark.parametrize("content,match", [
    (b"not a checkpoint at all", "is not a readable checkpoint"),
    (None, "is not a readable checkpoint"),  # truncated
    ("list", "is not a checkpoint"),
    ("dict", "is not a policy file"),
])
def test_corrupt_policy_files(refused, tmp_path, content, match):
    run = tmp_path / "run"
    run.mkdir()
    path = run / "policy.pt"
    if content is None:
        torch.save({"config": {}, "policy": {"w": torch.zeros(1000)}}, path)
        path.write_bytes(path.read_bytes()[:300])
    elif content == "list":
        torch.save([1, 2, 3], path)
    elif content == "dict":
        torch.save({"something": torch.zeros(2)}, path)
    else:
        path.write_bytes(content)
    line = refused("eval", "generalization", run, "--objects", "cube", "--out",
                   tmp_path / "eval", match=match)
    assert "weights_only" not in line and "policy.pt" in line


def test_corrupt_training_checkpoint_on_resume(refused, tmp_path):
    from pipelines.visuomotor.config import load_run_config
    from pipelines.visuomotor.rundir import prepare_run_dir

    run = tmp_path / "run"
    prepare_run_dir(run, load_run_config("quickstart")[0], resume=False)
    (run / "checkpoint.pt").write_bytes(b"\x80\x02garbage")
    refused("train", "quickstart", "--resume", "--out", run, match="checkpoint.pt")


@pytest.mark.parametrize("command", [["rollout", "run", "--object"], ["eval", "generalization",
                                                                       "run", "--objects"],
                                     ["check-env"]])
def test_unknown_objects_are_refused_by_every_command(refused, command):
    line = refused(*command, "nosuchobject", match="unknown object 'nosuchobject'")
    assert "--object" in line or command == ["check-env"]
