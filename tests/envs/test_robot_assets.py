import xml.etree.ElementTree as ET
from pathlib import Path

import pybullet as p
import pytest
import trimesh

from envs.robot_assets import baxter_urdf_path


@pytest.fixture(scope="module", autouse=True)
def fresh_cache(tmp_path_factory):
    """A cache of this module's own, so generation itself is tested."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GPS_GRASP_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


def _joints(path):
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
        info = [p.getJointInfo(body, j, physicsClientId=client)
                for j in range(p.getNumJoints(body, physicsClientId=client))]
        visuals = p.getVisualShapeData(body, physicsClientId=client)
        return [(i[1], i[2], i[8], i[9], i[10], i[12]) for i in info], visuals
    finally:
        p.disconnect(client)


def _visual_triangles(path):
    total = 0
    for mesh in ET.parse(path).getroot().findall("link/visual/geometry/mesh"):
        total += len(trimesh.load(mesh.get("filename"), force="mesh").faces)
    return total


def _mesh_files(path):
    return [m.get("filename") for m in ET.parse(path).getroot().iter("mesh")]


@pytest.fixture(scope="module")
def full_joints():
    return _joints(baxter_urdf_path("full"))[0]


@pytest.mark.parametrize("visual", ["simplified", "none"])
def test_generated_urdf_keeps_the_kinematics(full_joints, visual):
    path = baxter_urdf_path(visual)
    joints, visuals = _joints(path)
    assert joints == full_joints  # names, types, limits, effort, link names
    assert all(Path(f).is_absolute() and Path(f).is_file() for f in _mesh_files(path))
    if visual == "none":
        assert visuals and all(v[7][3] == 0.0 for v in visuals)


def test_simplified_visuals_are_a_small_fraction_of_the_original():
    simplified = _visual_triangles(baxter_urdf_path("simplified"))
    full = baxter_urdf_path("full")
    share = full.parents[4]
    count = 0
    for mesh in ET.parse(full).getroot().findall("link/visual/geometry/mesh"):
        name = mesh.get("filename").removeprefix("package://")
        count += len(trimesh.load(share / name, force="mesh").faces)
    assert simplified < 0.01 * count, (simplified, count)


def test_cache_is_reused_and_regenerated_when_incomplete():
    path = baxter_urdf_path("simplified")
    stamp = path.stat().st_mtime_ns
    assert baxter_urdf_path("simplified") == path and path.stat().st_mtime_ns == stamp
    path.unlink()  # as if generation had died before its final, atomic write
    assert baxter_urdf_path("simplified") == path and path.is_file()


def test_bad_visual_mode():
    with pytest.raises(ValueError, match="visual must be one of"):
        baxter_urdf_path("wireframe")


def test_an_install_elsewhere_does_not_reuse_another_installs_cache(tmp_path, monkeypatch):
    """Generated URDFs hold absolute mesh paths; a cache shared by two environments must
    not hand one the other's (the second venv then failed to load a deleted path)."""
    import envs.robot_assets as assets

    real = assets.package_share_dir()
    first = baxter_urdf_path("none")
    elsewhere = tmp_path / "share"
    elsewhere.symlink_to(real, target_is_directory=True)  # the same files, another install
    monkeypatch.setattr(assets, "package_share_dir", lambda: elsewhere)
    second = baxter_urdf_path("none")
    assert second != first
    meshes = _mesh_files(second)
    assert meshes and all(m.startswith(str(elsewhere)) for m in meshes)
