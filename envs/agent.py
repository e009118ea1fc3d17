"""The grasping world as a GPS agent (``gps.agent.Agent``): rollouts stacked into samples.

Observations are flat float32 vectors, the layout ``models.CNNPolicy.forward_flat`` reads:
``[image pixels (3·H·W, CHW order, in [0, 1]) | state x (32) | grasp posture (9)]``; without
images (the trajectory-only stage, which never looks at the camera) only the last two parts.
"""

from __future__ import annotations

import dataclasses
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
        placement_noise: Std (metres) of a Gaussian jitter of the object's (x, y) placement
            drawn before every noisy rollout; the grasp posture follows the object. Training
            on a neighbourhood of each placement, rather than one point, is what lets the
            policy hold under a few millimetres of placement error at test time. Noise-free
            rollouts (evaluations) leave the placement as :meth:`place` last set it.
    """

    def __init__(self, world: GraspWorld, images: bool = False, placement_noise: float = 0.0):
        if placement_noise < 0:
            raise ValueError(f"placement_noise must be >= 0, got {placement_noise}")
        self.world = world
        self.images = images
        self.placement_noise = placement_noise
        self.nominal_conditions = [c.config for c in world.conditions]
        """The world's conditions when this agent was made; :meth:`place` offsets from these."""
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
        if noisy and self.placement_noise > 0:
            self.place(condition, rng.normal(0.0, self.placement_noise, 2))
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

    def place(self, condition: int, offset: np.ndarray | tuple[float, float] = (0.0, 0.0)) -> None:
        """Put condition ``condition``'s object at its nominal (x, y) plus ``offset`` (metres)."""
        nominal = self.nominal_conditions[condition]
        position = (nominal.position[0] + float(offset[0]), nominal.position[1] + float(offset[1]))
        if self.world.conditions[condition].config.position != position:
            self.world.set_condition(condition, dataclasses.replace(nominal, position=position))
