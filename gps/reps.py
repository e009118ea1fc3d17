"""Episodic relative entropy policy search (REPS) over a Gaussian search distribution.

Peters et al. 2010; Deisenroth et al. 2013 §2.4.2; seed 001 §IV-B. Given parameters θᵢ drawn
from the old policy q = N(μ, Σ) and their returns Rᵢ, the new policy maximises the expected
return subject to KL(π ‖ q) ≤ ε. Its dual (seed 001 eq. 6, with the max subtracted so the
exponentials cannot overflow) is

    g(η) = η ε + R_max + η log( (1/N) Σᵢ exp((Rᵢ − R_max)/η) ),

minimised over η > 0 with bounded L-BFGS-B; the sample weights are dᵢ = exp((Rᵢ − R_max)/η*)
and the new Gaussian is their weighted maximum-likelihood fit (with the unbiased weighted
covariance normaliser Z = Σd − Σd²/Σd), plus a ridge so a rank-deficient batch still gives
a valid covariance. Pure numpy/scipy: no simulator.

:func:`reps_linear_gaussian_update` is the same step for a policy that explores in its
actions rather than its parameters: ``a ~ N(W s, Σ)`` for a context ``s`` (contextual REPS,
Kupcsik et al. 2013; Deisenroth et al. 2013 §2.4.3), whose weighted ML fit is a weighted
linear regression of the actions on the contexts; :func:`reps_mixture_update` the step for a
mixture of such policies, whose modes can hold several solutions a single Gaussian would
average. Each takes optional value-baseline features of the contexts: with them the weights
come from the contextual dual :func:`contextual_reps_dual`, which measures every return
against the baseline ``V(s)`` of its own context.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

__all__ = ["BASELINES", "contextual_reps_dual", "reps_dual", "reps_linear_gaussian_update",
           "reps_mixture_update", "reps_update", "reps_weights", "value_features"]

BASELINES = ("none", "linear", "quadratic")
"""Kinds of contextual value baseline, :func:`value_features`."""


def contextual_reps_dual(eta: float, v: np.ndarray, R: np.ndarray, features: np.ndarray,
                         epsilon: float) -> tuple[float, float, np.ndarray]:
    """The contextual REPS dual g(η, v) and its gradient (Deisenroth et al. 2013 §2.4.3).

    Samples drawn in different contexts sᵢ compare their returns to a value baseline
    ``V(s) = vᵀφ(s)``: with ``δᵢ = Rᵢ − vᵀφᵢ`` and ``φ̂`` the mean feature,

        g(η, v) = η ε + vᵀφ̂ + δ_max + η log( (1/N) Σᵢ exp((δᵢ − δ_max)/η) ),

    whose minimiser keeps the new policy's context distribution the sampled one
    (``Σ dᵢ φᵢ = φ̂``) while bounding the KL. No features (F = 0) is the plain dual.

    Args:
        eta: Temperature η > 0.
        v: Baseline weights (F,).
        R: Returns (N,).
        features: Baseline features φ(sᵢ) (N, F).
        epsilon: KL bound ε.

    Returns:
        ``(g, ∂g/∂η, ∂g/∂v)`` with ``∂g/∂η = ε + log mean w − Σ wᵢ (δᵢ − δ_max) / (η Σ w)``
        and ``∂g/∂v = φ̂ − Σ wᵢ φᵢ / Σ w``.
    """
    delta = R - features @ v
    A = delta - delta.max()
    w = np.exp(A / eta)
    sw = w.sum()
    mean_feature = features.mean(axis=0)
    g = eta * epsilon + float(mean_feature @ v) + delta.max() + eta * np.log(sw / R.size)
    dg = epsilon + np.log(sw / R.size) - float(w @ A) / (eta * sw)
    return float(g), float(dg), mean_feature - w @ features / sw


def reps_dual(eta: float, R: np.ndarray, epsilon: float) -> tuple[float, float]:
    """The REPS dual g(η) and its derivative g′(η).

    Args:
        eta: Temperature η > 0.
        R: Returns (N,).
        epsilon: KL bound ε.

    Returns:
        ``(g(η), g′(η))`` with ``g′ = ε + log mean w − Σ wᵢ (Rᵢ − R_max) / (η Σ w)``.
    """
    g, dg, _ = contextual_reps_dual(eta, np.zeros(0), R, np.zeros((R.size, 0)), epsilon)
    return g, dg


def value_features(contexts: np.ndarray, kind: str) -> np.ndarray | None:
    """Features φ(s) of the contextual value baseline ``V(s) = vᵀφ(s)`` (or None).

    Args:
        contexts: Contexts sᵢ (N, k).
        kind: ``none`` (no baseline: the plain dual), ``linear`` (φ = s) or ``quadratic``
            (s and every product sⱼsₗ, j ≤ l: a V that can rise and fall with the context).
            A constant needs no feature: it cancels in the weights.

    Returns:
        φ (N, F), or None for ``none``.
    """
    if kind not in BASELINES:
        raise ValueError(f"baseline must be one of {BASELINES}, got {kind!r}")
    if kind == "none":
        return None
    S = np.asarray(contexts, dtype=np.float64)
    if kind == "linear":
        return S
    j, k = np.triu_indices(S.shape[1])
    return np.concatenate([S, S[:, j] * S[:, k]], axis=1)


def reps_weights(R: np.ndarray, epsilon: float, eta_bounds: tuple[float, float] = (1e-8, 1e8),
                 features: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Sample weights of the REPS update.

    Args:
        R: Returns (N,).
        epsilon: KL bound ε > 0.
        eta_bounds: Bounds of η for L-BFGS-B.
        features: Baseline features φ(sᵢ) (N, F) of the samples' contexts
            (:func:`value_features`): the weights become ``exp((Rᵢ − V(sᵢ))/η)``, so a sample
            counts by how much better it did than its context's expected return, and a
            context where every action does well no longer outweighs one where few do
            (contextual REPS). None: the plain weights ``exp(Rᵢ/η)``.

    Returns:
        Normalised weights (N,) summing to 1, and η*. All-equal returns give uniform weights
        (and η* = the upper bound): no sample is better, so the policy keeps its mean.
    """
    R = np.asarray(R, dtype=np.float64)
    if epsilon <= 0:
        raise ValueError(f"epsilon must be > 0, got {epsilon}")
    spread = R.max() - R.min()
    if not spread > 1e-12 * max(1.0, abs(R.max())):
        return np.full(R.size, 1.0 / R.size), eta_bounds[1]
    # the weights do not change under an affine map of the features (v absorbs it), so
    # standardise them for the optimiser, and drop constant ones (they cancel)
    F = np.zeros((R.size, 0)) if features is None else np.asarray(features, dtype=np.float64)
    if F.shape[0] != R.size:
        raise ValueError(f"features have {F.shape[0]} rows for {R.size} returns")
    scale = F.std(axis=0)
    varies = scale > 1e-12
    F = (F[:, varies] - F[:, varies].mean(axis=0)) / scale[varies]

    def fun(x: np.ndarray) -> tuple[float, np.ndarray]:
        g, dg, dv = contextual_reps_dual(float(x[0]), x[1:], R, F, epsilon)
        return g, np.concatenate([[dg], dv])

    # start at the return spread: the optimum has η of the order of the spread / ε
    x0 = np.zeros(1 + F.shape[1])
    x0[0] = min(max(spread, eta_bounds[0]), eta_bounds[1])
    res = minimize(fun, x0=x0, jac=True, method="L-BFGS-B",
                   bounds=[eta_bounds] + [(None, None)] * F.shape[1])
    eta = float(res.x[0])
    delta = R - F @ res.x[1:]
    d = np.exp((delta - delta.max()) / eta)
    return d / d.sum(), eta


