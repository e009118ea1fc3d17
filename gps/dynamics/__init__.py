"""Fitted time-varying linear-Gaussian dynamics with a GMM prior."""

from gps.dynamics.gmm import GaussianMixture
from gps.dynamics.linear_gaussian import (
    DynamicsConfig,
    LinearGaussianDynamics,
    dynamics_points,
    fit_dynamics,
    fit_linear_gaussian,
)
from gps.dynamics.prior import GMMPrior, GMMPriorConfig, PriorTerms

__all__ = ["DynamicsConfig", "GMMPrior", "GMMPriorConfig", "GaussianMixture",
           "LinearGaussianDynamics", "PriorTerms", "dynamics_points", "fit_dynamics",
           "fit_linear_gaussian"]
