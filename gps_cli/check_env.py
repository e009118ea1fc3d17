"""``gps check-env``: a scripted grasp of every object, printed as an outcome table."""

from __future__ import annotations

import argparse
import math
import time

from tqdm import tqdm

from envs.config import ConditionConfig, WorldConfig
from envs.objects import SIZE_RANGE, TEST_SET
from envs.scripted import scripted_grasp_success
from envs.world import GraspWorld
from gps_cli.objects import object_list

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``gps check-env``."""
    parser.add_argument("objects", nargs="*", default=list(TEST_SET),
                        help="object names, OBJ/STL/URDF files, folders of them or .txt "
                             "lists of them (default: the six objects of Table I)")
    parser.add_argument("--size", type=_size, default=0.036, help="object size in metres")


def _size(text: str) -> float:
    """``--size``: a finite number of metres in ``SIZE_RANGE``, else argparse's one-line error."""
    try:
        size = float(text)
    except ValueError:
        size = math.nan
    low, high = SIZE_RANGE
    if not (math.isfinite(size) and low < size <= high):
        raise argparse.ArgumentTypeError(f"{text!r} is not an object size: give metres in "
                                         f"({low}, {high}]")
    return size


def run(args: argparse.Namespace) -> int:
    """Grasp each object once from the nominal posture; exit 1 if any grasp fails."""
    start = time.perf_counter()
    args.objects = object_list(args.objects, "objects")
    world = GraspWorld(WorldConfig(object_size=args.size),
                       [ConditionConfig(name) for name in args.objects])
    rows = []
    for i, name in enumerate(tqdm(args.objects, desc="scripted grasps", unit="object",
                                  disable=None)):
        rows.append((name, scripted_grasp_success(world, i)))
    world.close()
    width = max(len("object"), *(len(n) for n, _ in rows))
    print(f"\n| {'object':<{width}} | success |\n|{'-' * (width + 2)}|---------|")
    for name, ok in rows:
        print(f"| {name:<{width}} | {'yes' if ok else 'NO':<7} |")
    n_ok = sum(ok for _, ok in rows)
    print(f"\n{n_ok}/{len(rows)} grasped in {time.perf_counter() - start:.1f} s")
    return 0 if n_ok == len(rows) else 1
