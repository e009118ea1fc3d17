"""Beltran-Hernandez et al. §III-B pretraining: the regressor whose conv layers start the policy.

A CNN with the policy's conv layers learns to predict the gripper's and the object's 3-point
encodings from ~2000 simulated images (:mod:`pipelines.pretrain.data`); its conv weights then
initialise the policy (:meth:`models.cnn_policy.CNNPolicy.load_conv_from`). The training
pipeline calls :func:`load_or_train_regressor`, which caches the trained regressor on disk
keyed by every parameter, so the pretraining runs once per data set and setting.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from envs.cache import cache_dir
from envs.config import ConditionConfig, WorldConfig
from envs.world import GraspWorld
from gps.utils.io import atomic_torch_save
from gps.utils.keys import content_key
from gps.utils.log import log_line
from gps.utils.numerics import resolve_device
from models.conv import images_to_tensor
from models.distance_regressor import DistanceRegressor, train_regressor
from pipelines.pretrain.data import (
    DistanceDataConfig,
    DistanceDataset,
    dataset_key,
    generate_distance_dataset,
)

__all__ = ["DEFAULT_EPOCHS", "OBJECT_ROWS", "TARGETS", "Pretraining", "load_or_train_regressor",
           "load_regressor", "localisation_errors", "pretrained_conv_path",
           "regression_targets", "save_regressor", "train_distance_regressor"]

DEFAULT_EPOCHS = 60
"""Most epochs of the default pretraining."""

TARGETS = ("gripper_object", "object", "object_relative")
"""What the regressor predicts from an image: ``gripper_object``, the gripper's and the
object's 3-point encodings (Beltran-Hernandez et al. §III-B); ``object``, the object's alone;
and ``object_relative``, the object's, the object's minus the gripper's, and the gripper's."""


OBJECT_ROWS = {"gripper_object": slice(9, 18), "object": slice(0, 9),
               "object_relative": slice(0, 9)}
"""Which of a regressor's outputs are the object's posture points, per target set."""


def regression_targets(labels: np.ndarray, targets: str) -> np.ndarray:
    """The regression targets (N, 3k) of data-set labels (N, 18) [gripper 9 | object 9].

    Raises:
        ValueError: An unknown target set (see :data:`TARGETS`).
    """
    gripper, obj = labels[:, :9], labels[:, 9:18]
    if targets == "gripper_object":
        return labels[:, :18]
    if targets == "object":
        return obj
    if targets == "object_relative":
        return np.concatenate([obj, obj - gripper, gripper], axis=1)
    raise ValueError(f"unknown regression targets {targets!r}; expected one of {TARGETS}")


@dataclass(frozen=True)
class Pretraining:
    """One regressor pretraining: its data set and how it is trained (all of it keys the cache)."""

    data: DistanceDataConfig
    """The data set."""
    epochs: int = DEFAULT_EPOCHS
    """Most training epochs."""
    seed: int = 0
    """Seed of the initialisation, the validation split and the batch order."""
    targets: str = "gripper_object"
    """What the regressor predicts (see :data:`TARGETS`)."""
    patience: int = 0
    """Stop after this many epochs without progress in the validation error, and keep the
    best epoch's weights (see :func:`models.train_regressor`); 0: train all ``epochs``."""
    min_improvement: float = 0.0
    """Share by which the validation error must fall to count as progress."""
    device: str = "auto"
    """Where the training runs (:func:`gps.utils.numerics.resolve_device`); not part of the
    cache key."""


def train_distance_regressor(pretraining: Pretraining, progress: bool = True, workers: int = 1,
                             timings: dict[str, float] | None = None,
                             ) -> tuple[DistanceRegressor, dict[str, list[float]]]:
    """Generate (or load from the cache) the data set and train a regressor on it.

    ``workers`` processes render the data set's missing chunks (the data do not depend on it).
    ``timings``, if given, receives the seconds of each part (``dataset_s``, ``regressor_s``).

    Returns:
        The trained regressor and its history (see :func:`models.train_regressor`); the
        history's ``val_object_error`` holds the mean distance (metres) of the predicted to
        the true object points on the held-out images for the weights returned.
    """
    p = pretraining
    tic = time.perf_counter()
    dataset = generate_distance_dataset(p.data, progress=progress, workers=workers)
    rendered = time.perf_counter()
    log_line(f"distance regressor: training up to {p.epochs} epochs on {len(dataset.images)} "
             f"images ({p.targets} targets"
             + (f", stopping after {p.patience} without progress)" if p.patience else ")"))
    y = regression_targets(dataset.labels, p.targets).astype("float32")
    model, history = train_regressor(dataset.images, y, epochs=p.epochs, seed=p.seed,
                                     progress=progress, patience=p.patience,
                                     min_improvement=p.min_improvement,
                                     device=resolve_device(p.device))
    history["val_object_error"] = [_object_error(model, dataset, p.targets, p.seed)]
    if timings is not None:
        timings.update(dataset_s=rendered - tic, regressor_s=time.perf_counter() - rendered)
    return model, history


