"""The stable-baselines3 side of the baselines: the environment, the success window, the model.

Imported only when a baseline trains (stable-baselines3 is the optional ``baselines`` extra).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from envs.gym_env import BaxterGraspEnv
from gps.utils.log import log_line
from pipelines.baselines.checkpoint import save_checkpoint
from pipelines.visuomotor.config import RunConfig

__all__ = ["SB3Policy", "SuccessWindow", "env_factory", "evaluate_model", "make_model"]


def env_factory(config: RunConfig, reward: str) -> Callable[[], gym.Env]:
    """A function that builds the run config's task as a monitored, [-1, 1]-action gym env."""
    eef, c = config.cost.eef, config.cost
    weights = (eef.w_l2, eef.w_log, eef.alpha, c.action.w_u, c.grasp.w_g)

    def make() -> gym.Env:
        env = BaxterGraspEnv(config.objects[0], config.positions[0], world=config.world,
                             placement=config.placement, cost_weights=weights,
                             observation="state", render_mode=None, reward=reward)
        scaled = gym.wrappers.RescaleAction(env, np.float32(-1.0), np.float32(1.0))
        return Monitor(scaled, info_keywords=("success",))
    return make


def make_model(algorithm: str, make: Callable[[], gym.Env], n_envs: int, seed: int,
               kwargs: dict[str, Any], rollouts: dict[str, np.ndarray] | None = None
               ) -> PPO | SAC:
    """PPO (with ``VecNormalize``, as RL Zoo), SAC or RLPD on ``n_envs`` copies of the task.

    RLPD's prior data are ``rollouts`` (:func:`pipelines.visuomotor.rollouts.load_rollouts`)
    as the task's transitions (:func:`pipelines.baselines.rlpd.prior_transitions`).
    """
    venv = DummyVecEnv([make] * n_envs)
    venv.seed(seed)
    if algorithm == "ppo":
        return PPO("MlpPolicy", VecNormalize(venv, gamma=0.99), **kwargs)
    if algorithm == "rlpd":
        from pipelines.baselines import rlpd

        if rollouts is None:
            raise ValueError("rlpd needs prior data: a GPS run's stage-1 rollouts")
        env = venv.envs[0].unwrapped
        assert isinstance(env, BaxterGraspEnv)
        prior = rlpd.prior_transitions(rollouts, env.world.robot.effort, env.reward,
                                  env.cost_weights)
        return rlpd.RLPD(rlpd.RLPDPolicy, venv, replay_buffer_class=rlpd.MixedReplayBuffer,
                    replay_buffer_kwargs={"prior": prior}, **kwargs)
    return SAC("MlpPolicy", venv, **kwargs)


class SuccessWindow(BaseCallback):
    """Success of the training episodes, averaged in windows of ``window`` steps.

    Also saves the job's checkpoint every ``checkpoint_every`` steps.
    """

    def __init__(self, label: str, budget: int, window: int, checkpoint: str | None,
                 checkpoint_every: int):
        super().__init__()
        self.label, self.budget, self.window_steps = label, budget, window
        self.checkpoint, self.checkpoint_every = checkpoint, checkpoint_every
        self.window: list[bool] = []
        self.distances: list[float] = []
        self.curve: list[tuple[int, float]] = []
        self.distance: list[tuple[int, float]] = []
        self.episodes = 0
        self.next_point = window
        self.saved_at = 0
        self.elapsed = 0.0
        self.started = time.perf_counter()

    def progress(self) -> dict[str, Any]:
        """What a checkpoint keeps of the callback."""
        return {"window": self.window, "distances": self.distances, "curve": self.curve,
                "distance": self.distance, "episodes": self.episodes,
                "next_point": self.next_point,
                "elapsed": self.elapsed + time.perf_counter() - self.started}

    def resume(self, progress: dict[str, Any], steps: int) -> None:
        """Continue from a checkpoint's :meth:`progress` taken at ``steps``."""
        self.window, self.distances = list(progress["window"]), list(progress["distances"])
        self.curve = [tuple(p) for p in progress["curve"]]
        self.distance = [tuple(p) for p in progress["distance"]]
        self.episodes, self.next_point = progress["episodes"], progress["next_point"]
        self.elapsed, self.saved_at = progress["elapsed"], steps

    def save(self) -> None:
        """Checkpoint the model and the callback (with a checkpoint file)."""
        if self.checkpoint is not None:
            save_checkpoint(self.checkpoint, self.model, self.progress())
            self.saved_at = self.num_timesteps

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self.saved_at + self.checkpoint_every:
            self.save()

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if "episode" in info:
                self.window.append(bool(info["success"]))
                # eef_distance is the norm over the three points' offsets
                self.distances.append(float(info["eef_distance"] / np.sqrt(3.0)))
                self.episodes += 1
        if self.num_timesteps >= self.next_point and self.window:
            self.curve.append((self.num_timesteps, float(np.mean(self.window))))
            self.distance.append((self.num_timesteps, float(np.mean(self.distances))))
            self.logger.record("success/window", self.curve[-1][1])
            log_line(f"{self.label}: {self.num_timesteps}/{self.budget} steps, success "
                     f"{self.curve[-1][1]:.0%} of {len(self.window)} episodes, gripper "
                     f"{100 * self.distance[-1][1]:.0f} cm from the posture")
            self.window, self.distances = [], []
            self.next_point += self.window_steps
        return True


class SB3Policy:
    """A trained model as a :class:`gps.agent.Policy` of the grasp world.

    Its deterministic action on the gym env's state observation, rescaled to the effort
    limits. The observation is ``BaxterGraspEnv``'s ``state`` variant, ``[x, true posture points]``
    (normalised as the model's ``VecNormalize`` did in training, for PPO); the action the
    inverse of ``RescaleAction``: ``u = a · effort``.
    """

    def __init__(self, model: PPO | SAC, world: Any):
        self.model, self.world = model, world
        self.normalize = model.get_vec_normalize_env()

    def act(self, x: np.ndarray, obs: np.ndarray, t: int, noise: np.ndarray) -> np.ndarray:
        """The deterministic action at state ``x``; ``obs`` and ``noise`` are unused."""
        state: Any = np.concatenate([x, self.world.target_points]).astype(np.float32)
        if self.normalize is not None:
            state = self.normalize.normalize_obs(state)
        action, _ = self.model.predict(state, deterministic=True)
        return np.clip(action, -1.0, 1.0) * self.world.robot.effort


def evaluate_model(model: PPO | SAC, config: RunConfig) -> dict[str, Any]:
    """The model scored as ``gps train`` scores its final policy (``evaluation.json``).

    The run's evaluation trials on its first condition (the baselines' task), noise-free,
    placed and posture-erred by ``evaluation.placement`` (or the training placement) with
    the run's seed: the same placements a GPS run of that config is evaluated on.
    """
    from envs.agent import GraspAgent
    from envs.world import GraspWorld
    from pipelines.visuomotor.evaluate import evaluate_policy

    world = GraspWorld(config.world, config.conditions()[:1])
    try:
        agent = GraspAgent(world, images=False)
        placement = config.evaluation.placement or config.placement
        results = evaluate_policy(SB3Policy(model, world), agent, config.evaluation.trials,
                                  placement, seed=config.seed, progress=False)
    finally:
        world.close()
    return {"policy": "state MLP, deterministic", **results}
