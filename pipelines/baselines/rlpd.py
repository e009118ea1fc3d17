"""RLPD: SAC with prior data, after Ball, Smith, Kostrikov & Levine (ICML 2023).

RLPD's three changes to SAC (the paper's Algorithm 1), and where each lives here:

- **Symmetric sampling**: every batch is half online replay, half prior data
  (:class:`MixedReplayBuffer`, passed to stable-baselines3's SAC as its
  ``replay_buffer_class``: configured, not subclassed in the algorithm).
- **Layer normalisation in the critics** (:class:`LayerNormCritic`, built by
  :class:`RLPDPolicy`; stable-baselines3's critic has no such option).
- **A critic ensemble with a high update-to-data ratio**: ``n_critics`` (10) Q-networks,
  ``gradient_steps`` critic updates per environment step (the UTD ratio, 20 in the paper),
  each target the minimum over a random subset of ``critic_subset`` (2) target critics
  (REDQ, Chen et al. 2021), and one actor and temperature update per environment step on
  the ensemble's mean Q (:class:`RLPD`, a small subclass of SAC overriding ``train``).

The prior data are a GPS run's stage-1 rollouts (:mod:`pipelines.visuomotor.rollouts`)
turned into the transitions of ``BaxterGraspEnv``'s state variant by
:func:`prior_transitions`: the same observation, rescaled action, reward and end of episode
the environment gives.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
import torch.nn.functional as F
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.sac.policies import SACPolicy
from torch import nn

from envs.gym_env import step_reward

__all__ = ["RLPD", "LayerNormCritic", "MixedReplayBuffer", "RLPDPolicy", "prior_transitions"]


def prior_transitions(rollouts: dict[str, np.ndarray], effort: np.ndarray, reward: str,
                      cost_weights: tuple[float, float, float, float, float],
                      condition: int = 0) -> dict[str, np.ndarray]:
    """The transitions ``BaxterGraspEnv(observation="state")`` would have given for the rollouts.

    Args:
        rollouts: :func:`pipelines.visuomotor.rollouts.load_rollouts`'s arrays.
        effort: The arm's effort limits (dU,): actions are rescaled to [-1, 1] by them, as
            ``RescaleAction`` does for the baselines.
        reward: ``BaxterGraspEnv``'s reward (``cost`` or ``shaped``).
        cost_weights: ``(w_l2, w_log, alpha, w_u, w_g)``.
        condition: The condition whose rollouts are kept (the baselines train on the first).

    Returns:
        ``observations``, ``next_observations`` (N·T, dX + 9) float32, ``actions``
        (N·T, dU) float32, ``rewards`` and ``dones`` (N·T,) float32.

    Raises:
        ValueError: No rollout of ``condition``.
    """
    keep = rollouts["condition"] == condition
    if not keep.any():
        raise ValueError(f"the stage-1 rollouts hold no rollout of condition {condition}")
    X, U = rollouts["X"][keep], rollouts["U"][keep]
    final, target = rollouts["final_state"][keep], rollouts["target_points"][keep]
    success = rollouts["success"][keep]
    N, T, _ = X.shape
    after = np.concatenate([X[:, 1:], final[:, None]], axis=1)
    posture = np.repeat(target[:, None], T, axis=1)
    rewards = np.array([[step_reward(after[n, t], U[n, t],
                                     bool(success[n]) if t == T - 1 else None, reward,
                                     cost_weights) for t in range(T)] for n in range(N)])
    dones = np.zeros((N, T))
    dones[:, -1] = 1.0

    def flat(a: np.ndarray) -> np.ndarray:
        return a.reshape(N * T, *a.shape[2:]).astype(np.float32)

    return {"observations": flat(np.concatenate([X, posture], axis=2)),
            "next_observations": flat(np.concatenate([after, posture], axis=2)),
            "actions": flat(U / effort), "rewards": flat(rewards), "dones": flat(dones)}


class MixedReplayBuffer(ReplayBuffer):
    """A replay buffer whose batches are ``prior_fraction`` prior data, the rest online.

    The online part is stable-baselines3's buffer as usual (what a checkpoint saves); the
    prior data are fixed (rebuilt from the rollouts when the model is built).

    Args:
        prior: :func:`prior_transitions`'s arrays.
        prior_fraction: Share of every batch drawn from the prior data (RLPD: 0.5).
        *args, **kwargs: Those of ``ReplayBuffer``.
    """

    def __init__(self, *args: Any, prior: dict[str, np.ndarray], prior_fraction: float = 0.5,
                 **kwargs: Any):
        super().__init__(*args, **kwargs)
        if not 0.0 <= prior_fraction < 1.0:
            raise ValueError(f"prior_fraction must be in [0, 1), got {prior_fraction}")
        self.prior = {k: np.asarray(v, dtype=np.float32) for k, v in prior.items()}
        self.prior_fraction = prior_fraction

    def sample(self, batch_size: int, env: Any = None) -> ReplayBufferSamples:
        """``batch_size`` transitions: the prior share first, then the online ones."""
        n_prior = int(round(batch_size * self.prior_fraction))
        online = super().sample(batch_size - n_prior, env=env)
        rows = np.random.randint(0, len(self.prior["rewards"]), size=n_prior)
        p = {k: self.to_torch(v[rows]) for k, v in self.prior.items()}
        return ReplayBufferSamples(
            th.cat([p["observations"], online.observations]),
            th.cat([p["actions"], online.actions]),
            th.cat([p["next_observations"], online.next_observations]),
            th.cat([p["dones"].reshape(-1, 1), online.dones]),
            th.cat([p["rewards"].reshape(-1, 1), online.rewards]))


class LayerNormCritic(ContinuousCritic):
    """stable-baselines3's Q-network ensemble, layer-normalised.

    Layer normalisation after every hidden linear layer, before its activation (RLPD §3.2:
    it bounds the Q extrapolation on actions the data do not cover).
    """

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        net_arch, activation_fn = kwargs["net_arch"], kwargs["activation_fn"]
        inputs = int(kwargs["features_dim"]) + gym.spaces.flatdim(self.action_space)
        self.q_networks = []
        for idx in range(self.n_critics):
            q_net = nn.Sequential(*create_mlp(inputs, 1, net_arch, activation_fn,
                                              post_linear_modules=[nn.LayerNorm]))
            self.add_module(f"qf{idx}", q_net)
            self.q_networks.append(q_net)


class RLPDPolicy(SACPolicy):
    """SAC's policy with :class:`LayerNormCritic` critics."""

    def make_critic(self, features_extractor: Any = None) -> ContinuousCritic:
        """The critic ensemble, layer-normalised."""
        kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return LayerNormCritic(**kwargs).to(self.device)


