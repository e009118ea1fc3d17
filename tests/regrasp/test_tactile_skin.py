"""The elastic-skin tactile model on real PyBullet grasps (no mocks)."""

import dataclasses

import numpy as np
import pytest

from envs.regrasp_world import EpisodeConfig, RegraspWorld
from envs.tactile import TactileConfig

_BOX = EpisodeConfig(object="box", mass=0.4, grip_force=16.0, friction=0.5)
_CYLINDER = dataclasses.replace(_BOX, object="cylinder", mass=0.25)


def _world(config: EpisodeConfig, skin_depth: float) -> RegraspWorld:
    return RegraspWorld(dataclasses.replace(config, tactile=TactileConfig(skin_depth=skin_depth)))


@pytest.fixture(scope="module")
def box_worlds():
    worlds = _world(_BOX, 0.003), _world(_BOX, 0.0)
    yield worlds
    for w in worlds:
        w.close()


def _column_centroid(image: np.ndarray) -> float:
    """Load-weighted column of the left pad (the right one is mirrored onto it)."""
    both = image[:, :4] + image[:, 4:][:, ::-1]
    return float((both.sum(axis=0) * np.arange(4)).sum() / both.sum())


def test_skin_keeps_physics_and_each_pads_load(box_worlds):
    skin, splat = box_worlds
    offset = np.array([0.003, -0.002, 0.0, 0.05, 0.0, 0.1])
    a, b = skin.run(offset, shake=False), splat.run(offset, shake=False)
    # sensing changes no contact: the fingers and the wrist see the same episode
    np.testing.assert_array_equal(a.fingers, b.fingers)
    np.testing.assert_array_equal(a.wrench, b.wrench)
    # each pad's image still sums to its normal force, only spread differently
    for pad in (slice(0, 4), slice(4, 8)):
        np.testing.assert_allclose(a.tactile[..., pad].sum(axis=(-1, -2)),
                                   b.tactile[..., pad].sum(axis=(-1, -2)), rtol=1e-4, atol=1e-4)
    # a flat face loads the whole pad through the skin; four splatted points do not
    last_a, last_b = a.tactile[-1], b.tactile[-1]
    assert (last_a > 0.05 * last_a.max()).mean() > 0.9
    assert (last_b > 0.05 * last_b.max()).mean() < 0.7


def test_skin_shows_a_turned_box_face_as_a_gradient(box_worlds):
    skin, _ = box_worlds
    plus = skin.run(np.array([0, 0, 0, 0, 0, 0.15]), shake=False).tactile[-1]
    minus = skin.run(np.array([0, 0, 0, 0, 0, -0.15]), shake=False).tactile[-1]
    flat = skin.run(np.zeros(6), shake=False).tactile[-1]
    slope = [np.polyfit(np.arange(4), im[:, :4].sum(axis=0), 1)[0] for im in (plus, flat, minus)]
    assert abs(slope[1]) < 0.1 * abs(slope[0])
    assert np.sign(slope[0]) == -np.sign(slope[2]) and abs(slope[2]) > 0.5 * abs(slope[0])


def test_skin_ridge_follows_the_cylinder_across_the_pads():
    world = _world(_CYLINDER, 0.003)
    try:
        centroids = [_column_centroid(world.run(np.array([x, 0, 0, 0, 0, 0]),
                                                shake=False).tactile[-1])
                     for x in (-0.006, 0.0, 0.006)]
    finally:
        world.close()
    assert abs(centroids[1] - 1.5) < 0.15  # centred grasp: ridge in the pad's middle
    assert np.all(np.diff(centroids) * np.sign(centroids[2] - centroids[0]) > 0.3)


def test_bad_skin_depth_is_named():
    with pytest.raises(ValueError, match="skin_depth"):
        TactileConfig(skin_depth=-0.001)


def test_the_first_grasp_of_a_world_runs_the_physics_of_every_later_one():
    # the skin's collision-filter bit re-inserts the object in Bullet (its contacts reorder);
    # set when the world is built, the first episode must not differ from a repeat of it
    world = _world(dataclasses.replace(_BOX, object="novel", mass=0.2), 0.003)
    try:
        offset = np.array([0.004, -0.006, 0.003, 0.05, -0.05, 0.4])
        first, again = world.run(offset, shake=False), world.run(offset, shake=False)
    finally:
        world.close()
    np.testing.assert_array_equal(first.fingers, again.fingers)
    np.testing.assert_array_equal(first.tactile, again.tactile)
