import numpy as np
import pybullet as p
import pytest

from envs.config import ConditionConfig, WorldConfig
from envs.objects import OBJECT_NAMES
from envs.scripted import scripted_grasp_success
from envs.world import STATE_SLICES, GraspWorld


@pytest.mark.parametrize("index,name", list(enumerate(OBJECT_NAMES)))
def test_scripted_grasp_holds_each_object(six_object_world, index, name):
    assert scripted_grasp_success(six_object_world, index), f"scripted grasp dropped {name}"


def test_grasp_that_never_approaches_fails(six_object_world):
    # same controller, but its grasp pose 12 cm above the object: the gripper closes on air
    assert not scripted_grasp_success(six_object_world, 1, target_offset=(0.0, 0.0, 0.12))


def test_grasp_beside_the_object_fails(six_object_world):
    assert not scripted_grasp_success(six_object_world, 1, target_offset=(0.0, 0.06, 0.0))


def test_objects_rest_still_on_the_table(six_object_world):
    world = six_object_world
    for i, name in enumerate(OBJECT_NAMES):
        world.reset(i)
        body = world.object_id
        start = np.array(p.getBasePositionAndOrientation(body, physicsClientId=world.client)[0])
        for _ in range(40):  # 1 s with the arm hovering above
            world.step(np.zeros(7))
        end = np.array(p.getBasePositionAndOrientation(body, physicsClientId=world.client)[0])
        assert np.linalg.norm(end - start) < 1e-3, f"{name} drifted {end - start}"
        contacts = p.getContactPoints(body, world.table, physicsClientId=world.client)
        assert contacts, f"{name} does not touch the table"
        depth = -min(c[8] for c in contacts)  # contactDistance < 0 is penetration
        assert depth < 1e-3, f"{name} sinks {depth * 1e3:.2f} mm into the table"


def test_gravity_compensation_holds_the_arm(six_object_world):
    world = six_object_world
    x0 = world.reset(0)
    for _ in range(80):  # 2 s of zero policy torque
        x = world.step(np.zeros(7))
    assert np.max(np.abs(x[:7] - x0[:7])) < 1e-6


def test_torque_moves_the_joint_it_is_applied_to(six_object_world):
    world = six_object_world
    x0 = world.reset(0)
    u = np.zeros(7)
    u[6] = 1.0  # right_w2
    for _ in range(4):
        x = world.step(u)
    dq = x[:7] - x0[:7]
    assert dq[6] > 1e-3
    assert np.argmax(np.abs(dq)) == 6


def test_state_layout_and_eef_velocity(six_object_world):
    world = six_object_world
    x = world.reset(2)
    assert x.shape == (32,)
    np.testing.assert_allclose(x[STATE_SLICES["eef"]], world.eef_points() - world.target_points)
    u = np.random.default_rng(0).uniform(-2, 2, 7)
    for _ in range(3):
        world.step(u)
    before = world.eef_points()
    v_mid = world.step(u)[STATE_SLICES["eef_vel"]]
    world.step(u)
    # central difference of the points over two control steps ≈ the reported velocity
    fd = (world.eef_points() - before) / (2 / world.config.control_hz)
    assert np.linalg.norm(fd) > 0.05
    assert np.linalg.norm(fd - v_mid) < 0.05 * np.linalg.norm(fd)


def test_same_actions_same_rollout(six_object_world):
    world = six_object_world
    u = np.random.default_rng(3).uniform(-5, 5, (30, 7))
    runs = []
    for _ in range(2):
        world.reset(4)
        runs.append(np.array([world.step(ut) for ut in u]))
    np.testing.assert_array_equal(runs[0], runs[1])
    other = GraspWorld(WorldConfig(), [ConditionConfig("nut")])
    other.reset(0)
    third = np.array([other.step(ut) for ut in u])
    other.close()
    np.testing.assert_allclose(third, runs[0], atol=1e-9)


def test_posture_error_shifts_the_planned_posture_not_the_true_one():
    cfg = WorldConfig(robot_visual="none")
    world = GraspWorld(cfg, [ConditionConfig("cube"),
                             ConditionConfig("cube", posture_error=(0.01, 0.0, 0.0))])
    shift = world.conditions[1].planned - world.conditions[0].planned
    np.testing.assert_allclose(shift, np.tile([0.01, 0.0, 0.0], 3), atol=1e-12)
    np.testing.assert_array_equal(world.conditions[1].target, world.conditions[0].target)
    world.set_condition(1, ConditionConfig("sphere", position=(0.70, -0.45)))
    world.reset(1)
    pos = p.getBasePositionAndOrientation(world.object_id, physicsClientId=world.client)[0]
    np.testing.assert_allclose(pos[:2], (0.70, -0.45), atol=1e-4)
    world.reset(0)  # the older condition still restores after a new object was loaded
    pos = p.getBasePositionAndOrientation(world.object_id, physicsClientId=world.client)[0]
    np.testing.assert_allclose(pos[:2], (0.68, -0.50), atol=1e-4)
    world.close()


