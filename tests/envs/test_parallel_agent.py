"""Parallel rollouts give exactly the serial samples, in worker processes and Ray actors."""

import numpy as np
import pytest

from envs.agent import GraspAgent
from envs.config import ConditionConfig, PlacementConfig, WorldConfig
from envs.parallel import ParallelGraspAgent
from envs.world import GraspWorld
from gps.agent import sample_all
from gps.controllers import LinearGaussianController

PLACEMENT = PlacementConfig(region=(0.01, 0.01), posture_error=(0.01, 0.01))

CONFIG = WorldConfig(episode_steps=6, close_seconds=0.1, retract_seconds=0.1)
CONDITIONS = [ConditionConfig("cube"), ConditionConfig("sphere", position=(0.7, -0.45))]


def _controller(T=6, dX=32, dU=7):
    rng = np.random.default_rng(0)
    return LinearGaussianController(K=0.1 * rng.standard_normal((T, dU, dX)),
                                    k=rng.standard_normal((T, dU)),
                                    pol_covar=np.tile(4.0 * np.eye(dU), (T, 1, 1)))


@pytest.fixture()
def world():
    w = GraspWorld(CONFIG, CONDITIONS)
    yield w
    w.close()


def _requests():
    policy = _controller()
    return [(policy, m) for m in (0, 1, 1, 0, 1)], [11, 12, 13, 14, 15]


def _assert_same(a, b):
    assert len(a) == len(b)
    for s, t in zip(a, b, strict=True):
        np.testing.assert_array_equal(s.X, t.X)
        np.testing.assert_array_equal(s.U, t.U)
        np.testing.assert_array_equal(s.obs, t.obs)
        assert s.success == t.success


@pytest.mark.parametrize("images", [False, True])
def test_two_workers_give_the_serial_samples(world, images):
    requests, seeds = _requests()
    serial_agent = GraspAgent(world, images, placement=PLACEMENT)
    agent = ParallelGraspAgent(world, images, placement=PLACEMENT, workers=2)
    serial = sample_all(serial_agent, requests, seeds)
    try:
        parallel = agent.sample_batch(requests, seeds)
    finally:
        agent.close()
    _assert_same(serial, parallel)
    assert not np.array_equal(serial[1].X, serial[2].X)  # different seeds, different noise
    assert (agent.render_seconds > 0) == images


def test_two_workers_evaluate_as_the_serial_agent_and_restore_the_placements(world):
    policy = _controller()
    trials = [(policy, 0, (0.01, 0.0), (0.0, 0.02, 0.0)),
              (policy, 1, (0.0, -0.01), (0.0, 0.0, 0.3)),
              (policy, 1, (0.0, 0.0), (0.0, 0.0, 0.0)),
              (policy, 0, (-0.01, 0.01), (0.01, 0.0, 0.0))]
    serial_agent = GraspAgent(world, True)
    agent = ParallelGraspAgent(world, True, workers=2)
    requests, seeds = _requests()
    try:
        serial = serial_agent.evaluate(trials)
        parallel = agent.evaluate(trials)
        _assert_same(serial, parallel)
        # the workers' conditions are back where they were: their next samples are serial ones
        _assert_same(sample_all(serial_agent, requests, seeds), agent.sample_batch(requests, seeds))
    finally:
        agent.close()
    assert [c.config for c in world.conditions] == CONDITIONS
    assert not np.array_equal(serial[2].obs[0, -9:], serial[1].obs[0, -9:])  # errors observed


@pytest.mark.integration
def test_ray_actors_give_the_serial_samples(world):
    pytest.importorskip("ray")
    requests, seeds = _requests()
    serial_agent = GraspAgent(world, False, placement=PLACEMENT)
    agent = ParallelGraspAgent(world, False, placement=PLACEMENT, workers=2, pool="ray")
    serial = sample_all(serial_agent, requests, seeds)
    try:
        _assert_same(serial, agent.sample_batch(requests, seeds))
    finally:
        agent.close()


def test_bad_pool_settings_are_refused(world):
    with pytest.raises(ValueError, match="workers"):
        ParallelGraspAgent(world, workers=0)
    with pytest.raises(ValueError, match="'mpi'"):
        ParallelGraspAgent(world, pool="mpi")
