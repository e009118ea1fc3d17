"""``gps bench [env|core|pretrain|train|tactile|all|efficiency|algorithms] [--json]``.

Speed benchmarks (as ratios from one run), the sample-efficiency comparison with PPO and SAC,
and the comparison of the registered GPS algorithms.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``gps bench``."""
    parser.add_argument("part", nargs="?", default="all",
                        choices=["env", "core", "pretrain", "train", "tactile", "all",
                                 "efficiency", "algorithms"],
                        help="which benchmark to run (default: all = env, core, pretrain, "
                             "train, tactile; efficiency trains GPS, PPO and SAC, algorithms every "
                             "registered GPS algorithm (and PPO, SAC): both take hours)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--image-size", type=int, default=64, help="camera resolution (env)")
    parser.add_argument("--full-meshes", action="store_true",
                        help="also time a frame with Baxter's full DAE meshes (env; slow)")
    parser.add_argument("--config", help="run config (train: default sphere_cylinder_cube; "
                                          "efficiency: default cylinder)")
    parser.add_argument("--sampling-workers", type=int, nargs="+", default=[1, 2], metavar="N",
                        help="sampling-worker counts to time the iteration with (train)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a value of the run config (train, efficiency)")
    parser.add_argument("--whole-run", action="store_true",
                        help="train: also train the config from an empty cache and again "
                             "warm, and report each run's phases (~7 min)")
    eff = parser.add_argument_group("efficiency")
    eff.add_argument("--budget-multiplier", type=float,
                     help="baselines get this many times GPS's environment steps (default: "
                          "10 efficiency, 20 algorithms)")
    eff.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    eff.add_argument("--algos", nargs="*", default=["ppo", "sac"],
                     choices=["ppo", "sac", "rlpd"],
                     help="baselines (algorithms: none with an empty list); rlpd is SAC with "
                          "the same seed's GPS stage-1 rollouts as prior data (Ball et al. "
                          "2023), which count in its budget")
    eff.add_argument("--preset", choices=["default", "zoo"],
                     help="baselines' hyperparameters: stable-baselines3's defaults or RL "
                          "Zoo's tuned ones (default: default efficiency, zoo algorithms)")
    eff.add_argument("--reward", choices=["cost", "shaped"],
                     help="baselines' reward: the cost of Beltran-Hernandez et al. or the dense "
                          "shaped one "
                          "(default: cost efficiency, shaped algorithms)")
    eff.add_argument("--gps-runs", type=Path, nargs="+",
                     help="finished GPS runs, one per seed (default: train them)")
    eff.add_argument("--window", type=int, default=5000,
                     help="baseline steps per point of the success curve")
    eff.add_argument("--workers", type=int, default=2,
                     help="processes at a time: trainings run side by side (default 2)")
    eff.add_argument("--out", type=Path,
                     help="output folder (default runs/efficiency, runs/algorithms)")
    eff.add_argument("--tensorboard", type=Path, metavar="DIR",
                     help="efficiency: the GPS runs' and the baselines' TensorBoard logs, "
                          "side by side in DIR")
    alg = parser.add_argument_group("algorithms")
    alg.add_argument("--tasks", nargs="+", default=["cylinder", "sphere_cylinder_cube"],
                     metavar="CONFIG", help="run configs to train on (baselines: the first)")
    alg.add_argument("--gps-algorithms", nargs="+", metavar="NAME",
                     help="registered algorithms to compare (default: all)")
    alg.add_argument("--baseline-seeds", type=int, nargs="+",
                     help="seeds of the baselines (default: --seeds)")
    alg.add_argument("--baseline-set", action="append", default=[], metavar="KEY=VALUE",
                     help="override a baseline hyperparameter (a keyword of SB3's PPO/SAC or "
                          "of RLPD; dotted keys reach into dicts, e.g. "
                          "policy_kwargs.n_critics=2; values are YAML); each setting is its "
                          "own row")
    alg.add_argument("--baseline-steps", type=int,
                     help="baselines' environment steps (default: --budget-multiplier times "
                          "the most a GPS run of the first task used)")


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmarks and print their figures."""
    result: dict[str, dict] = {}
    if args.part in ("env", "all"):
        from envs.benchmark import run_env

        result["env"] = run_env(image_size=args.image_size, full_meshes=args.full_meshes)
    if args.part in ("core", "all"):
        from gps_cli.bench_core import run_core

        result["core"] = run_core()
    if args.part in ("pretrain", "all"):
        from gps_cli.bench_pretrain import run_pretrain

        result["pretrain"] = run_pretrain(args.config or "sphere_cylinder_cube",
                                          overrides=tuple(args.set))
    if args.part in ("train", "all"):
        from gps_cli.bench_train import run_train

        result["train"] = run_train(args.config or "sphere_cylinder_cube",
                                    tuple(args.sampling_workers), tuple(args.set))
        if args.whole_run:
            from gps_cli.bench_train import run_whole

            result["train"]["whole_run"] = run_whole(args.config or "sphere_cylinder_cube",
                                                     tuple(args.set))
    if args.part in ("tactile", "all"):
        from gps_cli.bench_tactile import run_tactile

        result["tactile"] = run_tactile()
    if args.part == "efficiency":
        from pipelines.baselines import run_efficiency
        from pipelines.sweep.backends import make_backend

        result["efficiency"] = run_efficiency(
            args.config or "cylinder", args.seeds, args.algos, args.budget_multiplier or 10.0,
            args.out or Path("runs/efficiency"), make_backend("local", args.workers),
            args.gps_runs, args.window, tuple(args.set), args.preset or "default",
            args.reward or "cost", args.tensorboard)
    if args.part == "algorithms":
        from gps.algorithms import algorithm_names
        from gps.utils.config import apply_overrides
        from pipelines.baselines.algorithms import run_algorithms
        from pipelines.sweep.backends import make_backend

        out_dir = args.out or Path("runs/algorithms")
        rows = run_algorithms(
            args.tasks, args.gps_algorithms or algorithm_names(), args.seeds, out_dir,
            make_backend("local", args.workers), tuple(args.set), tuple(args.algos),
            args.budget_multiplier or 20.0, args.preset or "zoo", args.reward or "shaped",
            args.baseline_seeds, args.window, args.baseline_steps,
            apply_overrides({}, args.baseline_set, "--baseline-set"))
        if not args.json:  # the table, as written to algorithms.md
            print((out_dir / "algorithms.md").read_text(), end="")
            return 0
        result["algorithms"] = {f"{r['task']} {r['method']}": r for r in rows}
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
