"""One evaluation job: a trained policy, a list of test conditions, rollouts, outcomes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from envs.agent import GraspAgent
from envs.config import ConditionConfig
from envs.world import GraspWorld
from pipelines.visuomotor.config import EvaluationConfig
from pipelines.visuomotor.evaluate import evaluate_policy
from pipelines.visuomotor.policy import load_policy

__all__ = ["PolicyRef", "evaluate_conditions", "load_policy_ref", "policy_label"]


@dataclass(frozen=True)
class PolicyRef:
    """A trained policy as a job's input: its table label and the bytes of ``policy.pt``.

    Carrying the bytes (a few hundred kB) rather than a path lets a job run on a machine
    that does not see the run directory (a Ray worker on another node).
    """

    label: str
    data: bytes
    source: str


def policy_label(objects: tuple[str, ...]) -> str:
    """Seed 002's name of a policy: its training objects joined by ``-``."""
    return "-".join(Path(o).stem for o in objects)


def load_policy_ref(run_dir: Path, label: str | None = None) -> PolicyRef:
    """The policy of a finished run directory, labelled by its training objects.

    Raises:
        FileNotFoundError: ``run_dir`` holds no ``policy.pt`` (the message names it).
    """
    path = Path(run_dir) / "policy.pt"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: is {run_dir} a finished training run?")
    data = path.read_bytes()
    if label is None:
        label = policy_label(load_policy(data, str(path))[1].objects)
    return PolicyRef(label, data, str(path))


def evaluate_conditions(ref: PolicyRef,
                        build: Callable[[tuple[float, float]], list[ConditionConfig]],
                        trials: int, position_noise: float, seed: int, progress: bool = False,
                        threads: int | None = None) -> dict[str, Any]:
    """Roll ``ref``'s policy out noise-free ``trials`` times on each condition.

    ``build(position)`` makes the test conditions from the policy's (first) training
    placement. The world is the policy's own training world (camera, timing, object
    properties), so a test differs from training only in what the conditions change.
    ``threads`` caps torch's and BLAS's threads (one per job when jobs share the cores).

    Returns:
        :func:`~pipelines.visuomotor.evaluate.evaluate_policy`'s dict, every condition's
        ``posture_error`` and the policy's label and source added.
    """
    from threadpoolctl import threadpool_limits

    from gps.utils.numerics import torch_threads

    with torch_threads(threads), threadpool_limits(limits=threads):
        policy, config = load_policy(ref.data, ref.source)
        conditions = build(config.positions[0])
        world = GraspWorld(config.world, conditions)
        try:
            results = evaluate_policy(policy, GraspAgent(world, images=True),
                                      EvaluationConfig(trials, position_noise), seed, progress)
        finally:
            world.close()
    for result, condition in zip(results["conditions"], conditions, strict=True):
        result["posture_error"] = list(condition.posture_error)
    return {"policy": ref.label, "source": ref.source, **results}