def test_a_condition_sizes_its_object_and_its_posture_height():
    world = GraspWorld(WorldConfig(robot_visual="none"),
                       [ConditionConfig("cube"), ConditionConfig("cube", size=0.028)])
    try:
        default, small = world.conditions
        np.testing.assert_allclose(default.obj.half_extents, [0.018] * 3, atol=1e-9)
        np.testing.assert_allclose(small.obj.half_extents, [0.014] * 3, atol=1e-9)
        assert small.obj is not default.obj
        # a top grasp closes at half the object's height: 4 mm lower for the smaller cube
        np.testing.assert_allclose(small.target[2::3] - default.target[2::3], -0.004,
                                   atol=1e-9)
        world.reset(1)
        aabb = p.getAABB(world.object_id, physicsClientId=world.client)
        assert abs((aabb[1][2] - aabb[0][2]) - 0.028) < 0.003
    finally:
        world.close()


@pytest.mark.parametrize("action,match", [
    (np.full(7, np.nan), "non-finite"),
    (np.zeros(6), "shape"),
    (np.array([0, 0, 0, 0, 0, 0, 99.0]), "right_w2"),
])
def test_bad_actions_are_rejected(six_object_world, action, match):
    six_object_world.reset(0)
    with pytest.raises(ValueError, match=match):
        six_object_world.step(action)


def test_bad_world_inputs_are_clear():
    with pytest.raises(ValueError, match="teapot"):
        GraspWorld(WorldConfig(robot_visual="none"), [ConditionConfig("teapot")])
    with pytest.raises(ValueError, match="object_size"):
        WorldConfig(object_size=-1.0)
    with pytest.raises(ValueError, match="initial_joints"):
        ConditionConfig("cube", initial_joints=(0.0, 1.0))
    with pytest.raises(FileNotFoundError, match="missing.obj"):
        GraspWorld(WorldConfig(robot_visual="none"), [ConditionConfig("/nonexistent/missing.obj")])


def _contacts(world):
    return sorted((c[1], c[2], c[3], c[4], *np.round(c[5], 9), round(c[8], 12))
                  for c in p.getContactPoints(physicsClientId=world.client))


def test_an_episode_does_not_depend_on_the_episodes_before_it():
    """After an episode that left the object on the table (its contacts with it) and one that
    sagged the idle joints, a new placement starts as in a fresh world, and runs the same."""
    rng = np.random.default_rng(0)
    torques = 3.0 * rng.standard_normal((40, 7))
    config = WorldConfig(episode_steps=40)
    moved = ConditionConfig("cylinder", position=(0.68, -0.49))
    worlds = []
    for history in (False, True):
        world = GraspWorld(config, [ConditionConfig("cylinder"), ConditionConfig("cube")])
        if history:
            for m in (0, 1, 0):
                world.reset(m)
                for u in torques:
                    world.step(u)
                world.finish()
        world.set_condition(0, moved)
        world.reset(0)
        worlds.append(world)
    try:
        fresh, used = worlds
        assert _contacts(fresh) == _contacts(used)
        for u in torques:
            np.testing.assert_array_equal(fresh.step(u), used.step(u))
    finally:
        for world in worlds:
            world.close()


def test_one_layout_wires_the_observation_the_network_and_the_cost(six_object_world):
    """The agent's observation, the CNN's object-relative input and the cost's gripper entries
    all read ``envs.layout``: the gripper's absolute points are eef + posture in the
    observation, and the cost and the network take the same columns."""
    from envs.agent import GraspAgent
    from envs.layout import POSTURE, STATE_SLICES, observed_state_dim
    from pipelines.visuomotor.config import RunConfig

    world = six_object_world
    agent = GraspAgent(world, images=False, observe_posture=True)
    x = world.reset(0)
    obs = agent.observation(x)
    eef = STATE_SLICES["eef"]
    np.testing.assert_allclose(obs[eef] + obs[POSTURE], world.eef_points(), atol=1e-6)
    np.testing.assert_array_equal(obs[agent.state_columns][eef.stop:], x[eef.stop:])
    config = RunConfig()
    assert config.network.state_dim == observed_state_dim(True) == agent.state_dim
    assert config.network.eef_columns == (eef.start, eef.stop)
    assert config.network.posture_columns == (POSTURE.start, POSTURE.stop)
    assert (config.cost.eef.start, config.cost.eef.size) == (eef.start, eef.stop - eef.start)
