"""Initial local controllers: LQR around the initial state, or a PD law holding it.

Both assume the state starts with ``dU`` positions followed by ``dU`` velocities (the actions
are forces or torques on those positions); further state entries are left unmodelled.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gps.controllers.linear_gaussian import LinearGaussianController
from gps.cost.quadratic import QuadraticCost
from gps.dynamics.linear_gaussian import LinearGaussianDynamics
from gps.traj_opt.lqr import backward_pass

__all__ = ["InitLQRConfig", "InitPDConfig", "init_lqr", "init_pd"]


def _check_positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if value <= 0:
            raise ValueError(f"{owner}.{name} must be > 0, got {value}")


@dataclasses.dataclass(frozen=True)
class InitLQRConfig:
    """LQR initialisation, as in the GPS code base's ``init_lqr``."""

    dt: float = 0.05
    """Control period of the guessed second-order model, seconds."""
    init_var: float = 1.0
    """Target action variance; the whole quadratic cost is divided by it."""
    stiffness: float = 1.0
    """Cost weight pulling positions back to the initial state."""
    stiffness_vel: float = 0.5
    """Velocity weight, as a fraction of ``stiffness``."""
    final_weight: float = 1.0
    """Multiplier of the state cost at the last step."""
    gain: float = 1.0
    """Guessed acceleration per unit action."""

    def __post_init__(self) -> None:
        _check_positive("InitLQRConfig", dt=self.dt, init_var=self.init_var, gain=self.gain)
        if min(self.stiffness, self.stiffness_vel, self.final_weight) < 0:
            raise ValueError("InitLQRConfig.stiffness, stiffness_vel and final_weight "
                             "must be >= 0")


@dataclasses.dataclass(frozen=True)
class InitPDConfig:
    """PD initialisation ``u = −Kp (q − q0) − Kd q̇`` plus Gaussian noise."""

    pos_gain: float = 1.0
    """Proportional gain Kp."""
    vel_gain: float = 0.5
    """Derivative gain Kd."""
    init_var: float = 1.0
    """Action noise variance."""

    def __post_init__(self) -> None:
        _check_positive("InitPDConfig", init_var=self.init_var)
        if min(self.pos_gain, self.vel_gain) < 0:
            raise ValueError("InitPDConfig.pos_gain and vel_gain must be >= 0")


def _check_layout(x0: np.ndarray, dU: int) -> int:
    if x0.ndim != 1 or x0.shape[0] < 2 * dU:
        raise ValueError(f"x0 must be a vector holding at least dU={dU} positions and dU "
                         f"velocities, got shape {x0.shape}")
    return int(x0.shape[0])


def init_lqr(x0: np.ndarray, T: int, dU: int, config: InitLQRConfig) -> LinearGaussianController:
    """LQR controller that stays near ``x0`` under a guessed double-integrator model.

    The model is ``q′ = q + dt·q̇ + dt²·gain·u``, ``q̇′ = q̇ + dt·gain·u`` (other state entries
    are unmodelled); the cost ``½ (xu − xu0)ᵀ diag(stiffness, stiffness·stiffness_vel, 0, 1)
    (xu − xu0) / init_var`` penalises leaving ``x0`` and using actions, so the resulting
    covariance ``Quu⁻¹`` is at most ``init_var``.

    Args:
        x0: Initial state, shape (dX,).
        T: Horizon.
        dU: Action dimension.
        config: Model and cost settings.

    Returns:
        The controller, K of shape (T, dU, dX).
    """
    dX = _check_layout(x0, dU)
    c = config
    eye = np.eye(dU)
    Fm = np.zeros((T, dX, dX + dU))
    Fm[:, :dU, :dU] = eye
    Fm[:, :dU, dU:2 * dU] = c.dt * eye
    Fm[:, dU:2 * dU, dU:2 * dU] = eye
    Fm[:, :dU, dX:] = c.dt**2 * c.gain * eye
    Fm[:, dU:2 * dU, dX:] = c.dt * c.gain * eye
    dynamics = LinearGaussianDynamics(Fm, np.zeros((T, dX)), np.zeros((T, dX, dX)), x0,
                                      np.zeros((dX, dX)))
    diag = np.concatenate([np.full(dU, c.stiffness), np.full(dU, c.stiffness * c.stiffness_vel),
                           np.zeros(dX - 2 * dU), np.ones(dU)]) / c.init_var
    Cm = np.tile(np.diag(diag), (T, 1, 1))
    Cm[-1, :dX, :dX] *= c.final_weight
    xu0 = np.concatenate([x0, np.zeros(dU)])
    cv = -np.einsum("tij,j->ti", Cm, xu0)
    cost = QuadraticCost(Cm, cv, np.zeros(T))
    return backward_pass(dynamics, cost).controller


def init_pd(x0: np.ndarray, T: int, dU: int, config: InitPDConfig) -> LinearGaussianController:
    """PD controller holding the initial positions ``q0 = x0[:dU]``.

    Args:
        x0: Initial state, shape (dX,).
        T: Horizon.
        dU: Action dimension.
        config: Gains and noise.

    Returns:
        The controller, K of shape (T, dU, dX).
    """
    dX = _check_layout(x0, dU)
    K = np.zeros((T, dU, dX))
    K[:, :, :dU] = -config.pos_gain * np.eye(dU)
    K[:, :, dU:2 * dU] = -config.vel_gain * np.eye(dU)
    k = np.tile(config.pos_gain * x0[:dU], (T, 1))
    return LinearGaussianController(K, k, np.tile(config.init_var * np.eye(dU), (T, 1, 1)))
