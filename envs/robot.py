"""Baxter's right arm under torque control, with gravity compensation and the electric gripper.

The model is the real Baxter URDF from the ``example-robot-data`` package (BSD licence), loaded
with a fixed base. The seven right-arm joints ``right_s0 … right_w2`` run in torque mode: their
default velocity motors are disabled and, as on the real Baxter in torque mode, gravity is
compensated by inverse dynamics; the commanded torques add on top and are clipped to the URDF
effort limits (gravity compensation is budgeted separately, since gravity alone can exceed a
joint's limit at some poses). PyBullet applies a torque for one ``stepSimulation`` only, so
torques are re-sent before every physics substep.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from envs.robot_assets import baxter_urdf_path

__all__ = ["ARM_JOINTS", "BaxterArm", "EndEffectorPose", "gripper_points"]

ARM_JOINTS = ("right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2")
FINGER_JOINTS = ("r_gripper_l_finger_joint", "r_gripper_r_finger_joint")
EEF_LINK = "right_gripper"
"""The gripper frame; its origin lies between the fingertips, its z axis along the fingers."""
POINT_OFFSETS = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0]])
"""The 3 end-effector points of Beltran-Hernandez et al. Fig. 3, in the gripper frame (metres): the
grasp centre and two points 5 cm along the frame's x and y axes, so position and orientation
are both encoded in 9 numbers."""


@dataclass(frozen=True)
class EndEffectorPose:
    """Gripper frame in the base frame: ``position`` (3,) and rotation matrix ``rotation``."""

    position: np.ndarray
    rotation: np.ndarray


def gripper_points(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """The 3 end-effector points (Beltran-Hernandez et al. Fig. 3) of a gripper frame, as (9,)."""
    return (position + POINT_OFFSETS @ rotation.T).reshape(9)


class BaxterArm:
    """The right arm and gripper of a Baxter loaded into one PyBullet client.

    Args:
        client: PyBullet physics client id.
        visual: Robot geometry the camera draws (``simplified``, ``full`` or ``none``).
        finger_friction: Lateral friction of the finger pads.
    """

    def __init__(self, client: int, visual: str = "simplified", finger_friction: float = 1.5):
        self.client = client
        self.body = p.loadURDF(str(baxter_urdf_path(visual)), useFixedBase=True,
                               flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        by_name = {}
        link_by_name = {}
        for j in range(p.getNumJoints(self.body, physicsClientId=client)):
            info = p.getJointInfo(self.body, j, physicsClientId=client)
            by_name[info[1].decode()] = j
            link_by_name[info[12].decode()] = j
        self.arm = [by_name[n] for n in ARM_JOINTS]
        self.fingers = [by_name[n] for n in FINGER_JOINTS]
        self.eef_link = link_by_name[EEF_LINK]
        self.finger_links = [link_by_name["r_gripper_l_finger_tip"],
                             link_by_name["r_gripper_r_finger_tip"],
                             link_by_name["r_gripper_l_finger"],
                             link_by_name["r_gripper_r_finger"]]
        self.movable = [j for j in range(p.getNumJoints(self.body, physicsClientId=client))
                        if p.getJointInfo(self.body, j, physicsClientId=client)[2]
                        != p.JOINT_FIXED]
        infos = [p.getJointInfo(self.body, j, physicsClientId=client) for j in self.arm]
        self.lower = np.array([i[8] for i in infos])
        self.upper = np.array([i[9] for i in infos])
        self.effort = np.array([i[10] for i in infos])
        finger_infos = [p.getJointInfo(self.body, j, physicsClientId=client) for j in self.fingers]
        # open: left finger at its upper limit, right finger at its lower limit (mirror joints)
        self.finger_open = np.array([finger_infos[0][9], finger_infos[1][8]])
        self.finger_sign = np.array([-1.0, 1.0])  # closing direction of each finger joint
        self._arm_pos = [self.movable.index(j) for j in self.arm]
        self._zeros = [0.0] * len(self.movable)
        # the joints no command holds (other arm, head): their angles as loaded
        self._idle = [(j, p.getJointState(self.body, j, physicsClientId=client)[0])
                      for j in self.movable if j not in self.arm and j not in self.fingers]
        for link in self.finger_links:
            p.changeDynamics(self.body, link, lateralFriction=finger_friction,
                             physicsClientId=client)
        # torque mode: switch off the default velocity motors of the arm
        p.setJointMotorControlArray(self.body, self.arm, p.VELOCITY_CONTROL,
                                    forces=[0.0] * 7, physicsClientId=client)

    # --- state -----------------------------------------------------------------------------
    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Right-arm joint angles and velocities, each (7,)."""
        states = p.getJointStates(self.body, self.arm, physicsClientId=self.client)
        return (np.array([s[0] for s in states]), np.array([s[1] for s in states]))

    def eef_pose(self) -> EndEffectorPose:
        """Pose of the gripper frame in the base frame."""
        state = p.getLinkState(self.body, self.eef_link, computeForwardKinematics=True,
                               physicsClientId=self.client)
        rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return EndEffectorPose(np.array(state[4]), rot)

    def eef_points_and_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """The 3 end-effector points (9,) and their linear velocities (9,)."""
        state = p.getLinkState(self.body, self.eef_link, computeLinkVelocity=True,
                               computeForwardKinematics=True, physicsClientId=self.client)
        pos = np.array(state[4])
        rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        lin, ang = np.array(state[6]), np.array(state[7])
        r = POINT_OFFSETS @ rot.T
        return (pos + r).reshape(9), (lin + np.cross(ang, r)).reshape(9)

    def finger_opening(self) -> np.ndarray:
        """Finger joint positions (2,), metres."""
        states = p.getJointStates(self.body, self.fingers, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    # --- commands --------------------------------------------------------------------------
    def reset_joints(self, q: np.ndarray) -> None:
        """Teleport the arm to ``q`` (7,) at rest, open the gripper, reset the other joints.

        Every other joint (other arm, head) goes back to its loaded angle.

        The other joints sag slowly under gravity; putting them back makes a state saved
        after this a function of ``q`` and the scene alone, not of the episodes before it.
        """
        for j, angle in zip(self.arm, q, strict=True):
            p.resetJointState(self.body, j, float(angle), 0.0, physicsClientId=self.client)
        for j, angle in self._idle:
            p.resetJointState(self.body, j, angle, 0.0, physicsClientId=self.client)
        for j, opening in zip(self.fingers, self.finger_open, strict=True):
            p.resetJointState(self.body, j, float(opening), 0.0, physicsClientId=self.client)
        self.set_gripper(closed=False)

    def _movable_angles(self) -> list[float]:
        """Angles of every movable joint (arm, other arm, head, fingers).

        PyBullet's dynamics queries need them all.
        """
        states = p.getJointStates(self.body, self.movable, physicsClientId=self.client)
        return [s[0] for s in states]

    def gravity_torque(self) -> np.ndarray:
        """Gravity-compensation torques of the arm joints at the current pose, (7,)."""
        tau = p.calculateInverseDynamics(self.body, self._movable_angles(), self._zeros,
                                         self._zeros, physicsClientId=self.client)
        return np.asarray(tau)[self._arm_pos]

    def arm_mass_matrix(self) -> np.ndarray:
        """Joint-space mass matrix of the arm at the current pose, (7, 7)."""
        mass = np.asarray(p.calculateMassMatrix(self.body, self._movable_angles(),
                                                physicsClientId=self.client))
        return mass[np.ix_(self._arm_pos, self._arm_pos)]

    def apply_torque(self, torque: np.ndarray) -> None:
        """Send ``gravity + clip(torque, ±effort)`` to the arm for the next physics step."""
        tau = self.gravity_torque() + np.clip(torque, -self.effort, self.effort)
        p.setJointMotorControlArray(self.body, self.arm, p.TORQUE_CONTROL, forces=tau.tolist(),
                                    physicsClientId=self.client)

    def set_gripper(self, closed: bool, force: float = 20.0) -> None:
        """Drive both fingers closed (with ``force`` newtons each) or to fully open."""
        target = self.finger_open + self.finger_sign * 0.03 if closed else self.finger_open
        p.setJointMotorControlArray(self.body, self.fingers, p.POSITION_CONTROL,
                                    targetPositions=target.tolist(), forces=[force, force],
                                    positionGains=[0.05, 0.05], physicsClientId=self.client)

    def hold_position(self, q: np.ndarray) -> None:
        """Hand the arm to position motors (at effort limits) that track ``q`` (7,)."""
        p.setJointMotorControlArray(self.body, self.arm, p.POSITION_CONTROL,
                                    targetPositions=list(map(float, q)),
                                    forces=self.effort.tolist(), positionGains=[0.03] * 7,
                                    physicsClientId=self.client)

    def release_position(self) -> None:
        """Back to torque mode: zero the arm's motor forces."""
        p.setJointMotorControlArray(self.body, self.arm, p.VELOCITY_CONTROL, forces=[0.0] * 7,
                                    physicsClientId=self.client)

    def inverse_kinematics(self, position: np.ndarray, rotation: np.ndarray,
                           rest: np.ndarray | None = None, iterations: int = 200) -> np.ndarray:
        """Arm angles (7,) placing the gripper frame at ``position`` with ``rotation`` (3, 3).

        Solved by PyBullet's damped least squares, within the URDF joint limits; the other
        joints keep their current angles.
        """
        quat = _matrix_to_quaternion(rotation)
        n = len(self.movable)
        states = p.getJointStates(self.body, self.movable, physicsClientId=self.client)
        current = [s[0] for s in states]
        lower, upper, ranges, rest_all = list(current), list(current), [1e-3] * n, list(current)
        for k, i in enumerate(self._arm_pos):
            lower[i], upper[i] = float(self.lower[k]), float(self.upper[k])
            ranges[i] = float(self.upper[k] - self.lower[k])
            if rest is not None:
                rest_all[i] = float(rest[k])
        sol = p.calculateInverseKinematics(
            self.body, self.eef_link, list(map(float, position)), quat, lowerLimits=lower,
            upperLimits=upper, jointRanges=ranges, restPoses=rest_all, maxNumIterations=iterations,
            residualThreshold=1e-6, physicsClientId=self.client)
        return np.asarray(sol)[self._arm_pos]


def _matrix_to_quaternion(rotation: np.ndarray) -> list[float]:
    """Rotation matrix (3, 3) to a PyBullet quaternion (x, y, z, w)."""
    return list(map(float, Rotation.from_matrix(rotation).as_quat()))
