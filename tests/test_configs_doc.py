"""``docs/configs.md`` is generated from the config dataclasses: it must not be stale."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_config_reference_is_regenerated_after_every_config_change():
    result = subprocess.run([sys.executable, "-m", "tools.gen_configs_doc", "--check"],
                            cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_reference_holds_every_field_of_the_run_configs():
    sys.path.insert(0, str(ROOT))
    try:
        from tools.gen_configs_doc import field_docs, rows
    finally:
        sys.path.remove(str(ROOT))
    from pipelines.visuomotor.config import RunConfig
    from regrasp.config import RegraspConfig, REPSRunConfig

    keys = [k for k, *_ in rows(RegraspConfig)]
    assert "reps.epsilon" in keys and "mdgps.samples" in keys and "episode.tactile.width" in keys
    assert "stage1.iterations" in [k for k, *_ in rows(RunConfig)]
    docs = field_docs(REPSRunConfig)
    assert docs["epsilon"] == "KL bound per update."


def test_the_reference_has_every_algorithms_settings_and_the_sweep_file():
    """A new algorithm's settings, or a new sweep key, shows up in the reference."""
    import dataclasses

    from gps.algorithms.registry import algorithm_class, algorithm_names

    text = (ROOT / "docs" / "configs.md").read_text()
    for name in algorithm_names():
        assert f"### `{name}`" in text
        for field in dataclasses.fields(algorithm_class(name).Settings):
            assert f"`stageN.settings.{field.name}`" in text, (name, field.name)
    assert "`generalization.objects`" in text and "`robustness.offsets`" in text
