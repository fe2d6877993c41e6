"""Readings of Section 4.1's stability rule (D22, D30-D32): "the curve's final reward
fluctuations [do] not exceed 10% of the overall value".

D22 (the default, every committed table) reads it as: the window curve enters, for good,
the band of +-10% of its own final value around that final value. Three words of the
sentence admit other readings, each a field of ``StabilityRule``:

- D30 ``reference``, what "the overall value" is, whose 10% is the band's half-width:
  ``own_final`` the curve's own final value (D22); ``overall_final`` the **Overall**
  curve's final value (Tables 4 and 5 name a curve "Overall"); ``range`` the curve's range
  over training (max - min of its window means: "overall" as the whole curve's scale);
  ``mean`` the curve's mean over training (its overall value across all episodes).
- D31 ``entry``, what "final fluctuations do not exceed" requires: ``for_good`` (D22) the
  curve stays inside from that window to the end of training; ``stays`` it first enters
  and stays inside for ``stay_windows`` consecutive windows (the steady state a reader
  sees on a plotted curve that flattens for a while).
- D32 ``smoothing``: the fluctuations of the curve as plotted, either the window means
  themselves (1) or their trailing moving mean over ``smoothing`` windows.

The band is always centred on the curve's final value, the stable reward of D23 (mean of
the last 3 raw windows), and its width is always 10%; the window stays 1,000 episodes
(every Table 5 number is a multiple of 1,000).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Annotated, Literal, get_args

import numpy as np
from pydantic import Field, Strict
from pydantic.dataclasses import dataclass

from agents.config import CONFIG

from . import metrics

Reference = Literal["own_final", "overall_final", "range", "mean"]
Entry = Literal["for_good", "stays"]
REFERENCES = get_args(Reference)
Windows = Annotated[int, Strict(), Field(ge=1, le=25)]


@dataclass(frozen=True, config=CONFIG)
class StabilityRule:
    """One reading of the stability rule; the defaults are D22's."""

    reference: Reference = "own_final"
    entry: Entry = "for_good"
    stay_windows: Windows = 3
    """D31: how many consecutive windows ``stays`` needs (ignored by ``for_good``)."""
    smoothing: Windows = 1
    """D32: trailing moving mean over this many windows before the test (1: none)."""

    def __post_init__(self) -> None:
        if self.entry == "for_good" and self.stay_windows != 3:
            raise ValueError(
                "stay_windows is read only with entry='stays'; leave it at 3 with 'for_good'"
            )

    @property
    def name(self) -> str:
        """A short stable label, e.g. ``own_final/for_good/s1`` or ``range/stays3/s3``."""
        entry = "for_good" if self.entry == "for_good" else f"stays{self.stay_windows}"
        return f"{self.reference}/{entry}/s{self.smoothing}"

    def departures(self) -> int:
        """How many of the three readings (D30, D31, D32) differ from D22's."""
        d = StabilityRule()
        return sum(
            (self.reference != d.reference, self.entry != d.entry, self.smoothing != d.smoothing)
        )

    @classmethod
    def from_dict(cls, data: Mapping) -> StabilityRule:
        return cls(**dict(data))

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


D22 = StabilityRule()


def smooth(means: np.ndarray, k: int) -> np.ndarray:
    """Trailing moving mean over ``k`` windows ``[windows]`` (the first ``k - 1`` points
    average what exists so far), so point ``j`` uses windows ``<= j`` only."""
    means = np.asarray(means, dtype=np.float64)
    if k == 1 or means.size == 0:
        return means
    c = np.cumsum(np.concatenate([[0.0], means]))
    j = np.arange(means.size)
    lo = np.maximum(0, j - k + 1)
    return (c[j + 1] - c[lo]) / (j + 1 - lo)


def half_width(means: np.ndarray, overall_means: np.ndarray, rule: StabilityRule) -> float:
    """10% of the rule's reference value (D30) for a curve of window means ``means``; the
    Overall curve's ``overall_means`` are read only by ``overall_final``."""
    means = np.asarray(means, dtype=np.float64)
    if rule.reference == "own_final":
        ref = abs(metrics.stable_reward(means))
    elif rule.reference == "overall_final":
        ref = abs(metrics.stable_reward(overall_means))
    elif rule.reference == "range":
        ref = float(means.max() - means.min())
    else:
        ref = abs(float(means.mean()))
    return metrics.BAND * ref


def stable_time(
    means: np.ndarray,
    overall_means: np.ndarray,
    rule: StabilityRule = D22,
    window: int = metrics.WINDOW,
) -> int | None:
    """Episodes to the stable state under ``rule``, or ``None`` if never reached.

    ``means`` ``[windows]`` (the curve's window means); the answer is ``(k+1)*window``
    for the first qualifying window ``k`` (the end of that window, as D22 counts). Under
    ``for_good`` the last window must be inside; under ``stays`` a run of
    ``stay_windows`` inside windows qualifies, and so does a shorter one that reaches the
    last window (the curve stays inside to the end of what was observed). Equal to
    ``metrics.stable_training_time`` for the default rule (tested).
    """
    means = np.asarray(means, dtype=np.float64)
    if means.ndim != 1:
        raise ValueError(f"means must be 1-D [windows], got shape {means.shape}")
    if means.size == 0:
        return None
    centre = metrics.stable_reward(means)
    inside = np.abs(smooth(means, rule.smoothing) - centre) <= half_width(
        means, overall_means, rule
    )
    if rule.entry == "for_good":
        if not inside[-1]:
            return None
        outside = np.flatnonzero(~inside)
        k = int(outside[-1]) + 1 if outside.size else 0
        return (k + 1) * int(window)
    n, run = inside.size, rule.stay_windows
    for k in range(n):
        stretch = inside[k : k + run]
        if stretch.all() and (stretch.size == run or k + stretch.size == n):
            return (k + 1) * int(window)
    return None


def grid() -> tuple[StabilityRule, ...]:
    """The readings fitted (pre-registered in results/stability/PREREGISTRATION.md), D22
    first: 4 references x 3 entries (for good, stays 3, stays 5) x 2 smoothings (none,
    3 windows) = 24."""
    out = []
    for smoothing in (1, 3):
        for entry, k in (("for_good", 3), ("stays", 3), ("stays", 5)):
            for reference in REFERENCES:
                out.append(StabilityRule(reference, entry, k, smoothing))
    return tuple(out)


class RunMetricsMemo:
    """``metrics.run_metrics`` computed once per run (a run's curves do not depend on the
    rule), for the fit and the grid, which read every run under each of the 24 readings."""

    def __init__(self) -> None:
        self._memo: dict[int, tuple[object, dict]] = {}

    def __call__(self, run) -> dict:
        if id(run) not in self._memo:  # the run is kept with its result, so its id stays its own
            self._memo[id(run)] = (run, metrics.run_metrics(run))
        return self._memo[id(run)][1]


def by_name(name: str) -> StabilityRule:
    for rule in grid():
        if rule.name == name:
            return rule
    raise ValueError(f"unknown stability rule {name!r}; allowed: {[r.name for r in grid()]}")
