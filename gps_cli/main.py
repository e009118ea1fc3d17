"""Entry point of the ``gps`` command; each subcommand lives in its own module."""

from __future__ import annotations

import argparse
import importlib
import sys

__all__ = ["main"]

# subcommand -> (module, help). Each module defines ``add_arguments(parser)`` and ``run(args)``.
_COMMANDS: dict[str, tuple[str, str]] = {
    "check-env": ("gps_cli.check_env", "scripted grasp of every object; prints the outcome table"),
    "regrasp": ("gps_cli.regrasp", "tactile regrasping: collect data, predictor, REPS policies, distillation, eval"),  # noqa: E501
    "train": ("gps_cli.train", "train a visuomotor MDGPS policy from a run config"),
    "eval": ("gps_cli.eval", "seed 002's generalisation (Table I) and robustness (Table II) tests"),
    "rollout": ("gps_cli.rollout", "run a trained policy once, optionally to a video"),
    "sweep": ("gps_cli.sweep", "train many runs and evaluate them (local processes or Ray)"),
    "bench": ("gps_cli.bench", "speed benchmarks (env, core); one JSON object with --json"),
    "pretrain": ("gps_cli.pretrain", "generate the distance-regressor data set and pretrain the conv layers"),  # noqa: E501
}


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen subcommand; returns the exit status."""
    from gps.utils.numerics import flush_denormals

    flush_denormals()  # before any torch kernel runs: its threads inherit the mode
    parser = argparse.ArgumentParser(prog="gps", description="Guided policy search for grasping.")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module, help_text) in _COMMANDS.items():
        sp = sub.add_parser(name, help=help_text)
        sp.set_defaults(_module=module)
        importlib.import_module(module).add_arguments(sp)
    args = parser.parse_args(argv)
    from gps.utils.config import ConfigError

    try:
        return int(importlib.import_module(args._module).run(args) or 0)
    except ConfigError as err:  # a bad config is the user's input: its message, no traceback
        print(f"gps {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
