"""PI2 under a KL bound: cost-to-go per sample, the temperature from its dual, the update.

The path-integral update of Theodorou, Buchli & Schaal (2010, "A generalized path integral
control approach to reinforcement learning", JMLR 11, the PI2 parameter update) reweights
each sample ``i`` at step ``t`` by ``P_i(t) ∝ exp(−S_i(t)/η_t)``, with
``S_i(t) = Σ_{j≥t} c_ij`` its cost-to-go. As the C-step of guided policy search, the
temperature ``η_t`` is not a hand-set constant but the solution of the dual of
``max Σ_i P_i(−S_i) s.t. KL(P ‖ uniform) ≤ ε_t``, the relative-entropy bound of REPS
(Peters, Mülling & Altun 2010, "Relative entropy policy search", AAAI, the dual function
``g(η)``), as in Chebotar, Kalakrishnan, Yahya, Li, Schaal & Levine 2017, "Path integral
guided policy search", ICRA (PI2 under a KL bound per time step). The new Gaussian
is the weighted maximum-likelihood fit to the samples' actions.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from gps.utils.checks import require_finite

__all__ = ["PI2Config", "PI2Result", "cost_to_go", "pi2_temperature", "pi2_update",
           "pi2_weights", "weights_kl"]


@dataclasses.dataclass(frozen=True)
class PI2Config:
    """Settings of the PI2 update."""

    min_temperature: float = 1e-3
    """Smallest temperature, on cost-to-go normalised to [0, 1] per step; the KL bound is
    inactive when even this temperature keeps the weights within it."""
    covariance_damping: float = 2.0
    """The new covariance is the old one times ``mult^(1/damping)``, ``mult`` the mean
    eigenvalue ratio ``tr(Σ_old⁻¹ Σ_ML)/dU`` of the weighted-ML covariance to the old (> 1
    keeps exploring longer; our choice, so that a few samples per step cannot collapse the
    covariance). 0: the weighted-ML covariance itself, as in PI2-CMA (Stulp & Sigaud 2012,
    ICML), which needs more samples than action dimensions."""
    min_variance: float = 1e-8
    """Added to the diagonal of the weighted-ML covariance when ``covariance_damping`` is 0."""
    kl_tolerance: float = 1e-3
    """The temperature search stops at ``|KL − ε| ≤ kl_tolerance·ε``."""

    def __post_init__(self) -> None:
        if not self.min_temperature > 0:
            raise ValueError(f"PI2Config.min_temperature must be > 0, "
                             f"got {self.min_temperature}")
        if self.covariance_damping < 0 or self.min_variance < 0:
            raise ValueError("PI2Config.covariance_damping and min_variance must be >= 0")
        if not 0 < self.kl_tolerance < 1:
            raise ValueError(f"PI2Config.kl_tolerance must be in (0, 1), "
                             f"got {self.kl_tolerance}")


class PI2Result(NamedTuple):
    """Outcome of :func:`pi2_update`.

    Attributes:
        mean: New mean of the updated action part, shape (T, dU).
        covariance: New covariance, shape (T, dU, dU).
        eta: Temperature per step, in the units of the cost-to-go it was fitted to,
            shape (T,) (``inf`` where those costs were all equal).
        kl: ``KL(w_t ‖ uniform)`` of the sample weights per step, shape (T,): the
            sample estimate of ``KL(p_new,t ‖ p_old,t)``.
    """

    mean: np.ndarray
    covariance: np.ndarray
    eta: np.ndarray
    kl: np.ndarray


def cost_to_go(costs: np.ndarray) -> np.ndarray:
    """``S_i(t) = Σ_{j≥t} c_ij`` for per-sample, per-step costs ``costs`` of shape (N, T)."""
    return np.cumsum(costs[:, ::-1], axis=1)[:, ::-1]


def weights_kl(weights: np.ndarray) -> float:
    """``KL(w ‖ uniform) = Σ w_i log(N w_i)`` of normalised weights (N,)."""
    positive = weights[weights > 0]
    return float(np.sum(positive * np.log(len(weights) * positive)))


def pi2_weights(S: np.ndarray, eta: float) -> np.ndarray:
    """Normalised weights ``w_i ∝ exp(−S_i/η)`` of cost-to-go ``S`` (N,) at temperature η.

    ``η = inf`` gives uniform weights.
    """
    if not np.isfinite(eta):
        return np.full(len(S), 1.0 / len(S))
    w = np.exp(-(S - S.min()) / eta)
    return w / w.sum()


def pi2_temperature(S: np.ndarray, eps: float, config: PI2Config) -> tuple[float, np.ndarray]:
    """The temperature that makes the PI2 weights of cost-to-go ``S`` spend the KL bound ``eps``.

    The REPS dual ``g(η) = η·ε + η·log mean_i exp(−S_i/η)`` is convex with
    ``g′(η) = ε − KL(w(η) ‖ uniform)``, and that KL falls monotonically in η; its minimiser
    is the η with ``KL = ε``, found by bisection in log η. The search runs on ``S``
    normalised to [0, 1], which puts ``min_temperature`` on a fixed scale; the η returned is
    in the units of ``S``. All-equal costs give uniform weights.

    Args:
        S: Cost-to-go of the N samples at one step, shape (N,).
        eps: KL bound of that step, > 0.
        config: Search settings.

    Returns:
        ``(η, w)``: the temperature (``inf`` for all-equal costs) and the weights
        ``w_i ∝ exp(−S_i/η)``, shape (N,).
    """
    span = float(S.max() - S.min())
    N = len(S)
    if span <= 1e-12 * max(1.0, float(np.abs(S).max())):
        return float("inf"), np.full(N, 1.0 / N)
    S = (S - S.min()) / span
    lo, hi = np.log(config.min_temperature), np.log(1e6)
    w = pi2_weights(S, np.exp(lo))
    if weights_kl(w) <= eps:  # the bound is inactive: the sharpest allowed weights
        return float(np.exp(lo)) * span, w
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        w = pi2_weights(S, np.exp(mid))
        kl = weights_kl(w)
        if abs(kl - eps) <= config.kl_tolerance * eps:
            break
        if kl > eps:
            lo = mid
        else:
            hi = mid
    return float(np.exp(mid)) * span, w


def pi2_update(actions: np.ndarray, costs: np.ndarray, covariance: np.ndarray,
               eps: float | np.ndarray, config: PI2Config,
               temperature_costs: np.ndarray | None = None) -> PI2Result:
    """One KL-bounded PI2 step of a time-varying Gaussian over (part of) the actions.

    At each step ``t``: weights from the cost-to-go (:func:`pi2_temperature`), then the
    weighted-ML mean ``Σ_i w_i a_it`` (the probability-weighted average of PI2, Theodorou
    et al. 2010) and covariance (damped toward the old one, see :class:`PI2Config`).

    With ``temperature_costs``, the temperature of step t is the one that spends ``eps`` on
    *their* cost-to-go, and the weights are ``exp(−S_i(t)/η_t)`` of ``costs``' cost-to-go
    at that fixed temperature: PILQR's PI2 half (Chebotar, Hausman et al. 2017), where the
    temperature comes from the total cost and the weights from the residual the LQR step
    left, so that the step shrinks with the residual instead of always spending ``eps``.
    The temperature is never below the one that spends ``eps`` on ``costs`` themselves, so
    the step keeps its KL bound when the residual spreads more than the total cost does (a
    quadratic cost model far off on some samples): at the total cost's temperature alone
    the weights would fall on a single sample.

    Args:
        actions: The sampled values of the part being updated, shape (N, T, dU): for a
            linear-Gaussian controller with its gains kept, ``u_it − K_t x_it`` (the
            feed-forward part).
        costs: Per-sample, per-step costs ``c_it``, shape (N, T).
        covariance: The old covariance the samples were drawn with, shape (T, dU, dU).
        eps: KL bound per step, scalar or shape (T,).
        config: Settings.
        temperature_costs: Per-sample, per-step costs (N, T) whose cost-to-go sets the
            temperature; None: ``costs`` themselves (the weights then spend ``eps``).

    Returns:
        The new mean and covariance, the temperatures and the weights' KL per step.

    Raises:
        NonFiniteError: ``actions`` or ``costs`` hold a NaN or an infinity.
        ValueError: Shapes disagree or ``eps`` is not positive.
    """
    require_finite("PI2 actions", actions, 1)
    require_finite("PI2 costs", costs, 1)
    N, T, dU = actions.shape
    if temperature_costs is None:
        temperature_costs = costs
    require_finite("PI2 temperature costs", temperature_costs, 1)
    if (costs.shape != (N, T) or temperature_costs.shape != (N, T)
            or covariance.shape != (T, dU, dU)):
        raise ValueError(f"pi2_update needs costs (N, T) = {(N, T)} and covariance (T, dU, dU) "
                         f"= {(T, dU, dU)}, got {costs.shape}, {temperature_costs.shape} and "
                         f"{covariance.shape}")
    eps_t = np.broadcast_to(np.asarray(eps, dtype=float), (T,))
    if np.any(eps_t <= 0):
        raise ValueError(f"the PI2 KL bound must be > 0, got {eps}")
    S = cost_to_go(costs)
    S_temperature = S if temperature_costs is costs else cost_to_go(temperature_costs)
    mean = np.empty((T, dU))
    new_cov = np.empty((T, dU, dU))
    eta, kl = np.empty(T), np.empty(T)
    for t in range(T):
        eta[t], w = pi2_temperature(S_temperature[:, t], float(eps_t[t]), config)
        if S_temperature is not S:
            own, bounded = pi2_temperature(S[:, t], float(eps_t[t]), config)
            if own > eta[t]:
                eta[t], w = own, bounded
            else:
                w = pi2_weights(S[:, t], eta[t])
        kl[t] = weights_kl(w)
        mean[t] = w @ actions[:, t]
        diff = actions[:, t] - mean[t]
        ml = (w[:, None] * diff).T @ diff
        if config.covariance_damping > 0:
            ratio = np.trace(np.linalg.solve(covariance[t], ml)) / dU
            new_cov[t] = max(ratio, 1e-12) ** (1.0 / config.covariance_damping) * covariance[t]
        else:
            new_cov[t] = ml + config.min_variance * np.eye(dU)
    return PI2Result(mean, 0.5 * (new_cov + np.swapaxes(new_cov, 1, 2)), eta, kl)
