"""A scripted grasp: inverse kinematics waypoints tracked by a computed-torque PD law.

This is the world's proof of graspability (``gps check-env``) and a reference controller for
tests: it sees only what a policy sees plus the simulator's kinematics and mass matrix. The
gripper frame goes from the start pose to a pre-grasp pose above the grasp posture, then
straight down onto it; the torque is ``M(q)·(Kp·(q_ref − q) + Kd·(q̇_ref − q̇))`` on top of the
world's gravity compensation, with gains low enough for Baxter's small wrist inertias at a
40 Hz zero-order hold.
"""

from __future__ import annotations

import numpy as np

from envs.grasp_posture import top_grasp_pose
from envs.world import GraspWorld

__all__ = ["ScriptedGrasp", "ScriptedPolicy", "scripted_grasp_success"]


class ScriptedGrasp:
    """Torque controller for one episode of ``world``'s current condition.

    Args:
        world: A world just reset to the condition to grasp.
        pregrasp_height: Height of the pre-grasp pose above the grasp posture, metres.
        approach_fraction: Share of the episode spent reaching the pre-grasp pose.
        natural_frequency: Closed-loop natural frequency of the PD law, rad/s.
        target_offset: (dx, dy, dz) added to the grasp pose, metres (a wrong one tests that
            a grasp which misses the object fails).
        true_posture: Plan from the object's true pose, ignoring the condition's
            ``posture_error`` (the ceiling of an object: can the gripper grasp it at all?).
    """

    def __init__(self, world: GraspWorld, pregrasp_height: float = 0.08,
                 approach_fraction: float = 0.5, natural_frequency: float = 8.0,
                 target_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 true_posture: bool = False):
        self.world = world
        cond = world.conditions[world.condition]
        cc = cond.config
        dx, dy, dyaw = (0.0, 0.0, 0.0) if true_posture else cc.posture_error
        pose = top_grasp_pose(np.array([cc.position[0] + dx, cc.position[1] + dy]),
                              cc.yaw + dyaw, 2.0 * float(cond.obj.half_extents[2]),
                              cond.obj.primitive, world.config.table_top)
        grasp_pos = pose.position + np.asarray(target_offset)
        robot = world.robot
        self.q0 = cond.initial_joints
        self.q_pre = robot.inverse_kinematics(grasp_pos + [0, 0, pregrasp_height], pose.rotation,
                                              rest=self.q0)
        self.q_grasp = robot.inverse_kinematics(grasp_pos, pose.rotation, rest=self.q_pre)
        robot.reset_joints(self.q0)  # IK moved the joints: put them back where the episode is
        self.T = world.config.episode_steps
        self.t_pre = int(approach_fraction * self.T)
        self.t_down = int(0.9 * self.T)
        self.kp = natural_frequency**2
        self.kd = 2.0 * natural_frequency
        self.dt = 1.0 / world.config.control_hz

    def reference(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """Joint reference angle and velocity (7,) at control step ``t`` (smooth blends)."""
        def blend(a: np.ndarray, b: np.ndarray, t0: int, t1: int) -> tuple[np.ndarray, np.ndarray]:
            s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
            w = s * s * (3 - 2 * s)
            dw = 6 * s * (1 - s) / ((t1 - t0) * self.dt) if 0 < s < 1 else 0.0
            return a + w * (b - a), dw * (b - a)
        if t < self.t_pre:
            return blend(self.q0, self.q_pre, 0, self.t_pre)
        return blend(self.q_pre, self.q_grasp, self.t_pre, self.t_down)

    def __call__(self, t: int, x: np.ndarray) -> np.ndarray:
        """Torque (7,) at step ``t`` in state ``x``."""
        robot = self.world.robot
        q, qd = x[:7], x[7:14]
        q_ref, qd_ref = self.reference(t)
        acc = self.kp * (q_ref - q) + self.kd * (qd_ref - qd)
        tau = robot.arm_mass_matrix() @ acc
        return np.clip(tau, -robot.effort, robot.effort)


class ScriptedPolicy:
    """The scripted grasp as a :class:`gps.agent.Policy`, planned at the episode's first step.

    Rolled out by an agent (``GraspAgent.evaluate``), it sees each trial's placement; with
    ``true_posture`` it plans from the object's true pose (the object's ceiling).
    """

    def __init__(self, world: GraspWorld, true_posture: bool = True):
        self.world, self.true_posture = world, true_posture
        self._controller: ScriptedGrasp | None = None

    def act(self, x: np.ndarray, obs: np.ndarray, t: int, noise: np.ndarray) -> np.ndarray:
        """The scripted torque at step ``t``; ``obs`` and ``noise`` are unused."""
        if t == 0:
            self._controller = ScriptedGrasp(self.world, true_posture=self.true_posture)
        assert self._controller is not None, "an episode starts at t = 0"
        return self._controller(t, x)


def scripted_grasp_success(world: GraspWorld, condition: int, **kwargs: object) -> bool:
    """Run one scripted episode on ``condition`` of ``world``; True if the object is held."""
    x = world.reset(condition)
    controller = ScriptedGrasp(world, **kwargs)  # type: ignore[arg-type]
    for t in range(world.config.episode_steps):
        x = world.step(controller(t, x))
    return world.finish()
