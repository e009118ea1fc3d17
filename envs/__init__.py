"""PyBullet grasping worlds: a torque-controlled Baxter, objects on a table, a fixed camera.

Importing this package registers the Gymnasium id ``BaxterGrasp-v0`` and imports PyBullet
with its build banner silenced; the world itself (:class:`GraspWorld`) is imported on first
use.
"""

from typing import Any

import gymnasium as gym

from envs.config import CameraConfig, ConditionConfig, PlacementConfig, WorldConfig
from envs.quiet import quiet_output

with quiet_output():  # PyBullet prints its build banner to stderr when first imported
    import pybullet  # noqa: F401

__all__ = ["STATE_SLICES", "CameraConfig", "ConditionConfig", "GraspWorld", "PlacementConfig",
           "WorldConfig"]

if "BaxterGrasp-v0" not in gym.registry:
    gym.register("BaxterGrasp-v0", entry_point="envs.gym_env:BaxterGraspEnv",
                 max_episode_steps=None)


def __getattr__(name: str) -> Any:
    if name == "GraspWorld":
        from envs.world import GraspWorld

        return GraspWorld
    if name == "STATE_SLICES":
        from envs.layout import STATE_SLICES

        return STATE_SLICES
    raise AttributeError(f"module 'envs' has no attribute {name!r}")
