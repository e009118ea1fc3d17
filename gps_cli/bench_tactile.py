"""``gps bench tactile``: what the elastic-skin tactile model costs over the contact splat.

Both sides run the same regrasp episode (a centred cylinder grasp, grasp and lift, no
shaking) in worlds that differ only in ``TactileConfig.skin_depth``; the physics is identical
(the skin only reads), so the ratio is the sensing cost. Figures are medians of interleaved
repeats, reported as a ratio measured in one run:

- ``skin_over_splat``: episode time with the skin's rays over episode time with the splat.
"""

from __future__ import annotations

import dataclasses
import statistics
import time

import numpy as np

from envs.regrasp_world import EpisodeConfig, RegraspWorld
from envs.tactile import TactileConfig

__all__ = ["run_tactile"]


def run_tactile(repeats: int = 6) -> dict:
    """Measure the tactile benchmark; returns the figures as a dict (module docstring)."""
    base = EpisodeConfig(object="cylinder", mass=0.25, grip_force=16.0, friction=0.5)
    worlds = {name: RegraspWorld(dataclasses.replace(base, tactile=TactileConfig(skin_depth=d)))
              for name, d in (("skin", 0.003), ("splat", 0.0))}
    times: dict[str, list[float]] = {name: [] for name in worlds}
    try:
        for _ in range(repeats):  # interleaved, so drifts in machine load hit both alike
            for name, world in worlds.items():
                start = time.perf_counter()
                world.run(np.zeros(6), shake=False)
                times[name].append(time.perf_counter() - start)
    finally:
        for world in worlds.values():
            world.close()
    skin, splat = (1e3 * statistics.median(times[n]) for n in ("skin", "splat"))
    return {"episode_ms_skin": skin, "episode_ms_splat": splat, "skin_over_splat": skin / splat}
