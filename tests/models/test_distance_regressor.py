import numpy as np
import pytest
import torch

from models.distance_regressor import DistanceRegressor, train_regressor


def square_images(n: int, size: int = 32, side: int = 5, seed: int = 0):
    """Dark images with one bright square at a random place; target = its centre (3 numbers)."""
    rng = np.random.default_rng(seed)
    images = np.full((n, size, size, 3), 20, dtype=np.uint8)
    corners = rng.integers(0, size - side + 1, size=(n, 2))
    for image, (row, col) in zip(images, corners, strict=True):
        image[row:row + side, col:col + side] = (255, 230, 200)
    centre = corners + (side - 1) / 2
    targets = np.column_stack([0.01 * centre[:, 1], 0.01 * centre[:, 0], np.full(n, 0.3)])
    return images, targets.astype(np.float32)


def test_regressor_learns_the_position_of_a_square():
    images, targets = square_images(384)
    model, history = train_regressor(images, targets, epochs=12, seed=0, val_fraction=0.2,
                                     progress=False)
    assert len(history["train_loss"]) == len(history["val_error"]) == 12
    # error of predicting the mean (standardised MSE of the mean predictor is 1)
    baseline = float(np.linalg.norm(targets - targets.mean(axis=0), axis=1).mean())
    assert history["val_error"][-1] < 0.3 * baseline
    assert history["val_loss"][-1] < 0.1
    # forward() is in the targets' units (metres), thanks to the stored mean and std
    x = torch.as_tensor(images[:8]).permute(0, 3, 1, 2).float() / 255
    with torch.no_grad():
        error = np.abs(model(x).numpy() - targets[:8]).mean()
    assert error < 0.3 * baseline


def test_training_is_deterministic_under_a_seed():
    images, targets = square_images(64, seed=1)
    _, h1 = train_regressor(images, targets, epochs=2, batch_size=16, seed=3, progress=False)
    m2, h2 = train_regressor(images, targets, epochs=2, batch_size=16, seed=3, progress=False)
    m3, h3 = train_regressor(images, targets, epochs=2, batch_size=16, seed=4, progress=False)
    assert h1 == h2
    assert h1 != h3


def test_regressor_output_is_in_metres_via_buffers():
    model = DistanceRegressor(output_dim=6)
    with torch.no_grad():
        model.target_mean.fill_(2.0)
        model.target_std.fill_(0.5)
    x = torch.rand(3, 3, 32, 32)
    torch.testing.assert_close(model(x), model.forward_normalized(x) * 0.5 + 2.0)
    assert set(model.state_dict()) >= {"target_mean", "target_std"}


def test_train_regressor_rejects_bad_shapes():
    images, targets = square_images(10)
    with pytest.raises(ValueError, match="targets"):
        train_regressor(images, targets[:, :2], epochs=1, progress=False)
    with pytest.raises(ValueError, match="no training images"):
        train_regressor(images, targets, epochs=1, val_fraction=1.0, progress=False)


def test_early_stopping_keeps_the_best_epoch_and_stops_after_the_patience():
    images, targets = square_images(96, seed=2)
    model, history = train_regressor(images, targets, epochs=60, batch_size=16, seed=1,
                                     val_fraction=0.25, lr=3e-3, progress=False, patience=2)
    errors = history["val_error"]
    best = int(history["best_epoch"][0])
    assert len(errors) < 60 and best == int(np.argmin(errors))
    assert len(errors) == best + 3  # two epochs without a lower error, then it stopped
    val = np.random.default_rng(1).permutation(96)[:24]  # train_regressor's held-out split
    x = torch.as_tensor(images[val]).permute(0, 3, 1, 2).float() / 255
    with torch.no_grad():
        pred = model(x).numpy()
    error = np.linalg.norm((pred - targets[val]).reshape(-1, 1, 3), axis=2).mean()
    assert error == pytest.approx(errors[best], rel=1e-5)  # the best epoch's weights


def test_progress_must_beat_the_minimum_improvement():
    images, targets = square_images(96, seed=2)
    kwargs = dict(epochs=60, batch_size=16, seed=1, val_fraction=0.25, lr=3e-3, progress=False,
                  patience=2)
    _, strict = train_regressor(images, targets, **kwargs)
    _, coarse = train_regressor(images, targets, min_improvement=0.2, **kwargs)
    errors = coarse["val_error"]
    assert errors == strict["val_error"][:len(errors)]  # the same epochs, stopped sooner
    assert len(errors) < len(strict["val_error"])
    progress = [0]  # epochs that lowered the last progressing one's error by over 20 %
    for epoch, error in enumerate(errors[1:], start=1):
        if error < 0.8 * errors[progress[-1]]:
            progress.append(epoch)
    assert len(errors) == progress[-1] + 3
    assert int(coarse["best_epoch"][0]) == int(np.argmin(errors))