def reps_update(theta: np.ndarray, R: np.ndarray, epsilon: float,
                ridge: np.ndarray | float = 1e-6, features: np.ndarray | None = None,
                ) -> tuple[np.ndarray, np.ndarray, float]:
    """One episodic REPS update of a Gaussian policy from its samples.

    Args:
        theta: Parameter samples (N, d) drawn from the old policy.
        R: Their returns (N,).
        epsilon: KL bound ε.
        ridge: Added to the covariance diagonal, scalar or (d,), so that fewer effective
            samples than parameters still give a positive-definite covariance.
        features: Baseline features of the samples' contexts, :func:`reps_weights`.

    Returns:
        New mean (d,), new covariance (d, d), and η*.
    """
    theta = np.asarray(theta, dtype=np.float64)
    d, eta = reps_weights(R, epsilon, features=features)
    mu = d @ theta
    diff = theta - mu
    Z = 1.0 - float(d @ d)  # Σd − Σd²/Σd with Σd = 1
    cov = (d[:, None] * diff).T @ diff / max(Z, 1e-12)
    cov = 0.5 * (cov + cov.T) + np.diag(np.broadcast_to(ridge, (theta.shape[1],)))
    return mu, cov, eta


def reps_linear_gaussian_update(contexts: np.ndarray, actions: np.ndarray, R: np.ndarray,
                                epsilon: float, ridge: np.ndarray | float = 1e-6,
                                regularization: float = 1e-6,
                                features: np.ndarray | None = None,
                                previous: np.ndarray | None = None, prior_weight: float = 0.0,
                                ) -> tuple[np.ndarray, np.ndarray, float]:
    """One REPS update of a linear-Gaussian policy ``a ~ N(W s, Σ)`` from its samples.

    The REPS weights dᵢ of the returns (as :func:`reps_update`) weight a least-squares fit of
    the actions on the contexts, ``W = (Sᵀ D S + λI)⁻¹ Sᵀ D A``, and Σ is the weighted
    covariance of the residuals (normaliser Z = 1 − Σd² for weights summing to 1). Each sample
    informs the policy through the action it took in its own context, not through the
    parameters it drew, so a d·k-weight map learns from fewer samples than a search over those
    weights would need.

    With ``prior_weight`` ρ > 0 the fit is the MAP estimate under a Gaussian prior centred on
    the old map W₀: ``W = (Sᵀ D S + (λ + ρ) I)⁻¹ (Sᵀ D A + ρ W₀ᵀ)``. The weights sum to 1, so
    for whitened contexts (Sᵀ D S ≈ I) ρ = 1 counts W₀ as much as the batch, and the map moves
    about 1/(1 + ρ) of the way to the batch's own fit. This is the penalty form of a trust
    region on the mean in the weighted-ML step (the M-step bound of MPO, Abdolmaleki et al.
    2018): REPS bounds the sample weights' KL, not how far the regression on them jumps, and a
    map of many weights fitted to one batch carries that batch's noise in every column.

    Args:
        contexts: Contexts sᵢ (N, k).
        actions: Actions aᵢ (N, d) taken by the old policy in them.
        R: Returns (N,).
        epsilon: KL bound ε.
        ridge: Added to Σ's diagonal, scalar or (d,).
        regularization: λ, for a batch whose weighted contexts do not span k dimensions.
        features: Baseline features of the contexts, :func:`reps_weights`.
        previous: The old map W₀ (d, k), the prior's centre (needed when ρ > 0).
        prior_weight: ρ ≥ 0, the prior's weight against the batch's; 0: the plain fit.

    Returns:
        New W (d, k), new Σ (d, d), and η*.

    Raises:
        ValueError: ρ < 0, or ρ > 0 without ``previous``.
    """
    if prior_weight < 0 or (prior_weight > 0 and previous is None):
        raise ValueError(f"prior_weight must be >= 0 and, when > 0, come with the previous "
                         f"map; got prior_weight={prior_weight}, previous={previous is not None}")
    d, eta = reps_weights(R, epsilon, features=features)
    prior = None if prior_weight == 0 else (np.asarray(previous, dtype=np.float64), prior_weight)
    W, cov = _weighted_linear_gaussian(contexts, actions, d, ridge, regularization, prior)
    return W, cov, eta


