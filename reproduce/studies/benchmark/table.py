"""The benchmark's table and figure (``reproduce/studies/benchmark/plan.py`` has the plan): per
scene, team and measure, both methods' means with intervals, MPT-NCE vs MADDPG as a %
with its interval, P(better) and the direction rule of ``tables.direction``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ...analysis import metrics, stats
from ...analysis.tables import METHOD_LABEL, METHODS, curve_bands, direction, seed_metrics
from ...analysis.writers import csv_bytes, interval_text, md_table
from ...protocol import EXPERIMENTS
from ...store.atomic import atomic_write_bytes
from ...store.runfolder import RunLog, finished_run, finished_runs, run_folder
from .plan import SCENES, plan, root

TEAM_LABEL = {"overall": "all agents", "detection": "adversaries", "interference": "good agents"}
PAPER_TEAM_LABEL = {"overall": "all agents", "detection": "detectors",
                    "interference": "interference agents"}  # fmt: skip
MEASURES = (
    ("stable_reward", "stable reward (D23)", metrics.pct_increase_reward, True),
    ("stable_time", "stable time, episodes (D22)", metrics.pct_increase_time, False),
)
RNG_NAME = {"stable_reward": "table4", "stable_time": "table5"}
"""Bootstrap keys as ``tables.table4`` / ``table5`` use them, so a paper scene's row here
has the very numbers of its protocol's Table 4 / 5 row."""
RULES = (
    "Per scene, team and measure: each method's across-seed mean with its 95% bootstrap "
    "interval; % = MPT-NCE relative to MADDPG (D25) with a stratified bootstrap interval; "
    "P = probability that an MPT-NCE seed beats a MADDPG seed.",
    "Direction: 'MPT-NCE better' / 'MPT-NCE worse' when the interval of % excludes 0 "
    "(for time, lower is better), 'no clear difference' otherwise, 'NA' with fewer than "
    "3 seeds per method.",
    "Both teams of a run learn with the same method, so a team's row compares MPT-NCE "
    "against MPT-NCE with MADDPG against MADDPG: one team's gain is partly the other's "
    "loss (as for the paper's detection and interference curves).",
    "Stable time: a seed whose curve never settles counts as its episode budget; "
    "'unstable' says how many (D22).",
    "The paper scenes' rows (after the benchmark's) come from their protocols' runs "
    "(results/runs, results/calibrated/runs) and equal those protocols' Table 4 / 5 rows "
    "(tracking under the calibrated reading: the red interference agents only, D28).",
)


PAPER_READINGS = (("default reading", "runs"), ("calibrated reading", "calibrated/runs"))
"""The paper scenes' protocol runs, shown beside the benchmark (``<results>/<folder>``)."""


def benchmark_table(groups: dict[str, Sequence[RunLog]]) -> pd.DataFrame:
    """One row per (scene, curve, measure): per method ``n``, ``mean`` and its interval,
    ``our_pct`` with its interval, ``prob_improvement`` and ``direction``. ``groups``:
    ``{scene label: runs of one scene}`` (the benchmark's, then the paper scenes beside
    them)."""
    rows = []
    for scene, group in groups.items():
        sm = seed_metrics(group)
        experiment = group[0].experiment if group else scene
        for curve in metrics.CURVES:
            for col, _, pct, higher in MEASURES:
                row: dict[str, Any] = {"scene": scene, "curve": curve, "measure": col}
                xs = {}
                for method in METHODS:
                    sel = sm[(sm["method"] == method) & (sm["curve"] == curve)]
                    xs[method] = sel[col].to_numpy(np.float64)
                    rng = stats.rng_for(0, RNG_NAME[col], experiment, curve, method)
                    s = stats.summarize(xs[method], rng)
                    row.update({f"{method}_{k}": s[k] for k in ("n", "mean", "mean_lo", "mean_hi")})
                    never = int((~sel["reached_stable"].astype(bool)).sum())
                    row[f"{method}_unstable"] = never if col == "stable_time" else 0
                new, old = xs["mptnce"], xs["maddpg"]
                row["our_pct"] = pct(row["mptnce_mean"], row["maddpg_mean"])
                row["our_pct_lo"], row["our_pct_hi"] = stats.stratified_bootstrap_compare(
                    new, old, stats.mean, pct,
                    rng=stats.rng_for(0, RNG_NAME[col], experiment, curve, "pct"),
                )  # fmt: skip
                row["prob_improvement"] = stats.probability_of_improvement(new, old, higher)
                row["direction"] = direction(row["our_pct_lo"], row["our_pct_hi"], new.size,
                                             old.size)  # fmt: skip
                rows.append(row)
    return pd.DataFrame(rows)


