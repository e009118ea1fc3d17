"""Evaluation of a global policy: success rate per condition over jittered placements."""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np
from tqdm import tqdm

from envs.agent import GraspAgent
from gps.agent import Policy
from pipelines.visuomotor.config import EvaluationConfig

__all__ = ["evaluate_policy"]


def evaluate_policy(policy: Policy, agent: GraspAgent, config: EvaluationConfig, seed: int = 0,
                    progress: bool = True) -> dict[str, Any]:
    """Run ``config.trials`` noise-free rollouts of ``policy`` on every condition of ``agent``.

    Each trial moves the object by a Gaussian jitter of std ``config.position_noise`` (the
    grasp posture follows the true pose) and records it, so a table can be re-checked: the
    same seed gives the same placements and, the rollouts being deterministic, the same
    outcomes. The placements are drawn per object name (``seed`` and the name's CRC-32), so
    every condition of one object sees the same placements: a posture-error sweep compares
    errors on paired trials, and adding an object to a table changes no other column.

    Returns:
        ``{"conditions": [{"object", "position", "success_rate", "trials": [{"offset",
        "success"}, ...]}, ...]}``.
    """
    originals = agent.nominal_conditions
    results = []
    bar = tqdm(total=len(originals) * config.trials, desc="evaluation", unit="rollout",
               disable=not progress)
    for m, original in enumerate(originals):
        trials = []
        rng = np.random.default_rng([seed, zlib.crc32(original.object.encode())])
        for _ in range(config.trials):
            offset = rng.normal(0.0, config.position_noise, 2)
            agent.place(m, offset)
            sample = agent.sample(policy, m, rng, noisy=False)
            trials.append({"offset": offset.tolist(), "success": bool(sample.success)})
            bar.update(1)
        agent.place(m)
        results.append({"object": original.object, "position": list(original.position),
                        "success_rate": float(np.mean([t["success"] for t in trials])),
                        "trials": trials})
    bar.close()
    return {"conditions": results}
