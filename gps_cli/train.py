"""``gps train CONFIG [--out DIR] [--seed N] [--set key=value ...] [--resume]``."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``gps train``."""
    parser.add_argument("config", help="a shipped config name (e.g. quickstart) or a YAML path")
    parser.add_argument("--out", type=Path, help="run directory (default: runs/NAME-seedN)")
    parser.add_argument("--seed", type=int, help="override the config's seed")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value by dotted key, e.g. stage2.iterations=5")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its last checkpoint")
    parser.add_argument("--tensorboard", type=Path, metavar="DIR",
                        help="write every iteration's scalars to TensorBoard under "
                             "DIR/<run directory's name> (config key: tensorboard)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")


def run(args: argparse.Namespace) -> int:
    """Train; print where the run went and how long it took."""
    from pipelines.visuomotor.config import load_run_config
    from pipelines.visuomotor.train import train

    overrides = list(args.set)
    if args.tensorboard is not None:
        overrides.append(f"tensorboard={args.tensorboard}")
    config, path = load_run_config(args.config, overrides, args.seed)
    out = args.out or Path("runs") / f"{path.stem}-seed{config.seed}"
    start = time.perf_counter()
    policy = train(config, out, resume=args.resume, progress=not args.no_progress)
    evaluation = json.loads((out / "evaluation.json").read_text())
    print(f"\n| object | position | success ({config.evaluation.trials} trials) |\n|---|---|---|")
    for c in evaluation["conditions"]:
        print(f"| {c['object']} | ({c['position'][0]:.2f}, {c['position'][1]:.2f}) | "
              f"{100 * c['success_rate']:.0f} % |")
    print(f"\npolicy: {policy or 'none (trajectory-only run: local controllers evaluated)'}"
          f"\nrun directory: {out} (metrics.jsonl, learning_curve.png)\n"
          f"wall time: {time.perf_counter() - start:.0f} s")
    return 0
