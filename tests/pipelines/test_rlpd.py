import dataclasses
import json

import numpy as np
import pytest

from envs.agent import GraspAgent
from envs.config import ConditionConfig, WorldConfig
from envs.gym_env import BaxterGraspEnv
from envs.world import GraspWorld
from gps.sample import SampleList
from gps.utils.config import to_dict
from pipelines.visuomotor.config import load_run_config
from pipelines.visuomotor.rollouts import ROLLOUTS_FILE, append_rollouts, load_rollouts

pytest.importorskip("stable_baselines3")

from pipelines.baselines.rlpd import (  # noqa: E402
    RLPD,
    LayerNormCritic,
    MixedReplayBuffer,
    RLPDPolicy,
    prior_transitions,
)

WEIGHTS = (1.0, 1.0, 1e-5, 1e-3, 1.0)


class _Push:
    """A policy that pushes the shoulder and the elbow with torques that change over time."""

    def act(self, x, obs, t, noise):
        u = np.zeros(7)
        u[1], u[3] = 3.0 * np.sin(0.5 * t), -2.0
        return u


@pytest.mark.parametrize("reward", ["cost", "shaped"])
def test_saved_rollouts_become_the_transitions_the_env_gives(reward, tmp_path):
    world_config = WorldConfig(episode_steps=12, close_seconds=0.2, retract_seconds=0.3)
    condition = ConditionConfig("cube", position=(0.68, -0.50))
    world = GraspWorld(world_config, [condition])
    try:
        sample = GraspAgent(world, images=False).sample(_Push(), 0, np.random.default_rng(0),
                                                        noisy=False)
        effort = world.robot.effort.copy()
    finally:
        world.close()
    path = tmp_path / ROLLOUTS_FILE
    append_rollouts(path, [SampleList([sample])], iteration=0)
    prior = prior_transitions(load_rollouts(path), effort, reward, WEIGHTS)

    env = BaxterGraspEnv("cube", (0.68, -0.50), world=world_config, observation="state",
                         render_mode=None, reward=reward, cost_weights=WEIGHTS)
    try:
        obs, _ = env.reset(seed=0)
        rows = []
        for u in sample.U:
            after, r, done, _, _ = env.step(u)
            rows.append((obs, after, r, done))
            obs = after
    finally:
        env.close()
    np.testing.assert_allclose(prior["observations"], [o for o, _, _, _ in rows], atol=1e-5)
    np.testing.assert_allclose(prior["next_observations"], [a for _, a, _, _ in rows],
                               atol=1e-5)
    np.testing.assert_allclose(prior["rewards"], [r for _, _, r, _ in rows], rtol=1e-5)
    assert prior["dones"].tolist() == [float(d) for _, _, _, d in rows]
    np.testing.assert_allclose(prior["actions"] * effort, sample.U, rtol=1e-6)


def test_a_repeated_iteration_replaces_its_rollouts(tiny_run):
    path = tiny_run / ROLLOUTS_FILE
    saved = load_rollouts(path)
    # the tiny run: 2 stage-1 iterations of 3 rollouts of 12 steps
    assert saved["X"].shape == (6, 12, GraspWorld.dX)
    assert saved["iteration"].tolist() == [0, 0, 0, 1, 1, 1]
    copy = path.parent / "copy.npz"
    copy.write_bytes(path.read_bytes())
    first = SampleList([dataclasses.replace(_stub(saved, 0), success=True)])
    append_rollouts(copy, [first], iteration=1)  # a resumed run repeats iteration 1
    again = load_rollouts(copy)
    assert again["iteration"].tolist() == [0, 0, 0, 1]
    assert again["success"][-1]
    np.testing.assert_array_equal(again["X"][:3], saved["X"][:3])


def _stub(saved, row):
    from gps.sample import Sample

    return Sample(saved["X"][row], saved["U"][row], saved["X"][row],
                  extras={"final_state": saved["final_state"][row],
                          "target_points": saved["target_points"][row]})


def _prior(n, value, dim=3):
    rng = np.random.default_rng(1)
    obs = (value + 0.1 * rng.standard_normal((n, dim))).astype(np.float32)
    return {"observations": obs, "next_observations": obs,
            "actions": rng.uniform(-1, 1, (n, 1)).astype(np.float32),
            "rewards": np.full(n, value, np.float32), "dones": np.ones(n, np.float32)}


def _model(prior, **kwargs):
    from stable_baselines3.common.logger import configure

    model = RLPD(RLPDPolicy, "Pendulum-v1", replay_buffer_class=MixedReplayBuffer,
                 replay_buffer_kwargs={"prior": prior}, buffer_size=1000, seed=0,
                 device="cpu", policy_kwargs={"net_arch": [32, 32], "n_critics": 4}, **kwargs)
    model.set_logger(configure(None, []))
    online = _prior(200, 1.0)
    for i in range(200):
        model.replay_buffer.add(online["observations"][i:i + 1], online["observations"][i:i + 1],
                                online["actions"][i:i + 1], np.array([1.0]), np.array([True]),
                                [{}])
    return model


def test_half_of_every_batch_is_prior_data():
    model = _model(_prior(50, -1.0))
    batch = model.replay_buffer.sample(64)
    assert batch.rewards.flatten().tolist() == [-1.0] * 32 + [1.0] * 32


def test_the_critics_are_layer_normalised_and_fit_terminal_rewards():
    model = _model(_prior(200, -1.0), learning_rate=3e-3, critic_subset=2)
    assert isinstance(model.critic, LayerNormCritic)
    assert sum(type(m).__name__ == "LayerNorm" for m in model.critic.modules()) == 4 * 2
    model.train(gradient_steps=300, batch_size=64)
    import torch as th

    def q(value):
        data = _prior(64, value)
        with th.no_grad():
            qs = model.critic(th.as_tensor(data["observations"]),
                              th.as_tensor(data["actions"]))
        return th.cat(qs, dim=1).mean().item()

    # every transition ends its episode: each critic's target is the reward itself, online
    # (+1) and prior (-1) data alike
    assert q(1.0) == pytest.approx(1.0, abs=0.15)
    assert q(-1.0) == pytest.approx(-1.0, abs=0.15)


def test_the_target_subset_must_fit_the_ensemble():
    with pytest.raises(ValueError, match="critic_subset"):
        _model(_prior(10, -1.0), critic_subset=5)


@pytest.mark.integration
def test_rlpd_counts_its_prior_rollouts_in_the_budget(tiny_overrides, tiny_run):
    from pipelines.baselines import baseline_job

    config = load_run_config("quickstart", tiny_overrides)[0]
    prior_steps = 6 * 12  # the tiny run's stage 1: 6 rollouts of 12 steps
    budget = prior_steps + 96
    result = baseline_job("rlpd", to_dict(config), budget=budget, seed=0, window=48,
                          hyperparameters={"gradient_steps": 1, "learning_starts": 24,
                                           "policy_kwargs": {"net_arch": [32, 32],
                                                             "n_critics": 4}},
                          prior=str(tiny_run / ROLLOUTS_FILE))
    assert result["prior_steps"] == prior_steps and result["env_steps"] == budget
    assert [s for s, _ in result["curve"]] == [prior_steps + 48, prior_steps + 96]
    gps_trials = json.loads((tiny_run / "evaluation.json").read_text())["conditions"][0]["trials"]
    assert len(result["evaluation"]["conditions"][0]["trials"]) == len(gps_trials)
    with pytest.raises(ValueError, match="prior"):
        baseline_job("rlpd", to_dict(config), budget=budget, seed=0)
