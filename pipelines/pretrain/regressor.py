"""Seed 002 §III-B pretraining: the distance regressor whose conv layers initialise the policy.

A CNN with the policy's conv layers learns to predict the gripper's and the object's 3-point
encodings from ~2000 simulated images (:mod:`pipelines.pretrain.data`); its conv weights then
initialise the policy (:meth:`models.cnn_policy.CNNPolicy.load_conv_from`). The training
pipeline calls :func:`load_or_train_regressor`, which caches the trained regressor on disk
keyed by every parameter, so the pretraining runs once per data set and setting.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import torch

from envs.cache import cache_dir
from gps.utils.io import atomic_torch_save
from models.distance_regressor import DistanceRegressor, train_regressor
from pipelines.pretrain.data import DistanceDataConfig, dataset_key, generate_distance_dataset

__all__ = ["DEFAULT_EPOCHS", "load_or_train_regressor", "load_regressor",
           "pretrained_conv_path", "save_regressor", "train_distance_regressor"]

DEFAULT_EPOCHS = 60
"""Epochs of the default pretraining. Measured on 2000 images at 64x64 (seed 0): validation
mean point error 3.3 cm after 30 epochs, 2.7 cm after 60 (gripper 4.6 cm, object 0.7 cm, vs
9.9 cm and 3.8 cm for predicting the mean), still falling slowly."""


def train_distance_regressor(data: DistanceDataConfig, epochs: int, seed: int,
                             progress: bool = True,
                             ) -> tuple[DistanceRegressor, dict[str, list[float]]]:
    """Generate (or load from the cache) ``data`` and train a regressor on it.

    Returns:
        The trained regressor and its history (see :func:`models.train_regressor`).
    """
    dataset = generate_distance_dataset(data, progress=progress)
    return train_regressor(dataset.images, dataset.labels.astype("float32"), epochs=epochs,
                           seed=seed, progress=progress)


def pretrained_conv_path(data: DistanceDataConfig, epochs: int, seed: int,
                         root: Path | None = None) -> Path:
    """Cache file of the regressor trained on ``data`` for ``epochs`` with ``seed``.

    Under ``root`` or ``cache_dir("pretrained")``; the name hashes the data set's key, the
    epochs and the seed.
    """
    spec = json.dumps({"data": dataset_key(data), "epochs": epochs, "seed": seed})
    key = hashlib.sha256(spec.encode()).hexdigest()[:16]
    return (root or cache_dir("pretrained")) / f"regressor-{key}.pt"


def load_or_train_regressor(data: DistanceDataConfig | None = None,
                            epochs: int = DEFAULT_EPOCHS, seed: int = 0,
                            progress: bool = True, root: Path | None = None) -> DistanceRegressor:
    """The pretrained regressor for these settings: loaded if cached, else trained and cached.

    Args:
        data: Data-set parameters (default: 2000 images at 64x64, seed 0).
        epochs: Training epochs.
        seed: Training seed.
        progress: Show progress bars while generating and training.
        root: Cache folder of the regressor (default ``cache_dir("pretrained")``).

    Returns:
        The regressor in eval mode; pass it to ``CNNPolicy.load_conv_from``.
    """
    data = data or DistanceDataConfig()
    path = pretrained_conv_path(data, epochs, seed, root)
    if path.exists():
        return load_regressor(path)
    model, _ = train_distance_regressor(data, epochs, seed, progress)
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
