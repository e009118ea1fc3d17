import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers BaxterGrasp-v0)


def test_gym_env_passes_the_checker_and_reports_success():
    env = gym.make("BaxterGrasp-v0", object="duck")
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (64, 64, 3) and obs["image"].dtype == np.uint8
    assert obs["state"].shape == (32,)
    steps, done, info = 0, False, {}
    while not done:
        obs, reward, done, truncated, info = env.step(np.zeros(7, np.float32))
        steps += 1
        assert np.isfinite(reward)
    assert steps == 100
    assert info["success"] is False  # zero torque never reaches the object
    env.close()


def test_state_only_variant_is_the_gps_state_and_posture():
    env = gym.make("BaxterGrasp-v0", object="cube", observation="state")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    world = env.unwrapped.world
    assert obs.shape == (41,) and obs.dtype == np.float32
    np.testing.assert_allclose(obs[:32], world.state(), atol=1e-6)
    np.testing.assert_allclose(obs[32:], info["target_points"], atol=1e-6)
    env.close()