class RLPD(SAC):
    """SAC with RLPD's update (Ball et al. 2023, Algorithm 1; see the module docstring).

    Args:
        critic_subset: Target critics the minimum is taken over, drawn anew for every
            update (RLPD and REDQ: 2 of an ensemble of 10).
        *args, **kwargs: Those of stable-baselines3's ``SAC`` (``policy_kwargs`` with
            ``n_critics``; ``gradient_steps`` is the UTD ratio with ``train_freq`` 1).
    """

    def __init__(self, *args: Any, critic_subset: int = 2, **kwargs: Any):
        self.critic_subset = critic_subset
        super().__init__(*args, **kwargs)
        if not 1 <= critic_subset <= self.critic.n_critics:
            raise ValueError(f"critic_subset must be between 1 and n_critics "
                             f"({self.critic.n_critics}), got {critic_subset}")

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """``gradient_steps`` critic updates, then one actor and temperature update."""
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        self._update_learning_rate(optimizers)
        ent_coef = (th.exp(self.log_ent_coef.detach()) if self.log_ent_coef is not None
                    else self.ent_coef_tensor)
        critic_losses = []
        for step in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            if self.use_sde:
                self.actor.reset_noise()
            with th.no_grad():
                next_actions, next_log_prob = self.actor.action_log_prob(data.next_observations)
                subset = np.random.choice(self.critic.n_critics, self.critic_subset,
                                          replace=False)
                next_q = th.cat(self.critic_target(data.next_observations, next_actions),
                                dim=1)[:, subset].min(dim=1, keepdim=True).values
                next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
                target = data.rewards + (1 - data.dones) * self.gamma * next_q
            current = self.critic(data.observations, data.actions)
            critic_loss = 0.5 * sum(F.mse_loss(q, target) for q in current)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()  # type: ignore[union-attr]
            self.critic.optimizer.step()
            critic_losses.append(critic_loss.item())  # type: ignore[union-attr]
            if step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(),
                              self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        actions_pi, log_prob = self.actor.action_log_prob(data.observations)
        log_prob = log_prob.reshape(-1, 1)
        q_pi = th.cat(self.critic(data.observations, actions_pi), dim=1).mean(dim=1,
                                                                             keepdim=True)
        actor_loss = (ent_coef * log_prob - q_pi).mean()
        self.actor.optimizer.zero_grad()
        actor_loss.backward()
        self.actor.optimizer.step()
        if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
            assert isinstance(self.target_entropy, float)
            ent_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()
            self.ent_coef_optimizer.zero_grad()
            ent_loss.backward()
            self.ent_coef_optimizer.step()
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", float(ent_coef))
        self.logger.record("train/actor_loss", actor_loss.item())
        self.logger.record("train/critic_loss", float(np.mean(critic_losses)))
