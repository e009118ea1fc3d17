"""``gps bench pretrain``: the regressor's data set and training against their bare parts.

Every figure is a ratio measured in one run (this machine is noisy), the two sides
interleaved in blocks so that a drift in the machine's load hits both alike:

- ``image_vs_frame``: one data-set image (scene posed, arm drawn by IK, frame rendered,
  labels read) over a bare camera frame of the same world.
- ``workers_speedup``: a data set rendered by 1 process over the same data set rendered by
  ``workers`` processes (worker start-up included, as a run pays it).
- ``training_vs_bare``: the regressor's training (:func:`models.train_regressor`, batches
  drawn, converted and checked against the validation images) over the bare forward +
  backward + Adam step of the same network on one fixed batch, same batch size and threads.
"""

from __future__ import annotations

import dataclasses
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from gps.utils.timing import throughput

__all__ = ["run_pretrain"]


def _bare_images_per_s(images: np.ndarray, targets: np.ndarray, batch: int,
                       steps: int) -> float:
    from models.conv import images_to_tensor
    from models.distance_regressor import DistanceRegressor

    net = DistanceRegressor(output_dim=targets.shape[1]).train()
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    x, y = images_to_tensor(images[:batch]), torch.as_tensor(targets[:batch])

    def step() -> None:
        loss = ((net.forward_normalized(x) - y) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    return throughput(step, steps, batch, warmup=3)


def run_pretrain(config_name: str = "sphere_cylinder_cube", images: int = 2000,
                 workers: int = 2, overrides: tuple[str, ...] = (),
                 blocks: int = 5) -> dict[str, Any]:
    """Measure the pretraining benchmark; returns its figures (see the module docstring)."""
    from gps.utils.numerics import flush_denormals
    from models.distance_regressor import train_regressor
    from pipelines.pretrain.data import generate_distance_dataset, make_world, render_chunk
    from pipelines.visuomotor.config import load_run_config

    flush_denormals()
    config, _ = load_run_config(config_name, list(overrides))
    data = dataclasses.replace(config.pretraining.data, images=images)
    results: dict[str, Any] = {"config": config_name, "images": images, "workers": workers,
                               "torch_threads": torch.get_num_threads()}

    timed = dataclasses.replace(data, images=data.chunk_size * (blocks + 1))
    world = make_world(timed)
    try:
        render_chunk(timed, 0, world)  # loads every object of the pool once
        per_image, per_frame = [], []
        n = timed.chunk_size
        for block in range(blocks):
            start = time.perf_counter()
            render_chunk(timed, 1 + block, world)
            per_image.append((time.perf_counter() - start) / n)
            start = time.perf_counter()
            for _ in range(n):
                world.render()
            per_frame.append((time.perf_counter() - start) / n)
    finally:
        world.close()
    image_ms, frame_ms = 1e3 * statistics.median(per_image), 1e3 * statistics.median(per_frame)
    results.update(image_ms=round(image_ms, 2), frame_ms=round(frame_ms, 2),
                   image_vs_frame=round(image_ms / frame_ms, 2))

    times: dict[int, list[float]] = {1: [], workers: []}
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(2):
            for count in (1, workers) if repeat == 0 else (workers, 1):
                start = time.perf_counter()
                dataset = generate_distance_dataset(data, Path(tmp) / f"{repeat}-{count}",
                                                    progress=False, workers=count)
                times[count].append(time.perf_counter() - start)
    results.update(dataset_s={str(k): round(min(v), 2) for k, v in times.items()},
                   workers_speedup=round(min(times[1]) / min(times[workers]), 2))

    targets = dataset.labels[:, 9:].astype("float32")
    batch, epochs = 32, 2
    train_rate, bare_rate = [], []
    for _ in range(3):
        bare_rate.append(_bare_images_per_s(dataset.images, targets, batch, steps=30))
        start = time.perf_counter()
        train_regressor(dataset.images, targets, epochs=epochs, batch_size=batch,
                        progress=False)
        n_train = len(dataset.images) - max(1, round(0.1 * len(dataset.images)))
        train_rate.append(epochs * n_train / (time.perf_counter() - start))
    train, bare = statistics.median(train_rate), statistics.median(bare_rate)
    results.update(training_images_per_s=round(train, 1), bare_images_per_s=round(bare, 1),
                   training_vs_bare=round(train / bare, 3))
    return results
