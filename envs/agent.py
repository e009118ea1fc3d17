"""The grasping world as a GPS agent (``gps.agent.Agent``): rollouts stacked into samples.

Observations are flat float32 vectors, the layout ``models.CNNPolicy.forward_flat`` reads:
``[image pixels (3·H·W, CHW order, in [0, 1]) | state x (32) | grasp posture (9)]``; without
images (the trajectory-only stage, which never looks at the camera) only the last two parts.
"""

from __future__ import annotations

import time

import numpy as np

from envs.world import GraspWorld
from gps.agent import Policy
from gps.sample import Sample

__all__ = ["GraspAgent"]


class GraspAgent:
    """Rolls out policies in a :class:`~envs.world.GraspWorld`.

    Args:
        world: The world, holding the conditions.
        images: Render the camera into the observations at every step.
    """

    def __init__(self, world: GraspWorld, images: bool = False):
        self.world = world
        self.images = images
        cam = world.config.camera
        self.image_shape = (3, cam.height, cam.width)
        self.dX = GraspWorld.dX
        self.dU = GraspWorld.dU
        self.dO = (int(np.prod(self.image_shape)) if images else 0) + self.dX + 9
        self.T = world.config.episode_steps
        self.conditions = len(world.conditions)
        self.render_seconds = 0.0
        """Wall time spent rendering camera frames so far (for the phase timings)."""

    def observation(self, x: np.ndarray) -> np.ndarray:
        """The observation (dO,) float32 in the current world state with state ``x``."""
        parts = [x.astype(np.float32), self.world.target_points.astype(np.float32)]
        if self.images:
            start = time.perf_counter()
            pixels = self.world.render().transpose(2, 0, 1).reshape(-1)
            self.render_seconds += time.perf_counter() - start
            parts.insert(0, pixels.astype(np.float32) / 255.0)
        return np.concatenate(parts)

    def sample(self, policy: Policy, condition: int, rng: np.random.Generator,
               noisy: bool = True) -> Sample:
        """Roll out ``policy`` for ``T`` steps from ``condition``, then close and retract.

        Actions are clipped to the effort limits (both sides) before they are applied, and
        the clipped actions are what the sample records.
        """
        world = self.world
        effort = world.robot.effort
        X = np.empty((self.T, self.dX))
        U = np.empty((self.T, self.dU))
        obs_all = np.empty((self.T, self.dO), dtype=np.float32)
        x = world.reset(condition)
        for t in range(self.T):
            obs = self.observation(x)
            noise = rng.standard_normal(self.dU) if noisy else np.zeros(self.dU)
            u = np.clip(policy.act(x, obs, t, noise), -effort, effort)
            X[t], U[t], obs_all[t] = x, u, obs
            x = world.step(u)
        return Sample(X, U, obs_all, success=world.finish())
