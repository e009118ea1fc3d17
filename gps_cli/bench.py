"""``gps bench [env|core|all] [--json]``: speed benchmarks, reported as ratios from one run."""

from __future__ import annotations

import argparse
import json

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``gps bench``."""
    parser.add_argument("part", nargs="?", default="all", choices=["env", "core", "all"],
                        help="which benchmark to run (default: all)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--image-size", type=int, default=64, help="camera resolution (env)")
    parser.add_argument("--full-meshes", action="store_true",
                        help="also time a frame with Baxter's full DAE meshes (env; slow)")


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmarks and print their figures."""
    result: dict[str, dict] = {}
    if args.part in ("env", "all"):
        from gps_cli.bench_env import run_env

        result["env"] = run_env(image_size=args.image_size, full_meshes=args.full_meshes)
    if args.part in ("core", "all"):
        from gps_cli.bench_core import run_core

        result["core"] = run_core()
    out = result[args.part] if args.part != "all" else result
    if args.json:
        print(json.dumps(out))
    else:
        for part, figures in result.items():
            print(f"[{part}]")
            for key, value in figures.items():
                print(f"  {key:<26} {value:.4g}" if isinstance(value, float)
                      else f"  {key:<26} {value}")
    return 0
