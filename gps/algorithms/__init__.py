"""GPS algorithms, chosen by name: ``make_algorithm("mdgps", agent, cost, config, ...)``."""

from gps.algorithms.base import ConditionFit, GPSAlgorithm, IterationInfo, expected_total_cost
from gps.algorithms.config import AlgorithmConfig
from gps.algorithms.mdgps import MDGPS
from gps.algorithms.registry import algorithm_names, make_algorithm, register_algorithm
from gps.algorithms.traj_opt import TrajectoryOptimization

__all__ = ["MDGPS", "AlgorithmConfig", "ConditionFit", "GPSAlgorithm", "IterationInfo",
           "TrajectoryOptimization", "algorithm_names", "expected_total_cost", "make_algorithm",
           "register_algorithm"]
