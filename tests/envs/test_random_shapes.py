from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import trimesh

from envs.config import ConditionConfig, WorldConfig
from envs.objects import ObjectSpec, load_object
from envs.random_shapes import random_shapes
from envs.world import GraspWorld

TABLE_TOP = 0.25
SIZE = 0.036


@pytest.fixture(scope="module")
def shapes(tmp_path_factory):
    return random_shapes(8, seed=1, root=tmp_path_factory.mktemp("shapes"))


@pytest.fixture(scope="module")
def table():
    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    box = p.createCollisionShape(p.GEOM_BOX, halfExtents=(0.5, 0.5, 0.05), physicsClientId=client)
    body = p.createMultiBody(0, box, -1, (0.0, 0.0, TABLE_TOP - 0.05), physicsClientId=client)
    yield client, body
    p.disconnect(client)


def test_same_seed_same_shapes_and_a_longer_list_extends_a_shorter(shapes, tmp_path):
    again = random_shapes(5, seed=1, root=tmp_path)
    assert [open(a).read() for a in again] == [open(b).read() for b in shapes[:5]]
    other = random_shapes(5, seed=2, root=tmp_path)
    assert [open(a).read() for a in other] != [open(b).read() for b in again]
    with pytest.raises(ValueError, match="count"):
        random_shapes(-1)


def _settle(path, client, surface):
    """Load ``path`` on the table, check its size and that it neither drops nor sinks in
    half a second; its half extents."""
    obj = load_object(ObjectSpec(path, size=SIZE), client, (0.0, 0.0, TABLE_TOP))
    assert max(2 * obj.half_extents) == pytest.approx(SIZE, abs=1e-9)
    start = np.array(p.getBasePositionAndOrientation(obj.body_id, physicsClientId=client)[0])
    for _ in range(120):
        p.stepSimulation(physicsClientId=client)
    end = np.array(p.getBasePositionAndOrientation(obj.body_id, physicsClientId=client)[0])
    assert np.linalg.norm(end - start) < 1e-3, path
    assert -min(c[8] for c in p.getContactPoints(obj.body_id, surface,
                                                 physicsClientId=client)) < 1e-4
    p.removeBody(obj.body_id, physicsClientId=client)
    return obj.half_extents


def test_shapes_load_sized_and_at_rest_on_the_table(shapes, table):
    """Every shape loads as one body of the object size that neither drops nor sinks."""
    client, surface = table
    heights = []
    for path in shapes:
        heights.append(2 * _settle(path, client, surface)[2])
    # they differ in the cues a regressor of three 3.6 cm primitives reads: height and outline
    assert max(heights) / min(heights) > 1.5
    texts = [open(path).read() for path in shapes]
    assert len({text.count("<collision>") for text in texts}) >= 2
    assert all(any(f"<{kind} " in text for text in texts) for kind in ("box", "cylinder",
                                                                         "sphere"))


@pytest.mark.parametrize("kind", ["compound", "blob"])
def test_shapes_pass_the_worlds_upright_check(kind, tmp_path):
    """The world refuses an object that tips at reset; none of the first 24 shapes may."""
    shapes = random_shapes(24, seed=0, root=tmp_path, kind=kind)
    world = GraspWorld(WorldConfig(robot_visual="none"), [ConditionConfig(s) for s in shapes])
    try:
        for k in range(len(shapes)):
            world.reset(k)
    finally:
        world.close()


def test_blobs_are_chains_of_overlapping_convex_parts_resting_on_the_table(table, tmp_path):
    from envs.meshes import load_hulls

    client, surface = table
    blobs = random_shapes(8, seed=1, root=tmp_path, kind="blob")
    assert random_shapes(8, seed=1, root=tmp_path, kind="mixed")[1::2] == blobs[1::2]
    fills = []
    for path in blobs:
        hulls = load_hulls(Path(path).with_suffix(".obj"))
        assert 2 <= len(hulls) <= 6 and all(h.is_convex for h in hulls)
        # one body: every part overlaps another (their bounding boxes intersect)
        for k, h in enumerate(hulls):
            others = [o for j, o in enumerate(hulls) if j != k]
            assert any(np.all(h.bounds[0] <= o.bounds[1]) and np.all(o.bounds[0] <= h.bounds[1])
                       for o in others), path
        _settle(path, client, surface)
        union = trimesh.util.concatenate(hulls)
        fills.append(sum(h.volume for h in hulls) / np.prod(union.extents))
    # unlike a primitive, much of a blob's bounding box is empty
    assert np.median(fills) < 0.6
    with pytest.raises(ValueError, match="kind"):
        random_shapes(1, kind="round")
