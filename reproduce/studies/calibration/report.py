"""The calibration's sections of ``results/README.md``: what the pre-registered calibration
selected, and every claim's verdict under the default and the calibrated reading side by
side. Absent (no section) when the results folder holds no calibration."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from ...analysis.tables import compute_tables
from ...store.runfolder import finished_runs
from . import plan as cal

ROWS = (
    ("table5", "prediction", "overall", "prediction ability (convergence), 23.52%"),
    ("table4", "prediction", "overall", "evolution efficiency (reward), 16.89%"),
    ("table5", "tracking", "overall", "tracking convergence, 11.76%"),
    ("table4", "tracking", "overall", "tracking ability (reward), 25.85%"),
)


def verdict_cell(r: pd.Series) -> str:
    pct = float(r["our_pct"])
    if not math.isfinite(pct):
        return f"**{r['verdict']}** (NA)"
    seeds = min(int(r.get("maddpg_n", 2)), int(r.get("mptnce_n", 2)))
    if seeds < 2:  # the bootstrap of one value per side is that value: [x, x], no interval
        return f"**{r['verdict']}**: {pct:.2f}% (1 seed: no interval)"
    return f"**{r['verdict']}**: {pct:.2f}% [{r['our_pct_lo']:.2f}, {r['our_pct_hi']:.2f}]"


def rate_cell(pr: pd.DataFrame) -> str:
    sel = pr[(pr["method"] == "mptnce") & (pr["definition"] == "random_detector_in_box")]
    sel = sel[sel["seeds"] > 0]
    if sel.empty:
        return "**missing**"
    r = sel.iloc[0]
    return (
        f"**{r['verdict_over_90']}**: {r['pooled_rate']:.3f} "
        f"[{r['interval_lo']:.3f}, {r['interval_hi']:.3f}]"
    )


def calibrated_tables(results_dir: Path) -> dict[str, pd.DataFrame] | None:
    """The calibrated protocol's tables (``compute_tables`` of its finished runs), or
    ``None`` where the results folder holds no calibrated runs."""
    runs_root = cal.calibrated_root(results_dir) / "runs"
    return compute_tables(finished_runs(runs_root)) if runs_root.exists() else None


def calibration_sections(
    results_dir: Path,
    default: dict[str, pd.DataFrame],
    calibrated: dict[str, pd.DataFrame] | None,
) -> list[str]:
    """Markdown lines, or ``[]`` without ``calibration/table.md``; ``calibrated``:
    ``calibrated_tables(results_dir)``."""
    results_dir = Path(results_dir)
    sel_path = results_dir / "calibration" / "selection.json"
    if not (results_dir / "calibration" / "table.md").exists() or not sel_path.exists():
        return []
    chosen = cal.read_selection(results_dir)
    out = [
        "",
        "## Scene calibration",
        "",
        "Pre-registered in [calibration/PREREGISTRATION.md](calibration/PREREGISTRATION.md): "
        "scene readings fitted to the paper's MADDPG stable detection and interference "
        "rewards only (Table 4), screened by scripted envelopes, then trained with MADDPG "
        f"on seeds {', '.join(map(str, cal.SEEDS))}. Every candidate: "
        "[calibration/table.md](calibration/table.md); figure: "
        "[fig_calibration.png](calibration/fig_calibration.png).",
        "",
    ]
    if not chosen:
        out += ["No candidate has finished training yet: nothing is selected.", ""]
        return out
    for e, s in chosen.items():
        status = "**matched**" if s["matched"] else "**not matched**, best available"
        if s.get("provisional", True):
            status += "; *provisional*: calibration runs of this experiment are unfinished"
        held = "passes" if s["held_out_pass"] else "fails"
        twin = s.get("cross_experiment")
        cross = (
            f"; the same overrides in the other experiment ({twin['candidate']}) have loss "
            f"{twin['loss']:.3f}"
            if twin
            else ""
        )
        out.append(
            f"- {e}: `{s['candidate']}` selected, loss {s['loss']:.3f} against the "
            f"tolerance {cal.TOLERANCE} ({status}); the Table 5 held-out check {held}{cross}."
        )
    if calibrated is None:
        calibrated = compute_tables([])
    expected = len(cal.PROTOCOL_SEEDS) * len(cal.METHODS) * len(chosen)
    finished = len(calibrated["runs"])  # run_table: one row per finished run
    out += [
        "",
        "## Verdicts under the default and the calibrated reading",
        "",
        f"Calibrated reading: {finished} of {expected} protocol runs finished (seeds "
        "0-9, both methods, the selected reading of each experiment; "
        "[calibrated/README.md](calibrated/README.md) has its tables and figures). The "
        "same verdict rules as above; cells are verdict: our % [95% CI].",
        "",
        "| claim or row | default reading | calibrated reading |",
        "|---|---|---|",
        f"| prediction rate > 90% (D24 default) | {rate_cell(default['prediction_rate'])} | "
        f"{rate_cell(calibrated['prediction_rate'])} |",
    ]
    for name, e, curve, label in ROWS:
        out.append(
            f"| {label} | {verdict_cell(table_row(default[name], e, curve))} | "
            f"{verdict_cell(table_row(calibrated[name], e, curve))} |"
        )
    for name in ("table4", "table5"):
        for _, r in default[name].iterrows():
            c = table_row(calibrated[name], r["experiment"], r["curve"])
            out.append(
                f"| {name} {r['experiment']} {r['curve']} | {verdict_cell(r)} | {verdict_cell(c)} |"
            )
    return out


def table_row(df: pd.DataFrame, experiment: str, curve: str) -> pd.Series:
    return df[(df["experiment"] == experiment) & (df["curve"] == curve)].iloc[0]