def table_markdown(df: pd.DataFrame, is_quick: bool = False) -> str:
    header = ["scene", "team", "measure"]
    header += [f"{METHOD_LABEL[m]} (n)" for m in METHODS]
    header += ["MPT-NCE vs MADDPG, %", "P(MPT-NCE better)", "direction"]
    label = {col: text for col, text, _, _ in MEASURES}
    rows = []
    for _, r in df.iterrows():
        digits = 2 if r["measure"] == "stable_reward" else 0
        teams = TEAM_LABEL if r["scene"] in SCENES else PAPER_TEAM_LABEL
        cells = [r["scene"], teams[r["curve"]], label[r["measure"]]]
        for m in METHODS:
            n, never = int(r[f"{m}_n"]), int(r[f"{m}_unstable"])
            extra = f", {never} unstable" if never else ""
            cells.append(
                f"{interval_text(r[f'{m}_mean'], r[f'{m}_mean_lo'], r[f'{m}_mean_hi'], digits)}"
                f" ({n}{extra})"
            )
        cells.append(interval_text(r["our_pct"], r["our_pct_lo"], r["our_pct_hi"], 2))
        cells.append("NA" if not np.isfinite(r["prob_improvement"]) else
                     f"{r['prob_improvement']:.2f}")  # fmt: skip
        cells.append(f"**{r['direction']}**")
        rows.append(cells)
    smoke = ["> **SMOKE RUN (`--quick`): a check of the pipeline, not a result.**", ""]
    return "\n".join(["# Benchmark: MADDPG vs MPT-NCE on MPE's standard scenes", "",
                      *(smoke if is_quick else []), *[f"- {x}" for x in RULES], "",
                      md_table(header, rows)]) + "\n"  # fmt: skip


def figure(bands: pd.DataFrame, out_dir: Path) -> list[Path]:
    """One row of panels per scene (all agents, adversaries, good agents): both methods'
    window-mean reward curves, mean across seeds with its 95% bootstrap band."""
    import seaborn as sns
    from matplotlib.figure import Figure

    from ...analysis.figures import COLORS, save_figure

    scenes = [s for s in SCENES if (bands["experiment"] == s).any()]
    if not scenes:
        return []
    sns.set_theme(style="whitegrid", context="paper")
    fig = Figure(figsize=(11, 3.2 * len(scenes)), layout="constrained")
    axes = fig.subplots(len(scenes), len(metrics.CURVES), squeeze=False)
    for i, scene in enumerate(scenes):
        for j, curve in enumerate(metrics.CURVES):
            ax = axes[i][j]
            for m in METHODS:
                b = bands[(bands["experiment"] == scene) & (bands["method"] == m)
                          & (bands["curve"] == curve)]  # fmt: skip
                if b.empty:
                    continue
                n = int(b["seeds"].iloc[0])
                ax.plot(b["episode"], b["mean"], color=COLORS[m], label=f"{METHOD_LABEL[m]} ({n})")
                ax.fill_between(b["episode"], b["lo"], b["hi"], color=COLORS[m], alpha=0.25)
            ax.set_title(f"{scene}: {TEAM_LABEL[curve]}")
            ax.set_xlabel("episode")
            if j == 0:
                ax.set_ylabel("reward per episode (window mean)")
            ax.legend(fontsize=7)
    return save_figure(fig, out_dir, "fig_benchmark")


def paper_scene_runs(results: Path) -> dict[str, list[RunLog]]:
    """The paper scenes' finished protocol runs, by ``"<experiment> (<reading>)"``."""
    out = {}
    for reading, folder in PAPER_READINGS:
        runs = finished_runs(Path(results) / folder)
        for e in EXPERIMENTS:
            chosen = [r for r in runs if r.experiment == e]
            if chosen:
                out[f"{e} ({reading})"] = chosen
    return out


def plan_runs(results: Path, **plan_args) -> tuple[list[RunLog], Path]:
    """The finished runs of ``plan(results, **plan_args)`` (config hashes checked) and the
    folder the plan trains into (``benchmark/`` or, for ``--quick``, ``benchmark/quick/``)."""
    runs, out = [], root(results)
    for cfg, where in plan(results, **plan_args):
        out = where
        run = finished_run(run_folder(where, cfg), cfg.hash())
        if run is not None:
            runs.append(run)
    return runs, out


def write(results: Path, is_quick: bool = False, **plan_args) -> list[Path]:
    """``table.csv``, ``table.md``, ``curve_bands.csv`` and ``fig_benchmark.png/.pdf`` from
    the plan's finished runs, in the folder it trains into."""
    runs, out = plan_runs(results, is_quick=is_quick, **plan_args)
    groups = {s: [r for r in runs if r.experiment == s] for s in SCENES}
    if not is_quick:  # beside them, the paper scenes' protocols (same metrics and rules)
        groups.update(paper_scene_runs(results))
    df = benchmark_table(groups)
    bands = curve_bands(runs, experiments=SCENES)
    paths = [out / "table.csv", out / "table.md", out / "curve_bands.csv"]
    atomic_write_bytes(paths[0], csv_bytes(df))
    atomic_write_bytes(paths[1], table_markdown(df, is_quick).encode())
    atomic_write_bytes(paths[2], csv_bytes(bands))
    return paths + figure(bands, out)
