"""The world's overhead over bare PyBullet, and the cost of the robot in view (``gps bench env``).

Figures are ratios measured in one run (this machine is noisy), each timing the median of
interleaved repeats:

- ``step_ratio``: one control step with rendering (``world.step`` + ``world.render``) over the
  same physics substeps plus one frame done with bare ``stepSimulation``/``getCameraImage``.
- ``render_ratio``: a frame with the (simplified) robot in view over a frame of the same scene
  with the robot not drawn.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import pybullet as p

from envs.config import CameraConfig, ConditionConfig, WorldConfig
from envs.world import GraspWorld
from gps.utils.timing import median_ms

__all__ = ["run_env"]


def run_env(image_size: int = 64, repeats: int = 200, full_meshes: bool = False) -> dict:
    """Measure the env benchmark; returns the figures as a dict (see the module docstring)."""
    cam = CameraConfig(width=image_size, height=image_size)
    world = GraspWorld(WorldConfig(camera=cam), [ConditionConfig("cube")])
    hidden = GraspWorld(WorldConfig(camera=cam, robot_visual="none"), [ConditionConfig("cube")])
    c, sub = world.client, world.config.substeps
    view, proj = world.camera.view, world.camera.projection
    u = np.zeros(7)

    def env_step() -> None:
        if world.t >= world.config.episode_steps:
            world.reset(0)
        world.step(u)
        world.render()

    def bare_step() -> None:
        for _ in range(sub):
            p.stepSimulation(physicsClientId=c)
        p.getCameraImage(image_size, image_size, view, proj, renderer=p.ER_TINY_RENDERER,
                         flags=p.ER_NO_SEGMENTATION_MASK, shadow=0, physicsClientId=c)

    world.reset(0)
    hidden.reset(0)
    env_ms, bare_ms, with_ms, without_ms = [], [], [], []
    for _ in range(5):  # interleave blocks so drifts in machine load hit both sides alike
        env_ms.append(median_ms(env_step, repeats // 5))
        bare_ms.append(median_ms(bare_step, repeats // 5))
        with_ms.append(median_ms(world.render, repeats // 5))
        without_ms.append(median_ms(hidden.render, repeats // 5))
    result = {
        "image_size": image_size,
        "env_step_ms": statistics.median(env_ms),
        "bare_step_ms": statistics.median(bare_ms),
        "step_ratio": statistics.median(env_ms) / statistics.median(bare_ms),
        "render_ms_with_robot": statistics.median(with_ms),
        "render_ms_without_robot": statistics.median(without_ms),
        "render_ratio": statistics.median(with_ms) / statistics.median(without_ms),
        "steps_per_s": 1e3 / statistics.median(env_ms),
        "physics_substeps": sub,
    }
    start = time.perf_counter()
    for _ in range(20):
        world.reset(0)
    result["reset_ms"] = 1e3 * (time.perf_counter() - start) / 20
    world.close()
    hidden.close()
    if full_meshes:
        full = GraspWorld(WorldConfig(camera=cam, robot_visual="full"), [ConditionConfig("cube")])
        full.reset(0)
        result["render_ms_full_meshes"] = median_ms(full.render, 10)
        full.close()
    return result
