"""Local controllers: time-varying linear-Gaussian policies.

Their initialisers (:func:`gps.controllers.initializers.init_lqr`, ``init_pd``) live in a
submodule that is imported explicitly, because ``init_lqr`` uses the trajectory optimiser.
"""

from gps.controllers.linear_gaussian import LinearGaussianController

__all__ = ["LinearGaussianController"]
