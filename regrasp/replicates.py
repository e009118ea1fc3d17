"""Replicated evaluations: a Table 1 cell's spread over several runs, and sets compared.

A combined policy's success moves with the distillation (its split and initial weights,
``distill.seed``) as well as with the grasps (round 18: the shipped teachers' four
distillations hold 65.7–69.0 % of the same box grasps). One evaluation per teacher set
cannot tell a teacher change from that spread. :func:`replicate_summary` reads several
``gps regrasp eval --out`` folders per set (each a replicate: another distillation or
training seed, evaluated on the same grasps) and gives each Table 1 cell's mean, standard
deviation and range over them; for each set after the first, the difference of its mean
from the first's and Welch's two-sided t-test over the replicates, whose variance is the
replicates' own spread, not the grasps' (:func:`~regrasp.evaluate.paired_comparison`
answers the per-grasp question for one pair of evaluations).
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.stats import ttest_ind

from gps.utils.plotting import pyplot, save_figure
from regrasp.evaluate import read_rows, table_order

__all__ = ["RATE_COLUMNS", "CellSpread", "ReplicateRow", "paired_plot", "replicate_plot",
           "replicate_rates", "replicate_summary", "replicate_table"]

RATE_COLUMNS = ("after_0", "after_1", "after_2", "after_3", "combined_1")
"""The Table 1 columns that are success rates."""


def replicate_rates(folders: Sequence[Path]) -> dict[str, dict[str, np.ndarray]]:
    """Per object and rate column, one value per folder (NaN where a folder lacks it)."""
    per_folder = [{r["object"]: r for r in read_rows(f)} for f in folders]
    names = table_order(set().union(*per_folder))
    return {n: {c: np.array([float(rows[n][c]) if n in rows else np.nan
                             for rows in per_folder]) for c in RATE_COLUMNS} for n in names}


class CellSpread(NamedTuple):
    """One set's values of one Table 1 cell over its replicates (rates, 0–1)."""

    mean: float
    sd: float
    """Sample standard deviation (NaN for one replicate)."""
    low: float
    high: float
    values: tuple[float, ...]
    """Each replicate's rate, in the order of its folders."""

    @property
    def n(self) -> int:
        """Replicates."""
        return len(self.values)


@dataclass(frozen=True)
class ReplicateRow:
    """A Table 1 cell over the replicates of each set, and each later set against the first."""

    object: str
    column: str
    sets: dict[str, CellSpread]
    versus: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Per set after the first: its mean minus the first's, and Welch's two-sided p of the
    two sets' replicates (NaN below two replicates per set, or with no spread in either)."""

    @property
    def difference(self) -> float:
        """Of two sets, the second's mean minus the first's (NaN otherwise)."""
        return next(iter(self.versus.values()))[0] if len(self.versus) == 1 else np.nan

    @property
    def p(self) -> float:
        """Of two sets, Welch's p of :attr:`difference` (NaN otherwise)."""
        return next(iter(self.versus.values()))[1] if len(self.versus) == 1 else np.nan


def _spread(v: np.ndarray) -> CellSpread:
    return CellSpread(float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else np.nan,
                      float(v.min()), float(v.max()), tuple(float(x) for x in v))


