"""Sweeps: many training runs and their evaluations as jobs on a backend (local or Ray)."""

from pipelines.sweep.backends import BACKENDS, Backend, Job, LocalBackend, RayBackend, make_backend
from pipelines.sweep.config import SweepConfig
from pipelines.sweep.sweep import run_sweep

__all__ = ["BACKENDS", "Backend", "Job", "LocalBackend", "RayBackend", "SweepConfig",
           "make_backend", "run_sweep"]
