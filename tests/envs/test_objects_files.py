"""Bring-your-own objects: URDFs sized by their geometry, objects at rest, bad files refused."""

import argparse
import math
from pathlib import Path

import coacd
import numpy as np
import pybullet as p
import pytest
import trimesh

from envs.config import ConditionConfig, WorldConfig
from envs.objects import (
    OBJECT_NAMES,
    ObjectFileError,
    ObjectFileNotFoundError,
    ObjectSpec,
    load_object,
)
from envs.world import GraspWorld
from gps_cli import check_env

TABLE_TOP = 0.25
SIZE = 0.036
_INERTIA = '<inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>'


def _link(name: str, geometry: str, origin: str = "", com: str | None = "") -> str:
    """A URDF link with one collision; ``com`` is the inertial origin (None: no <inertial>)."""
    inertial = "" if com is None else (f'<inertial><origin {com}/><mass value="0.1"/>'
                                       f"{_INERTIA}</inertial>")
    return (f'<link name="{name}">{inertial}<collision><origin {origin}/><geometry>{geometry}'
            f"</geometry></collision></link>")


def _robot(*parts: str) -> str:
    return f'<robot name="t">{"".join(parts)}</robot>'


_OFFSET = 'xyz="0.01 0.02 0.03" rpy="0 0 1.5707963267948966"'
URDFS = {
    # name: (text, extents of the file's geometry in its rest pose, at scale 1)
    "box": (_robot(_link("a", '<box size="0.06 0.04 0.03"/>')), (0.06, 0.04, 0.03)),
    "mesh_scale": (_robot(_link("a", '<mesh filename="unit.obj" scale="0.02 0.05 0.08"/>')),
                   (0.02, 0.025, 0.02)),
    "offset": (_robot(_link("a", '<mesh filename="meshes/unit.obj" scale="0.04 0.04 0.04"/>',
                            _OFFSET, _OFFSET)), (0.02, 0.04, 0.01)),
    "cylinder": (_robot(_link("a", '<cylinder radius="0.01" length="0.06"/>',
                              'rpy="1.5707963267948966 0 0"')), (0.02, 0.06, 0.02)),
    "two_links": (_robot(_link("a", '<box size="0.02 0.02 0.02"/>'),
                         _link("b", '<box size="0.02 0.02 0.02"/>'),
                         '<joint name="j" type="fixed"><parent link="a"/><child link="b"/>'
                         '<origin xyz="0.04 0 0"/></joint>'), (0.06, 0.02, 0.02)),
    "inertial_rpy": (_robot(_link("a", '<box size="0.06 0.04 0.03"/>',
                                  com='xyz="0 0 0" rpy="0.3 0.2 0.1"')), (0.06, 0.04, 0.03)),
    "no_inertial": (_robot(_link("a", '<box size="0.05 0.03 0.03"/>', 'xyz="0 0 0.015"',
                                 com=None)), (0.05, 0.03, 0.03)),
    # Stands on its 2 x 2 cm end with its centre of mass 1.5 cm to the side: it lies down.
    "tips_over": (_robot(_link("a", '<box size="0.02 0.02 0.06"/>', com='xyz="0.015 0 0"')),
                  (0.06, 0.02, 0.02)),
}
AT_REST = ["box", "mesh_scale", "offset", "two_links", "inertial_rpy", "no_inertial",
           "tips_over"]


pytestmark = pytest.mark.usefixtures("fresh_cache")


@pytest.fixture(scope="module")
def urdfs(tmp_path_factory):
    """The URDFS written to a folder, with the 1 x 0.5 x 0.25 box mesh they use."""
    folder = tmp_path_factory.mktemp("urdfs")
    (folder / "meshes").mkdir()
    for where in (folder, folder / "meshes"):
        trimesh.creation.box((1.0, 0.5, 0.25)).export(where / "unit.obj")
    for name, (text, _) in URDFS.items():
        (folder / f"{name}.urdf").write_text(text)
    return {name: str(folder / f"{name}.urdf") for name in URDFS}


@pytest.fixture(scope="module")
def table():
    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    half = (0.5, 0.5, 0.05)
    box = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    body = p.createMultiBody(0, box, -1, (0.0, 0.0, TABLE_TOP - half[2]), physicsClientId=client)
    yield client, body
    p.disconnect(client)