def _versus(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """The mean of b minus that of a, and Welch's two-sided p (NaN where undefined)."""
    spread = len(a) > 1 and len(b) > 1 and (np.ptp(a) > 0 or np.ptp(b) > 0)
    return float(b.mean() - a.mean()), float(
        ttest_ind(b, a, equal_var=False).pvalue) if spread else np.nan


def replicate_summary(groups: Mapping[str, Sequence[Path]]) -> list[ReplicateRow]:
    """Each object's rate columns over the replicates of one or more sets of evaluations.

    Every set after the first is compared with the first (:attr:`ReplicateRow.versus`), as
    configs are compared with a baseline; the rest of the pairs are one call each.

    Args:
        groups: A label per set, each with its evaluation folders (one per replicate).

    Returns:
        A row per object and rate column that every folder of every set holds.

    Raises:
        ValueError: no sets, or a set without folders.
    """
    if not groups:
        raise ValueError("replicate_summary needs at least one set of evaluations")
    empty = [label for label, folders in groups.items() if not folders]
    if empty:
        raise ValueError(f"the set {empty[0]!r} holds no evaluation folders")
    rates = {label: replicate_rates(folders) for label, folders in groups.items()}
    names = table_order(set.intersection(*(set(r) for r in rates.values())))
    first, *later = groups
    rows = []
    for name in names:
        for column in RATE_COLUMNS:
            values = {label: rates[label][name][column] for label in groups}
            if any(np.isnan(v).any() for v in values.values()):
                continue
            rows.append(ReplicateRow(
                name, column, {label: _spread(v) for label, v in values.items()},
                {label: _versus(values[first], values[label]) for label in later}))
    return rows


def replicate_table(rows: list[ReplicateRow]) -> str:
    """:func:`replicate_summary`'s rows as a markdown table (rates in percent)."""
    labels = list(rows[0].sets) if rows else []
    later = labels[1:]
    lines = ["| object | column | " + " | ".join(f"{lab}: mean ± sd [min–max] (n)"
                                                for lab in labels)
             + "".join(f" | {lab} − {labels[0]} | Welch p" for lab in later) + " |",
             "|---|---|" + "---|" * (len(labels) + 2 * len(later))]
    for r in rows:  # one replicate has no sd, and a set without one no test: "–"
        cells = [f"{100 * c.mean:.1f} ± {f'{100 * c.sd:.1f}' if c.n > 1 else '–'} "
                 f"[{100 * c.low:.1f}–{100 * c.high:.1f}] ({c.n})" for c in r.sets.values()]
        for difference, p in r.versus.values():
            cells += [f"{100 * difference:+.1f}", f"{p:.3g}" if np.isfinite(p) else "–"]
        lines.append(f"| {r.object} | {r.column} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def replicate_plot(rows: list[ReplicateRow], path: Path) -> Path:
    """PNG of every replicate's rate, one panel per column of ``rows``, objects side by side.

    Each set's replicates are dots (shifted apart per set), its mean a bar across them: a
    set whose dots sit above the other's in a panel beats it beyond the distillation spread.
    """
    columns = list(dict.fromkeys(r.column for r in rows))
    fig, axes = pyplot().subplots(1, len(columns), figsize=(3.6 * len(columns), 3.2),
                                  squeeze=False)
    for ax, column in zip(axes[0], columns, strict=True):
        cells = [r for r in rows if r.column == column]
        labels = list(cells[0].sets)
        for j, label in enumerate(labels):
            shift = 0.3 * (j - (len(labels) - 1) / 2)
            for i, cell in enumerate(cells):
                v = 100 * np.array(cell.sets[label].values)
                ax.plot(np.full(len(v), i + shift), v, "o", ms=4, alpha=0.7, color=f"C{j}",
                        label=label if i == 0 else None)
                ax.plot([i + shift - 0.12, i + shift + 0.12], [v.mean()] * 2, "-",
                        color=f"C{j}", lw=2)
        ax.set_xticks(range(len(cells)), [c.object for c in cells])
        ax.set(title=column, ylabel="success %")
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].legend(fontsize=8)
    return save_figure(fig, path, dpi=100)


def paired_plot(pairs: Mapping[tuple[str, str], Sequence[tuple[float, float]]],
                pooled: Mapping[tuple[str, str], tuple[float, float]],
                labels: tuple[str, str], path: Path) -> Path:
    """PNG of paired evaluations: per (object, column), each pair's two rates joined by a line.

    Args:
        pairs: Per (object, column) of ``gps regrasp compare``'s table, every pair's rates
            (A, B) as fractions, in the order the pairs were given.
        pooled: Per (object, column), the pooled rates (A, B): the thick line.
        labels: The two sides' names (the x axis).
        path: PNG to write.

    A line that rises from A to B in most pairs is what McNemar's pooled test counts: B
    holds more of the same grasps, draw after draw.
    """
    keys = list(pairs)
    fig, axes = pyplot().subplots(1, len(keys), figsize=(3.0 * len(keys), 3.4), squeeze=False,
                                  sharey=True)
    for ax, key in zip(axes[0], keys, strict=True):
        for i, (a, b) in enumerate(pairs[key]):
            ax.plot([0, 1], [100 * a, 100 * b], "o-", ms=4, alpha=0.6, color="C0",
                    label="one pair" if i == 0 else None)
        ax.plot([0, 1], [100 * v for v in pooled[key]], "-", color="C3", lw=2.5,
                label="pooled")
        ax.set_xticks([0, 1], [textwrap.fill(label, 18) for label in labels], fontsize=8)
        ax.set_xlim(-0.3, 1.3)
        ax.set_title(f"{key[0]}\n{key[1]}", fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].set_ylabel("success %")
    axes[0][0].legend(fontsize=8)
    return save_figure(fig, path, dpi=100)
