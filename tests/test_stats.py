"""Across-seed statistics: IQM, bootstrap coverage on a known distribution, the stratified
comparison, probability of improvement, and determinism of the seeded rngs."""

from __future__ import annotations

import numpy as np
import pytest

from reproduce.analysis import stats
from reproduce.analysis.metrics import pct_increase_reward


def test_iqm_is_the_mean_of_the_middle_half():
    assert stats.iqm(np.arange(1.0, 9.0)) == 4.5  # drops 1, 2 and 7, 8
    x = np.array([0.0, 1, 2, 3, 4, 5, 6, 7, 8, 1000])  # 10 seeds: 2 cut each side
    assert stats.iqm(x) == pytest.approx(np.mean([2, 3, 4, 5, 6, 7]))
    np.testing.assert_allclose(stats.iqm(np.stack([x, -x]), axis=-1), [4.5, -4.5])


def test_bootstrap_interval_of_the_mean_covers_a_known_mean_about_95_percent():
    rng = np.random.default_rng(123)
    hits = 0
    for _ in range(200):
        x = rng.normal(5.0, 2.0, size=30)
        lo, hi = stats.bootstrap_ci(x, stats.mean, n_boot=1000, rng=rng)
        hits += lo <= 5.0 <= hi
    assert 0.90 <= hits / 200 <= 0.98, hits


def test_stratified_comparison_covers_a_known_percentage():
    rng = np.random.default_rng(7)
    true = pct_increase_reward(110.0, 100.0)
    hits = 0
    for _ in range(100):
        new, old = rng.normal(110, 5, 20), rng.normal(100, 5, 20)
        lo, hi = stats.stratified_bootstrap_compare(
            new, old, stats.mean, pct_increase_reward, n_boot=1000, rng=rng
        )
        hits += lo <= true <= hi
    assert 0.88 <= hits / 100 <= 0.99, hits


def test_stratified_comparison_resamples_each_method_on_its_own():
    # old is constant: the interval of new - old is the interval of new, shifted
    new, old = np.arange(10.0), np.full(7, 3.0)
    lo, hi = stats.stratified_bootstrap_diff(new, old, rng=np.random.default_rng(0))
    assert lo < 4.5 - 3 < hi and hi - lo > 1.0
    # unequal seed counts are fine; a constant pair gives a point
    assert stats.stratified_bootstrap_diff(
        np.full(4, 2.0), np.full(9, 1.0), rng=np.random.default_rng(0)
    ) == (1.0, 1.0)


def test_bootstrap_is_deterministic_given_its_generator_and_refuses_none():
    x = np.random.default_rng(0).normal(size=10)
    a = stats.bootstrap_ci(x, stats.iqm, rng=stats.rng_for(0, "table4", "row"))
    b = stats.bootstrap_ci(x, stats.iqm, rng=stats.rng_for(0, "table4", "row"))
    c = stats.bootstrap_ci(x, stats.iqm, rng=stats.rng_for(0, "table4", "other row"))
    assert a == b and a != c
    with pytest.raises(ValueError, match="Generator"):
        stats.bootstrap_ci(x)
    assert stats.bootstrap_ci([4.0], rng=np.random.default_rng(0)) == (4.0, 4.0)
    assert all(np.isnan(stats.bootstrap_ci([], rng=np.random.default_rng(0))))


def test_probability_of_improvement_counts_pairs_and_half_ties():
    assert stats.probability_of_improvement([1, 2, 3], [2, 2, 2]) == pytest.approx(0.5)
    assert stats.probability_of_improvement([3, 4], [1, 2]) == 1.0
    assert stats.probability_of_improvement([3, 4], [1, 2], higher_is_better=False) == 0.0
    assert stats.probability_of_improvement([1, 5], [2, 3, 4]) == pytest.approx(3 / 6)
    assert stats.probability_of_improvement([2.0], [2.0]) == 0.5


def test_summarize_and_curve_band():
    s = stats.summarize(np.arange(10.0), np.random.default_rng(0))
    assert s["n"] == 10 and s["mean"] == 4.5 and s["iqm"] == 4.5
    assert s["mean_lo"] < 4.5 < s["mean_hi"] and s["iqm_lo"] < 4.5 < s["iqm_hi"]
    curves = np.stack([np.linspace(0, 1, 5) + k for k in range(6)])
    mean, lo, hi = stats.curve_band(curves, np.random.default_rng(0))
    np.testing.assert_allclose(mean, curves.mean(0))
    assert mean.shape == lo.shape == hi.shape == (5,)
    assert np.all(lo < mean) and np.all(mean < hi)
