"""``gps pretrain [CONFIG] [--set key=value ...]``: the distance regressor of a run config.

The library code is :mod:`pipelines.pretrain`; ``gps train`` calls it on its own when the
regressor is not cached yet. This command trains (or finds in the cache) exactly the regressor
``gps train CONFIG`` would use, prints its held-out errors, and with ``--objects`` how well it
finds each object where the policy will meet it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from gps_cli.objects import object_list

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``gps pretrain``."""
    parser.add_argument("config", nargs="?", default="sphere_cylinder_cube",
                        help="the run config whose regressor to train (default "
                             "sphere_cylinder_cube); its policy.pretrain_* keys, camera and "
                             "seed set it")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value, e.g. policy.pretrain_epochs=30")
    parser.add_argument("--seed", type=int, help="override the config's seed")
    parser.add_argument("--out", type=Path, default=None,
                        help="state-dict file (default: the cache used by `gps train`)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    parser.add_argument("--retrain", action="store_true",
                        help="train again even if the cache holds this regressor")
    parser.add_argument("--objects", nargs="+", metavar="OBJECT",
                        help="also report how far the object estimate lies from each of these "
                             "objects (names, mesh/URDF files, folders or .txt lists of them), "
                             "placed over the config's region with the arm at its start, as "
                             "the policy first sees them")
    parser.add_argument("--trials", type=int, default=15,
                        help="placements per object for --objects (default 15)")


def run(args: argparse.Namespace) -> int:
    """Generate or load the data set, train the regressor, save it and print its errors."""
    import numpy as np

    from gps.utils.errors import InputError
    from pipelines.evaluation.tables import object_label
    from pipelines.pretrain.regressor import (
        load_regressor,
        localisation_errors,
        pretrained_conv_path,
        save_regressor,
        train_distance_regressor,
    )
    from pipelines.visuomotor.config import load_run_config

    config, _ = load_run_config(args.config, args.set, args.seed)
    if args.trials < 1:
        raise InputError(f"--trials must be >= 1, got {args.trials}")
    pretraining = config.pretraining
    data, targets = pretraining.data, pretraining.targets
    cached = pretrained_conv_path(pretraining)
    out = args.out or cached
    if cached.exists() and not args.retrain:
        model = load_regressor(cached)
        print(f"distance regressor ({targets}): cached at {cached} (--retrain to train again)")
        if out != cached:
            save_regressor(model, out)
    else:
        start = time.perf_counter()
        model, history = train_distance_regressor(pretraining, progress=not args.no_progress,
                                                  workers=config.workers)
        save_regressor(model, out)
        best = int(history["best_epoch"][0])
        train_cm, val_cm = 100 * history["train_error"][best], 100 * history["val_error"][best]
        cam = data.camera
        print(f"distance regressor ({targets}): {data.images} images of "
              f"{cam.width}x{cam.height}, {len(history['train_loss'])} epochs (best "
              f"{best + 1}), {time.perf_counter() - start:.0f} s")
        print(f"  mean point error: train {train_cm:.2f} cm, validation {val_cm:.2f} cm; "
              f"object points on held-out images {1000 * history['val_object_error'][0]:.1f} mm")
    print(f"  saved to {out}")
    if args.objects:
        errors = localisation_errors(model, config.world, object_list(args.objects, "--objects"),
                                     targets,
                                     config.placement.region, config.positions[0],
                                     args.trials, config.seed)
        print(f"object estimate error over the {100 * config.placement.region[0]:g} x "
              f"{100 * config.placement.region[1]:g} cm region ({args.trials} placements), mm:")
        for name, err in errors.items():
            mm = 1000 * err
            print(f"  {object_label(name):<18} mean {mm.mean():5.1f}  median "
                  f"{np.median(mm):5.1f}  max {mm.max():5.1f}")
        means = np.array([1000 * err.mean() for err in errors.values()])
        print(f"over the {len(means)} objects: median of the per-object means "
              f"{np.median(means):.1f} mm, worst {means.max():.1f} mm "
              f"({object_label(list(errors)[int(means.argmax())])})")
    return 0
