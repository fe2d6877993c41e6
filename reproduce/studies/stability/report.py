"""``reproduce stability report``: the fit of the stability rule (``fit.py``), the
Table 5 verdicts under every reading x scene reading, the selected rule's Table 5, and the
noise of our window means, into ``results/stability/``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ...analysis import metrics
from ...analysis.stability import RunMetricsMemo, StabilityRule, grid
from ...analysis.tables import compare_markdown, seed_metrics, table5
from ...analysis.writers import csv_bytes, md_table
from ...paper_numbers import PAPER_DIR, paper_table
from ...store.atomic import atomic_write_bytes
from ...store.runfolder import RunLog
from .fit import ROWS, SCENE_READINGS, TOLERANCE, fit_table, loss_of, scene_runs, selection

HEADLINE = {
    ("prediction", "overall"): "prediction ability (convergence), 23.52%",
    ("tracking", "overall"): "tracking convergence, 11.76%",
}
NOISE_TAIL = 3000
"""Episodes at the end of training whose spread gives a window mean's sampling error."""


def verdict_grid(
    by_scene: dict[str, list[RunLog]], chosen: dict, per_run: RunMetricsMemo | None = None
) -> pd.DataFrame:
    """Long form: one row per (scene reading, reading of the rule, Table 5 row) with both
    methods' mean times, the never-stable counts, our % and CI, verdict and direction."""
    rows, per_run = [], per_run or RunMetricsMemo()
    for scene in SCENE_READINGS:
        runs = by_scene.get(scene, [])
        if not runs:
            continue
        for rule in grid():
            t5 = table5(seed_metrics(runs, rule=rule, per_run=per_run))
            for _, r in t5.iterrows():
                rows.append({
                    "scene": scene, "rule": rule.name,
                    "selected": chosen.get(scene, {}).get("name") == rule.name,
                    "experiment": r["experiment"], "curve": r["curve"],
                    "paper_pct": r["paper_pct"],
                    "maddpg_mean": r["maddpg_mean"], "mptnce_mean": r["mptnce_mean"],
                    "maddpg_unstable": r["maddpg_unstable"],
                    "mptnce_unstable": r["mptnce_unstable"],
                    "our_pct": r["our_pct"], "lo": r["our_pct_lo"], "hi": r["our_pct_hi"],
                    "verdict": r["verdict"], "direction": r["direction"],
                })  # fmt: skip
    return pd.DataFrame(rows)


def noise_table(by_scene: dict[str, list[RunLog]], paper_dir: Path = PAPER_DIR) -> pd.DataFrame:
    """Our MADDPG curves' wobble against D22's band, per scene reading and Table 5 row
    (means over seeds): the final value (D23) and 10% of it, the sampling error of one
    1,000-episode window mean (sd of the last 3,000 episode returns / sqrt(1000)), the sd
    of the last ten window means; and the paper's MADDPG final value (Table 4) with 10%
    of it, the band D22 would give the paper's own curve."""
    t4 = paper_table("table4", paper_dir)
    rows = []
    for scene in SCENE_READINGS:
        runs = [r for r in by_scene.get(scene, []) if r.method == "maddpg"]
        if not runs:
            continue
        per: dict[tuple[str, str], list[tuple[float, float, float]]] = {}
        for run in runs:
            window = metrics.run_window(run)
            for curve, x in metrics.team_curves(run).items():
                means = metrics.window_means(x, window)
                final = metrics.stable_reward(means)
                se = float(np.std(x[-NOISE_TAIL:], ddof=1) / math.sqrt(window))
                sd10 = float(np.std(means[-10:], ddof=1))
                # the same wobble at the paper's level: D22 on the curve shifted to end there
                paper = float(t4[(run.experiment, curve)].maddpg)
                t = metrics.stable_training_time(means - final + paper, window)
                shifted = math.nan if t is None else float(t)
                per.setdefault((run.experiment, curve), []).append((final, se, sd10, shifted))
        for e, c in ROWS:
            vals = np.array(per.get((e, c), []), dtype=np.float64).reshape(-1, 4)
            final, se, sd10 = vals[:, :3].mean(axis=0) if len(vals) else (math.nan,) * 3
            settled = vals[np.isfinite(vals[:, 3]), 3]
            paper = float(t4[(e, c)].maddpg)
            rows.append({
                "scene": scene, "experiment": e, "curve": c, "seeds": len(vals),
                "final": final, "d22_half_width": metrics.BAND * abs(final),
                "window_mean_se": se, "sd_last10_windows": sd10,
                "paper_final": paper, "paper_d22_half_width": metrics.BAND * abs(paper),
                "shifted_never": int(len(vals) - settled.size),
                "shifted_min": float(settled.min()) if settled.size else math.nan,
                "shifted_max": float(settled.max()) if settled.size else math.nan,
            })  # fmt: skip
    return pd.DataFrame(rows)


def _f(x: float, digits: int = 0) -> str:
    return "NA" if not math.isfinite(float(x)) else f"{float(x):,.{digits}f}"


