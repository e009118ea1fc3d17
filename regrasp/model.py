"""What a regrasping robot knows of one object: ST-HMP dictionary, stability SVM and PCA.

A :class:`GraspModel` is fitted on a grasp data set (seed 001 §III, §IV-A): the K-SVD
dictionary of :class:`~regrasp.predictor.FeatureExtractor`, a ``LinearSVC(C=1)`` on the tactile
ST-HMP descriptors (the stability predictor) and a whitened PCA of the same descriptors (the
policies' inputs: the first 5 components for a linear policy, 20 for the distilled network).
Its state is plain tensors, so it saves with ``torch.save`` and loads with
``weights_only=True``; prediction and projection are numpy, no sklearn object is kept.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from sklearn.decomposition import PCA
from sklearn.svm import LinearSVC

from regrasp.data import GraspDataset
from regrasp.predictor import FeatureExtractor
from regrasp.sthmp import STHMPConfig, sthmp_features

__all__ = ["GraspModel"]


def _descriptors(tactile: np.ndarray, D: np.ndarray, config: STHMPConfig,
                 chunk: int = 20) -> np.ndarray:
    """ST-HMP descriptors in chunks of grasps (batched OMP holds all of a chunk's patches)."""
    return np.concatenate([sthmp_features(tactile[i:i + chunk], D, config)
                           for i in range(0, len(tactile), chunk)])


@dataclass
class GraspModel:
    """Dictionary, SVM and PCA of one object (or of several, for the general policy).

    Attributes:
        config: ST-HMP sizes.
        dictionary: (patch², M) K-SVD dictionary.
        svm_coef: (D,) SVM weights on the ST-HMP descriptor (D = 86 800 by default).
        svm_intercept: SVM bias.
        pca_mean: (D,) descriptor mean.
        pca_basis: (C, D) principal axes divided by the square roots of their variances.
    """

    config: STHMPConfig
    dictionary: np.ndarray
    svm_coef: np.ndarray
    svm_intercept: float
    pca_mean: np.ndarray
    pca_basis: np.ndarray

    @classmethod
    def fit(cls, data: GraspDataset, config: STHMPConfig, components: int = 20,
            seed: int = 0) -> GraspModel:
        """Fit the dictionary, the SVM on ``data.success`` and a ``components``-PCA."""
        extractor = FeatureExtractor.fit(data, config, seed=seed)
        X = _descriptors(data.tactile, extractor.dictionary, config)
        svm = LinearSVC(C=1.0, max_iter=10000, random_state=seed).fit(X, data.success)
        pca = PCA(min(components, *X.shape), random_state=seed).fit(X)
        basis = pca.components_ / np.sqrt(np.maximum(pca.explained_variance_, 1e-12))[:, None]
        return cls(config, extractor.dictionary, svm.coef_[0].astype(np.float64),
                   float(svm.intercept_[0]), pca.mean_.astype(np.float64), basis)

    def descriptors(self, tactile: np.ndarray) -> np.ndarray:
        """ST-HMP descriptors (N, D) of tactile sequences (N, T, 7, 8)."""
        return _descriptors(tactile, self.dictionary, self.config)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Predicted stability (N,) bool of descriptors (N, D)."""
        return X @ self.svm_coef + self.svm_intercept > 0

    def phi(self, X: np.ndarray, components: int | None = None) -> np.ndarray:
        """Whitened PCA features (N, components) of descriptors (N, D)."""
        basis = self.pca_basis[:components]
        return (X - self.pca_mean) @ basis.T

    def fingerprint(self) -> str:
        """A short hash of the fitted arrays, which changes with any refit.

        A REPS checkpoint must resume on the features it was learned with.
        """
        h = hashlib.sha1()
        for a in (self.dictionary, self.svm_coef, self.pca_mean, self.pca_basis):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        h.update(repr(float(self.svm_intercept)).encode())
        return h.hexdigest()[:16]

    def state_dict(self) -> dict[str, Any]:
        """Plain tensors and numbers (``torch.load(weights_only=True)`` safe)."""
        return {"dictionary": torch.from_numpy(self.dictionary),
                "svm_coef": torch.from_numpy(self.svm_coef),
                "svm_intercept": self.svm_intercept,
                "pca_mean": torch.from_numpy(self.pca_mean),
                "pca_basis": torch.from_numpy(self.pca_basis)}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any], config: STHMPConfig) -> GraspModel:
        """Rebuild what :meth:`state_dict` saved."""
        return cls(config, state["dictionary"].numpy(), state["svm_coef"].numpy(),
                   float(state["svm_intercept"]), state["pca_mean"].numpy(),
                   state["pca_basis"].numpy())
