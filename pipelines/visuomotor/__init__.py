"""Visuomotor MDGPS grasping (seed 002): configs, the training pipeline, evaluation."""

from pipelines.visuomotor.config import (
    CostConfig,
    EvaluationConfig,
    PolicyConfig,
    RunConfig,
    StageConfig,
)

__all__ = ["CostConfig", "EvaluationConfig", "PolicyConfig", "RunConfig", "StageConfig"]