def reps_mixture_update(contexts: np.ndarray, actions: np.ndarray, R: np.ndarray,
                        epsilon: float, previous: list[np.ndarray], cov: np.ndarray,
                        weights: np.ndarray, ridge: np.ndarray | float = 1e-6,
                        regularization: float = 1e-6, iterations: int = 20,
                        min_effective: float | None = None,
                        features: np.ndarray | None = None,
                        ) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, float]:
    """One REPS update of a mixture of linear-Gaussian policies ``Σₖ pₖ N(a | Wₖ s, Σ)``.

    REPS weights the samples by their returns (the same dᵢ as :func:`reps_update`), and the
    new policy is the dᵢ-weighted maximum-likelihood mixture, fitted by EM from the old one:
    responsibilities ``rᵢₖ ∝ pₖ N(aᵢ | Wₖ sᵢ, Σ)``, then per mode the weighted regression of
    :func:`reps_linear_gaussian_update` with weights ``dᵢ rᵢₖ``, ``pₖ = Σᵢ dᵢ rᵢₖ``, and one
    covariance Σ of every mode's weighted residuals (normaliser 1 − Σd²). A single Gaussian
    whose samples succeed at ``+a`` and at ``−a`` moves its mean to their average, which may
    fail; EM gives each success to the mode nearest it, so modes pull apart onto the separate
    solutions, and a mode left without successes loses its weight. The modes share Σ (a tied
    mixture): a mode's own covariance, fitted on its share of the ~N/e effective samples with
    as many regressors per output as inputs, collapsed to a few tenths of a degree on the box
    and stopped its exploring. The KL bound holds for the weights as in REPS; the mixture
    fit is their M-projection (as for GMM policies in Deisenroth et al. 2013 §2.4.2).

    Args:
        contexts: Contexts sᵢ (N, k).
        actions: Actions aᵢ (N, d) taken by the old policy in them.
        R: Returns (N,).
        epsilon: KL bound ε.
        previous: The old modes' W (d, k), EM's start.
        cov: The old Σ (d, d).
        weights: The old mode probabilities (K,).
        ridge: Added to Σ's diagonal, scalar or (d,).
        regularization: λ of each mode's regression.
        iterations: EM iterations.
        min_effective: A mode whose weighted samples count fewer than this (effective sample
            size ``(Σw)² / Σw²`` of its weights ``wᵢ = dᵢ rᵢₖ``) keeps its W, which they could
            not support; default k + 1.
        features: Baseline features of the contexts, :func:`reps_weights`.

    Returns:
        The new modes' W, Σ, the mode probabilities (K,), and η*.
    """
    S = np.asarray(contexts, dtype=np.float64)
    A = np.asarray(actions, dtype=np.float64)
    if len(previous) != len(weights):
        raise ValueError(f"{len(previous)} modes but {len(weights)} weights")
    floor = S.shape[1] + 1 if min_effective is None else min_effective
    d, eta = reps_weights(R, epsilon, features=features)
    Ws, p = [np.asarray(W, dtype=np.float64) for W in previous], np.asarray(weights, float)
    Z = max(1.0 - float(d @ d), 1e-12)
    for _ in range(iterations):
        log_r = np.stack([np.log(max(pk, 1e-300)) + _log_gaussian(A - S @ W.T, cov)
                          for pk, W in zip(p, Ws, strict=True)], axis=1)
        r = np.exp(log_r - log_r.max(axis=1, keepdims=True))
        r /= r.sum(axis=1, keepdims=True)
        w = d[:, None] * r  # (N, K)
        p = w.sum(axis=0)
        cov = np.zeros((A.shape[1], A.shape[1]))
        for k in range(len(Ws)):
            if p[k] > 0 and p[k]**2 >= floor * float(w[:, k] @ w[:, k]):
                Ws[k] = _weighted_regression(S, A, w[:, k] / p[k], regularization)
            res = A - S @ Ws[k].T
            cov += (w[:, k, None] * res).T @ res
        cov = 0.5 * (cov + cov.T) / Z + np.diag(np.broadcast_to(ridge, (A.shape[1],)))
        p = p / p.sum()
    return Ws, cov, p, eta


