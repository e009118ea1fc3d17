"""Training-time placement jitter of the agent: the object moves, the posture follows."""

import numpy as np
import pybullet as p
import pytest

from envs.agent import GraspAgent
from envs.config import ConditionConfig, WorldConfig
from envs.world import GraspWorld


class Zero:
    def act(self, x, obs, t, noise):
        return np.zeros(7)


@pytest.fixture(scope="module")
def world():
    w = GraspWorld(WorldConfig(episode_steps=2, close_seconds=0.05, retract_seconds=0.05),
                   [ConditionConfig("cube", position=(0.68, -0.5))])
    yield w
    w.close()


def _placement(world):
    cond = world.conditions[0]
    return np.array(cond.config.position), cond.target.copy()


def test_noisy_rollouts_jitter_the_object_and_the_posture_follows(world):
    agent = GraspAgent(world, placement_noise=0.01)
    nominal = np.array([0.68, -0.5])
    agent.place(0)
    nominal_target = world.conditions[0].target.copy()
    seen = []
    for seed in (1, 1, 2):
        agent.sample(Zero(), 0, np.random.default_rng(seed), noisy=True)
        position, target = _placement(world)
        offset = position - nominal
        seen.append(offset)
        assert 0 < np.linalg.norm(offset) < 0.06
        np.testing.assert_allclose(target[0::3] - nominal_target[0::3], offset[0], atol=1e-9)
        np.testing.assert_allclose(target[1::3] - nominal_target[1::3], offset[1], atol=1e-9)
        world.reset(0)  # the saved start state holds the object at the jittered placement
        body = p.getBasePositionAndOrientation(world.object_id, physicsClientId=world.client)
        np.testing.assert_allclose(body[0][:2], position, atol=1e-4)
    np.testing.assert_array_equal(seen[0], seen[1])  # same seed, same placement
    assert not np.array_equal(seen[0], seen[2])
    agent.sample(Zero(), 0, np.random.default_rng(3), noisy=False)  # noise-free: stays put
    np.testing.assert_array_equal(_placement(world)[0] - nominal, seen[2])
    agent.place(0)
    np.testing.assert_allclose(_placement(world)[0], nominal)


def test_negative_placement_noise_is_refused(world):
    with pytest.raises(ValueError, match="placement_noise"):
        GraspAgent(world, placement_noise=-0.01)