@pytest.mark.parametrize("name", list(URDFS))
def test_urdf_is_sized_by_its_geometry(table, urdfs, name):
    client, _ = table
    obj = load_object(ObjectSpec(urdfs[name], size=SIZE), client, (0.1, -0.2, TABLE_TOP), yaw=0.7)
    extents = np.array(URDFS[name][1])
    np.testing.assert_allclose(2 * obj.half_extents, extents * SIZE / extents.max(), atol=5e-4)
    assert max(2 * obj.half_extents) == pytest.approx(SIZE, abs=1e-9)
    p.performCollisionDetection(physicsClientId=client)
    boxes = [p.getAABB(obj.body_id, link, physicsClientId=client)
             for link in range(-1, p.getNumJoints(obj.body_id, physicsClientId=client))]
    low, high = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    # Bullet pads AABBs equally on both sides: their centre is the geometry's.
    np.testing.assert_allclose((low + high)[:2] / 2, (0.1, -0.2), atol=5e-4)
    p.removeBody(obj.body_id, physicsClientId=client)


@pytest.mark.parametrize("name", ["box", "mesh_scale", "offset"])
def test_urdf_rests_on_its_bottom_offset(table, urdfs, name):
    client, surface = table
    obj = load_object(ObjectSpec(urdfs[name], size=SIZE), client, (-0.2, 0.2, TABLE_TOP))
    start = np.array(p.getBasePositionAndOrientation(obj.body_id, physicsClientId=client)[0])
    for _ in range(120):
        p.stepSimulation(physicsClientId=client)
    end = np.array(p.getBasePositionAndOrientation(obj.body_id, physicsClientId=client)[0])
    assert np.linalg.norm(end - start) < 1e-4  # neither drops nor is pushed out of the table
    depth = -min(c[8] for c in p.getContactPoints(obj.body_id, surface, physicsClientId=client))
    assert depth < 1e-4
    p.removeBody(obj.body_id, physicsClientId=client)


def test_urdf_physics(table, urdfs):
    client, _ = table
    bare = load_object(ObjectSpec(urdfs["no_inertial"], mass=0.2), client, (0.3, 0.3, TABLE_TOP))
    assert p.getDynamicsInfo(bare.body_id, -1, physicsClientId=client)[0] == pytest.approx(0.2)
    obj = load_object(ObjectSpec(urdfs["mesh_scale"], size=SIZE), client, (0.3, 0.0, TABLE_TOP))
    mass, _, inertia = p.getDynamicsInfo(obj.body_id, -1, physicsClientId=client)[:3]
    assert mass == pytest.approx(0.1)  # the file's
    a, b, c = 2 * obj.half_extents  # a box's inertia on the unpadded geometry
    np.testing.assert_allclose(inertia, np.array([b*b + c*c, a*a + c*c, a*a + b*b]) * mass / 12,
                               rtol=1e-6)


def test_object_that_tips_over_is_loaded_lying_down(table, urdfs):
    client, _ = table
    obj = load_object(ObjectSpec(urdfs["tips_over"], size=SIZE), client, (-0.3, -0.3, TABLE_TOP))
    assert 2 * obj.half_extents[2] == pytest.approx(0.012, abs=5e-4)  # on its 6 x 2 cm side
    assert obj.tilt(client) < 1e-6


@pytest.fixture(scope="module")
def urdf_world(urdfs):
    world = GraspWorld(WorldConfig(robot_visual="none"),
                       [ConditionConfig(urdfs[name], yaw=0.3) for name in AT_REST])
    yield world
    world.close()


def _stays_at_rest(world: GraspWorld, condition: int) -> None:
    """After reset and 100 control steps of zero torque, the object is upright and still."""
    world.reset(condition)
    cond, c = world.conditions[condition], world.client
    start = np.array(p.getBasePositionAndOrientation(cond.obj.body_id, physicsClientId=c)[0])
    assert cond.obj.at_rest(c), "moving at the start"
    for _ in range(100):
        world.step(np.zeros(7))
    end = np.array(p.getBasePositionAndOrientation(cond.obj.body_id, physicsClientId=c)[0])
    linear, angular = p.getBaseVelocity(cond.obj.body_id, physicsClientId=c)
    assert math.degrees(cond.obj.tilt(c)) < 1.0
    assert np.linalg.norm(linear) < 1e-3 and np.linalg.norm(angular) < 0.02
    assert np.linalg.norm(end - start) < 1e-3
    assert not p.getContactPoints(cond.obj.body_id, world.robot.body, physicsClientId=c)


