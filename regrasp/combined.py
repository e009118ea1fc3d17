"""The combined regrasp policy: general grasp model, transfer set and distilled network.

The general grasp model (dictionary, SVM, 20-component PCA) is fitted on the union of the
training objects' data sets, so one feature space serves every object, the novel one
included. The transfer set (seed 000 §3.3) takes each training object's failed grasps (of its
training data set, or of the larger collection ``distill.transfer_data`` names): the input is
their general 20-D PCA features, the target the object's linear policy's correction (its mean
weights on its own 5 PCA features).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from gps.utils.io import atomic_torch_save
from regrasp.config import RegraspConfig
from regrasp.data import GraspDataset, load_dataset
from regrasp.distill import TanhNet, fit_adam, fit_lm, fit_standardized, split_transfer_set
from regrasp.model import GraspModel
from regrasp.train import TrainedObject, fitted_model

__all__ = ["CombinedPolicy", "distill", "load_combined", "save_combined", "transfer_set"]


@dataclass
class CombinedPolicy:
    """The general grasp model and the network (20 PCA features → 6-D correction)."""

    model: GraspModel
    net: TanhNet
    report: dict[str, float]
    """Fit figures: per fitter its test MSE, steps and seconds; the transfer set size."""

    def correction(self, phi: np.ndarray) -> np.ndarray:
        """Corrections (N, 6) for general PCA features (N, 20)."""
        return self.net(phi)


def transfer_set(trained: dict[str, TrainedObject], datasets: dict[str, GraspDataset],
                 general: GraspModel) -> tuple[np.ndarray, np.ndarray]:
    """Inputs (n, 20) and target corrections (n, 6) from every object's failed grasps."""
    X, Y = [], []
    for name, obj in trained.items():
        tactile = datasets[name].tactile[~datasets[name].success]
        own = obj.model.encode(tactile)[1]
        X.append(general.encode(tactile)[1])
        Y.append(obj.correction(own))
    return np.concatenate(X), np.concatenate(Y)


def distill(trained: dict[str, TrainedObject], data_root: Path, config: RegraspConfig,
            ) -> CombinedPolicy:
    """Fit the general model, build the transfer set and fit both fitters; keep one.

    Returns:
        The combined policy with the network of ``config.distill.fitter``.
    """
    cfg = config.distill
    datasets = {name: load_dataset(Path(data_root) / cfg.transfer_data.get(name, name))
                for name in trained}
    general = fitted_model([Path(data_root) / n for n in trained], config, Path(data_root))
    X, Y = transfer_set(trained, datasets, general)
    split = split_transfer_set(X, Y, cfg, seed=config.seed)
    report: dict[str, float] = {"examples": float(len(X)), "test": float(len(split.X_test)),
                                "target_ms": float(np.mean(split.Y_test**2))}
    nets = {}
    for name, fitter in (("adam", fit_adam), ("lm", fit_lm)):
        start = time.perf_counter()
        if cfg.standardize_targets:
            nets[name], steps = fit_standardized(fitter, split, cfg, seed=config.seed)
        else:
            nets[name], steps = fitter(split, cfg, seed=config.seed)
        report[f"{name}_seconds"] = time.perf_counter() - start
        report[f"{name}_steps"] = float(steps)
        test_se = (nets[name](split.X_test) - split.Y_test)**2
        report[f"{name}_test_mse"] = float(np.mean(test_se))
        report[f"{name}_test_r2"] = float(np.mean(1.0 - test_se.mean(axis=0)
                                                  / split.Y_test.var(axis=0)))
        report[f"{name}_train_mse"] = float(np.mean((nets[name](split.X_train)
                                                     - split.Y_train)**2))
    return CombinedPolicy(general, nets[cfg.fitter], report)


def save_combined(policy: CombinedPolicy, path: Path) -> None:
    """Write atomically (plain tensors, ``weights_only`` loadable)."""
    atomic_torch_save(path, {"model": policy.model.state_dict(), "net": policy.net.state_dict(),
                             "report": dict(policy.report)})


def load_combined(path: Path, config: RegraspConfig) -> CombinedPolicy:
    """Read what :func:`save_combined` wrote."""
    state: dict[str, Any] = torch.load(path, weights_only=True)
    return CombinedPolicy(GraspModel.from_state_dict(state["model"], config.features),
                          TanhNet.from_state_dict(state["net"]), dict(state["report"]))
