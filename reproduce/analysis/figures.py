"""Figures 5, 6, 9 and 10 redrawn from our runs (seaborn style, matplotlib's Agg canvas;
no pyplot, so no global backend or figure state). Figures only draw what ``metrics`` and
``stats`` return; the bars' intervals are the very ones of ``tables`` (same seeded rngs).

- Fig. 5 / Fig. 9: window-mean reward curves (D21), panels (a) overall, (b) detection,
  (c) interference; one line per method (mean across seeds) with its 95% bootstrap band.
- Fig. 6 / Fig. 10: (a) stable training times (D22), (b) stable reward values (D23);
  bars = across-seed means with 95% bootstrap intervals, dots = seeds, black diamonds =
  the paper's Table 4/5 values.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..paper_numbers import PAPER_DIR, paper_table
from ..store.runfolder import RunLog
from . import metrics
from .tables import FIGURE_NAMES, METHOD_LABEL, METHODS, method_curves

PAPER_FIGURE = {"prediction": (5, 6), "tracking": (9, 10)}
PANEL_TITLE = {"overall": "Overall", "detection": "Detection", "interference": "Interference"}
COLORS = dict(zip(METHODS, sns.color_palette("colorblind", 2), strict=True))


def save_figure(fig: Figure, out_dir: Path, stem: str) -> list[Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    png, pdf = out_dir / f"{stem}.png", out_dir / f"{stem}.pdf"
    fig.savefig(png, dpi=150, metadata={"Software": None})
    fig.savefig(pdf, metadata={"CreationDate": None, "Producer": None, "Creator": None})
    return [png, pdf]


def fig_curves(
    frames: dict[str, pd.DataFrame],
    runs: Sequence[RunLog],
    experiment: str,
    out_dir: Path,
    paper_dir: Path = PAPER_DIR,
) -> list[Path]:
    """Fig. 5 (``prediction``) or Fig. 9 (``tracking``) from ``curve_bands``; returns the
    PNG and PDF paths (none if the experiment has no runs). Dotted lines: the paper's
    stable rewards; dashed: single seeds whose curve never became stable (D22)."""
    bands = frames["curve_bands"]
    bands = bands[bands["experiment"] == experiment]
    if bands.empty:
        return []
    paper = paper_table("table4", paper_dir)
    with sns.axes_style("whitegrid"):
        fig = Figure(figsize=(13, 4.8), layout="constrained")
        axes = fig.subplots(1, 3)
        for ax, curve, letter in zip(axes, metrics.CURVES, "abc", strict=True):
            for method in METHODS:
                b = bands[(bands["method"] == method) & (bands["curve"] == curve)]
                if b.empty:
                    continue
                x = b["episode"].to_numpy()
                label = f"{METHOD_LABEL[method]} (n={int(b['seeds'].iloc[0])})"
                ax.plot(x, b["mean"].to_numpy(), color=COLORS[method], label=label, lw=1.6)
                ax.fill_between(x, b["lo"].to_numpy(), b["hi"].to_numpy(),
                                color=COLORS[method], alpha=0.25, lw=0)  # fmt: skip
                curves, window = method_curves(runs, experiment, method)
                never = [
                    c for c in curves[curve] if metrics.stable_training_time(c, window) is None
                ]
                for k, c in enumerate(never):  # D22: these seeds' curves never became stable
                    ax.plot(x, c, color=COLORS[method], lw=0.7, ls="--", alpha=0.8,
                            label=f"{METHOD_LABEL[method]}: {len(never)} seed(s) never stable"
                            if k == 0 else None)  # fmt: skip
                p = paper[(experiment, curve)]
                ax.axhline(
                    getattr(p, method),
                    color=COLORS[method],
                    ls=":",
                    lw=1.2,
                    label=f"paper {METHOD_LABEL[method]} stable value",
                )
            ax.set_title(f"({letter}) {PANEL_TITLE[curve]}")
            ax.set_xlabel("episodes")
            ax.set_ylabel("reward (window mean)")
        for ax in axes:
            ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2)
        fig.suptitle(
            f"Fig. {PAPER_FIGURE[experiment][0]} redrawn: {experiment} experiment reward "
            "curves, mean across seeds with 95% bootstrap band\ndashed: single seeds whose "
            "curve never became stable (D22)"
        )
    return save_figure(fig, out_dir, FIGURE_NAMES[(experiment, "curves")])


def fig_bars(
    frames: dict[str, pd.DataFrame], experiment: str, out_dir: Path, paper_dir: Path = PAPER_DIR
) -> list[Path]:
    """Fig. 6 (``prediction``) or Fig. 10 (``tracking``): (a) stable training times,
    (b) stable reward values per curve and method, from Tables 5 and 4 (their means and
    intervals) and ``seed_metrics`` (the dots); returns the PNG and PDF paths (none
    without runs)."""
    sm = frames["seed_metrics"]
    sm = sm[sm["experiment"] == experiment]
    if sm.empty:
        return []
    panels = [
        ("table5", "stable_time", "(a) stable training times", "episodes"),
        ("table4", "stable_reward", "(b) stable reward values", "reward"),
    ]
    width = 0.38
    with sns.axes_style("whitegrid"):
        fig = Figure(figsize=(11, 5), layout="constrained")
        axes = fig.subplots(1, 2)
        for ax, (name, col, title, unit) in zip(axes, panels, strict=True):
            paper = paper_table(name, paper_dir)
            table = frames[name]
            censored_label = "seed never stable (drawn at the episode budget)"
            for i, method in enumerate(METHODS):
                offset = (i - 0.5) * width
                for j, curve in enumerate(metrics.CURVES):
                    sel = (sm["method"] == method) & (sm["curve"] == curve)
                    x = sm.loc[sel, col].to_numpy(dtype=np.float64)
                    row = table[(table["experiment"] == experiment) & (table["curve"] == curve)]
                    s = {
                        k: row[f"{method}_{k}"].iloc[0] for k in ("n", "mean", "mean_lo", "mean_hi")
                    }
                    pos = j + offset
                    if s["n"]:
                        err = [[s["mean"] - s["mean_lo"]], [s["mean_hi"] - s["mean"]]]
                        ax.bar(
                            pos,
                            s["mean"],
                            width,
                            color=COLORS[method],
                            alpha=0.85,
                            yerr=err,
                            capsize=4,
                            ecolor="black",
                            label=f"{METHOD_LABEL[method]} (ours, n={s['n']})" if j == 0 else None,
                        )
                        jitter = np.linspace(-0.25, 0.25, x.size) * width
                        censored = np.zeros(x.size, dtype=bool)
                        if col == "stable_time":  # D22: never stable, drawn at the budget
                            censored = ~sm.loc[sel, "reached_stable"].to_numpy(dtype=bool)
                        dots = "seeds" if (i, j) == (0, 0) else None
                        ax.scatter((pos + jitter)[~censored], x[~censored], s=6, color="0.25",
                                   zorder=3, label=dots)  # fmt: skip
                        if censored.any():
                            ax.scatter((pos + jitter)[censored], x[censored], s=22, marker="x",
                                       color="crimson", zorder=5, label=censored_label)  # fmt: skip
                            censored_label = None
                    p = getattr(paper[(experiment, curve)], method)
                    ax.scatter(
                        pos,
                        p,
                        marker="D",
                        s=30,
                        color="black",
                        zorder=4,
                        label="paper" if (i, j) == (0, 0) else None,
                    )
            ax.set_xticks(range(len(metrics.CURVES)), [PANEL_TITLE[c] for c in metrics.CURVES])
            ax.set_title(title)
            ax.set_ylabel(unit)
            ax.axhline(0, color="0.3", lw=0.8)
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3)
        fig.suptitle(
            f"Fig. {PAPER_FIGURE[experiment][1]} redrawn: {experiment} experiment, means "
            "across seeds with 95% bootstrap intervals; dots are seeds"
        )
    return save_figure(fig, out_dir, FIGURE_NAMES[(experiment, "bars")])


def write_figures(
    runs: Sequence[RunLog], out_dir: Path, paper_dir: Path, frames: dict[str, pd.DataFrame]
) -> dict[str, list[Path]]:
    """Every figure that the runs allow, keyed by file stem (empty list: no runs), drawn
    from ``frames`` (``tables.compute_tables`` of the same runs)."""
    out = {}
    for experiment in PAPER_FIGURE:
        out[FIGURE_NAMES[(experiment, "curves")]] = fig_curves(
            frames, runs, experiment, out_dir, paper_dir
        )
        out[FIGURE_NAMES[(experiment, "bars")]] = fig_bars(frames, experiment, out_dir, paper_dir)
    return out
