"""Simulated tactile pads on Baxter's fingertips, and the other sensing modalities of seed 001.

Each fingertip carries a **4 × 7 taxel grid** (4 across the pad, 7 along the finger): the
fingertip's contact face is about 1.9 cm wide and 4 cm long, so the taxels are ~5 mm apart,
close to the spacing of the BioTac's 19 electrodes over its ~2 × 3 cm face (seed 001 Fig. 2)
and fine enough for the 4 × 4 patches of ST-HMP to see where on the pad the object sits.

A pad reads the PyBullet contact points between its fingertip link and the object (one
``getContactPoints`` per pad, ~8 µs). Bullet keeps at most 4 points per contact manifold, so
each point's normal force is splatted onto the taxels with a Gaussian kernel (σ = 0.8 taxel),
which spreads the sparse points into a pressure image the way an elastic skin spreads load.
A ray grid (``rayTestBatch``) was not added: 56 rays a step at ~6 µs would cost more than the
rest of the step's physics, and the splatted contact map already gives every image a dense
neighbourhood around each contact; shape beyond the 4 contact points is not what the
predictor needs (it needs where and how hard the pad is loaded).

The tactile image of a time step lays the two pads side by side, (7 rows, 8 columns): columns
0–3 the left finger's pad, 4–7 the right finger's, both seen from the object so that the same
object position lands in mirrored columns. Other modalities per step (seed 001 Table I):
finger joint positions (2), the wrist force-torque reading of the gripper base joint (6), and
the hand orientation as two axes of its rotation matrix (6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from envs.robot import BaxterArm

__all__ = ["PAD_COLUMNS", "PAD_ROWS", "TactileConfig", "TactileSensors"]

PAD_ROWS = 7
"""Taxel rows along the finger (image height)."""
PAD_COLUMNS = 4
"""Taxel columns across the pad; the image is ``2 * PAD_COLUMNS`` wide."""
_FT_JOINT = "right_gripper_base_joint"


@dataclass(frozen=True)
class TactileConfig:
    """Geometry of one fingertip pad in its link frame (metres) and the splatting kernel."""

    width: float = 0.019
    """Pad extent across the finger (the link's x axis)."""
    length: float = 0.040
    """Pad extent along the finger (the link's z axis)."""
    center_x: float = 0.0
    """Pad centre along the link's x axis."""
    center_z: float = -0.015
    """Pad centre along the link's z axis (the fingertip mesh's offset)."""
    sigma: float = 0.8
    """Standard deviation of the Gaussian splat, in taxel spacings."""

    def __post_init__(self) -> None:
        if self.width <= 0 or self.length <= 0 or self.sigma <= 0:
            raise ValueError("TactileConfig.width, length and sigma must be > 0")


class TactileSensors:
    """Reads both pads, the finger joints, the wrist F/T sensor and the hand orientation.

    Args:
        robot: The arm whose fingertips carry the pads.
        config: Pad geometry.
    """

    def __init__(self, robot: BaxterArm, config: TactileConfig | None = None):
        config = config or TactileConfig()
        self.robot, self.config = robot, config
        c, body = robot.client, robot.body
        self.tips = robot.finger_links[:2]  # left, right fingertip links
        names = {p.getJointInfo(body, j, physicsClientId=c)[1].decode(): j
                 for j in range(p.getNumJoints(body, physicsClientId=c))}
        self.ft_joint = names[_FT_JOINT]
        p.enableJointForceTorqueSensor(body, self.ft_joint, True, physicsClientId=c)
        # taxel centres in pad coordinates: column (across) and row (along) in metres
        col = (np.arange(PAD_COLUMNS) + 0.5) / PAD_COLUMNS * config.width - config.width / 2
        row = (np.arange(PAD_ROWS) + 0.5) / PAD_ROWS * config.length - config.length / 2
        self._col, self._row = col, row
        self._sigma_x = config.sigma * config.width / PAD_COLUMNS
        self._sigma_z = config.sigma * config.length / PAD_ROWS

    def pad(self, tip: int, body: int) -> np.ndarray:
        """Pressure image (PAD_ROWS, PAD_COLUMNS) of one fingertip touching ``body``, newtons.

        Row 0 is the fingertip's end; column 0 the pad's −x edge. Each contact point's normal
        force is spread with a normalised Gaussian, so the image sums to the total normal force
        of points on the pad.
        """
        c, cfg = self.robot.client, self.config
        image = np.zeros((PAD_ROWS, PAD_COLUMNS))
        contacts = p.getContactPoints(self.robot.body, body, linkIndexA=tip, physicsClientId=c)
        if not contacts:
            return image
        state = p.getLinkState(self.robot.body, tip, computeForwardKinematics=True,
                               physicsClientId=c)
        rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        points = np.array([cp[5] for cp in contacts])  # positionOnA, world frame
        force = np.array([cp[9] for cp in contacts])
        local = (points - np.array(state[4])) @ rot
        u = local[:, 0] - cfg.center_x
        v = local[:, 2] - cfg.center_z
        gx = np.exp(-0.5 * ((u[:, None] - self._col[None]) / self._sigma_x) ** 2)
        gz = np.exp(-0.5 * ((v[:, None] - self._row[None]) / self._sigma_z) ** 2)
        kernel = gz[:, :, None] * gx[:, None, :]  # (points, rows, columns)
        total = kernel.sum(axis=(1, 2), keepdims=True)
        kernel = np.divide(kernel, total, out=np.zeros_like(kernel), where=total > 1e-12)
        return np.einsum("p,prc->rc", force, kernel)

    def tactile_image(self, body: int) -> np.ndarray:
        """Both pads side by side, (PAD_ROWS, 2 * PAD_COLUMNS), newtons.

        The right pad is mirrored left-right so both pads are seen from the object.
        """
        left, right = (self.pad(tip, body) for tip in self.tips)
        return np.concatenate([left, right[:, ::-1]], axis=1)

    def finger_positions(self) -> np.ndarray:
        """Finger joint positions (2,), metres."""
        return self.robot.finger_opening()

    def wrist_wrench(self) -> np.ndarray:
        """Reaction force and torque (6,) at the gripper base joint (N, N·m), joint frame."""
        state = p.getJointState(self.robot.body, self.ft_joint, physicsClientId=self.robot.client)
        return np.asarray(state[2], dtype=np.float64)

    def hand_orientation(self) -> np.ndarray:
        """The gripper frame's x and z axes in the base frame, (6,).

        Two rotation-matrix columns rather than a quaternion: continuous (a top grasp sits
        near a quaternion's w = 0, where its sign flips) and averaging over a frame is safe.
        """
        state = p.getLinkState(self.robot.body, self.robot.eef_link,
                               computeForwardKinematics=True, physicsClientId=self.robot.client)
        rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.concatenate([rot[:, 0], rot[:, 2]])
