"""Pretraining of the policy's conv layers (Beltran-Hernandez et al. §III-B).

:mod:`pipelines.pretrain.data` renders the regressor's data set (simulator only: its worker
processes start without torch); :mod:`pipelines.pretrain.regressor` trains and caches the
regressor.
"""

__all__ = ["data", "regressor"]
