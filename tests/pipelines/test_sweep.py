"""``gps sweep`` on a tiny sweep: outputs, resume without rework, the Ray backend agrees."""

import csv
import json

import pytest
import yaml

from gps.utils.config import ConfigError, load_yaml
from gps_cli.main import main
from pipelines.sweep import LocalBackend, RayBackend, SweepConfig, run_sweep
from pipelines.sweep import sweep as sweep_module


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory, tiny_overrides):
    data = {"runs": ["quickstart"], "seeds": [0, 1], "set": tiny_overrides,
            "generalization": {"objects": ["cylinder", "cube"], "trials": 1},
            "robustness": {"axes": ["x", "yaw"], "offsets": [0.01], "offsets_yaw": [10],
                           "trials": 1, "objects": ["cube"]}}
    path = tmp_path_factory.mktemp("sweep") / "tiny_sweep.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def local_sweep(sweep_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "sweep"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "2"]) == 0
    return out


@pytest.mark.integration
def test_sweep_trains_every_run_and_writes_both_tables(local_sweep):
    for seed in (0, 1):
        assert (local_sweep / "runs" / f"quickstart-seed{seed}" / "policy.pt").is_file()
    rows = list(csv.reader((local_sweep / "generalization.csv").open()))
    assert rows[0] == ["object", "cylinder s0", "cylinder s1"]
    assert [r[0] for r in rows[1:]] == ["cylinder", "cube", "mean"]
    for axis, unit in (("x", "cm"), ("yaw", "deg")):
        header = next(csv.reader((local_sweep / f"robustness_{axis}.csv").open()))
        assert header == ["object", f"cylinder s0 @ {'1' if axis == 'x' else '10'} {unit}",
                          f"cylinder s1 @ {'1' if axis == 'x' else '10'} {unit}"]
    seeds = (local_sweep / "seeds.md").read_text()
    means = [float(r[i]) for i in (1, 2) for r in rows[-1:]]
    assert f"| quickstart | 2 | {100 * sum(means) / 2:.0f} %" in seeds and "| best |" in seeds
    summary = json.loads((local_sweep / "sweep.json").read_text())
    assert set(summary["runs"]) == {"quickstart-seed0", "quickstart-seed1"}
    assert len(summary["evaluations"]) == 2 + 4


@pytest.mark.integration
def test_rerunning_a_finished_sweep_redoes_nothing(local_sweep, sweep_file, monkeypatch):
    before = (local_sweep / "generalization.json").read_text()

    def no_training(*args, **kwargs):
        raise AssertionError("a finished run was trained again")

    monkeypatch.setattr("pipelines.visuomotor.train.train", no_training)
    monkeypatch.setattr(sweep_module, "_timed", lambda *a, **k: pytest.fail("re-evaluated"))
    summary = run_sweep(load_yaml(SweepConfig, sweep_file), local_sweep, LocalBackend(1))
    assert summary["evaluations"] == {}
    assert (local_sweep / "generalization.json").read_text() == before


@pytest.mark.integration
def test_ray_backend_gives_the_local_tables(local_sweep, sweep_file, tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    run_sweep(load_yaml(SweepConfig, sweep_file), out, RayBackend(workers=2))
    for name in ("generalization.csv", "robustness_x.csv", "robustness_yaw.csv"):
        assert (out / name).read_text() == (local_sweep / name).read_text(), name


def test_sweep_file_errors_name_the_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("runs: [cube]\nrobustnes: {trials: 5}\n")
    with pytest.raises(ConfigError, match=r"robustnes.*bad\.yaml"):
        load_yaml(SweepConfig, bad)
    bad.write_text("runs: [cube]\nrobustness: {runs: [sphere]}\n")
    with pytest.raises((ConfigError, ValueError), match="sphere"):
        load_yaml(SweepConfig, bad)
