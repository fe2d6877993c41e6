"""The fit of the stability rule (results/stability/PREREGISTRATION.md): every reading of
``stability.grid()`` scored on **our MADDPG runs only** against the paper's six MADDPG rows
of Table 5, for each scene reading (default: ``results/runs``; calibrated:
``results/calibrated/runs``), and the pre-registered selection. No MPT-NCE number, ours or
the paper's, enters anything in this file."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ...analysis.metrics import CURVES
from ...analysis.stability import D22, RunMetricsMemo, StabilityRule, by_name, grid
from ...analysis.tables import seed_metrics
from ...paper_numbers import PAPER_DIR, paper_table
from ...protocol import EXPERIMENTS
from ...store.runfolder import RunLog, finished_runs

TOLERANCE = 5000
"""Matched: every one of the six rows' mean stable time within 5,000 episodes of the
paper's (the scene calibration's held-out Table 5 band)."""
SCENE_READINGS = ("default", "calibrated")
ROWS = tuple((e, c) for e in EXPERIMENTS for c in CURVES)
HALVES = {"seeds 0-4": tuple(range(5)), "seeds 5-9": tuple(range(5, 10))}


def scene_runs(results: Path) -> dict[str, list[RunLog]]:
    """The finished runs of each scene reading (both methods; the fit reads MADDPG's)."""
    roots = {"default": Path(results) / "runs", "calibrated": Path(results) / "calibrated/runs"}
    return {k: finished_runs(v) for k, v in roots.items()}  # a missing root: no runs


def paper_maddpg(paper_dir: Path = PAPER_DIR) -> dict[tuple[str, str], float]:
    t5 = paper_table("table5", paper_dir)
    return {row: float(t5[row].maddpg) for row in ROWS}


def score(
    runs: Sequence[RunLog],
    rule: StabilityRule,
    paper: dict[tuple[str, str], float],
    seeds: Sequence[int] | None = None,
    per_run: RunMetricsMemo | None = None,
) -> dict:
    """One reading on one scene reading: MADDPG's mean stable time per row (a curve that
    never settles counts as its episode budget), the never-settled seed-curves, the loss
    (the largest |ours - paper| over the six rows, episodes) and the mean |ours - paper|."""
    maddpg = [r for r in runs if r.method == "maddpg" and (seeds is None or r.seed in seeds)]
    sm = seed_metrics(maddpg, rule=rule, per_run=per_run or RunMetricsMemo())
    out: dict = {"rule": rule.name, **rule.to_dict(), "departures": rule.departures()}
    devs, never = [], 0
    for e, c in ROWS:
        sel = sm[(sm["experiment"] == e) & (sm["curve"] == c)]
        mean = float(sel["stable_time"].mean()) if len(sel) else math.nan
        out[f"{e}_{c}"] = mean
        out[f"{e}_{c}_never"] = int((~sel["reached_stable"].astype(bool)).sum())
        never += out[f"{e}_{c}_never"]
        devs.append(abs(mean - paper[(e, c)]))
    out["seeds"] = int(sm["seed"].nunique()) if len(sm) else 0
    out["never_stable"] = never
    out["loss"] = float(max(devs))
    out["mean_abs_error"] = float(np.mean(devs))
    out["matched"] = bool(out["loss"] <= TOLERANCE)
    return out


def fit_table(
    by_scene: dict[str, list[RunLog]],
    rules: Sequence[StabilityRule] | None = None,
    paper_dir: Path = PAPER_DIR,
    per_run: RunMetricsMemo | None = None,
) -> pd.DataFrame:
    """One row per (scene reading, reading of the rule), in grid order."""
    paper, per_run = paper_maddpg(paper_dir), per_run or RunMetricsMemo()
    rows = []
    for scene in SCENE_READINGS:
        for rule in rules or grid():
            rows.append({"scene": scene, **score(by_scene.get(scene, []), rule, paper, None,
                                                 per_run)})  # fmt: skip
    return pd.DataFrame(rows)


def select(fit: pd.DataFrame, scene: str) -> pd.Series:
    """The pre-registered rule: lowest loss; ties (within 1 episode) broken by the lower mean
    |error|, then fewer departures from D22, then grid order. Selected whether or not it is
    matched."""
    sel = fit[fit["scene"] == scene].reset_index(drop=True)
    sel = sel.assign(order=np.arange(len(sel)))
    tied = sel[sel["loss"] <= sel["loss"].min() + 1.0]
    tied = tied.sort_values(["mean_abs_error", "departures", "order"], kind="stable")
    return tied.iloc[0].drop("order")


def selection(
    by_scene: dict[str, list[RunLog]],
    fit: pd.DataFrame,
    paper_dir: Path = PAPER_DIR,
    per_run: RunMetricsMemo | None = None,
) -> dict:
    """Per scene reading: the selected rule, its loss and whether it is matched; the
    held-out checks (never used to select): the selection repeated on each half of the
    seeds, and the selected rule's loss on the other scene reading."""
    paper, per_run = paper_maddpg(paper_dir), per_run or RunMetricsMemo()
    out = {}
    for scene in SCENE_READINGS:
        if not by_scene.get(scene):
            continue
        best = select(fit, scene)
        rule = by_name(str(best["rule"]))
        halves = {}
        for label, seeds in HALVES.items():
            half = pd.DataFrame(
                [
                    {"scene": scene, **score(by_scene[scene], r, paper, seeds, per_run)}
                    for r in grid()
                ]
            )
            pick = select(half, scene)
            own = half[half["rule"] == rule.name].iloc[0]
            halves[label] = {"selected": pick["rule"], "loss_of_full_selection": own["loss"]}
        others = {
            o: loss_of(fit, o, rule.name) for o in SCENE_READINGS if o != scene and by_scene.get(o)
        }
        out[scene] = {
            "rule": rule.to_dict(),
            "name": rule.name,
            "loss": float(best["loss"]),
            "mean_abs_error": float(best["mean_abs_error"]),
            "never_stable": int(best["never_stable"]),
            "matched": bool(best["matched"]),
            "tolerance": TOLERANCE,
            "d22_loss": loss_of(fit, scene, D22.name),
            "held_out_halves": halves,
            "loss_on_other_scene": others,
        }
    return out


def loss_of(fit: pd.DataFrame, scene: str, rule: str) -> float:
    return float(fit[(fit["scene"] == scene) & (fit["rule"] == rule)]["loss"].iloc[0])
