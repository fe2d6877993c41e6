"""The one-screen summary at the top of ``results/README.md``: the paper's five headline
claims under the default reading, the calibrated reading and the readings grid, each cell
a verdict with its %; the standard benchmark's two measures in a table of their own (it
has no paper claim); and one figure of the claims' numbers.
Every cell is read from the tables the pipeline wrote; nothing here is typed by hand."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from ..analysis.figures import save_figure
from ..analysis.writers import md_table
from ..protocol import BENCHMARKS
from .calibration.report import ROWS, rate_cell, table_row, verdict_cell
from .robustness.table import RATE_CLAIM

CLAIMS = (("rate", "prediction", "overall", "prediction rate > 90%"), *ROWS)


def _grid_cell(rob: pd.DataFrame | None, table: str, label: str) -> str:
    if rob is None:
        return "not run"
    claim = RATE_CLAIM if table == "rate" else label
    sel = rob[rob["claim"] == claim]
    if sel.empty:
        return "missing"
    n = int((sel["verdict"] == "reproduced").sum())
    names = ", ".join(f"`{r}`" for r in sel.loc[sel["verdict"] == "reproduced", "reading"])
    vals = sel["value"][pd.to_numeric(sel["value"], errors="coerce").notna()].astype(float)
    unit = "" if table == "rate" else "%"
    span = f"; {vals.min():.2f}{unit} to {vals.max():.2f}{unit}" if len(vals) else ""
    return f"reproduced under **{n} of {len(sel)}** readings" + (f" ({names})" if n else "") + span


BENCH_MEASURES = (("stable_time", "convergence (stable time)"),
                  ("stable_reward", "reward (stable reward)"))  # fmt: skip
"""The benchmark's two measures, as the paper's convergence and reward claims read them."""


def bench_section(bench: pd.DataFrame | None) -> list[str]:
    """The standard benchmark's overall rows, one per scene and measure: MPT-NCE's % against
    MADDPG and the direction (no paper claim, so no verdict)."""
    if bench is None:
        return []
    rows = []
    for measure, label in BENCH_MEASURES:
        sel = bench[(bench["curve"] == "overall") & (bench["measure"] == measure)]
        sel = sel[sel["scene"].isin(BENCHMARKS)]  # the table repeats the paper scenes' rows
        rows += [[r["scene"], label, r["direction"], f"{r['our_pct']:+.2f}%"]
                 for _, r in sel.iterrows()]  # fmt: skip
    return [
        "Standard benchmark (no paper claim, so a direction, not a verdict; "
        "[benchmark/table.md](benchmark/table.md)): MPT-NCE against MADDPG on MPE's scenes.",
        "",
        md_table(["scene", "measure", "direction", "MPT-NCE vs MADDPG"], rows),
    ]


def _read(path: Path) -> pd.DataFrame | None:
    return pd.read_csv(path) if path.exists() else None


def summary_section(
    results_dir: Path,
    default: dict[str, pd.DataFrame],
    calibrated: dict[str, pd.DataFrame] | None,
) -> list[str]:
    """Markdown lines for the top of ``results/README.md`` (and ``fig_summary.png``);
    ``calibrated``: the calibrated protocol's tables, ``None`` without them."""
    results_dir = Path(results_dir)
    rob = _read(results_dir / "robustness" / "table.csv")
    bench = _read(results_dir / "benchmark" / "table.csv")
    header = ["headline claim", "default reading", "calibrated reading"]
    header += ["readings grid (calibrated scenes)"]
    rows, points = [], []
    for table, e, c, label in CLAIMS:
        cells = [label]
        for name, frames in (("default", default), ("calibrated", calibrated)):
            if frames is None:
                cells.append("not run")
            elif table == "rate":
                cells.append(rate_cell(frames["prediction_rate"]))
            else:
                r = table_row(frames[table], e, c)
                cells.append(verdict_cell(r))
                points.append((label, name, r["our_pct"], r["our_pct_lo"], r["our_pct_hi"],
                               r["paper_pct"]))  # fmt: skip
        cells.append(_grid_cell(rob, table, label))
        rows.append(cells)
    fig = summary_figure(points, rob, results_dir)
    out = [
        "## Summary: the paper's five headline claims",
        "",
        "Each cell is a verdict with MPT-NCE's % against MADDPG [95% CI] under the verdict "
        "rules of [tables/table4.md](tables/table4.md) (prediction rate: the pooled rate "
        "[interval]); the readings grid counts its readings' verdicts "
        "([robustness/table.md](robustness/table.md)). Sections below give every row.",
        "",
        md_table(header, rows),
    ]
    if fig:
        out += [f"![summary]({fig[0].relative_to(results_dir)})", ""]
    return out + bench_section(bench)


def summary_figure(points: list, rob: pd.DataFrame | None, out_dir: Path) -> list[Path]:
    """``fig_summary.png/.pdf``: per Table 4 / 5 headline claim, our % with its 95% CI
    under the default and the calibrated reading and under each reading of the grid, the
    paper's % as a black cross and 0 as a grey line."""
    if not points:
        return []
    import seaborn as sns
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    labels = [label for _, _, _, label in ROWS]
    grid = [] if rob is None else sorted(set(rob["reading"]) - {"default"})
    series = ["default", "calibrated", *grid]
    colors = dict(zip(series, sns.color_palette("colorblind", len(series)), strict=True))
    fig = Figure(figsize=(9, 4.8), layout="constrained")
    ax = fig.subplots()
    step = len(series) + 1
    for ci, label in enumerate(labels):
        for si, name in enumerate(series):
            if name in ("default", "calibrated"):
                sel = [p for p in points if p[0] == label and p[1] == name]
                if not sel:
                    continue
                _, _, v, lo, hi, paper = sel[0]
            else:
                r = rob[(rob["claim"] == label) & (rob["reading"] == name)]
                if r.empty:
                    continue
                v, lo, hi = (float(r[k].iloc[0]) for k in ("value", "lo", "hi"))
            if not math.isfinite(float(v)):
                continue
            ax.errorbar(v, ci * step + si, xerr=[[v - lo], [hi - v]], fmt="o", ms=4,
                        capsize=2, color=colors[name])  # fmt: skip
        paper = [p[5] for p in points if p[0] == label]
        if paper:
            ax.plot(paper[0], ci * step + (len(series) - 1) / 2, "x", color="black", ms=9, mew=2)
    ax.axvline(0.0, color="grey", lw=0.8)
    ax.set_xscale("symlog", linthresh=50)  # linear within +-50%, where the paper's are
    ax.set_yticks([ci * step + (len(series) - 1) / 2 for ci in range(len(labels))])
    ax.set_yticklabels(labels)
    ax.invert_yaxis()
    ax.set_xlabel("MPT-NCE vs MADDPG, % (95% CI; linear within +-50%, logarithmic beyond)")
    ax.set_title("The paper's headline claims: its % (x) against ours")
    handles = [Line2D([], [], color="black", marker="x", ls="", ms=8, mew=2, label="paper")]
    handles += [Line2D([], [], color=colors[n], marker="o", ls="",
                       label=n if n in ("default", "calibrated") else f"grid: {n}")
                for n in series]  # fmt: skip
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8)
    return save_figure(fig, out_dir, "fig_summary")
