"""The combined regrasp policy: general grasp model, transfer set and distilled network.

The general grasp model (dictionary, SVM, 20-component PCA) is fitted on the union of the
training objects' data sets, so one feature space serves every object, the novel one
included. The transfer set (seed 000 §3.3) takes each training object's failed grasps (of its
training data set, or of the larger collection ``distill.transfer_data`` names). The input is
their general 20-D PCA features (then ``distill.modalities``' PCA, when set). The target is
the object's linear policy's correction (its mean weights on its own 5 PCA features), or
with ``distill.targets: undo`` the exact undo of the grasp's error that only the simulator
knows (a privileged teacher, not the seed's), or with ``search`` each grasp's own local
search around its teacher (:mod:`regrasp.search`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from gps.utils.io import atomic_torch_save
from regrasp.config import DistillConfig, RegraspConfig
from regrasp.data import GraspDataset, load_dataset
from regrasp.distill import TanhNet, fit_adam, fit_lm, fit_standardized, split_transfer_set
from regrasp.model import GraspModel, modality_frames
from regrasp.probe import partial_undo, undo_adjustment
from regrasp.runner import GENERAL
from regrasp.search import load_search, merge_searches, search_targets
from regrasp.train import TrainedObject, fitted_model

__all__ = ["GENERAL", "CombinedPolicy", "distill", "general_model", "load_combined",
           "network_inputs", "save_combined", "teacher_key", "transfer_set"]


def teacher_key(name: str) -> str:
    """Name of teacher ``name``'s own features among a grasp's per-model features."""
    return f"teacher:{name}"


@dataclass
class CombinedPolicy:
    """The general grasp model and the network (20 PCA features [+ k] → 6-D correction).

    With ``teachers`` (``distill.teacher_inputs``) the network also reads, after the 20
    general features, the first ``teacher_components`` policy inputs of each teacher's own
    grasp model: feature extractors that apply to any grasp, the novel object's too.
    """

    model: GraspModel
    net: TanhNet
    report: dict[str, float]
    """Fit figures: per fitter its test MSE, steps and seconds; the transfer set size."""
    teachers: dict[str, GraspModel] = field(default_factory=dict)
    """Grasp models of the teachers whose inputs the network reads; empty: the seed's net."""
    teacher_components: int = 0
    """Inputs read from each teacher's model."""

    def models(self) -> dict[str, GraspModel]:
        """Every grasp model the network reads, under the names :meth:`correction` expects."""
        return {GENERAL: self.model, **{teacher_key(n): m for n, m in self.teachers.items()}}

    def correction(self, phi: dict[str, np.ndarray]) -> np.ndarray:
        """Corrections (N, 6) for each model's PCA features (N, C), keyed as :meth:`models`."""
        return self.net(network_inputs(phi, list(self.teachers), self.teacher_components))

    def correct(self, tactile: np.ndarray, others: dict[str, np.ndarray] | None = None
                ) -> np.ndarray:
        """Corrections (N, 6) for sensing windows' tactile images (N, T, 7, 8).

        ``others``: the windows' other modalities (:func:`~regrasp.model.modality_frames`),
        needed when a model the network reads has them among its features (the general one
        with ``distill.modalities``, a teacher's with its ``reps.modalities``).
        """
        return self.correction({m: model.encode(tactile, others=others)[1]
                                for m, model in self.models().items()})


def network_inputs(phi: dict[str, np.ndarray], teachers: list[str], components: int
                   ) -> np.ndarray:
    """The general features, then each teacher's first ``components`` ones: (N, 20 + t·k)."""
    return np.hstack([phi[GENERAL]] + [phi[teacher_key(n)][:, :components] for n in teachers])


