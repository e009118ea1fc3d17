"""``gps pretrain``: generate the distance-regressor data set and pretrain the conv layers.

The library code is :mod:`pipelines.pretrain`; ``gps train`` calls it on its own when the
regressor is not cached yet.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

__all__ = ["add_arguments", "run"]

_DEFAULT_EPOCHS = 60
"""``pipelines.pretrain.DEFAULT_EPOCHS``, repeated so ``gps --help`` imports no torch."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``gps pretrain``."""
    parser.add_argument("--images", type=int, default=2000, help="data-set size (default 2000)")
    parser.add_argument("--epochs", type=int, default=_DEFAULT_EPOCHS,
                        help=f"training epochs (default {_DEFAULT_EPOCHS})")
    parser.add_argument("--seed", type=int, default=0, help="seed of the data and the training")
    parser.add_argument("--image-size", type=int, default=64, help="camera resolution (pixels)")
    parser.add_argument("--out", type=Path, default=None,
                        help="state-dict file (default: the cache used by `gps train`)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")


def run(args: argparse.Namespace) -> int:
    """Generate or load the data set, train the regressor, save it and print its errors."""
    from pipelines.pretrain.data import DistanceDataConfig
    from pipelines.pretrain.regressor import (
        pretrained_conv_path,
        save_regressor,
        train_distance_regressor,
    )

    data = DistanceDataConfig(images=args.images, image_size=args.image_size, seed=args.seed)
    start = time.perf_counter()
    model, history = train_distance_regressor(data, args.epochs, args.seed,
                                              progress=not args.no_progress)
    out = args.out or pretrained_conv_path(data, args.epochs, args.seed)
    save_regressor(model, out)
    train_cm, val_cm = 100 * history["train_error"][-1], 100 * history["val_error"][-1]
    print(f"distance regressor: {args.images} images of {args.image_size}x{args.image_size}, "
          f"{args.epochs} epochs, {time.perf_counter() - start:.0f} s")
    print(f"  mean point error: train {train_cm:.2f} cm, validation {val_cm:.2f} cm")
    print(f"  saved to {out}")
    return 0
