"""Tactile regrasping (seeds 001 and 000): grasp data, ST-HMP stability predictor, REPS policies."""

from regrasp.config import ObjectSettings, RegraspConfig, REPSRunConfig
from regrasp.data import GraspDataset, collect, load_dataset
from regrasp.predictor import FeatureExtractor, cross_validate, modality_features
from regrasp.sthmp import STHMPConfig, descriptor_size, ksvd, omp, sthmp_features

__all__ = ["FeatureExtractor", "GraspDataset", "ObjectSettings", "REPSRunConfig",
           "RegraspConfig", "STHMPConfig", "collect", "cross_validate", "descriptor_size", "ksvd",
           "load_dataset", "modality_features", "omp", "sthmp_features"]
