"""Across-seed statistics: mean, IQM, percentile-bootstrap intervals, probability of
improvement (what the paper does not report; see REPRODUCIBILITY.md).

Every function that resamples takes an explicit ``numpy.random.Generator``; ``rng_for``
derives one from a base seed and the row's name, so a table row's interval depends on
nothing but its data and its name (byte-identical tables, any row order).

One Table 4/5 row is one task, so rliable's *stratified* bootstrap (resample runs within
each task) reduces to resampling seeds; for a comparison the two methods are resampled
independently, each within its own runs (``stratified_bootstrap_compare``).
"""

from __future__ import annotations

import zlib
from collections.abc import Callable

import numpy as np
from scipy.stats import trim_mean

Stat = Callable[..., np.ndarray]
N_BOOT = 2000
ALPHA = 0.05


def rng_for(seed: int, *names: str) -> np.random.Generator:
    """A Generator seeded by ``seed`` and a stable hash (CRC-32) of each name."""
    return np.random.default_rng([int(seed), *(zlib.crc32(n.encode()) for n in names)])


def mean(x: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(x, axis=axis)


def iqm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean: mean of the middle 50% (``scipy.stats.trim_mean(x, 0.25)``, as
    rliable). With 10 seeds the 2 lowest and 2 highest are dropped."""
    return trim_mean(np.asarray(x, dtype=np.float64), 0.25, axis=axis)


def _clean(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64).ravel()
    return x[np.isfinite(x)]


def _resample(x: np.ndarray, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """``[n_boot, n]`` samples of ``x`` ``[n]`` drawn with replacement."""
    return x[rng.integers(0, x.size, size=(n_boot, x.size))]


def _percentile(samples: np.ndarray, alpha: float) -> tuple[float, float]:
    samples = samples[np.isfinite(samples)]
    if samples.size == 0:
        return float("nan"), float("nan")
    lo, hi = np.percentile(samples, [100 * alpha / 2, 100 * (1 - alpha / 2)])
    return float(lo), float(hi)


def bootstrap_ci(
    x: np.ndarray,
    stat: Stat = mean,
    n_boot: int = N_BOOT,
    alpha: float = ALPHA,
    rng: np.random.Generator | None = None,
) -> tuple[float, float]:
    """Percentile-bootstrap ``1 - alpha`` interval of ``stat`` over ``x`` ``[seeds]``.

    ``stat(samples, axis=-1)`` must reduce ``[n_boot, seeds]`` to ``[n_boot]``. Non-finite
    entries of ``x`` are dropped; one value gives a zero-width interval; none gives NaN.
    """
    if rng is None:
        raise ValueError("bootstrap_ci needs an explicit numpy Generator (rng=...)")
    x = _clean(x)
    if x.size == 0:
        return float("nan"), float("nan")
    return _percentile(stat(_resample(x, n_boot, rng), axis=-1), alpha)


def stratified_bootstrap_compare(
    x_new: np.ndarray,
    x_old: np.ndarray,
    stat: Stat = mean,
    compare: Callable[[np.ndarray, np.ndarray], np.ndarray] = np.subtract,
    n_boot: int = N_BOOT,
    alpha: float = ALPHA,
    rng: np.random.Generator | None = None,
) -> tuple[float, float]:
    """Percentile-bootstrap interval of ``compare(stat(new), stat(old))``.

    Seeds are resampled within each method independently (``x_new`` ``[seeds_new]``,
    ``x_old`` ``[seeds_old]``); ``compare`` is e.g. ``metrics.pct_increase_reward``.
    """
    if rng is None:
        raise ValueError("stratified_bootstrap_compare needs an explicit numpy Generator")
    x_new, x_old = _clean(x_new), _clean(x_old)
    if x_new.size == 0 or x_old.size == 0:
        return float("nan"), float("nan")
    s_new = stat(_resample(x_new, n_boot, rng), axis=-1)
    s_old = stat(_resample(x_old, n_boot, rng), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return _percentile(np.asarray(compare(s_new, s_old), dtype=np.float64), alpha)


def stratified_bootstrap_diff(
    x_new: np.ndarray,
    x_old: np.ndarray,
    stat: Stat = mean,
    n_boot: int = N_BOOT,
    alpha: float = ALPHA,
    rng: np.random.Generator | None = None,
) -> tuple[float, float]:
    """Interval of ``stat(new) - stat(old)`` (``stratified_bootstrap_compare``)."""
    return stratified_bootstrap_compare(x_new, x_old, stat, np.subtract, n_boot, alpha, rng)


def probability_of_improvement(
    x_new: np.ndarray, x_old: np.ndarray, higher_is_better: bool = True
) -> float:
    """``P(X > Y) + 0.5 P(X = Y)`` over all seed pairs, X from ``x_new`` and Y from
    ``x_old`` (rliable's definition for one task; ``<`` if lower is better). NaN if empty."""
    x, y = _clean(x_new), _clean(x_old)
    if x.size == 0 or y.size == 0:
        return float("nan")
    diff = x[:, None] - y[None, :]
    if not higher_is_better:
        diff = -diff
    return float(np.mean(diff > 0) + 0.5 * np.mean(diff == 0))


def summarize(x: np.ndarray, rng: np.random.Generator) -> dict[str, float]:
    """Mean and IQM of ``x`` ``[seeds]``, each with its bootstrap interval, and ``n``."""
    x = _clean(x)
    if x.size == 0:
        nan = float("nan")
        return dict(n=0, mean=nan, mean_lo=nan, mean_hi=nan, iqm=nan, iqm_lo=nan, iqm_hi=nan)
    m_lo, m_hi = bootstrap_ci(x, mean, rng=rng)
    q_lo, q_hi = bootstrap_ci(x, iqm, rng=rng)
    return dict(
        n=int(x.size),
        mean=float(x.mean()),
        mean_lo=m_lo,
        mean_hi=m_hi,
        iqm=float(iqm(x)),
        iqm_lo=q_lo,
        iqm_hi=q_hi,
    )


def curve_band(
    curves: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean across seeds and its bootstrap band per window: ``curves`` ``[seeds, windows]``
    -> ``(mean, lo, hi)``, each ``[windows]``. One resampling of seeds serves all windows."""
    curves = np.asarray(curves, dtype=np.float64)
    if curves.ndim != 2:
        raise ValueError(f"curves must be [seeds, windows], got shape {curves.shape}")
    idx = rng.integers(0, curves.shape[0], size=(N_BOOT, curves.shape[0]))
    boot = curves[idx].mean(axis=1)  # [N_BOOT, windows]
    lo, hi = np.percentile(boot, [100 * ALPHA / 2, 100 * (1 - ALPHA / 2)], axis=0)
    return curves.mean(axis=0), lo, hi
