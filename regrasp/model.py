"""What a regrasping robot knows of one object: ST-HMP dictionary, stability SVM and PCA.

A :class:`GraspModel` is fitted on a grasp data set (seed 001 §III, §IV-A): the K-SVD
dictionary of :class:`~regrasp.predictor.FeatureExtractor`, a ``LinearSVC(C=1)`` on the tactile
ST-HMP descriptors (the stability predictor) and a whitened PCA of the same descriptors (the
policies' inputs: the first 5 components for a linear policy, 20 for the distilled network).

**Mirror-split PCA.** The gripper is symmetric under the reflection through the plane
between its fingers, which swaps the pads (:func:`~envs.tactile.mirror_pads`) and flips the
sign of the y, roll and yaw adjustments. The largest principal components of the descriptors
are all even under that reflection (total load, where across the pads the object sits), so a
linear policy on them cannot output an odd adjustment such as the closing-direction error
(out-of-fold R² ≈ 0, ``docs/regrasp-rounds.md`` round 4). With ``antisymmetric_share = s``
the features are instead the principal components of the even part ``(x + x̃)/2`` and of the odd part
``(x − x̃)/2`` of each descriptor ``x`` and its mirror image's ``x̃``, interleaved so that the
first ``k`` features hold ``round(s·k)`` odd ones (3 + 2 of 5 and 12 + 8 of 20 at s = 0.4);
``s = 0`` is the seed's plain PCA. With ``odd_window = f < 1`` the odd axes read only the
temporal-pyramid cells within the first ``f`` of the sensing window
(:func:`~regrasp.sthmp.early_cells`): which pad touches first tells the closing-direction
error, and once the closing has centred the object between the pads the odd part holds
little but noise (``docs/regrasp-rounds.md``, round 5).

**Other modalities as policy inputs** (``reps.modalities``, not the seed's). With
``others`` (:class:`ModalityPCA`) the features end with a whitened PCA of the temporally
pooled finger joints and wrist force-torque, after the tactile ones. The wrist reads
gravity's direction in the hand frame, so roll, pitch and the ball's height, which the touch
barely reads (``docs/regrasp-rounds.md``, round 24).

Its state is plain tensors, so it saves with ``torch.save`` and loads with
``weights_only=True``; prediction and projection are numpy, no sklearn object is kept.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from envs.tactile import mirror_pads
from regrasp.config import OTHER_MODALITIES, check_modalities
from regrasp.data import GraspDataset
from regrasp.predictor import FeatureExtractor, linear_svm, pooled
from regrasp.sthmp import STHMPConfig, early_cells, sthmp_features

__all__ = ["OTHER_MODALITIES", "GraspModel", "ModalityPCA", "mirror_split_signs",
           "modality_frames"]

_CLIP = 3.0
"""Whitened modality features are clipped to ±this: a few grasps' wrench lies far out in
the tails, and a linear map extrapolated there adjusts by metres."""


def _descriptors(tactile: np.ndarray, D: np.ndarray, config: STHMPConfig,
                 chunk: int = 20) -> np.ndarray:
    """ST-HMP descriptors in chunks of grasps (batched OMP holds all of a chunk's patches)."""
    return np.concatenate([sthmp_features(tactile[i:i + chunk], D, config)
                           for i in range(0, len(tactile), chunk)])


def mirror_split_signs(components: int, share: float) -> np.ndarray:
    """Parity (components,) of each feature: +1 even, −1 odd, 0 plain PCA (``share = 0``).

    Feature ``i`` (1-based) is odd when ``⌊share·i + ½⌋`` steps up there, so every prefix of
    ``k`` features holds ``⌊share·k + ½⌋`` odd ones.
    """
    if not 0.0 <= share < 1.0:
        raise ValueError(f"antisymmetric_share must be in [0, 1), got {share}")
    if share == 0.0:
        return np.zeros(components)
    odd = np.diff(np.floor(share * np.arange(components + 1) + 0.5)) > 0
    return np.where(odd, -1.0, 1.0)


def _principal_axes(Z: np.ndarray, k: int, center: bool) -> tuple[np.ndarray, np.ndarray]:
    """Mean (D,) and whitened principal axes (k, D) of rows ``Z`` (N, D), via the N × N Gram.

    Uncentred (``center=False``) for the odd part, whose mean over a data set and its mirror
    image is zero by construction. Each axis's sign makes its largest loading positive.
    """
    Z = np.asarray(Z, dtype=np.float64)
    mean = Z.mean(axis=0) if center else np.zeros(Z.shape[1])
    Zc = Z - mean
    w, U = np.linalg.eigh(Zc @ Zc.T)
    order = np.argsort(w)[::-1][:k]
    w, U = np.maximum(w[order], 1e-12), U[:, order]
    axes = (Zc.T @ U / np.sqrt(w)).T  # unit-norm rows
    axes *= np.sign(axes[np.arange(len(axes)), np.abs(axes).argmax(axis=1)])[:, None]
    variance = w / max(len(Z) - int(center), 1)
    return mean, axes / np.sqrt(variance)[:, None]


def modality_frames(data: Any, rows: Any = slice(None)) -> dict[str, np.ndarray]:
    """The ``rows`` of every :data:`OTHER_MODALITIES` field of ``data`` (a data set or record).

    What :meth:`GraspModel.encode` reads as ``others``; ``rows=None`` makes one record's
    frames (T, d) a batch of one.
    """
    return {m: np.asarray(getattr(data, m))[rows] for m in OTHER_MODALITIES}


@dataclass
class ModalityPCA:
    """Whitened, clipped PCA of the temporally pooled non-tactile modalities.

    Each modality's frames (N, T, d) are max-pooled over the temporal pyramid with their sign
    split (:func:`~regrasp.predictor.pooled`), the columns z-scored, and the first k principal
    axes taken, each scaled to unit variance on the fitting grasps.

    Attributes:
        modalities: Which of :data:`OTHER_MODALITIES`, in order.
        levels: Temporal-pyramid levels.
        mean: (D,) pooled-feature means.
        std: (D,) their standard deviations (constant columns: 1).
        basis: (k, D) whitened principal axes of the z-scored features.
    """

    modalities: tuple[str, ...]
    levels: tuple[int, ...]
    mean: np.ndarray
    std: np.ndarray
    basis: np.ndarray

    @classmethod
    def fit(cls, data: GraspDataset, modalities: tuple[str, ...], components: int,
            levels: tuple[int, ...]) -> ModalityPCA:
        """Fit on every grasp of ``data`` (as the tactile PCA is)."""
        if not modalities:
            raise ValueError("a modality PCA needs one or more modalities")
        check_modalities("GraspModel.fit", modalities, components)
        F = cls._pooled(modality_frames(data), modalities, levels)
        mean, std = F.mean(axis=0), F.std(axis=0)
        std = np.where(std > 1e-12, std, 1.0)
        _, basis = _principal_axes((F - mean) / std, components, center=True)
        return cls(tuple(modalities), tuple(levels), mean, std, basis)

    @staticmethod
    def _pooled(frames: Mapping[str, np.ndarray], modalities: tuple[str, ...],
                levels: tuple[int, ...]) -> np.ndarray:
        missing = [m for m in modalities if m not in frames]
        if missing:
            raise ValueError(f"this grasp model's policy inputs read {list(modalities)}: "
                             f"pass their frames as `others` (missing {missing})")
        return np.hstack([pooled(np.asarray(frames[m], dtype=np.float64), levels)
                          for m in modalities])

    def __call__(self, frames: Mapping[str, np.ndarray]) -> np.ndarray:
        """Features (N, k) of the frames (N, T, d) of each modality, clipped to ±3."""
        F = self._pooled(frames, self.modalities, self.levels)
        return np.clip(((F - self.mean) / self.std) @ self.basis.T, -_CLIP, _CLIP)

    def state_dict(self) -> dict[str, Any]:
        """Plain tensors, strings and ints."""
        return {"modalities": list(self.modalities), "levels": list(self.levels),
                "mean": torch.from_numpy(self.mean), "std": torch.from_numpy(self.std),
                "basis": torch.from_numpy(self.basis)}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> ModalityPCA:
        """Rebuild what :meth:`state_dict` saved."""
        return cls(tuple(state["modalities"]), tuple(int(v) for v in state["levels"]),
                   state["mean"].numpy(), state["std"].numpy(), state["basis"].numpy())


@dataclass
class GraspModel:
    """Dictionary, SVM and PCA of one object (or of several, for the general policy).

    Attributes:
        config: ST-HMP sizes.
        dictionary: (patch², M) K-SVD dictionary.
        svm_coef: (D,) SVM weights on the ST-HMP descriptor (D = 86 800 by default).
        svm_intercept: SVM bias.
        pca_mean: (D,) descriptor mean (of the descriptors and their mirror images when split).
        pca_basis: (C, D) principal axes divided by the square roots of their variances.
        pca_signs: (C,) feature parity, :func:`mirror_split_signs`; feature ``c`` is
            ``b_c·(x − μ) + sign_c·b_c·(x̃ − μ)``, with the even axes halved.
        others: The non-tactile features appended after the tactile ones, or None (the
            seed's tactile-only features).
    """

    config: STHMPConfig
    dictionary: np.ndarray
    svm_coef: np.ndarray
    svm_intercept: float
    pca_mean: np.ndarray
    pca_basis: np.ndarray
    pca_signs: np.ndarray
    others: ModalityPCA | None = None

    @classmethod
    def fit(cls, data: GraspDataset, config: STHMPConfig, components: int = 20,
            seed: int = 0, antisymmetric_share: float = 0.0,
            odd_window: float = 1.0, modalities: tuple[str, ...] = (),
            modality_components: int = 5) -> GraspModel:
        """Fit the dictionary, the SVM on ``data.success`` and a ``components``-PCA.

        ``antisymmetric_share > 0`` splits the PCA by mirror parity, and ``odd_window < 1``
        confines the odd axes to the start of the window (module docstring). ``modalities``
        adds a ``modality_components``-PCA of those (:class:`ModalityPCA`). Whitening
        ``components`` directions needs more grasps than that (a centred PCA of N rows has
        rank N − 1); fewer raise a ``ValueError``.
        """
        if len(data.success) <= components:
            raise ValueError(f"a {components}-component PCA needs more than {components} "
                             f"grasps, the data set has {len(data.success)}")
        signs = mirror_split_signs(components, antisymmetric_share)
        extractor = FeatureExtractor.fit(data, config, seed=seed)
        X = _descriptors(data.tactile, extractor.dictionary, config)
        svm = linear_svm(1.0, seed).fit(X, data.success)
        if not signs.any():
            mean, basis = _principal_axes(X, components, center=True)
        else:
            Xm = _descriptors(mirror_pads(data.tactile), extractor.dictionary, config)
            mean, even = _principal_axes(0.5 * (X + Xm), int((signs > 0).sum()), center=True)
            Z = 0.5 * (X - Xm)
            if odd_window < 1.0:  # zero outside the early cells: so are the odd axes
                keep = np.zeros(sum(config.temporal_levels), dtype=bool)
                keep[early_cells(config.temporal_levels, odd_window)] = True
                Z = (Z.reshape(len(Z), len(keep), -1) * keep[:, None]).reshape(Z.shape)
            _, odd = _principal_axes(Z, int((signs < 0).sum()), center=False)
            basis = np.zeros((components, X.shape[1]))
            basis[signs > 0], basis[signs < 0] = 0.5 * even, 0.5 * odd
        others = (ModalityPCA.fit(data, modalities, modality_components, config.temporal_levels)
                  if modalities else None)
        return cls(config, extractor.dictionary, svm.coef_[0].astype(np.float64),
                   float(svm.intercept_[0]), mean, basis, signs[:len(basis)], others)

    def descriptors(self, tactile: np.ndarray) -> np.ndarray:
        """ST-HMP descriptors (N, D) of tactile sequences (N, T, 7, 8)."""
        return _descriptors(tactile, self.dictionary, self.config)

    @property
    def tactile_components(self) -> int:
        """C, the tactile PCA features, which come first."""
        return len(self.pca_basis)

    @property
    def modality_components(self) -> int:
        """k, the non-tactile features after the tactile ones (0 without ``others``)."""
        return 0 if self.others is None else len(self.others.basis)

    def encode(self, tactile: np.ndarray, components: int | None = None,
               others: Mapping[str, np.ndarray] | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """Descriptors (N, D), for :meth:`predict`, and features (N, components [+ k]).

        The features are the tactile PCA's first ``components`` and, with ``others``
        fitted, its k features of the frames ``others`` (:func:`modality_frames`), which
        must then be given.
        """
        X = self.descriptors(tactile)
        mirrored = self.descriptors(mirror_pads(tactile)) if self.pca_signs.any() else None
        phi = self.phi(X, components, mirrored)
        if self.others is None:
            return X, phi
        return X, np.hstack([phi, self.others(others if others is not None else {})])

    def policy_inputs(self, phi: np.ndarray, components: int) -> np.ndarray:
        """A linear policy's inputs (..., components + k) from :meth:`encode`'s features.

        The first ``components`` tactile features of ``phi`` (..., C + k), then the k others.
        """
        phi = np.asarray(phi, dtype=np.float64)
        C = self.tactile_components
        return np.concatenate([phi[..., :components], phi[..., C:C + self.modality_components]],
                              axis=-1)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Predicted stability (N,) bool of descriptors (N, D)."""
        return X @ self.svm_coef + self.svm_intercept > 0

    def phi(self, X: np.ndarray, components: int | None = None,
            mirrored: np.ndarray | None = None) -> np.ndarray:
        """Whitened PCA features (N, components) of descriptors X (N, D).

        A mirror-split model also needs ``mirrored``, the descriptors of the mirror-image
        tactile sequences (:meth:`encode` computes both).
        """
        basis, signs = self.pca_basis[:components], self.pca_signs[:components]
        phi = (X - self.pca_mean) @ basis.T
        if signs.any():
            if mirrored is None:
                raise ValueError("this grasp model splits its PCA by mirror parity: pass the "
                                 "mirror images' descriptors (`mirrored`) or use encode()")
            phi += signs * ((mirrored - self.pca_mean) @ basis.T)
        return phi

    def fingerprint(self) -> str:
        """A short hash of the fitted arrays, which changes with any refit.

        A REPS checkpoint must resume on the features it was learned with.
        """
        h = hashlib.sha1()
        arrays = [self.dictionary, self.svm_coef, self.pca_mean, self.pca_basis]
        if self.others is not None:
            arrays += [self.others.mean, self.others.std, self.others.basis]
            h.update(repr(self.others.modalities).encode())
        for a in arrays + ([self.pca_signs] if self.pca_signs.any() else []):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        h.update(repr(float(self.svm_intercept)).encode())
        return h.hexdigest()[:16]

    def state_dict(self) -> dict[str, Any]:
        """Plain tensors and numbers (``torch.load(weights_only=True)`` safe)."""
        return {"dictionary": torch.from_numpy(self.dictionary),
                "svm_coef": torch.from_numpy(self.svm_coef),
                "svm_intercept": self.svm_intercept,
                "pca_mean": torch.from_numpy(self.pca_mean),
                "pca_basis": torch.from_numpy(self.pca_basis),
                "pca_signs": torch.from_numpy(self.pca_signs),
                **({"others": self.others.state_dict()} if self.others is not None else {})}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any], config: STHMPConfig) -> GraspModel:
        """Rebuild what :meth:`state_dict` saved.

        A file without ``pca_signs`` has a plain PCA, one without ``others`` tactile
        features only.
        """
        basis = state["pca_basis"].numpy()
        signs = state["pca_signs"].numpy() if "pca_signs" in state else np.zeros(len(basis))
        others = ModalityPCA.from_state_dict(state["others"]) if "others" in state else None
        return cls(config, state["dictionary"].numpy(), state["svm_coef"].numpy(),
                   float(state["svm_intercept"]), state["pca_mean"].numpy(), basis, signs,
                   others)
