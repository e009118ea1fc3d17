"""``BaxterGrasp-v0``: the grasping world as a Gymnasium environment (for model-free baselines).

Observation: ``{"image": (H, W, 3) uint8, "state": (32,) float64}``, or with
``observation="state"`` the flat float32 ``[state (32) | grasp posture (9)]`` the GPS policy
gets besides the image (no camera frame is rendered: the state-only variant the model-free
baselines train on); action: the 7 right-arm torques within the URDF effort limits (added on
top of gravity compensation). Reward is the negative of Beltran-Hernandez et al. eq. (1) without
the grasp term at every step; on the last step the episode ends, the gripper closes and the
arm retracts, ``info["success"]`` reports the grasp and the reward adds ``-w_g·C_grasp``
(C_grasp = −10 success, +1 failure).

``reward="shaped"`` gives the dense reward common in manipulation benchmarks instead (the
reaching term of robosuite's Lift task, Zhu et al. 2020): ``1 − tanh(10·d)`` per step, with
``d`` the root-mean-square distance (m) of the end-effector points to their targets, minus
``w_u·‖u‖²``, and a bonus of ``10·w_g`` on the last step if the grasp holds. It is bounded,
so a baseline's value function need not span the log term's range.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np

from envs.config import ConditionConfig, PlacementConfig, WorldConfig
from envs.layout import STATE_SLICES
from envs.world import GraspWorld

__all__ = ["REWARDS", "BaxterGraspEnv", "step_reward"]

REWARDS = ("cost", "shaped")
"""The rewards ``BaxterGraspEnv`` can give."""


def step_reward(x: np.ndarray, u: np.ndarray, success: bool | None, reward: str,
                cost_weights: tuple[float, float, float, float, float]) -> float:
    """The reward of one step: action ``u`` that led to state ``x`` (see the module docstring).

    Args:
        x: The state after the step (the gripper's points relative to the true posture).
        u: The torques applied.
        success: The grasp outcome on the episode's last step; None on every other step.
        reward: ``cost`` or ``shaped``.
        cost_weights: ``(w_l2, w_log, alpha, w_u, w_g)``.
    """
    w_l2, w_log, alpha, w_u, w_g = cost_weights
    eef = x[STATE_SLICES["eef"]]
    d2 = float(np.sum(eef ** 2))
    if reward == "cost":
        cost = w_l2 * d2 + w_log * np.log(d2 + alpha) + w_u * float(u @ u)
        if success is not None:
            cost += w_g * (-10.0 if success else 1.0)
    else:
        rms = np.sqrt(d2 / (eef.size // 3))
        cost = np.tanh(10.0 * rms) - 1.0 + w_u * float(u @ u)
        if success:
            cost -= 10.0 * w_g
    return -float(cost)


class BaxterGraspEnv(gym.Env[Any, np.ndarray]):
    """One-object grasping task with the 100-step torque episodes of Beltran-Hernandez et al.

    Args:
        object: Object name or mesh/URDF path.
        position: Object (x, y) on the table, metres.
        yaw: Object yaw, radians.
        image_size: Camera resolution (square), pixels.
        placement: How each reset places the object (see
            :class:`~envs.config.PlacementConfig`; its posture error is not used: the state
            is relative to the true posture); None keeps the nominal condition.
        world: Further world parameters (a :class:`~envs.config.WorldConfig`).
        cost_weights: ``(w_l2, w_log, alpha, w_u, w_g)`` of Beltran-Hernandez et al. eq. (1)-(2).
        observation: ``dict`` (image and state) or ``state`` (state and grasp posture).
        reward: ``cost`` (Beltran-Hernandez et al. eq. (1)-(2), negated) or ``shaped`` (see the
            module).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 40}

    def __init__(self, object: str = "cube", position: tuple[float, float] = (0.68, -0.50),
                 yaw: float = 0.0, image_size: int = 64,
                 placement: PlacementConfig | None = None,
                 world: WorldConfig | None = None,
                 cost_weights: tuple[float, float, float, float, float] = (
                     1.0, 1.0, 1e-5, 1e-3, 1.0),
                 render_mode: str | None = "rgb_array", observation: str = "dict",
                 reward: str = "cost"):
        if observation not in ("dict", "state"):
            raise ValueError(f"observation must be 'dict' or 'state', got {observation!r}")
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
        self.reward = reward
        """The reward this environment gives (one of :data:`REWARDS`)."""
        self._observation = observation
        base = world or WorldConfig()
        cam = dataclasses.replace(base.camera, width=image_size, height=image_size)
        self._config = dataclasses.replace(base, camera=cam)
        self._nominal = ConditionConfig(object, position=position, yaw=yaw)
        self._placement = placement
        self.world = GraspWorld(self._config, [self._nominal])
        self.render_mode = render_mode
        self.cost_weights = cost_weights
        effort = self.world.robot.effort.astype(np.float32)
        self.action_space = gym.spaces.Box(-effort, effort, dtype=np.float32)
        self.observation_space: gym.Space = gym.spaces.Dict({
            "image": gym.spaces.Box(0, 255, (image_size, image_size, 3), dtype=np.uint8),
            "state": gym.spaces.Box(-np.inf, np.inf, (GraspWorld.dX,), dtype=np.float64),
        })
        if observation == "state":
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (GraspWorld.dX + 9,),
                                                    dtype=np.float32)

    def _obs(self, x: np.ndarray) -> Any:
        if self._observation == "state":
            return np.concatenate([x, self.world.target_points]).astype(np.float32)
        return {"image": self.world.render(), "state": x}

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        """Reset to the nominal condition (with optional placement noise)."""
        super().reset(seed=seed)
        if self._placement is not None and self._placement.varies:
            offset, _ = self._placement.draw(self.np_random)
            pos = (self._nominal.position[0] + offset[0], self._nominal.position[1] + offset[1])
            cond = ConditionConfig(self._nominal.object, position=pos, yaw=self._nominal.yaw)
            self.world.set_condition(0, cond)
        x = self.world.reset(0)
        return self._obs(x), {"target_points": self.world.target_points.copy()}

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict]:
        """One 40 Hz control step; the last one also closes the gripper and retracts."""
        u = np.asarray(action, dtype=np.float64)
        x = self.world.step(u)
        info: dict[str, Any] = {"eef_distance": float(np.linalg.norm(x[STATE_SLICES["eef"]]))}
        terminated = self.world.t >= self._config.episode_steps
        obs = self._obs(x)
        success = None
        if terminated:
            success = info["success"] = self.world.finish()
        return (obs, step_reward(x, u, success, self.reward, self.cost_weights), terminated,
                False, info)

    def render(self) -> np.ndarray:
        """The camera frame, (H, W, 3) uint8."""
        return self.world.render()

    def close(self) -> None:
        """Release the PyBullet client."""
        self.world.close()
