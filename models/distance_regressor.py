"""Distance regressor that pretrains the conv layers (Beltran-Hernandez et al. §III-B, Fig. 2).

The regressor (the bottom of Fig. 2) shares the policy's conv trunk and learns to predict, from
one camera image, the 3-point encodings (Beltran-Hernandez et al. Fig. 3) of the gripper and of the
object's grasp posture: 18 numbers in metres. After training, its conv weights initialise the
policy (:meth:`models.cnn_policy.CNNPolicy.load_conv_from`), so the policy starts out knowing
where the gripper and the object are in the image.

Initialisation: Beltran-Hernandez et al. initialised the first conv layer from ImageNet
Inception-v3 weights. Those weights cannot be downloaded here, so every layer uses PyTorch's
default (Kaiming-uniform) initialisation and the regression pretraining alone shapes the
filters.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from models.conv import ConvTrunk, images_to_tensor

__all__ = ["DistanceRegressor", "train_regressor"]


class DistanceRegressor(nn.Module):
    """Conv trunk + spatial softmax + FC/ELU predicting gripper and object points.

    Beltran-Hernandez et al.'s head is "a fully connected layer followed by an ELU". Predictions
    are made in normalised units (targets standardised per number); an ELU *on the output*
    would bound them below at −1, i.e. one standard deviation under the mean, so here the ELU
    follows a hidden fully connected layer and a linear read-out gives the 18 numbers. The
    target mean and std are buffers, so :meth:`forward` returns metres.

    Args:
        filters: Filters per conv layer (must match the policy's to transfer them).
        hidden_units: Width of the FC + ELU layer.
        output_dim: Numbers predicted (18: gripper 3 points, then object 3 points).

    Shapes:
        input: (B, 3, H, W) float images in [0, 1].
        output: (B, output_dim) points in metres.
    """

    target_mean: torch.Tensor
    target_std: torch.Tensor

    def __init__(self, filters: int = 32, hidden_units: int = 64, output_dim: int = 18):
        super().__init__()
        self.trunk = ConvTrunk(filters)
        self.head = nn.Sequential(nn.Linear(self.trunk.out_features, hidden_units), nn.ELU(),
                                  nn.Linear(hidden_units, output_dim))
        self.register_buffer("target_mean", torch.zeros(output_dim))
        self.register_buffer("target_std", torch.ones(output_dim))

    def forward_normalized(self, image: torch.Tensor) -> torch.Tensor:
        """Standardised predictions (B, output_dim) of ``image`` (B, 3, H, W)."""
        return self.head(self.trunk(image))

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """Predicted points (B, output_dim) in metres of ``image`` (B, 3, H, W)."""
        return self.forward_normalized(image) * self.target_std + self.target_mean


def _point_error(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Sum over the batch of the mean Euclidean distance between 3-D points (B, 3k) in metres."""
    diff = (pred - target).reshape(pred.shape[0], -1, 3)
    return diff.norm(dim=-1).mean(dim=-1).sum()


def train_regressor(images: np.ndarray, targets: np.ndarray, epochs: int, batch_size: int = 32,
                    lr: float = 1e-3, seed: int = 0, val_fraction: float = 0.1,
                    progress: bool = True, filters: int = 32, patience: int = 0,
                    min_improvement: float = 0.0, device: str | torch.device = "cpu",
                    ) -> tuple[DistanceRegressor, dict[str, list[float]]]:
    """Train a :class:`DistanceRegressor`: images -> points (Beltran-Hernandez et al. §III-B).

    Targets are standardised with the training split's mean and std (stored in the model);
    the loss is the mean squared error of the standardised numbers. A random ``val_fraction``
    of the images is held out for validation. Same arguments, same model and history: the
    initialisation, split and batch order all follow ``seed`` (the global torch RNG is left
    as it was).

    With ``patience`` (and held-out images), training stops once the validation point error
    has not fallen by more than the share ``min_improvement`` for ``patience`` epochs, and
    the model returned holds the weights of the epoch with the lowest one (early stopping on
    a held-out set, Prechelt 1998, "Early stopping — but when?").

    Args:
        images: (N, H, W, 3) uint8 camera frames.
        targets: (N, D) points in metres, D a multiple of 3 (18 for gripper + object).
        epochs: Passes over the training split.
        batch_size: Images per Adam step.
        lr: Adam learning rate.
        seed: Seed of the initialisation, split and shuffling.
        val_fraction: Share of images held out (at least one image when > 0).
        progress: Show a tqdm bar over the epochs.
        filters: Filters per conv layer.
        patience: Epochs without progress in the validation error before training stops; 0:
            train all ``epochs``.
        min_improvement: Share by which an epoch must lower the validation error of the last
            epoch that progressed to count as progress (0: any decrease).
        device: Where the training runs (the model returned is on the CPU); the batch order
            does not depend on it.

    Returns:
        The trained model (eval mode) and its history: per epoch run ``train_loss`` and
        ``val_loss`` (standardised MSE) and ``train_error`` and ``val_error`` (mean distance
        between predicted and true points, metres), and ``best_epoch``, the index of the
        epoch whose weights are returned (the last without ``patience``). The ``val_*``
        lists are empty when nothing is held out.

    Raises:
        ValueError: Mismatched or malformed inputs.
    """
    n = len(images)
    if len(targets) != n or targets.ndim != 2 or targets.shape[1] % 3:
        raise ValueError(f"need images (N, H, W, 3) and targets (N, 3k); got "
                         f"{images.shape} and {targets.shape}")
    n_val = max(1, round(val_fraction * n)) if val_fraction > 0 else 0
    if n - n_val < 1:
        raise ValueError(f"no training images left: {n} images, val_fraction={val_fraction}")
    if patience < 0 or not 0.0 <= min_improvement < 1.0:
        raise ValueError(f"need patience >= 0 and 0 <= min_improvement < 1, got {patience} and "
                         f"{min_improvement}")
    order = np.random.default_rng(seed).permutation(n)
    val_idx, train_idx = order[:n_val], order[n_val:]
    pixels = torch.as_tensor(images)  # uint8 (N, H, W, 3); batches are converted on the fly
    y = torch.as_tensor(targets, dtype=torch.float32)

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = DistanceRegressor(filters=filters, output_dim=y.shape[1])
        generator = torch.Generator().manual_seed(seed)
    y_train = y[train_idx]
    model.target_mean.copy_(y_train.mean(dim=0))
    model.target_std.copy_(y_train.std(dim=0, correction=0).clamp_min(1e-6))
    model.to(device)
    y = y.to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    history: dict[str, list[float]] = {"train_loss": [], "val_loss": [], "train_error": [],
                                       "val_error": []}
    best: tuple[float, int, dict[str, torch.Tensor]] | None = None
    reference, progress_epoch = float("inf"), 0  # the error of the last epoch that progressed
    train_t = torch.as_tensor(train_idx)
    bar = tqdm(range(epochs), desc="pretrain regressor", unit="epoch",
               disable=None if progress else True)
    for _ in bar:
        model.train()
        loss_sum = error_sum = 0.0
        for batch in train_t[torch.randperm(len(train_t), generator=generator)].split(batch_size):
            target = y[batch.to(device)]
            pred = model.forward_normalized(images_to_tensor(pixels[batch]).to(device))
            loss = ((pred - (target - model.target_mean) / model.target_std) ** 2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            loss_sum += loss.item() * len(batch)
            with torch.no_grad():
                metres = pred * model.target_std + model.target_mean
                error_sum += float(_point_error(metres, target))
        history["train_loss"].append(loss_sum / len(train_idx))
        history["train_error"].append(error_sum / len(train_idx))
        if n_val:
            val_loss, val_error = _evaluate(model, pixels[val_idx], y[torch.as_tensor(val_idx)],
                                            batch_size)
            history["val_loss"].append(val_loss)
            history["val_error"].append(val_error)
            bar.set_postfix(val_cm=f"{100 * val_error:.2f}")
            epoch = len(history["val_error"]) - 1
            if patience:
                if best is None or val_error < best[0]:
                    best = (val_error, epoch, copy.deepcopy(model.state_dict()))
                if val_error < reference * (1.0 - min_improvement):
                    reference, progress_epoch = val_error, epoch
                elif epoch - progress_epoch >= patience:
                    break
    history["best_epoch"] = [len(history["train_loss"]) - 1 if best is None else best[1]]
    if best is not None:
        model.load_state_dict(best[2])
    model.to("cpu")
    model.eval()
    return model, history


@torch.no_grad()
def _evaluate(model: DistanceRegressor, pixels: torch.Tensor, y: torch.Tensor,
              batch_size: int) -> tuple[float, float]:
    """Standardised MSE and mean point distance (metres) of ``model`` on uint8 ``pixels``."""
    model.eval()
    loss_sum = error_sum = 0.0
    for images, target in zip(pixels.split(4 * batch_size), y.split(4 * batch_size),
                              strict=True):
        pred = model(images_to_tensor(images).to(target.device))
        loss_sum += float((((pred - target) / model.target_std) ** 2).mean()) * len(target)
        error_sum += float(_point_error(pred, target))
    return loss_sum / len(y), error_sum / len(y)
