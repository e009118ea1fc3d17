"""The image reaches the policy: trained under posture error, it fails without its image.

A real (small) training run: the distance regressor, stage 1, MDGPS with the CNN. Marked
``integration``; CI runs it in its second step.

The regressor is the primitives-only one (``pretrain_random_shapes=0``): with the default,
which also sees random shapes, this one-cylinder run's policy grasps 5 of 6 trials blind as
well as with its image, so the test could not tell whether the image reaches it. The
default three-shape policy's drop (``docs/results.md``, Table II) is measured at full size.
"""

import pytest

from pipelines.evaluation import load_policy_ref, robustness_job
from pipelines.visuomotor.config import load_run_config
from pipelines.visuomotor.train import train

pytestmark = pytest.mark.integration

SMALL = ["objects=[cylinder]", "placement.region=[0.0, 0.04]",
         "placement.posture_error=[0.0, 0.02]", "placement.posture_error_yaw=0",
         "stage1.iterations=6",
         "stage1.samples_per_iteration=8", "stage2.iterations=2",
         "stage2.samples_per_iteration=8", "evaluation.trials=2",
         "policy.pretrain_random_shapes=0"]


def test_policy_trained_under_posture_error_needs_its_image(tmp_path, monkeypatch):
    monkeypatch.setenv("GPS_GRASP_CACHE", str(tmp_path / "cache"))
    config, _ = load_run_config("quickstart", SMALL)
    train(config, tmp_path / "run", progress=False)
    ref = load_policy_ref(tmp_path / "run")
    rates = {}
    for ablate in (None, "image"):
        result = robustness_job(ref, ["cylinder"], "y", [1.5], trials=6, seed=1,
                                threads=1, ablate=ablate)
        rates[ablate] = result["conditions"][0]["success_rate"]
    assert rates[None] >= 0.8 and rates["image"] <= rates[None] - 0.5, rates
