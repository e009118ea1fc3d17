"""Beltran-Hernandez et al. §IV-B, Table I: each policy's success on each object, seen or not."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from envs.config import ConditionConfig
from gps.utils.io import atomic_write_text
from pipelines.evaluation.jobs import PlacementOverride, PolicyRef, evaluate_conditions
from pipelines.evaluation.tables import Table, column_label, object_label

__all__ = ["generalization_job", "generalization_table", "write_generalization"]


def generalization_job(ref: PolicyRef, objects: list[str], trials: int = 20,
                       placement: PlacementOverride | None = None, seed: int = 0,
                       progress: bool = False, threads: int | None = None,
                       ablate: str | None = None, ceiling: bool = False) -> dict[str, Any]:
    """Evaluate one policy on every object, placed where the policy was trained to grasp.

    Objects are names of ``envs.objects.OBJECTS`` or mesh/URDF paths; with ``ceiling``
    each object's scripted grasp from the true posture runs the same placements too.
    """
    def build(position: tuple[float, float]) -> list[ConditionConfig]:
        return [ConditionConfig(o, position=position) for o in objects]

    return evaluate_conditions(ref, build, trials, placement or PlacementOverride(), seed,
                               progress, threads, ablate, ceiling)


def generalization_table(results: list[dict[str, Any]]) -> Table:
    """Table I: rows are the objects, columns the policies, a last row of means."""
    objects = [c["object"] for c in results[0]["conditions"]]
    for r in results:
        if [c["object"] for c in r["conditions"]] != objects:
            raise ValueError(f"policy {r['policy']} was evaluated on other objects than "
                             f"{results[0]['policy']}")
    values = np.array([[c["success_rate"] for c in r["conditions"]] for r in results]).T
    trials = len(results[0]["conditions"][0]["trials"])
    return Table("Generalisation: success per object (Beltran-Hernandez et al., Table I)",
                 "object",
                 [object_label(o) for o in objects],
                 [column_label(r) for r in results], values, trials).with_mean_row()


def write_generalization(results: list[dict[str, Any]], out: Path) -> Table:
    """Write ``generalization.{md,csv,png,json}`` (the JSON holds every trial) into ``out``."""
    table = generalization_table(results)
    table.write(out / "generalization")
    table.heatmap(out / "generalization.png")
    atomic_write_text(out / "generalization.json", json.dumps(results, indent=1))
    return table