@pytest.mark.parametrize("index,name", list(enumerate(AT_REST)))
def test_urdf_objects_start_at_rest_and_stay_upright(urdf_world, index, name):
    _stays_at_rest(urdf_world, index)


@pytest.mark.parametrize("index,name", list(enumerate(OBJECT_NAMES)))
def test_named_objects_start_at_rest_and_stay_upright(six_object_world, index, name):
    _stays_at_rest(six_object_world, index)


def test_world_refuses_an_object_that_cannot_stand(tmp_path):
    # a tetrahedron whose lowest point is one vertex, not under its centre: it falls over
    path = tmp_path / "spike.obj"
    trimesh.Trimesh([[0, 0, 0], [1, 0, 1], [0, 1, 1], [1, 1, 1]],
                    [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]).export(path)
    with pytest.raises(ObjectFileError, match="spike.obj.*upright"):
        GraspWorld(WorldConfig(robot_visual="none"), [ConditionConfig(str(path))])


# --- bad files --------------------------------------------------------------------------------
_TETRA = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
BAD_FILES = {
    # name: (contents, error type, words the message must hold)
    "empty.obj": (b"", ObjectFileError, "is empty"),
    "empty.stl": (b"", ObjectFileError, "is empty"),
    "empty.urdf": (b"", ObjectFileError, "is empty"),
    "garbage.obj": (np.random.default_rng(0).bytes(3000), ObjectFileError, "no triangles"),
    "garbage.stl": (np.random.default_rng(1).bytes(3000), ObjectFileError, "no triangles"),
    "truncated.stl": (b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                      b"endloop\nendfacet\nendsolid\n", ObjectFileError, "cannot read"),
    "index_past_end.obj": ((_TETRA + "f 1 2 3\nf 1 2 5\n").encode(), ObjectFileError,
                           "bad face: line 6"),
    "index_zero.obj": ((_TETRA + "f 0 2 3\nf 1 2 4\n").encode(), ObjectFileError,
                       "bad face: line 5"),
    "index_negative.obj": ((_TETRA + "f -1 -2 -5\n").encode(), ObjectFileError, "bad face"),
    "nan_vertex.obj": ((_TETRA.replace("v 0 0 1", "v 0 0 nan") + "f 1 2 3\nf 1 2 4\nf 1 3 4\n"
                        "f 2 3 4\n").encode(), ObjectFileError, "NaN"),
    "coplanar.obj": (b"v 0 0 0\nv 1 0 1\nv 0 1 0\nv 1 1 1\nf 1 2 3\nf 2 4 3\n", ObjectFileError,
                     "degenerate"),  # a tilted plane: no axis of its bounding box is zero
    "collinear.obj": (b"v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\n", ObjectFileError, "degenerate"),
    "broken.urdf": (b"<robot><link", ObjectFileError, "not valid XML"),
    "not_robot.urdf": (b"<sdf/>", ObjectFileError, "<robot>"),
    "no_link.urdf": (b'<robot name="x"/>', ObjectFileError, "no <link>"),
    "no_collision.urdf": (b'<robot name="x"><link name="a"><visual><geometry><box size="1 1 1"/>'
                          b"</geometry></visual></link></robot>", ObjectFileError,
                          "no collision geometry"),
    "nan_box.urdf": (_robot(_link("a", '<box size="0.1 nan 0.1"/>')).encode(), ObjectFileError,
                     "size='0.1 nan 0.1'"),
    "unknown_shape.urdf": (_robot(_link("a", "<torus/>")).encode(), ObjectFileError, "<torus>"),
    "hinge.urdf": (_robot(_link("a", '<box size="1 1 1"/>'), _link("b", '<box size="1 1 1"/>'),
                          '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
                          "</joint>").encode(), ObjectFileError, "'revolute'"),
    "missing_mesh.urdf": (_robot(_link("a", '<mesh filename="nowhere.obj"/>')).encode(),
                          ObjectFileNotFoundError, "nowhere.obj"),
    "garbage_mesh.urdf": (_robot(_link("a", '<mesh filename="garbage.stl"/>')).encode(),
                          ObjectFileError, "garbage.stl holds no triangles"),
    "flat_mesh.urdf": (_robot(_link("a", '<mesh filename="coplanar.obj"/>')).encode(),
                       ObjectFileError, "coplanar.obj is degenerate"),
}


