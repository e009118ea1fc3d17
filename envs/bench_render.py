"""How much drawing Baxter costs the workspace camera: a benchmark, not a unit test.

The issue's goal is a frame with the robot in view costing at most 1.5× the same frame without
it (tiny renderer, 64×64). ``render_cost_ratio`` builds the workspace scene (floor, table, an
object, Baxter with its arm over the object) and times frames from the world's default camera.
"""

from __future__ import annotations

import time

import numpy as np
import pybullet as p
import pybullet_data

from envs.config import WorldConfig
from envs.objects import load_object
from envs.robot_assets import baxter_urdf_path

__all__ = ["render_cost_ratio"]

_ARM_JOINTS = ("right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2")


def render_cost_ratio(width: int = 64, height: int = 64, repeats: int = 20) -> dict[str, float]:
    """Time tiny-renderer frames of the workspace with and without Baxter in the scene.

    The camera, table height, object position and arm pose are the defaults of
    ``envs.config.WorldConfig``. Each variant is timed as the median of ``repeats`` frames.

    Args:
        width: Image width, pixels.
        height: Image height, pixels.
        repeats: Frames timed per variant.

    Returns:
        ``render_ms_with_robot`` (simplified visuals), ``render_ms_without_robot`` (the same
        scene without a robot), ``render_ratio`` (their quotient), ``render_ms_full_meshes``
        (the shipped DAE visuals), and two ways of hiding a loaded robot:
        ``render_ms_robot_transparent`` (all its visuals at alpha 0) and
        ``render_ms_robot_moved_away`` (its base 100 m below the floor).
    """
    config = WorldConfig()
    cam = config.camera
    view = p.computeViewMatrix(cam.eye, cam.target, cam.up)
    projection = p.computeProjectionMatrixFOV(cam.fov_deg, width / height, cam.near, cam.far)

    def frame_ms(client: int) -> float:
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            p.getCameraImage(width, height, view, projection, renderer=p.ER_TINY_RENDERER,
                             physicsClientId=client)
            times.append(time.perf_counter() - start)
        return 1e3 * float(np.median(times))

    results = {}
    bare = _workspace(config)
    results["render_ms_without_robot"] = frame_ms(bare)
    p.disconnect(bare)
    for visual in ("full", "simplified"):
        client = _workspace(config)
        robot = _add_baxter(client, visual, config.default_joints)
        results[f"render_ms_{visual}"] = frame_ms(client)
        if visual == "simplified":
            for link in range(-1, p.getNumJoints(robot, physicsClientId=client)):
                p.changeVisualShape(robot, link, rgbaColor=(0, 0, 0, 0), physicsClientId=client)
            results["render_ms_robot_transparent"] = frame_ms(client)
            p.resetBasePositionAndOrientation(robot, (0, 0, -100), (0, 0, 0, 1),
                                              physicsClientId=client)
            results["render_ms_robot_moved_away"] = frame_ms(client)
        p.disconnect(client)
    return {
        "render_ms_with_robot": results["render_ms_simplified"],
        "render_ms_without_robot": results["render_ms_without_robot"],
        "render_ratio": results["render_ms_simplified"] / results["render_ms_without_robot"],
        "render_ms_full_meshes": results["render_ms_full"],
        "render_ms_robot_transparent": results["render_ms_robot_transparent"],
        "render_ms_robot_moved_away": results["render_ms_robot_moved_away"],
    }


def _workspace(config: WorldConfig) -> int:
    """Connect a DIRECT client with a floor, a table and a cube at the default condition."""
    client = p.connect(p.DIRECT)
    p.loadURDF(f"{pybullet_data.getDataPath()}/plane.urdf", (0, 0, -0.93), physicsClientId=client)
    half = (0.3, 0.4, 0.02)
    table = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(0.6, 0.45, 0.3, 1),
                                physicsClientId=client)
    p.createMultiBody(0, -1, table, (0.7, -0.45, config.table_top - half[2]),
                      physicsClientId=client)
    load_object("cube", client, (0.68, -0.50, config.table_top))
    return client


def _add_baxter(client: int, visual: str, arm_joints: tuple[float, ...]) -> int:
    """Load Baxter (fixed base at the origin) with its right arm at ``arm_joints``."""
    robot = p.loadURDF(str(baxter_urdf_path(visual)), useFixedBase=True, physicsClientId=client)
    index = {p.getJointInfo(robot, j, physicsClientId=client)[1].decode(): j
             for j in range(p.getNumJoints(robot, physicsClientId=client))}
    for name, q in zip(_ARM_JOINTS, arm_joints, strict=True):
        p.resetJointState(robot, index[name], q, physicsClientId=client)
    return robot


if __name__ == "__main__":
    import json

    print(json.dumps(render_cost_ratio(), indent=2))
