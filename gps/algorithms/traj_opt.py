"""Trajectory-only GPS: local controllers improved on fitted dynamics, no global policy."""

from __future__ import annotations

from collections.abc import Sequence

from gps.algorithms.base import GPSAlgorithm
from gps.algorithms.registry import register_algorithm
from gps.controllers.linear_gaussian import LinearGaussianController
from gps.sample import SampleList

__all__ = ["TrajectoryOptimization"]


@register_algorithm("traj_opt")
class TrajectoryOptimization(GPSAlgorithm):
    """Each C-step is KL-constrained to the controller that produced the samples.

    (Levine & Abbeel 2014.) The visuomotor pipeline pretrains its local controllers with it.
    """

    def _references(self, samples: Sequence[SampleList]) -> list[LinearGaussianController]:
        return list(self.controllers)
