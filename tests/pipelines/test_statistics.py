"""Bootstrap intervals and the IQM over seeds, against direct computations."""

import numpy as np
import pytest

from pipelines.evaluation.statistics import (
    estimate,
    interquartile_mean,
    resolved,
    seed_table,
    separation,
)


def test_interval_holds_the_mean_and_matches_a_direct_bootstrap():
    values = [0.98, 0.95, 0.12, 0.78, 1.0, 1.0]
    e = estimate(values)
    assert e.n == 6 and e.mean == pytest.approx(np.mean(values))
    assert e.low < e.mean < e.high <= 1.0
    # percentile bootstrap by hand: the 2.5 and 97.5 % quantiles of resampled means
    rng = np.random.default_rng(1)
    means = rng.choice(values, size=(20000, len(values))).mean(axis=1)
    assert e.low == pytest.approx(np.quantile(means, 0.025), abs=0.02)
    assert e.high == pytest.approx(np.quantile(means, 0.975), abs=0.02)
    assert estimate(values) == e  # seeded: the same table every time


def test_iqm_is_the_mean_of_the_middle_half():
    assert interquartile_mean([0.0, 1.0, 2.0, 3.0, 100.0, 4.0, 5.0, 6.0]) == pytest.approx(3.5)
    assert estimate([0.1, 0.9, 0.8, 0.85, 0.95]).iqm == pytest.approx(np.mean([0.8, 0.85, 0.9]),
                                                                        abs=0.02)
    assert estimate([0.5, 0.6, 0.7, 0.8]).iqm is None  # too few seeds for quartiles


def test_degenerate_and_bad_inputs():
    e = estimate([1.0, 1.0, 1.0])
    assert (e.low, e.mean, e.high) == (1.0, 1.0, 1.0)
    assert estimate([0.4]).format() == "40 %"
    assert estimate([0.5, 0.7]).format().startswith("60 % [")
    with pytest.raises(ValueError, match="finite"):
        estimate([])
    with pytest.raises(ValueError, match="finite"):
        estimate([0.5, float("nan")])


def test_only_intervals_apart_count_as_resolved():
    high = estimate([0.95, 0.97, 1.0, 0.96, 0.98])
    low = estimate([0.5, 0.55, 0.45, 0.6, 0.52])
    wide = estimate([0.1, 1.0, 0.9, 0.2, 1.0])
    assert resolved(high, low) and resolved(low, high)
    assert not resolved(high, wide)
    assert not resolved(high, estimate([0.1]))  # one seed resolves nothing
    assert separation([low, high, wide]) == ["below", "best", "tied"]


def test_the_seed_table_marks_what_its_intervals_resolve():
    table = seed_table({"a": [0.95, 0.97, 1.0, 0.96, 0.98], "b": [0.5, 0.55, 0.45, 0.6, 0.52],
                        "c": [0.9]}, "title")
    assert "| a | 5 | 97 % [" in table and "| best |" in table
    assert "| b | 5 | 52 % [" in table and "below (resolved)" in table
    assert "| c | 1 | 90 % | — | not resolved |" in table