def _log_gaussian(residuals: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Log N(residuals | 0, cov) per row (N,)."""
    L = np.linalg.cholesky(cov)
    z = np.linalg.solve(L, residuals.T)
    return -0.5 * (z**2).sum(axis=0) - np.log(np.diag(L)).sum() \
        - 0.5 * residuals.shape[1] * np.log(2 * np.pi)


def _weighted_regression(S: np.ndarray, A: np.ndarray, d: np.ndarray, regularization: float,
                         prior: tuple[np.ndarray, float] | None = None) -> np.ndarray:
    """W (d, k) of the weighted least-squares fit ``A ≈ S Wᵀ``, ``(Sᵀ D S + λI)⁻¹ Sᵀ D A``.

    With ``prior`` (W₀, ρ) the MAP fit ``(Sᵀ D S + (λ + ρ) I)⁻¹ (Sᵀ D A + ρ W₀ᵀ)``.
    """
    Sd = S * d[:, None]
    lhs, rhs = S.T @ Sd + regularization * np.eye(S.shape[1]), Sd.T @ A
    if prior is not None:
        centre, rho = prior
        lhs, rhs = lhs + rho * np.eye(S.shape[1]), rhs + rho * centre.T
    return np.linalg.solve(lhs, rhs).T


def _weighted_linear_gaussian(contexts: np.ndarray, actions: np.ndarray, d: np.ndarray,
                              ridge: np.ndarray | float, regularization: float,
                              prior: tuple[np.ndarray, float] | None = None,
                              ) -> tuple[np.ndarray, np.ndarray]:
    """Weighted ML fit (W, Σ) of ``a ~ N(W s, Σ)``, weights d summing to 1.

    With ``prior``, W is the MAP fit of :func:`_weighted_regression`.
    """
    S = np.asarray(contexts, dtype=np.float64)
    A = np.asarray(actions, dtype=np.float64)
    W = _weighted_regression(S, A, d, regularization, prior)
    res = A - S @ W.T
    Z = 1.0 - float(d @ d)
    cov = (d[:, None] * res).T @ res / max(Z, 1e-12)
    cov = 0.5 * (cov + cov.T) + np.diag(np.broadcast_to(ridge, (A.shape[1],)))
    return W, cov
