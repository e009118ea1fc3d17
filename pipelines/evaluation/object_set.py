"""A policy over a set of objects: per-object success beside each object's ceiling.

An object the scripted grasp cannot take from its true posture (its *ceiling*,
``ceiling`` of :func:`pipelines.evaluation.jobs.evaluate_conditions`) says nothing about the
policy's vision, so the set's figures are given over every object and over the *graspable*
ones (ceiling ≥ :data:`GRASPABLE`): the mean success with a 95 % bootstrap interval over the
objects, and the share of graspable objects the policy takes less than half the time.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from gps.utils.io import atomic_write_text
from gps.utils.plotting import pyplot, save_figure
from pipelines.evaluation.statistics import estimate
from pipelines.evaluation.tables import column_label, object_label

__all__ = ["GRASPABLE", "set_summary", "write_object_set"]

GRASPABLE = 0.8
"""Ceiling from which an object counts as graspable."""


def set_summary(result: dict[str, Any]) -> dict[str, Any]:
    """The set's figures of one policy's result (see the module docstring).

    Returns:
        ``{"policy", "objects", "mean", "interval", "graspable", "graspable_mean",
        "graspable_interval", "graspable_below_half", "ungraspable"}`` (the graspable figures
        None without ceilings).
    """
    rates = np.array([c["success_rate"] for c in result["conditions"]])
    overall = estimate(rates.tolist())
    out: dict[str, Any] = {"policy": column_label(result), "objects": len(rates),
                           "mean": overall.mean, "interval": [overall.low, overall.high],
                           "graspable": None, "graspable_mean": None, "graspable_interval": None,
                           "graspable_below_half": None, "ungraspable": []}
    if all("ceiling" in c for c in result["conditions"]):
        ceilings = np.array([c["ceiling"] for c in result["conditions"]])
        mask = ceilings >= GRASPABLE
        out["graspable"] = int(mask.sum())
        out["ungraspable"] = [c["object"] for c, m in zip(result["conditions"], mask,
                                                          strict=True) if not m]
        if mask.any():
            graspable = estimate(rates[mask].tolist())
            out["graspable_mean"] = graspable.mean
            out["graspable_interval"] = [graspable.low, graspable.high]
            out["graspable_below_half"] = float(np.mean(rates[mask] < 0.5))
    return out


def summary_line(summary: dict[str, Any]) -> str:
    """One line of :func:`set_summary`'s figures."""
    low, high = summary["interval"]
    line = (f"{summary['policy']}: {summary['objects']} objects, mean success "
            f"{100 * summary['mean']:.0f} % [{100 * low:.0f}, {100 * high:.0f}]")
    if summary["graspable"] is not None:
        line += f"; {summary['graspable']} graspable (ceiling >= {100 * GRASPABLE:.0f} %)"
        if summary["graspable_mean"] is not None:
            low, high = summary["graspable_interval"]
            line += (f": {100 * summary['graspable_mean']:.0f} % [{100 * low:.0f}, "
                     f"{100 * high:.0f}], {100 * summary['graspable_below_half']:.0f} % of "
                     f"them below 50 %")
    return line


def write_object_set(results: list[dict[str, Any]], out: Path) -> list[str]:
    """Write ``object_set.csv`` and the sorted bar plot ``object_set.png``; the summary lines.

    The CSV has a row per object: each result's success (a column per policy and ablation)
    and the ceiling where it was measured.
    """
    objects = [c["object"] for c in results[0]["conditions"]]
    ceilings = [c.get("ceiling") for c in results[0]["conditions"]]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["object", *[column_label(r) for r in results], "ceiling"])
    for i, name in enumerate(objects):
        writer.writerow([name, *[f"{r['conditions'][i]['success_rate']:.3f}" for r in results],
                         "" if ceilings[i] is None else f"{ceilings[i]:.3f}"])
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "object_set.csv", buf.getvalue())
    _bar_plot(results, out / "object_set.png")
    return [summary_line(set_summary(r)) for r in results]


def _bar_plot(results: list[dict[str, Any]], path: Path) -> Path:
    """Each object's success under each result, objects sorted by the first result's."""
    first = np.array([c["success_rate"] for c in results[0]["conditions"]])
    order = np.argsort(-first, kind="stable")
    n = len(order)
    fig, ax = pyplot().subplots(figsize=(max(6.0, 0.12 * n + 2.0), 3.2))
    width = 0.8 / len(results)
    for j, r in enumerate(results):
        rates = np.array([c["success_rate"] for c in r["conditions"]])[order]
        ax.bar(np.arange(n) + (j - (len(results) - 1) / 2) * width, 100 * rates, width,
               label=column_label(r))
    ceilings = [c.get("ceiling") for c in results[0]["conditions"]]
    if all(c is not None for c in ceilings):
        ax.plot(np.arange(n), 100 * np.asarray(ceilings, dtype=float)[order], "k_",
                markersize=6, label="ceiling (scripted grasp, true posture)")
    labels = [object_label(results[0]["conditions"][i]["object"]) for i in order]
    ax.set_xticks(np.arange(n), labels, rotation=90, fontsize=5 if n > 30 else 8)
    ax.set_ylabel("success %")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("Success per object, sorted", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)
