import pytest

from pipelines.visuomotor.config import load_run_config
from pipelines.visuomotor.train import train

TINY = [
    "objects=[cylinder]",
    "world.episode_steps=12",
    "world.close_seconds=0.2",
    "world.retract_seconds=0.3",
    "world.camera.width=32",
    "world.camera.height=32",
    "policy.pretrained_conv=false",
    "policy.iterations=15",
    "stage1.iterations=2",
    "stage1.samples_per_iteration=3",
    "stage1.target_success=null",
    "stage2.iterations=2",
    "stage2.samples_per_iteration=3",
    "evaluation.trials=1",
    "sampling_workers=1",
]
"""Overrides of ``quickstart`` that make a whole run take seconds."""


def _tiny_config(*extra: str):
    return load_run_config("quickstart", [*TINY, *extra])[0]


@pytest.fixture(scope="session")
def tiny_config():
    """A function: the tiny run config, with more ``key=value`` overrides."""
    return _tiny_config


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """A finished tiny training run directory (trained once per test session)."""
    out = tmp_path_factory.mktemp("tiny") / "run"
    train(_tiny_config(), out, progress=False)
    return out


@pytest.fixture(scope="session")
def tiny_overrides():
    """The ``key=value`` overrides of ``quickstart`` that make a run take seconds."""
    return list(TINY)