def fit_markdown(fit: pd.DataFrame, chosen: dict, paper: dict) -> str:
    header = ["scene reading", "rule (D30/D31/D32)", "departures"]
    header += [f"{e[:4]}. {c}" for e, c in ROWS]
    header += ["loss (max abs. error)", "mean abs. error", "never stable", "matched"]
    rows = [["**paper's MADDPG**", "", "", *(_f(paper[r]) for r in ROWS), "", "", "", ""]]
    for _, r in fit.iterrows():
        mark = " (**selected**)" if chosen.get(r["scene"], {}).get("name") == r["rule"] else ""
        cells = [r["scene"], f"`{r['rule']}`{mark}", str(int(r["departures"]))]
        for e, c in ROWS:
            never = int(r[f"{e}_{c}_never"])
            cells.append(_f(r[f"{e}_{c}"]) + (f" ({never} never)" if never else ""))
        cells += [_f(r["loss"]), _f(r["mean_abs_error"]), str(int(r["never_stable"]))]
        cells.append("yes" if r["matched"] else "no")
        rows.append(cells)
    lines = [
        "# The stability rule's fit: our MADDPG's stable training times under each reading",
        "",
        "Pre-registered in [PREREGISTRATION.md](PREREGISTRATION.md). MADDPG runs only (no "
        "MPT-NCE number, ours or the paper's, is used). Each cell: the mean over seeds of "
        "MADDPG's stable training time (episodes; a curve that never becomes stable counts "
        "as its 25,000-episode budget, and the cell says how many seeds did so). Loss: the "
        "largest |ours - paper| over the six rows; matched: loss <= "
        f"{TOLERANCE:,} episodes. Rules are named reference/entry/smoothing (D30/D31/D32; "
        "`own_final/for_good/s1` is D22).",
        "",
        *_selection_lines(chosen),
        "",
        md_table(header, rows),
    ]
    return "\n".join(lines) + "\n"


def _selection_lines(chosen: dict) -> list[str]:
    out = []
    for scene, s in chosen.items():
        status = "**matched**" if s["matched"] else "**not matched**, best available"
        halves = "; ".join(
            f"{k}: `{v['selected']}` (the full-data selection's loss there "
            f"{_f(v['loss_of_full_selection'])})"
            for k, v in s["held_out_halves"].items()
        )
        other = "".join(
            f"; its loss on the {o} scene reading: {_f(v)}"
            for o, v in s["loss_on_other_scene"].items()
        )
        out.append(
            f"- {scene} scene reading: `{s['name']}` selected, loss {_f(s['loss'])} episodes "
            f"against the tolerance {TOLERANCE:,} ({status}; D22's loss: {_f(s['d22_loss'])}). "
            f"Held out, the selection on each half of the seeds: {halves}{other}."
        )
    return out


def _cell(r: pd.Series) -> str:
    if not math.isfinite(float(r["our_pct"])):
        return f"**{r['verdict']}** (NA)"
    return f"**{r['verdict']}** {r['our_pct']:.1f}% [{r['lo']:.1f}, {r['hi']:.1f}]"


def grid_markdown(df: pd.DataFrame, fit: pd.DataFrame) -> str:
    header = ["scene reading", "rule", "MADDPG loss", *(f"{e} {c}" for e, c in ROWS)]
    rows = []
    for (scene, rule), sel in df.groupby(["scene", "rule"], sort=False):
        loss = loss_of(fit, scene, rule)
        mark = " (**selected**)" if bool(sel["selected"].iloc[0]) else ""
        cells = [scene, f"`{rule}`{mark}", _f(loss)]
        for e, c in ROWS:
            cells.append(_cell(sel[(sel["experiment"] == e) & (sel["curve"] == c)].iloc[0]))
        rows.append(cells)
    lines = [
        "# Table 5 under every reading of the stability rule",
        "",
        "Cells: verdict, MPT-NCE vs MADDPG % [95% CI] (Table 5's formula, D25; positive = "
        "MPT-NCE stable sooner), under the verdict rules of ../tables/table5.md. The two "
        "headline convergence claims are the `overall` columns. MADDPG loss: the fit's "
        "(fit.md).",
        "",
        md_table(header, rows),
    ]
    return "\n".join(lines) + "\n"


