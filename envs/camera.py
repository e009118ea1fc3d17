"""The fixed off-screen RGB camera of the workspace (PyBullet's tiny renderer, headless)."""

from __future__ import annotations

import numpy as np
import pybullet as p

from envs.config import CameraConfig

__all__ = ["Camera"]


class Camera:
    """Renders RGB frames of one PyBullet client from a fixed viewpoint.

    Args:
        config: Resolution and viewpoint.
        client: PyBullet physics client id.
    """

    def __init__(self, config: CameraConfig, client: int):
        self.config = config
        self.client = client
        self.view = p.computeViewMatrix(config.eye, config.target, config.up,
                                        physicsClientId=client)
        self.projection = p.computeProjectionMatrixFOV(
            config.fov_deg, config.width / config.height, config.near, config.far,
            physicsClientId=client)

    def render(self) -> np.ndarray:
        """One frame, (height, width, 3) uint8."""
        c = self.config
        _, _, rgba, _, _ = p.getCameraImage(
            c.width, c.height, self.view, self.projection, renderer=p.ER_TINY_RENDERER,
            flags=p.ER_NO_SEGMENTATION_MASK, shadow=0, physicsClientId=self.client)
        return np.asarray(rgba, dtype=np.uint8).reshape(c.height, c.width, 4)[:, :, :3]
