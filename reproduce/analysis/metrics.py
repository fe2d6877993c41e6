"""The paper's evaluation metrics, one place for tables and figures alike (D21-D25).

- D21 team curves and 1000-episode window means (PARL's ``episode_reward`` and ``STAT_RATE``);
- D22 stable training time: the episode count at which the window curve enters, for good,
  the band of +-10% around its final value (Section 4.1: "the curve's final reward
  fluctuations [do] not exceed 10% of the overall value");
- D23 stable reward: the final value, the mean of the last 3 windows;
- D24 prediction rate with Clopper-Pearson intervals, per success definition;
- D25 the paper's two percentage formulas and the two ways it prints them.

Pure numpy (and ``scipy.stats.beta``); no randomness.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from decimal import ROUND_HALF_UP, Decimal
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import beta

from ..protocol import PAPER_SCENES, WINDOW
from ..store.runfolder import TEAMS, RunLog, read_config

CURVES = ("overall", "detection", "interference")
"""Figure 5/9 panels (a), (b), (c) and the ``Curves`` column of Tables 4 and 5."""
BAND = 0.10
"""D22: Section 4.1's 10%."""
REF_WINDOWS = 3
"""D22/D23: the final value is the mean of the last 3 windows."""
SUCCESS_DEFINITIONS = ("random_detector_in_box", "all_in_box", "any_detection")
"""D24: the default (a detector drawn uniformly at random is in the red box at the last
step) first, then "all four detectors inside" and "any detection during the episode"."""


# ------------------------------------------------------------------------------- D21
def team_curves(run: RunLog) -> dict[str, np.ndarray]:
    """Per-episode curves of one run (D21), each float64 ``[episodes]``.

    ``overall`` sums every agent's return (PARL's ``episode_reward``), ``detection`` the
    detectors', ``interference`` the interference agents' (only the red ones under D28
    ``red``, see ``interference_members``). Overall = detection + interference by
    construction (the paper's 88.6 != 172.97 - 25.45 is noted in D21).
    """
    returns = np.asarray(run.returns, dtype=np.float64)
    if returns.ndim != 2 or returns.shape[1] != len(run.teams):
        raise ValueError(
            f"returns must be [episodes, {len(run.teams)} agents], got shape {returns.shape}"
        )
    members = {team: run.team_mask(team) for team in TEAMS}
    if interference_members(run) == "red":
        members["interference"] &= np.array([n.startswith("interferer") for n in run.agent_names])
    out = {"overall": returns[:, members["detection"] | members["interference"]].sum(axis=1)}
    for team, mask in members.items():
        out[team] = returns[:, mask].sum(axis=1)
    return out


def interference_members(run: RunLog) -> str:
    """Which targets the Interference curve sums: ``red`` when the run's scene leaves the
    purple agents out of Eq. 11's sums (D28 ``eq11_targets = red``; Fig. 9c plots the red
    interference agents), else ``all``. Overall is then detection + red."""
    env = _run_config(run).get("env", {})
    return "red" if env.get("eq11_targets") == "red" else "all"