def noise_markdown(noise: pd.DataFrame) -> str:
    header = ["scene reading", "experiment", "curve", "seeds", "final value", "D22 band +-"]
    header += ["one window mean's s.e.", "sd of last 10 window means", "paper's final value"]
    header += ["D22 band +- on the paper's value", "shifted there: never stable (D22)"]
    header += ["shifted there: stable at"]
    rows = [
        [r["scene"], r["experiment"], r["curve"], str(int(r["seeds"])), _f(r["final"], 2),
         _f(r["d22_half_width"], 2), _f(r["window_mean_se"], 2),
         _f(r["sd_last10_windows"], 2), _f(r["paper_final"], 2),
         _f(r["paper_d22_half_width"], 2), f"{int(r['shifted_never'])} of {int(r['seeds'])}",
         "-" if not math.isfinite(r["shifted_min"])
         else f"{_f(r['shifted_min'])}-{_f(r['shifted_max'])}"]
        for _, r in noise.iterrows()
    ]  # fmt: skip
    lines = [
        "# How much a settled window curve wobbles, against D22's band",
        "",
        "Our MADDPG runs, means over seeds. A window mean's sampling error is the sd of the "
        f"last {NOISE_TAIL:,} episode returns / sqrt(1000); a band narrower than about twice "
        "that cannot hold ten windows in a row except by luck. The last two columns move "
        "each seed's curve, wobble and all, so that it ends at the paper's MADDPG value "
        "(Table 4), and apply D22: what D22 would say of a curve like ours at the paper's "
        "level.",
        "",
        md_table(header, rows),
    ]
    return "\n".join(lines) + "\n"


def summary_lines(df: pd.DataFrame, fit: pd.DataFrame, chosen: dict) -> list[str]:
    """The results/README.md section's verdict sentences, computed from the grid."""
    out = []
    for scene, s in chosen.items():
        sel = df[(df["scene"] == scene) & df["selected"]]
        cells = []
        for (e, c), label in HEADLINE.items():
            r = sel[(sel["experiment"] == e) & (sel["curve"] == c)].iloc[0]
            cells.append(f"{label}: {_cell(r)}")
        status = "matched" if s["matched"] else "not matched, best available"
        out.append(f"- {scene} scene reading, selected rule `{s['name']}` ({status}, loss "
                   f"{_f(s['loss'])} episodes): " + "; ".join(cells) + ".")  # fmt: skip
    n_rules = df.groupby(["scene", "rule"]).ngroups
    faster_any = []
    for scene, s in chosen.items():
        parts = []
        for (e, c), label in HEADLINE.items():
            sel = df[(df["scene"] == scene) & (df["experiment"] == e) & (df["curve"] == c)]
            faster = sel[sel["lo"] > 0]
            faster_any += [(scene, rule) for rule in faster["rule"]]
            part = f"{label}: faster (CI above 0) under {len(faster)} of {len(sel)} readings"
            if len(faster):
                losses = [loss_of(fit, scene, rule) for rule in faster["rule"]]
                names = ", ".join(f"`{r}`" for r in faster["rule"])
                part += (f" ({names}; their MADDPG losses {_f(min(losses))}-{_f(max(losses))} "
                         f"episodes, the selected reading's {_f(s['loss'])})")  # fmt: skip
            parts.append(part)
        out.append(f"- {scene} scene reading, every reading of the rule: " + "; ".join(parts) + ".")
    out.append(
        f"- So, across the {n_rules} combinations of a rule reading and a scene reading, "
        + (
            f"{len(set(faster_any))} make MPT-NCE converge faster (CI above 0) in a headline "
            "convergence claim (listed above); under each scene reading's selected rule, "
            + (
                "it does."
                if any((sc, c["name"]) in set(faster_any) for sc, c in chosen.items())
                else "it does not."
            )
            if faster_any
            else "no reading of the stability rule that the sentence allows makes MPT-NCE "
            "converge faster (CI above 0) in either headline convergence claim."
        )
    )
    return out


def write(results: Path, paper_dir: Path = PAPER_DIR) -> list[Path]:
    """Every file of ``results/stability/`` but the pre-registration."""
    by_scene = scene_runs(results)
    per_run = RunMetricsMemo()  # every run's curves once, for all 24 readings
    fit = fit_table(by_scene, paper_dir=paper_dir, per_run=per_run)
    chosen = selection(by_scene, fit, paper_dir, per_run)
    df = verdict_grid(by_scene, chosen, per_run)
    noise = noise_table(by_scene, paper_dir)
    out = Path(results) / "stability"
    out.mkdir(parents=True, exist_ok=True)
    paper = {r: float(paper_table("table5", paper_dir)[r].maddpg) for r in ROWS}
    files = {
        "fit.csv": csv_bytes(fit),
        "fit.md": fit_markdown(fit, chosen, paper).encode(),
        "selection.json": (json.dumps(chosen, indent=2, sort_keys=True) + "\n").encode(),
        "grid.csv": csv_bytes(df),
        "grid.md": grid_markdown(df, fit).encode(),
        "noise.csv": csv_bytes(noise),
        "noise.md": noise_markdown(noise).encode(),
        "summary.md": ("\n".join(summary_lines(df, fit, chosen)) + "\n").encode(),
    }
    for scene, s in chosen.items():
        rule = StabilityRule.from_dict(s["rule"])
        t5 = table5(seed_metrics(by_scene[scene], rule=rule, per_run=per_run))
        title = f"Table 5 under the selected stability rule `{rule.name}` ({scene} scene reading)"
        files[f"table5_{scene}.md"] = compare_markdown(t5, title, 0).encode()
    for name, data in files.items():
        atomic_write_bytes(out / name, data)
    return [out / name for name in files]