def _object_error(model: DistanceRegressor, dataset: DistanceDataset, targets: str,
                  seed: int) -> float:
    """Mean held-out distance of the predicted object points, metres.

    The held-out images are those of :func:`models.distance_regressor.train_regressor`.
    """
    n = len(dataset.images)
    val = np.random.default_rng(seed).permutation(n)[:max(1, round(0.1 * n))]
    with torch.no_grad():
        pred = model(images_to_tensor(dataset.images[val])).numpy()
    diff = (pred[:, OBJECT_ROWS[targets]] - dataset.labels[val, 9:18]).reshape(-1, 3, 3)
    return float(np.linalg.norm(diff, axis=2).mean())


def pretrained_conv_path(pretraining: Pretraining, root: Path | None = None) -> Path:
    """Cache file of the regressor of ``pretraining``.

    Under ``root`` or ``cache_dir("pretrained")``; the name hashes the data set's key and
    every training setting.
    """
    p = pretraining
    settings = {"data": dataset_key(p.data), "epochs": p.epochs, "seed": p.seed,
                "targets": p.targets}
    if p.patience:
        settings.update(patience=p.patience, min_improvement=p.min_improvement)
    return (root or cache_dir("pretrained")) / f"regressor-{content_key(settings)}.pt"


def load_or_train_regressor(pretraining: Pretraining | None = None, progress: bool = True,
                            root: Path | None = None, workers: int = 1,
                            timings: dict[str, float] | None = None) -> DistanceRegressor:
    """The regressor of ``pretraining``: loaded if cached, else trained and cached.

    Args:
        pretraining: Data set and training (default: 2000 images at 64x64, seed 0).
        progress: Show progress bars while generating and training.
        root: Cache folder of the regressor (default ``cache_dir("pretrained")``).
        workers: Processes that render the data set if it is not cached.
        timings: Receives the seconds of the data set and the training when they run
            (see :func:`train_distance_regressor`).

    Returns:
        The regressor in eval mode; pass it to ``CNNPolicy.load_conv_from``.
    """
    pretraining = pretraining or Pretraining(DistanceDataConfig())
    path = pretrained_conv_path(pretraining, root)
    if path.exists():
        return load_regressor(path)
    tic = time.perf_counter()
    model, history = train_distance_regressor(pretraining, progress, workers, timings)
    epochs = len(history["train_loss"])
    log_line(f"distance regressor: held-out object error "
             f"{1000 * history['val_object_error'][-1]:.1f} mm after {epochs} epochs "
             f"(best {int(history['best_epoch'][0]) + 1}); {time.perf_counter() - tic:.0f} s with "
             f"the data set; saved to {path}")
    save_regressor(model, path)
    return model


def save_regressor(model: DistanceRegressor, path: Path) -> Path:
    """Write ``model``'s state dict to ``path`` atomically; returns ``path``."""
    return atomic_torch_save(path, model.state_dict())


def load_regressor(path: Path) -> DistanceRegressor:
    """A :class:`DistanceRegressor` (eval mode) from a state dict saved by :func:`save_regressor`.

    The layer sizes are read from the tensors' shapes; only tensors are unpickled.
    """
    state = torch.load(path, map_location="cpu", weights_only=True)
    model = DistanceRegressor(filters=state["trunk.conv1.weight"].shape[0],
                              hidden_units=state["head.0.weight"].shape[0],
                              output_dim=state["head.2.weight"].shape[0])
    model.load_state_dict(state)
    return model.eval()


def localisation_errors(model: DistanceRegressor, world: WorldConfig, objects: list[str],
                        targets: str, region: tuple[float, float],
                        centre: tuple[float, float] = (0.68, -0.50), trials: int = 15,
                        seed: int = 0) -> dict[str, np.ndarray]:
    """How far the regressor's object estimate lies from each object, as a policy sees it.

    Each trial places the object uniformly in the ``region`` (side lengths x, y, metres)
    around ``centre``, with the arm at its start pose, renders the frame and compares the
    estimated posture points with the true ones (mean over the 3 points).

    Returns:
        Per object the ``trials`` errors, metres.
    """
    rng = np.random.default_rng(seed)
    sim = GraspWorld(world, [ConditionConfig(objects[0])])
    errors: dict[str, np.ndarray] = {}
    try:
        for name in objects:
            errs = []
            for _ in range(trials):
                dx, dy = rng.uniform(-0.5, 0.5, 2) * np.asarray(region)
                sim.set_condition(0, ConditionConfig(name, position=(centre[0] + dx,
                                                                     centre[1] + dy)))
                sim.reset(0)
                with torch.no_grad():
                    pred = model(images_to_tensor(sim.render()[None])).numpy()[0]
                diff = (pred[OBJECT_ROWS[targets]] - sim.target_points).reshape(3, 3)
                errs.append(float(np.linalg.norm(diff, axis=1).mean()))
            errors[name] = np.array(errs)
    finally:
        sim.close()
    return errors