@pytest.fixture
def bad_files(tmp_path, monkeypatch):
    """The BAD_FILES in a folder, an empty cache, and a coacd that must not run."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("GPS_GRASP_CACHE", str(cache))

    def refuse(*args, **kwargs):
        raise AssertionError("coacd ran on a bad file")

    monkeypatch.setattr(coacd, "run_coacd", refuse)
    for name, (data, _, _) in BAD_FILES.items():
        (tmp_path / name).write_bytes(data)
    return tmp_path, cache


@pytest.mark.parametrize("name", list(BAD_FILES))
def test_bad_file_is_refused_clearly_and_caches_nothing(table, bad_files, name):
    folder, cache = bad_files
    _, error, words = BAD_FILES[name]
    with pytest.raises(error) as caught:
        load_object(str(folder / name), table[0])
    message = str(caught.value)
    assert name in message and words in message and "\n" not in message, message
    err = caught.value  # raised from envs, not trimesh's or pybullet's chained exception
    assert err.__cause__ is None and (err.__context__ is None or err.__suppress_context__)
    assert isinstance(err, ValueError)
    assert not [f for f in cache.rglob("*") if f.is_file()]


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".urdf"])
def test_missing_file_is_refused(tmp_path, suffix):
    with pytest.raises(ObjectFileNotFoundError, match=f"missing{suffix}") as caught:
        ObjectSpec(str(tmp_path / f"missing{suffix}"))
    assert isinstance(caught.value, FileNotFoundError) and isinstance(caught.value, ValueError)


@pytest.mark.parametrize("value", ["nan", "inf", "-0.01", "0", "0.5", "big"])
def test_check_env_refuses_a_bad_size(value, capsys):
    parser = argparse.ArgumentParser(prog="gps check-env")
    check_env.add_arguments(parser)
    with pytest.raises(SystemExit) as caught:
        parser.parse_args(["--size", value, "cube"])
    assert caught.value.code == 2
    assert f"argument --size: {value!r} is not an object size" in capsys.readouterr().err
    assert parser.parse_args(["--size", "0.04"]).size == 0.04


def test_object_sets_expand_from_folders_and_lists(tmp_path):
    import pybullet_data

    from envs.objects import expand_objects

    folder = tmp_path / "shapes"
    for i in (2, 0, 1):
        (folder / f"{i:03d}").mkdir(parents=True)
        (folder / f"{i:03d}" / f"{i:03d}.urdf").write_text(
            _robot(_link("base", '<box size="0.02 0.02 0.03"/>')))
        (folder / f"{i:03d}" / "visual.obj").write_text("")  # a URDF's mesh, not an object
    urdfs = [str(folder / f"{i:03d}" / f"{i:03d}.urdf") for i in range(3)]
    assert expand_objects([str(folder)]) == urdfs
    listing = tmp_path / "set.txt"
    listing.write_text("# a test set\nduck\nshapes/001/001.urdf  # relative to the list\n\n"
                       "pybullet_data/random_urdfs/000/000.urdf\n")
    assert expand_objects(["cube", str(listing)]) == [
        "cube", "duck", str(tmp_path / "shapes/001/001.urdf"),
        str(Path(pybullet_data.getDataPath()) / "random_urdfs/000/000.urdf")]
    listing.write_text("duck\nshapes/009.urdf\n")
    with pytest.raises(ObjectFileNotFoundError, match="shapes/009.urdf"):
        expand_objects([str(listing)])
    with pytest.raises(ValueError, match="unknown object 'duckk'"):
        expand_objects(["duckk"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="empty holds no"):
        expand_objects([str(tmp_path / "empty")])


def test_shipping_an_object_is_one_table_entry(monkeypatch):
    """A new entry of ``OBJECTS`` alone gives an object with its mesh, colour and planner."""
    from envs import objects

    monkeypatch.setitem(objects.OBJECTS, "tall_box",
                        objects.NamedObject("box", (0.1, 0.2, 0.3, 1.0),
                                            lambda: trimesh.creation.box((1.0, 1.0, 2.0))))
    client = p.connect(p.DIRECT)
    try:
        obj = load_object("tall_box", client, (0.0, 0.0, TABLE_TOP))
        assert obj.primitive == "box"
        np.testing.assert_allclose(obj.half_extents, [SIZE / 4, SIZE / 4, SIZE / 2], rtol=1e-6)
        color = p.getVisualShapeData(obj.body_id, physicsClientId=client)[0][7]
        np.testing.assert_allclose(color, (0.1, 0.2, 0.3, 1.0))
    finally:
        p.disconnect(client)
