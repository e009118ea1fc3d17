"""Evaluation of a global policy: success rate per condition over random placements."""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np
from tqdm import tqdm

from envs.agent import GraspAgent
from envs.config import PlacementConfig
from gps.agent import Policy

__all__ = ["evaluate_policy"]


def evaluate_policy(policy: Policy | Sequence[Policy], agent: GraspAgent, trials: int,
                    placement: PlacementConfig, seed: int = 0, progress: bool = True
                    ) -> dict[str, Any]:
    """Run ``trials`` noise-free rollouts of ``policy`` on every condition of ``agent``.

    ``policy`` is one policy for every condition, or one per condition (e.g. the local
    controllers of a trajectory-only run).

    Each trial draws the object's placement offset and the planner's posture error from
    ``placement`` (the error adds to the condition's own ``posture_error``) and records them,
    so a table can be re-checked: the same seed gives the same placements and, the rollouts
    being deterministic, the same outcomes. The draws are made per object name (``seed`` and
    the name's CRC-32), so every condition of one object sees the same placements: a
    posture-error sweep compares errors on paired trials, and adding an object to a table
    changes no other column.

    Returns:
        ``{"conditions": [{"object", "position", "success_rate", "trials": [{"offset",
        "posture_error", "success"}, ...]}, ...]}``.
    """
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    originals = agent.nominal_conditions
    policies = list(policy) if isinstance(policy, Sequence) else [policy] * len(originals)
    if len(policies) != len(originals):
        raise ValueError(f"{len(policies)} policies for {len(originals)} conditions")
    results = []
    bar = tqdm(total=len(originals) * trials, desc="evaluation", unit="rollout",
               disable=None if progress else True)
    for m, original in enumerate(originals):
        rng = np.random.default_rng([seed, zlib.crc32(original.object.encode())])
        draws = []
        for _ in range(trials):
            offset, drawn = placement.draw(rng)
            base = original.posture_error
            draws.append((offset, (base[0] + drawn[0], base[1] + drawn[1], base[2] + drawn[2])))
        successes = [sample.success for sample in agent.evaluate(
            [(policies[m], m, (float(offset[0]), float(offset[1])), error)
             for offset, error in draws])]
        bar.update(trials)
        records = [{"offset": offset.tolist(), "posture_error": list(error),
                    "success": bool(success)}
                   for (offset, error), success in zip(draws, successes, strict=True)]
        results.append({"object": original.object, "position": list(original.position),
                        "success_rate": float(np.mean(successes)), "trials": records})
    bar.close()
    return {"conditions": results}