def transfer_set(trained: dict[str, TrainedObject], datasets: dict[str, GraspDataset],
                 general: GraspModel, teacher_components: int = 0, targets: str = "teachers",
                 undo_dims: tuple[int, ...] = (0, 1, 2, 3, 4, 5),
                 searched: dict[str, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Inputs (n, 20 + t·k) and target corrections (n, 6) from every object's failed grasps.

    Args:
        trained: The teachers by object; unused (may be empty) with ``targets="undo"`` or
            ``"search"`` (and no ``teacher_components``).
        datasets: Per training object, the data set whose failed grasps are the examples.
        general: The general grasp model, whose 20 PCA features are the inputs.
        teacher_components: k > 0: the inputs also hold every teacher's first k features.
        targets: ``teachers``: the grasp's own object's policy on its own features (seed 000
            §3.3); ``undo``: the exact undo of the grasp's error (privileged, simulation
            only); ``mixed``: the undo's ``undo_dims``, the teachers' others; ``search``:
            ``searched``.
        undo_dims: Indices of the undo's components kept (``undo``, ``mixed``); with
            ``undo`` the others are zero.
        searched: Per object, its failed grasps' local-search targets (n, 6), in order
            (:func:`~regrasp.search.search_targets`; ``targets="search"``).
    """
    teachers = list(trained) if teacher_components else []
    X, Y = [], []
    for name, data in datasets.items():
        failed = ~data.success
        tactile, others = data.tactile[failed], modality_frames(data, failed)
        phi = {GENERAL: general.encode(tactile, others=others)[1]}
        for t in teachers:
            phi[teacher_key(t)] = trained[t].model.encode(tactile, others=others)[1]
        X.append(network_inputs(phi, teachers, teacher_components))
        if targets == "undo":
            Y.append(partial_undo(data.offset[failed], undo_dims))
            continue
        if targets == "search":
            assert searched is not None, "targets='search' needs the searched targets"
            Y.append(searched[name])
            continue
        own = (phi[teacher_key(name)] if teachers
               else trained[name].model.encode(tactile, others=others)[1])
        taught = trained[name].correction(own)
        if targets == "mixed":
            kept = list(undo_dims)
            taught[:, kept] = undo_adjustment(data.offset[failed])[:, kept]
        Y.append(taught)
    return np.concatenate(X), np.concatenate(Y)


def general_model(config: RegraspConfig, data_root: Path) -> GraspModel:
    """The general grasp model: fitted on every training object's data set (cached there).

    With ``distill.modalities`` its features end with those modalities' PCA, which the
    network then reads after the 20 tactile ones.
    """
    cfg = config.distill
    return fitted_model([data_root / n for n in cfg.training_objects], config, data_root,
                        cfg.modalities, cfg.modality_components)


def distill(trained: dict[str, TrainedObject], data_root: Path, config: RegraspConfig,
            ) -> CombinedPolicy:
    """Fit the general model, build the transfer set and fit both fitters; keep one.

    With ``distill.ensemble`` K > 1 this is done K times (seeds ``distill.seed`` + i, each
    its own split and initial weights) and the kept networks are averaged into one.

    Args:
        trained: Every ``config.distill.training_objects``' teacher; may be empty with
            ``distill.targets: undo`` or ``search``.
        data_root: Folder of the objects' data sets.
        config: Run config (``distill`` above all).

    Returns:
        The combined policy with the network of ``config.distill.fitter``.

    Raises:
        ValueError: A training object has no teacher and the targets are the teachers'.
    """
    cfg = config.distill
    missing = [n for n in cfg.training_objects if n not in trained]
    if cfg.uses_teachers and missing:
        raise ValueError(f"distill.targets: {cfg.targets} needs the trained policies of "
                         f"{missing}")
    datasets = {name: load_dataset(Path(data_root) / cfg.transfer_data.get(name, name))
                for name in cfg.training_objects}
    general = general_model(config, Path(data_root))
    k = config.reps.components if cfg.teacher_inputs else 0
    searched = None
    if cfg.targets == "search":
        centre = load_combined(Path(cfg.search_centre), config) if cfg.search_centre else None
        searched = {}
        for name, data in datasets.items():
            failed = ~data.success
            result = merge_searches([load_search(Path(data_root) / f / name, data.offset[failed])
                                     for f in cfg.search_data])
            prior = (centre.correct(data.tactile[failed], modality_frames(data, failed))
                     if centre else None)
            searched[name] = search_targets(result, config.search.std, prior)
    X, Y = transfer_set(trained, datasets, general, k, cfg.targets, cfg.undo_dims, searched)
    # the undo's components left out are zero by definition: the net is not fitted to them
    fitted = list(cfg.undo_dims) if cfg.targets == "undo" else list(range(Y.shape[1]))
    seed = config.seed if cfg.seed is None else cfg.seed
    members = [_fit_member(X, Y[:, fitted], cfg, seed + i) for i in range(cfg.ensemble)]
    # one member: its own figures; several: each figure's mean over the members
    report = {key: float(np.mean([r[key] for _, r in members])) for key in members[0][1]}
    report.update({"examples": float(len(X)), "seed": float(seed)})
    if cfg.ensemble > 1:
        report["ensemble"] = float(cfg.ensemble)
    net = TanhNet.average([nets[cfg.fitter] for nets, _ in members]).padded(fitted, Y.shape[1])
    teachers = {n: trained[n].model for n in cfg.training_objects} if k else {}
    return CombinedPolicy(general, net, report, teachers, k)


def _fit_member(X: np.ndarray, Y: np.ndarray, cfg: DistillConfig, seed: int
                ) -> tuple[dict[str, TanhNet], dict[str, float]]:
    """One distillation: split ``seed``'s parts, fit both fitters; their nets and figures."""
    split = split_transfer_set(X, Y, cfg, seed=seed)
    report = {"test": float(len(split.X_test)), "target_ms": float(np.mean(split.Y_test**2))}
    nets = {}
    for name, fitter in (("adam", fit_adam), ("lm", fit_lm)):
        start = time.perf_counter()
        if cfg.standardize_targets:
            nets[name], steps = fit_standardized(fitter, split, cfg, seed=seed)
        else:
            nets[name], steps = fitter(split, cfg, seed=seed)
        report[f"{name}_seconds"] = time.perf_counter() - start
        report[f"{name}_steps"] = float(steps)
        test_se = (nets[name](split.X_test) - split.Y_test)**2
        report[f"{name}_test_mse"] = float(np.mean(test_se))
        report[f"{name}_test_r2"] = float(np.mean(1.0 - test_se.mean(axis=0)
                                                  / split.Y_test.var(axis=0)))
        report[f"{name}_train_mse"] = float(np.mean((nets[name](split.X_train)
                                                     - split.Y_train)**2))
    return nets, report


def save_combined(policy: CombinedPolicy, path: Path) -> None:
    """Write atomically (plain tensors, ``weights_only`` loadable)."""
    atomic_torch_save(path, {"model": policy.model.state_dict(), "net": policy.net.state_dict(),
                             "report": dict(policy.report),
                             "teachers": {n: m.state_dict() for n, m in policy.teachers.items()},
                             "teacher_components": policy.teacher_components})


def load_combined(path: Path, config: RegraspConfig) -> CombinedPolicy:
    """Read what :func:`save_combined` wrote (files from before teacher inputs: none)."""
    state: dict[str, Any] = torch.load(path, weights_only=True)
    teachers = {n: GraspModel.from_state_dict(m, config.features)
                for n, m in state.get("teachers", {}).items()}
    return CombinedPolicy(GraspModel.from_state_dict(state["model"], config.features),
                          TanhNet.from_state_dict(state["net"]), dict(state["report"]),
                          teachers, int(state.get("teacher_components", 0)))