def window_means(x: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """Means over non-overlapping windows along the last axis (D21).

    ``x`` ``[..., episodes]`` -> ``[..., episodes // window]``; an incomplete last window
    is dropped, as PARL logs only after each full ``STAT_RATE`` episodes. Window ``k``
    covers episodes ``k*window+1 .. (k+1)*window`` and is plotted at ``(k+1)*window``.
    """
    if not isinstance(window, int | np.integer) or window < 1:
        raise ValueError(f"window must be a positive integer, got {window!r}")
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[-1] // window
    return x[..., : n * window].reshape(*x.shape[:-1], n, window).mean(axis=-1)


def window_ends(n_windows: int, window: int = WINDOW) -> np.ndarray:
    """Episode count at the end of each window, ``[n_windows]``: the x axis of Fig. 5/9."""
    return (np.arange(n_windows) + 1) * window


# ------------------------------------------------------------------------- D22, D23
def stable_reward(means: np.ndarray) -> float:
    """D23: the stable reward value, the mean of the last ``REF_WINDOWS`` window means.

    ``means`` ``[windows]``; with fewer windows than ``REF_WINDOWS`` all are used; NaN if
    there are none.
    """
    means = np.asarray(means, dtype=np.float64)
    if means.ndim != 1:
        raise ValueError(f"means must be 1-D [windows], got shape {means.shape}")
    if means.size == 0:
        return math.nan
    return float(means[-REF_WINDOWS:].mean())


def stable_training_time(means: np.ndarray, window: int = WINDOW, band: float = BAND) -> int | None:
    """D22: episodes needed to reach the stable state, or ``None`` if never reached.

    ``means`` ``[windows]`` are window means (``window_means``). ``ref`` is the stable
    reward (``stable_reward``). The answer is ``(k+1)*window`` for the first window ``k``
    such that window ``k`` and every later one lie within ``ref +- band*|ref|``.

    We count to the *end* of that first stable window: that is where the curve's point
    sits on the paper's episode axis (PARL logs the mean of episodes ``1..1000`` at
    episode 1000), so reading Fig. 6a/10a off the curve gives this number; it is a
    multiple of the window, as all of Table 5's values are multiples of 1000. (Counting
    to the window's start would give ``k*window``, also a multiple, 1000 less.)
    ``None`` when the last window itself is outside the band.
    """
    means = np.asarray(means, dtype=np.float64)
    if means.ndim != 1:
        raise ValueError(f"means must be 1-D [windows], got shape {means.shape}")
    if means.size == 0:
        return None
    ref = stable_reward(means)
    inside = np.abs(means - ref) <= band * abs(ref)
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    k = int(outside[-1]) + 1 if outside.size else 0
    return (k + 1) * int(window)


def run_window(run: RunLog) -> int:
    """The window of a run: its config's ``window``, else D21's ``WINDOW``.

    A run too short for ``REF_WINDOWS`` complete windows (a ``--quick`` run without a
    ``window`` in its config) gets ``episodes // (REF_WINDOWS + 3)``, at least 1.
    """
    window = _run_config(run).get("window")
    window = int(window) if isinstance(window, int) and window else WINDOW
    episodes = int(np.asarray(run.returns).shape[0])
    if episodes // window < REF_WINDOWS:
        window = max(1, episodes // (REF_WINDOWS + 3))
    return window


def _run_config(run: RunLog) -> dict[str, Any]:
    if run.folder is None or not (Path(run.folder) / "config.json").exists():
        return {}
    return read_config(Path(run.folder))


def run_metrics(run: RunLog, window: int | None = None) -> dict[str, dict[str, Any]]:
    """Per curve of one run: ``means`` ``[windows]``, ``stable_reward``, ``stable_time``
    (``None`` if never stable), ``episodes`` and ``window``."""
    window = run_window(run) if window is None else window
    out = {}
    for name, curve in team_curves(run).items():
        means = window_means(curve, window)
        out[name] = {
            "means": means,
            "stable_reward": stable_reward(means),
            "stable_time": stable_training_time(means, window),
            "episodes": int(curve.size),
            "window": int(window),
        }
    return out


# ------------------------------------------------------------------------------- D25
def pct_increase_reward(new: Any, old: Any) -> Any:
    """Table 4's percentage increase, ``(new - old) / |old| * 100`` (D25).

    A negative reward moving toward zero is an increase (-25.45 -> -19.91 gives 21.77%).
    Works elementwise on arrays.
    """
    new, old = np.asarray(new, dtype=np.float64), np.asarray(old, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = (new - old) / np.abs(old) * 100.0
    return float(out) if out.ndim == 0 else out


def pct_increase_time(new: Any, old: Any) -> Any:
    """Table 5's percentage increase of speed, ``(old - new) / old * 100`` (D25): the
    reduction in episodes to the stable state (17,000 -> 13,000 gives 23.52%)."""
    new, old = np.asarray(new, dtype=np.float64), np.asarray(old, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = (old - new) / old * 100.0
    return float(out) if out.ndim == 0 else out


PAPER_ROUNDING = {"table4": "double_round", "table5": "truncate"}
"""How each table's printed percentages follow from its printed values (D25, tested).

Table 5 truncates: 23.529 -> 23.52, 17.647 -> 17.64 (rounding would give 23.53, 17.65).
Table 4 is *not* truncated: 8.8455 -> 8.85, 21.768 -> 21.77 and 25.847 -> 25.85 are
rounded. Its 16.89 is neither truncation nor rounding of 16.8849 (both give 16.88);
rounding to 3 decimals first (16.885) and then to 2, half up, gives all six values of
Table 4, as would percentages computed from unrounded rewards. The text's 25.86 for the
tracking overall row follows from neither and is recorded beside the table's 25.85.
"""


def paper_rounding(x: float, mode: str = "truncate") -> float:
    """A percentage printed the way the paper prints it (D25): ``truncate`` to 2 decimals
    (Table 5), or ``double_round``: half-up to 3 decimals, then to 2 (Table 4)."""
    if not math.isfinite(x):
        return x
    d = Decimal(repr(round(float(x), 9)))  # drop float noise (20.000000000000004)
    if mode == "truncate":
        return float(d.quantize(Decimal("0.01"), rounding="ROUND_DOWN"))
    if mode == "double_round":
        d3 = d.quantize(Decimal("0.001"), rounding=ROUND_HALF_UP)
        return float(d3.quantize(Decimal("0.01"), rounding=ROUND_HALF_UP))
    raise ValueError(f"mode must be 'truncate' or 'double_round', got {mode!r}")


# ------------------------------------------------------------------------------- D24
def clopper_pearson(k: int, n: int) -> tuple[float, float]:
    """Exact (Clopper-Pearson) two-sided 95% interval of a binomial rate k/n.

    ``lo = Beta(0.025; k, n-k+1)``, ``hi = Beta(0.975; k+1, n-k)``, with ``lo = 0``
    for ``k = 0`` and ``hi = 1`` for ``k = n``. 92/100 gives [0.848, 0.965] (D24).
    """
    k, n = int(k), int(n)
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n and n >= 1, got k={k}, n={n}")
    lo = 0.0 if k == 0 else float(beta.ppf(0.025, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(0.975, k + 1, n - k))
    return lo, hi


def prediction_blocks(evaluation: Any) -> list[dict[str, Any]]:
    """Every prediction-rate block found anywhere in an ``eval.json`` dict, in key order.

    A block is a mapping with ``scenes`` (int) and ``successes`` (a mapping from success
    definition to a count, or to a list of 0/1 per scene), e.g. ``{"scenes": 1000,
    "successes": {"random_detector_in_box": 917, "all_in_box": 702, "any_detection": 990}}``
    (D24); the paper-sized ``{"scenes": 100, ...}`` block is found the same way, also
    nested in another block (``reproduce.run.evaluate`` puts it under ``paper_sized``). If the
    dict has a ``final`` key, only that part is searched (periodic evaluations during
    training are not the trained policy's prediction rate).
    """
    found: list[dict[str, Any]] = []

    def walk(node: Any) -> None:
        if isinstance(node, Mapping):
            if isinstance(node.get("scenes"), int) and isinstance(node.get("successes"), Mapping):
                found.append(node)
            for key in sorted(node):
                if key != "successes":
                    walk(node[key])
        elif isinstance(node, list):
            for item in node:
                walk(item)

    if isinstance(evaluation, Mapping) and "final" in evaluation:
        evaluation = evaluation["final"]
    walk(evaluation)
    return found


def prediction_rate(evaluation: Any) -> list[dict[str, Any]]:
    """Prediction rates with Clopper-Pearson intervals, one dict per (scene count,
    definition): ``scenes``, ``definition``, ``successes``, ``rate``, ``ci_low``,
    ``ci_high`` (D24), largest scene count first.

    When several blocks have the same scene count, the last one (in key order) is kept.
    If no block has ``PAPER_SCENES`` scenes but a larger one lists 0/1 per scene, its first
    ``PAPER_SCENES`` scenes give the paper-sized rate too.
    """
    by_scenes: dict[int, dict[str, int]] = {}
    for block in prediction_blocks(evaluation):
        n = int(block["scenes"])
        counts = {}
        for definition, value in block["successes"].items():
            if isinstance(value, list | tuple):
                if len(value) != n:
                    raise ValueError(f"{definition}: {len(value)} outcomes for {n} scenes")
                if n > PAPER_SCENES and PAPER_SCENES not in by_scenes:
                    sub = by_scenes.setdefault(-PAPER_SCENES, {})
                    sub[str(definition)] = int(np.sum(value[:PAPER_SCENES]))
                value = int(np.sum(value))
            counts[str(definition)] = int(value)
        by_scenes[n] = counts
    derived = by_scenes.pop(-PAPER_SCENES, None)
    if derived is not None and PAPER_SCENES not in by_scenes:
        by_scenes[PAPER_SCENES] = derived
    out = []
    for n in sorted(by_scenes, reverse=True):
        for definition, k in by_scenes[n].items():
            lo, hi = clopper_pearson(k, n)
            out.append(
                {
                    "scenes": n,
                    "definition": definition,
                    "successes": k,
                    "rate": k / n,
                    "ci_low": lo,
                    "ci_high": hi,
                }
            )
    return out
