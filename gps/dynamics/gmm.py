"""A Gaussian mixture fitted by EM, warm-started from its previous fit."""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp

__all__ = ["GaussianMixture"]


class GaussianMixture:
    """Full-covariance Gaussian mixture over D-dimensional points.

    Attributes:
        means: Cluster means, shape (K, D); empty (0, D) before the first fit.
        covars: Cluster covariances, shape (K, D, D).
        log_weights: Log mixing weights, shape (K,).
    """

    def __init__(self, covariance_regularization: float = 1e-6):
        """Create an empty mixture.

        Args:
            covariance_regularization: Ridge added to every covariance, times the covariance's
                mean variance where that exceeds 1.
        """
        self.covariance_regularization = covariance_regularization
        self.means = np.zeros((0, 0))
        self.covars = np.zeros((0, 0, 0))
        self.log_weights = np.zeros(0)

    @property
    def K(self) -> int:
        """Number of clusters (0 before the first fit)."""
        return int(self.means.shape[0])

    def log_joint(self, points: np.ndarray) -> np.ndarray:
        """``log w_k + log N(p | μ_k, Σ_k)`` for every point and cluster.

        Args:
            points: Shape (P, D).

        Returns:
            Shape (P, K).
        """
        K, D = self.means.shape
        chol = np.linalg.cholesky(self.covars)
        inv_chol = np.linalg.inv(chol)
        # Whitening map of every cluster, p ↦ L_k⁻¹(p − μ_k), as one (D+1, K·D) matrix acting
        # on [p, 1]: a single matrix product whitens all points for all clusters.
        whiten = np.empty((D + 1, K, D))
        whiten[:D] = inv_chol.transpose(2, 0, 1)
        whiten[D] = -np.einsum("kij,kj->ki", inv_chol, self.means)
        white = (points @ whiten[:D].reshape(D, K * D) + whiten[D].reshape(K * D))
        white = white.reshape(-1, K, D)
        half_logdet = np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
        return (self.log_weights - half_logdet - 0.5 * D * np.log(2 * np.pi)
                - 0.5 * np.einsum("pkd,pkd->pk", white, white))

    def responsibilities(self, points: np.ndarray) -> np.ndarray:
        """Posterior cluster probabilities of each point, shape (P, K)."""
        log_joint = self.log_joint(points)
        return np.exp(log_joint - logsumexp(log_joint, axis=1, keepdims=True))

    def fit(self, points: np.ndarray, K: int, rng: np.random.Generator,
            max_iterations: int, tolerance: float) -> int:
        """Run EM on ``points`` (P, D); warm-starts when the previous fit had ``K`` clusters.

        A cold start puts the means on ``K`` points chosen by k-means++ seeding (each next one
        drawn with probability proportional to its squared distance to the chosen ones), each
        with the data covariance.
        A cluster whose total responsibility drops below one point is re-seeded at the point
        the mixture explains worst.

        Returns:
            The number of EM iterations run.
        """
        P, D = points.shape
        if self.K != K or self.means.shape[1] != D:
            self.means = _seed_means(points, K, rng)
            data_covar = np.cov(points.T)
            self.covars = np.broadcast_to(data_covar + self._ridge(data_covar[None]),
                                          (K, D, D)).copy()
            self.log_weights = np.full(K, -np.log(K))
        previous = -np.inf
        for iteration in range(1, max_iterations + 1):
            log_joint = self.log_joint(points)
            log_norm = logsumexp(log_joint, axis=1, keepdims=True)
            total = float(np.sum(log_norm))
            resp = np.exp(log_joint - log_norm)
            self._maximise(points, resp, log_joint.max(axis=1))
            if abs(total - previous) < tolerance * abs(total):
                return iteration
            previous = total
        return max_iterations

    def _ridge(self, covars: np.ndarray) -> np.ndarray:
        """Ridge ``reg · max(1, mean variance) · I`` for each covariance of (K, D, D).

        Relative to the data's scale, so rounding in large-valued data cannot leave a
        covariance indefinite.
        """
        D = covars.shape[-1]
        scale = np.maximum(1.0, np.trace(covars, axis1=1, axis2=2) / D)
        return self.covariance_regularization * scale[:, None, None] * np.eye(D)

    def _maximise(self, points: np.ndarray, resp: np.ndarray, best: np.ndarray) -> None:
        """M-step from ``resp`` (P, K); ``best`` (P,) ranks points for reseeding."""
        P, D = points.shape
        K = resp.shape[1]
        counts = resp.sum(axis=0)
        empty = counts < 1.0
        safe = np.maximum(counts, 1e-12)
        means = (resp.T @ points) / safe[:, None]
        covars = np.empty((K, D, D))
        for k in range(K):  # centred per cluster: second moments lose precision on large data
            centred = points - means[k]
            covars[k] = (resp[:, k, None] * centred).T @ centred / safe[k]
        covars = 0.5 * (covars + np.swapaxes(covars, 1, 2))
        covars += self._ridge(covars)
        if np.any(empty):
            worst = np.argsort(best)[: int(empty.sum())]
            means[empty] = points[worst]
            data_covar = np.cov(points.T)
            covars[empty] = data_covar + self._ridge(data_covar[None])
            counts = np.where(empty, 1.0, counts)
        self.means, self.covars = means, covars
        self.log_weights = np.log(counts / counts.sum())


def _seed_means(points: np.ndarray, K: int, rng: np.random.Generator) -> np.ndarray:
    """k-means++ seeding: ``K`` well-spread points of ``points`` (P, D)."""
    chosen = [int(rng.integers(len(points)))]
    nearest = np.sum((points - points[chosen[0]]) ** 2, axis=1)
    for _ in range(K - 1):
        total = nearest.sum()
        index = int(rng.choice(len(points), p=nearest / total)) if total > 0 else \
            int(rng.integers(len(points)))
        chosen.append(index)
        nearest = np.minimum(nearest, np.sum((points - points[index]) ** 2, axis=1))
    return points[chosen].copy()
