"""One evaluation job: a trained policy, a list of test conditions, rollouts, outcomes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from envs.agent import GraspAgent
from envs.config import ConditionConfig, PlacementConfig
from envs.scripted import ScriptedPolicy
from envs.world import GraspWorld
from pipelines.visuomotor.evaluate import evaluate_policy
from pipelines.visuomotor.policy import load_policy

__all__ = ["PlacementOverride", "PolicyRef", "evaluate_conditions", "load_policy_ref",
           "policy_label"]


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
    """Beltran-Hernandez et al.'s name of a policy: its training objects joined by ``-``."""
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
                        trials: int, placement: PlacementOverride, seed: int,
                        progress: bool = False, threads: int | None = None,
                        ablate: str | None = None, ceiling: bool = False) -> dict[str, Any]:
    """Roll ``ref``'s policy out noise-free ``trials`` times on each condition.

    ``build(position)`` makes the test conditions from the policy's (first) training
    placement. The world is the policy's own training world (camera, timing, object
    properties), so a test differs from training only in what the conditions change.
    ``threads`` caps torch's and BLAS's threads (one per job when jobs share the cores).
    With ``ceiling``, the scripted grasp (:class:`envs.scripted.ScriptedPolicy`) also runs
    every trial's placement from the true posture: whether the gripper can grasp the object
    there at all.

    Returns:
        :func:`~pipelines.visuomotor.evaluate.evaluate_policy`'s dict, every condition's
        ``posture_error`` (and with ``ceiling`` its ``ceiling``, the scripted grasp's success
        rate, and each trial's ``scripted`` outcome) and the policy's label, source and
        ablation added.
    """
    from threadpoolctl import threadpool_limits

    from gps.utils.numerics import torch_threads

    with torch_threads(threads), threadpool_limits(limits=threads):
        policy, config = load_policy(ref.data, ref.source)
        conditions = build(config.positions[0])
        world = GraspWorld(config.world, conditions)
        agent = GraspAgent(world, images=True, observe_posture=config.policy.observe_posture,
                           ablate=ablate)
        try:
            resolved = placement.resolve(config.placement)
            results = evaluate_policy(policy, agent, trials, resolved, seed, progress)
            if ceiling:
                scripted = evaluate_policy(
                    ScriptedPolicy(world), GraspAgent(world, images=False), trials, resolved,
                    seed, progress)  # the same seed: the same placements
                for result, limit in zip(results["conditions"], scripted["conditions"],
                                         strict=True):
                    result["ceiling"] = limit["success_rate"]
                    for trial, reference in zip(result["trials"], limit["trials"], strict=True):
                        assert trial["offset"] == reference["offset"]
                        trial["scripted"] = reference["success"]
        finally:
            world.close()
    for result, condition in zip(results["conditions"], conditions, strict=True):
        result["posture_error"] = list(condition.posture_error)
    return {"policy": ref.label, "source": ref.source, "ablate": ablate, **results}


@dataclass(frozen=True)
class PlacementOverride:
    """How an evaluation places its trials, relative to the policy's training placement.

    By default the trials are placed as in training, with an exact posture (the errors a
    table tests are its conditions' own). Each field given replaces the training value.
    """

    region: tuple[float, float] | None = None
    """Side lengths (x, y) of the placement rectangle, metres."""
    jitter: float | None = None
    """Std of the Gaussian placement jitter, metres."""
    posture_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Half-widths of a uniform random posture error per trial (x m, y m, yaw degrees)."""

    def resolve(self, training: PlacementConfig) -> PlacementConfig:
        """The placement of the trials for a policy trained with ``training``."""
        return PlacementConfig(
            region=training.region if self.region is None else self.region,
            jitter=training.jitter if self.jitter is None else self.jitter,
            posture_error=self.posture_error[:2], posture_error_yaw=self.posture_error[2])
