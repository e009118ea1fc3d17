"""``gps rollout RUN_DIR [--object NAME] [--video FILE.mp4]``: one episode of a trained policy."""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

from gps_cli.objects import object_list

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``gps rollout``."""
    parser.description = ("Roll a trained policy out once, noise-free. Exit status: 0 if the "
                          "object is held after the lift, 1 if it was dropped or missed, 2 on "
                          "an error.")
    parser.add_argument("run_dir", type=Path, help="a run directory holding policy.pt")
    parser.add_argument("--object", help="object name or OBJ/STL/URDF path (default: the "
                                         "policy's first training object)")
    parser.add_argument("--offset", nargs=2, type=float, default=(0.0, 0.0), metavar=("X", "Y"),
                        help="the object's placement from the policy's position, cm")
    parser.add_argument("--posture-error", nargs=3, type=float, default=(0.0, 0.0, 0.0),
                        metavar=("X", "Y", "YAW"),
                        help="error of the pose the planner is given, cm, cm and degrees")
    parser.add_argument("--video", type=Path, help="write the camera and a side view, the "
                                                  "grasp and the lift included, to this .mp4")
    parser.add_argument("--seed", type=int, default=0, help="seed of the rollout")


def run(args: argparse.Namespace) -> int:
    """Roll the policy out once; exit 0 if the grasp held, 1 if not."""
    import cv2
    import numpy as np
    import torch

    from envs.agent import GraspAgent
    from envs.camera import Camera
    from envs.config import ConditionConfig
    from envs.layout import STATE_SLICES
    from envs.world import GraspWorld
    from gps.utils.errors import InputError
    from pipelines.visuomotor.policy import load_policy

    torch.set_num_threads(1)  # one frame at a time: more threads only wait
    if args.video is not None and args.video.suffix.lower() != ".mp4":
        raise InputError(f"--video {args.video}: the video is written as MP4; give a .mp4 path")
    if args.object is not None:
        object_list([args.object], "--object")
    path = args.run_dir / "policy.pt"
    if not path.is_file():
        raise InputError(f"{path} not found (is {args.run_dir} a finished run?)")
    policy, config = load_policy(path)
    name = args.object or config.objects[0]
    x0, y0 = config.positions[0]
    dx, dy = (v / 100 for v in args.offset)
    error = (args.posture_error[0] / 100, args.posture_error[1] / 100,
             math.radians(args.posture_error[2]))
    condition = ConditionConfig(name, position=(x0 + dx, y0 + dy), posture_error=error)
    world = GraspWorld(config.world, [condition])
    agent = GraspAgent(world, images=True, observe_posture=config.policy.observe_posture)
    frames: list[np.ndarray] = []
    observer = None
    if args.video:
        side = Camera(dataclasses.replace(config.world.camera, width=256, height=256,
                                          eye=(0.65, -1.05, 0.15), target=(0.66, -0.50, -0.08),
                                          fov_deg=50.0), world.client)

        def observer() -> None:
            cam = cv2.resize(world.render(), (256, 256), interpolation=cv2.INTER_NEAREST)
            frames.append(np.concatenate([cam, side.render()], axis=1))

    try:
        sample = agent.sample(policy, 0, np.random.default_rng(args.seed), noisy=False,
                              observer=observer)
    finally:
        world.close()
    gap = np.linalg.norm(sample.X[-1, STATE_SLICES["eef"]])
    print(f"{name}: {'held' if sample.success else 'dropped'}; gripper 3-point distance to the "
          f"true posture before the grasp {gap * 100:.1f} cm")
    if args.video:
        _write_video(args.video, frames, config.world.control_hz)
        print(f"video: {args.video} ({len(frames)} frames)")
    return 0 if sample.success else 1


def _write_video(path: Path, frames: list, fps: float) -> None:
    import cv2

    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (512, 256))
    if not writer.isOpened():
        raise OSError(f"cannot write a video to {path}")
    for frame in frames:
        writer.write(frame[:, :, ::-1])
    writer.release()
