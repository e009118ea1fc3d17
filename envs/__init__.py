"""PyBullet grasping worlds: a torque-controlled Baxter, objects on a table, a fixed camera.

Importing this package registers the Gymnasium id ``BaxterGrasp-v0``.
"""

import gymnasium as gym

from envs.config import CameraConfig, ConditionConfig, WorldConfig
from envs.world import STATE_SLICES, GraspWorld

__all__ = ["STATE_SLICES", "CameraConfig", "ConditionConfig", "GraspWorld", "WorldConfig"]

if "BaxterGrasp-v0" not in gym.registry:
    gym.register("BaxterGrasp-v0", entry_point="envs.gym_env:BaxterGraspEnv",
                 max_episode_steps=None)
