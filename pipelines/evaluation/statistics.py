"""Figures over seeds that say how sure they are: bootstrap intervals and the IQM.

Agarwal, Schwarzer, Castro, Courville & Bellemare, "Deep reinforcement learning at the edge
of the statistical precipice" (NeurIPS 2021): with a handful of seeds a mean alone does not
rank methods; report it with a 95 % bootstrap confidence interval, and the interquartile
mean (the mean of the middle half of the seeds, robust to one failed seed) once there are
enough seeds for quartiles to mean something. Two methods are told apart only where their
intervals do not overlap. The resampling is :func:`scipy.stats.bootstrap`'s (percentile
intervals, which stay defined when every seed scores the same).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
from scipy import stats

__all__ = ["IQM_MIN_SEEDS", "SeedEstimate", "estimate", "interquartile_mean", "resolved",
           "seed_table", "separation"]

IQM_MIN_SEEDS = 5
"""Seeds from which the interquartile mean is reported."""


class SeedEstimate(NamedTuple):
    """A figure over seeds.

    Attributes:
        n: Seeds.
        mean: Mean over the seeds.
        low: Lower end of its 95 % bootstrap interval (the mean itself for one seed).
        high: Upper end.
        iqm: Interquartile mean, or None for fewer than :data:`IQM_MIN_SEEDS` seeds.
    """

    n: int
    mean: float
    low: float
    high: float
    iqm: float | None

    def format(self, percent: bool = True) -> str:
        """``87 % [78, 95]`` (or in the values' own units without ``percent``)."""
        scale, unit = (100.0, " %") if percent else (1.0, "")
        text = f"{scale * self.mean:.0f}{unit}"
        if self.n > 1:
            text += f" [{scale * self.low:.0f}, {scale * self.high:.0f}]"
        return text


def interquartile_mean(values: Sequence[float] | np.ndarray) -> float:
    """The mean of the values between the first and third quartile (25 % trimmed each side)."""
    return float(stats.trim_mean(np.asarray(values, dtype=float), 0.25))


def estimate(values: Sequence[float], confidence: float = 0.95, resamples: int = 10000,
             seed: int = 0) -> SeedEstimate:
    """The mean of per-seed ``values`` with its bootstrap interval, and the IQM.

    Args:
        values: One figure per seed (at least one).
        confidence: Level of the interval.
        resamples: Bootstrap resamples.
        seed: Seed of the resampling, so a table is the same every time it is written.

    Raises:
        ValueError: No values, or a non-finite one.
    """
    data = np.asarray(values, dtype=float)
    if data.size == 0 or not np.all(np.isfinite(data)):
        raise ValueError(f"need at least one finite value per seed, got {list(values)}")
    mean = float(data.mean())
    iqm = interquartile_mean(data) if data.size >= IQM_MIN_SEEDS else None
    if data.size == 1 or np.all(data == data[0]):
        return SeedEstimate(int(data.size), mean, mean, mean, iqm)
    result = stats.bootstrap((data,), np.mean, confidence_level=confidence,
                             n_resamples=resamples, method="percentile",
                             random_state=np.random.default_rng(seed))
    interval = result.confidence_interval
    return SeedEstimate(int(data.size), mean, float(interval.low), float(interval.high), iqm)


def resolved(a: SeedEstimate, b: SeedEstimate) -> bool:
    """True if the two intervals do not overlap (with one seed on either side: never)."""
    if a.n < 2 or b.n < 2:
        return False
    return a.high < b.low or b.high < a.low


def separation(estimates: Sequence[SeedEstimate]) -> list[str]:
    """Each estimate against the best mean: ``best``, ``below`` (intervals apart) or ``tied``.

    ``tied`` means the intervals overlap the best's: the difference is not resolved.
    """
    if not estimates:
        return []
    best = max(range(len(estimates)), key=lambda i: estimates[i].mean)
    return ["best" if i == best else ("below" if resolved(e, estimates[best]) else "tied")
            for i, e in enumerate(estimates)]


def seed_table(groups: Mapping[str, Sequence[float]], title: str) -> str:
    """A markdown table of one figure per seed, per group: mean [95 % CI], IQM, against the best.

    Args:
        groups: Per row (e.g. a policy), its values, one per seed.
        title: The table's caption.
    """
    names = list(groups)
    estimates = [estimate(groups[name]) for name in names]
    marks = separation(estimates)
    lines = [f"**{title}**", "", "| | seeds | mean [95 % CI] | IQM | against the best |",
             "|---|---|---|---|---|"]
    words = {"best": "best", "below": "below (resolved)", "tied": "not resolved"}
    for name, e, mark in zip(names, estimates, marks, strict=True):
        iqm = "—" if e.iqm is None else f"{100 * e.iqm:.0f} %"
        lines.append(f"| {name} | {e.n} | {e.format()} | {iqm} | {words[mark]} |")
    return "\n".join(lines) + "\n"
