"""The robustness table (``reproduce/studies/robustness/plan.py`` has the readings and the plan):
one row per claim, one column per reading, cells the verdict and the % with its CI."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ...analysis.figures import save_figure
from ...analysis.metrics import CURVES
from ...analysis.tables import VERDICTS, prediction_table, seed_metrics, table4, table5
from ...analysis.writers import csv_bytes, md_table
from ...protocol import EXPERIMENTS, METHODS
from ...store.atomic import atomic_write_bytes
from ..calibration.report import ROWS
from .plan import BY_NAME, NAMES, READINGS, SEEDS, reading_runs, root

RATE_CLAIM = "prediction rate > 90% (D24 default)"


def robustness_table(
    results: Path,
    readings: Sequence[str] = NAMES,
    seeds: Sequence[int] = SEEDS,
    is_quick: bool = False,
) -> pd.DataFrame:
    """Long form: one row per (claim, reading) with the verdict, the % and its interval
    (the prediction rate's row: the pooled rate and its interval), the seeds, the row's
    table / experiment / curve and the paper's % (NaN for the prediction rate)."""
    rows = []
    for name in readings:
        runs = reading_runs(results, BY_NAME[name], seeds, is_quick)
        sm = seed_metrics(runs)
        frames = {"table4": table4(sm), "table5": table5(sm)}
        pr = prediction_table(runs)
        sel = pr[(pr["method"] == "mptnce") & (pr["definition"] == "random_detector_in_box")]
        sel = sel[sel["seeds"] > 0]
        rate = sel.iloc[0] if len(sel) else None
        n = {(e, m): sum(r.experiment == e and r.method == m for r in runs)
             for e in EXPERIMENTS for m in METHODS}  # fmt: skip
        rows.append({
            "claim": RATE_CLAIM, "reading": name,
            "verdict": "missing" if rate is None else rate["verdict_over_90"],
            "value": float("nan") if rate is None else rate["pooled_rate"],
            "lo": float("nan") if rate is None else rate["interval_lo"],
            "hi": float("nan") if rate is None else rate["interval_hi"],
            "mptnce_seeds": n[("prediction", "mptnce")],
            "maddpg_seeds": n[("prediction", "maddpg")],
            "table": "rate", "experiment": "prediction", "curve": "overall",
            "paper_pct": float("nan"),
        })  # fmt: skip
        labels = {(t, e, c): label for t, e, c, label in ROWS}
        for table in ("table4", "table5"):
            for _, r in frames[table].iterrows():
                e, c = r["experiment"], r["curve"]
                claim = labels.get((table, e, c), f"{table} {e} {c}")
                rows.append({
                    "claim": claim, "reading": name, "verdict": r["verdict"],
                    "value": r["our_pct"], "lo": r["our_pct_lo"], "hi": r["our_pct_hi"],
                    "mptnce_seeds": n[(e, "mptnce")], "maddpg_seeds": n[(e, "maddpg")],
                    "table": table, "experiment": e, "curve": c, "paper_pct": r["paper_pct"],
                })  # fmt: skip
    return pd.DataFrame(rows)


HEADLINE = (RATE_CLAIM, *(label for *_, label in ROWS))
"""The paper's headline claims: the prediction rate and the four named Table 4 / 5 rows."""
TALLIED = tuple(v for v in VERDICTS if v != "missing")


def tally(df: pd.DataFrame, readings: Sequence[str] = NAMES) -> pd.DataFrame:
    """Per reading, how many claims got each verdict: all 13 rows, and the headline five.
    ``missing`` counts rows without their runs, so a column's counts sum to its rows."""
    out = []
    for name in readings:
        sel = df[df["reading"] == name]
        for scope, rows in (("all", sel), ("headline", sel[sel["claim"].isin(HEADLINE)])):
            counts = {v: int((rows["verdict"] == v).sum()) for v in TALLIED}
            counts["missing"] = len(rows) - sum(counts.values())  # missing, or no verdict
            out.append({"reading": name, "scope": scope, "rows": len(rows), **counts})
    return pd.DataFrame(out)


def _tally_cell(t: pd.DataFrame, name: str, scope: str) -> str:
    r = t[(t["reading"] == name) & (t["scope"] == scope)].iloc[0]
    cell = (f"{r['reproduced']} of {r['rows']} reproduced ({r['direction only']} direction "
            f"only, {r['not reproduced']} not, {r['inconclusive']} inconclusive)")  # fmt: skip
    return cell + (f", {r['missing']} missing" if r["missing"] else "")


def _cell(r: pd.Series, rate: bool) -> str:
    if not math.isfinite(float(r["value"])):
        return f"**{r['verdict']}** (NA)"
    if rate:
        return f"**{r['verdict']}**: {r['value']:.3f} [{r['lo']:.3f}, {r['hi']:.3f}]"
    return f"**{r['verdict']}**: {r['value']:.2f}% [{r['lo']:.2f}, {r['hi']:.2f}]"


def table_markdown(
    df: pd.DataFrame,
    readings: Sequence[str] = NAMES,
    seeds: Sequence[int] = SEEDS,
    is_quick: bool = False,
) -> str:
    header = ["claim or row", *readings]
    rows = []
    for claim in dict.fromkeys(df["claim"]):
        cells = [claim]
        for name in readings:
            sel = df[(df["claim"] == claim) & (df["reading"] == name)]
            cells.append(_cell(sel.iloc[0], claim == RATE_CLAIM) if len(sel)
                         else "**missing**")  # fmt: skip
        rows.append(cells)
    t = tally(df, readings)
    for scope, label in (("headline", "**headline claims**"), ("all", "**all rows**")):
        rows.append([label, *(_tally_cell(t, name, scope) for name in readings)])
    counts = []
    for name in readings:
        sel = df[df["reading"] == name]
        counts.append(f"{name}: MPT-NCE {int(sel['mptnce_seeds'].min())}-"
                     f"{int(sel['mptnce_seeds'].max())}, MADDPG {int(sel['maddpg_seeds'].min())}-"
                     f"{int(sel['maddpg_seeds'].max())} seeds")  # fmt: skip
    smoke = ["> **SMOKE RUN (`--quick`): a check of the pipeline, not a result.**", ""]
    lines = [
        "# Robustness: every claim's verdict under each reading of MPT-NCE",
        "",
        *(smoke if is_quick else []),
        "Calibrated scenes (results/calibration/selection.json); seeds "
        f"{', '.join(map(str, seeds))} of each method; the verdict rules of tables/table4.md. "
        "Cells: verdict: MPT-NCE vs MADDPG % [95% CI] (prediction rate: pooled rate "
        "[interval]).",
        "",
        *[f"- `{r.name}`: {r.ids}" for r in READINGS if r.name in readings],
        "",
        "Finished runs per column: " + "; ".join(counts) + ".",
        "",
        md_table(header, rows),
    ]
    return "\n".join(lines) + "\n"


def write(
    results: Path,
    readings: Sequence[str] = NAMES,
    seeds: Sequence[int] = SEEDS,
    is_quick: bool = False,
) -> list[Path]:
    """``robustness/table.csv`` and ``table.md`` from the finished runs."""
    df = robustness_table(results, readings, seeds, is_quick)
    out = root(results) / "quick" if is_quick else root(results)
    paths = [out / "table.csv", out / "table.md"]
    atomic_write_bytes(paths[0], csv_bytes(df))
    atomic_write_bytes(paths[1], table_markdown(df, readings, seeds, is_quick).encode())
    return paths + figure(df, out, readings)


PANELS = tuple((table, e) for table in ("table4", "table5") for e in EXPERIMENTS)
PANEL_TITLE = {"table4": "Table 4 (stable reward)", "table5": "Table 5 (stable time)"}


def figure(df: pd.DataFrame, out_dir: Path, readings: Sequence[str] = NAMES) -> list[Path]:
    """``fig_robustness.png/.pdf``: one panel per Table 4 / 5 experiment; per curve, each
    reading's MPT-NCE vs MADDPG % with its 95% CI (the table's own numbers), the paper's %
    as a black cross, and 0 (no difference) as a grey line. A reading without runs keeps
    its slot and says so in the legend."""
    import seaborn as sns
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    colors = dict(zip(readings, sns.color_palette("colorblind", len(readings)), strict=True))
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    axes = fig.subplots(2, 2)
    step, mid = len(readings) + 1, (len(readings) - 1) / 2  # a curve's slots; its centre
    for ax, (table, e) in zip(axes.flat, PANELS, strict=True):
        sel = df[(df["table"] == table) & (df["experiment"] == e)]
        for ci, curve in enumerate(CURVES):
            rows = sel[sel["curve"] == curve]
            for ri, name in enumerate(readings):
                r = rows[rows["reading"] == name]
                if r.empty or not math.isfinite(float(r["value"].iloc[0])):
                    continue
                r = r.iloc[0]
                y = ci * step + ri
                ax.errorbar(r["value"], y, xerr=[[r["value"] - r["lo"]], [r["hi"] - r["value"]]],
                            fmt="o", color=colors[name], capsize=2, ms=4)  # fmt: skip
            if len(rows) and math.isfinite(float(rows["paper_pct"].iloc[0])):
                ax.plot(rows["paper_pct"].iloc[0], ci * step + mid, "x",
                        color="black", ms=8, mew=2)  # fmt: skip
        ax.axvline(0.0, color="grey", lw=0.8)
        ax.set_yticks([ci * step + mid for ci in range(len(CURVES))])
        ax.set_yticklabels(CURVES)
        ax.invert_yaxis()
        ax.set_title(f"{PANEL_TITLE[table]}: {e}")
        ax.set_xlabel("MPT-NCE vs MADDPG, % (95% CI)")
    handles = [Line2D([], [], color="black", marker="x", ls="", ms=8, mew=2, label="paper")]
    for name in readings:
        has = np.isfinite(df.loc[(df["reading"] == name) & (df["table"] != "rate"), "value"])
        label = name if has.any() else f"{name} (no runs yet)"
        handles.append(Line2D([], [], color=colors[name], marker="o", ls="", label=label))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8)
    return save_figure(fig, out_dir, "fig_robustness")
