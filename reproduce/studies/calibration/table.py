"""The calibration's outcome, under ``results/calibration/``: ``table.csv`` and ``table.md``
(every candidate's MADDPG numbers beside the paper's, the pre-registered loss and
selection, the held-out check), ``selection.json`` (each experiment's selected reading,
which ``reproduce calibrate protocol`` trains) and ``fig_calibration.{png,pdf}``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ...analysis import metrics, stats
from ...paper_numbers import paper_table
from ...protocol import EPISODES
from ...store.atomic import atomic_write_bytes, atomic_write_json
from ...store.runfolder import finished_runs
from . import plan as cal

HELD_OUT_EPISODES = 5000
"""Table 5 check: stable times within +-5,000 episodes of the paper's MADDPG."""
AGGREGATIONS = ("sum", "team_mean", "count_weighted")
"""D21 readings of Overall, computed from the team curves: D + I, (D + I) / 2, and
(n_d D + n_t I) / (n_d + n_t)."""


def _seed_rows(c: cal.Candidate, results: Path) -> list[dict]:
    out = []
    for run in finished_runs(cal.run_root(results, c) / "runs"):
        if run.experiment != c.experiment or run.method != "maddpg":
            continue
        m = metrics.run_metrics(run)
        n_d = sum(t == "detection" for t in run.teams)
        red = sum(n.startswith("interferer") for n in run.agent_names)
        n_t = len(run.teams) - n_d if metrics.interference_members(run) == "all" else red
        d, i = m["detection"]["stable_reward"], m["interference"]["stable_reward"]
        out.append(
            {
                "seed": run.seed,
                "detection": d,
                "interference": i,
                "sum": d + i,
                "team_mean": (d + i) / 2,
                "count_weighted": (n_d * d + n_t * i) / (n_d + n_t),
                **{f"time_{k}": m[k]["stable_time"] for k in metrics.CURVES},
            }  # fmt: skip
        )
    return out


def _ci(values: np.ndarray, *names: str) -> tuple[float, float, float]:
    if values.size == 0:
        return math.nan, math.nan, math.nan
    lo, hi = stats.bootstrap_ci(values, rng=stats.rng_for(0, "calibration", *names))
    return float(values.mean()), lo, hi


def calibration_frame(results: Path) -> pd.DataFrame:
    """One row per candidate of ``screen.csv``: screen, seeds, D / I / Overall with 95%
    bootstrap intervals over seeds, loss, matched, selected, Table 5 held-out check."""
    screen = pd.read_csv(Path(results) / "calibration" / "screen.csv")
    t5 = paper_table("table5")
    rows = []
    for s in screen.itertuples():
        c = cal.candidate(s.experiment, s.candidate)
        seeds = _seed_rows(c, results)
        row = {
            "experiment": c.experiment, "candidate": c.name, "env": s.env,
            "interference_curve": c.interference, "hull_distance": s.hull_distance,
            "survives": bool(s.survives), "trained": bool(s.trained) or c.name == "default",
            "seeds": " ".join(str(r["seed"]) for r in sorted(seeds, key=lambda r: r["seed"])),
            "n_seeds": len(seeds),
        }  # fmt: skip
        for key in ("detection", "interference", *AGGREGATIONS):
            v = np.array([r[key] for r in seeds], dtype=np.float64)
            row[key], row[f"{key}_lo"], row[f"{key}_hi"] = _ci(v, c.experiment, c.name, key)
        row["loss"] = (
            cal.loss(c.experiment, row["detection"], row["interference"]) if seeds else math.nan
        )
        row["matched"] = bool(seeds) and row["loss"] <= cal.TOLERANCE
        for k in metrics.CURVES:
            # a curve that never stabilised counts as the whole budget (censored)
            vals = [EPISODES if r[f"time_{k}"] is None else r[f"time_{k}"] for r in seeds]
            row[f"stable_time_{k}"] = float(np.mean(vals)) if vals else math.nan
            row[f"paper_time_{k}"] = t5[(c.experiment, k)].maddpg
        row["held_out_pass"] = bool(seeds) and all(
            abs(row[f"stable_time_{k}"] - row[f"paper_time_{k}"]) <= HELD_OUT_EPISODES
            for k in ("detection", "interference")
        )
        rows.append(row)
    df = pd.DataFrame(rows)
    df["selected"] = False
    for e in cal.EXPERIMENTS:
        # the default reading is the reference, not a candidate for selection
        sub = df[(df["experiment"] == e) & (df["n_seeds"] > 0) & (df["candidate"] != "default")]
        cands = [cal.candidate(e, n) for n in sub["candidate"]]
        best = cal.select(dict(zip(sub["candidate"], sub["loss"], strict=True)), cands)
        if best is not None:
            df.loc[(df["experiment"] == e) & (df["candidate"] == best), "selected"] = True
    return df


def selection(df: pd.DataFrame) -> dict:
    """Each experiment's selected reading: overrides, curve, loss, matched, and the
    cross-experiment check (the same overrides' loss in the other experiment).
    ``provisional`` while any planned calibration run of that experiment is unfinished
    (Amendment 1): the calibrated protocol refuses to start on it."""
    out = {}
    for e in cal.EXPERIMENTS:
        sel = df[(df["experiment"] == e) & df["selected"]]
        if sel.empty:
            continue
        r = sel.iloc[0]
        c = cal.candidate(e, r["candidate"])
        other = [x for x in cal.EXPERIMENTS if x != e][0]
        twin = df[(df["experiment"] == other) & (df["env"] == r["env"]) & (df["n_seeds"] > 0)]
        planned = df[(df["experiment"] == e) & df["trained"] & (df["candidate"] != "default")]
        cross = None
        if not twin.empty:
            t = twin.iloc[0]
            cross = {"candidate": t["candidate"], "loss": round(float(t["loss"]), 4)}
        out[e] = {
            "provisional": bool((planned["n_seeds"] < len(cal.SEEDS)).any()),
            "candidate": c.name,
            "env": c.env,
            "interference_curve": c.interference,
            "loss": round(float(r["loss"]), 4),
            "matched": bool(r["matched"]),
            "held_out_pass": bool(r["held_out_pass"]),
            "cross_experiment": cross,
        }
    return out


def _interval(v, lo, hi, digits=1) -> str:
    if not np.isfinite(v):
        return "—"
    return f"{v:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def calibration_markdown(df: pd.DataFrame) -> str:
    lines = [
        "| experiment | candidate | overrides | screen (hull distance / S) | seeds | detection "
        "| interference | Overall: sum / team mean / count-weighted | loss | matched | "
        "Table 5 held out (det, int) | selected |",
        "|" + "---|" * 12,
    ]
    for e in cal.EXPERIMENTS:
        d, i = cal.paper_point(e)
        t4 = paper_table("table4")[(e, "overall")].maddpg
        t5 = paper_table("table5")
        lines.append(
            f"| {e} | **paper MADDPG** | — | — | — | {d:g} | {i:g} | {t4:g} | 0 | — | "
            f"{t5[(e, 'detection')].maddpg:,.0f}, {t5[(e, 'interference')].maddpg:,.0f} | — |"
        )
        for r in df[df["experiment"] == e].itertuples():
            screen = f"{r.hull_distance:.3f} {'survives' if r.survives else 'screened out'}"
            name = r.candidate + (" (red curve)" if r.interference_curve == "red" else "")
            if r.n_seeds == 0:
                lines.append(
                    f"| {e} | {name} | {r.env} | {screen} | not trained |" + " — |" * 6 + " |"
                )
                continue
            overall = " / ".join(f"{getattr(r, a):.1f}" for a in AGGREGATIONS)
            lines.append(
                f"| {e} | {name} | {r.env} | {screen} | {r.seeds} | "
                f"{_interval(r.detection, r.detection_lo, r.detection_hi)} | "
                f"{_interval(r.interference, r.interference_lo, r.interference_hi)} | {overall} | "
                f"{r.loss:.3f} | {'yes' if r.matched else 'no'} | {r.stable_time_detection:,.0f}, "
                f"{r.stable_time_interference:,.0f} ({'pass' if r.held_out_pass else 'fail'}) | "
                f"{'**selected**' if r.selected else ''} |"
            )
    return "\n".join(lines) + "\n"


def calibration_figure(df: pd.DataFrame, out: Path) -> list[Path]:
    """Per experiment: the paper's MADDPG point, its tolerance box, and every trained
    candidate's mean (D, I) with 95% intervals over seeds."""
    import seaborn as sns
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from ...analysis.figures import save_figure

    sns.set_theme(style="whitegrid")
    fig = Figure(figsize=(11, 4.8))
    FigureCanvasAgg(fig)
    for k, e in enumerate(cal.EXPERIMENTS):
        ax = fig.add_subplot(1, 2, k + 1)
        d, i = cal.paper_point(e)
        tol = cal.TOLERANCE * cal.scale(e)
        ax.add_patch(
            Rectangle((d - tol, i - tol), 2 * tol, 2 * tol, fill=False, ls="--", lw=1, ec="black")
        )
        ax.plot([d], [i], marker="*", ms=16, color="k", ls="none", label="paper MADDPG")
        sub = df[(df["experiment"] == e) & (df["n_seeds"] > 0)]
        palette = sns.color_palette("colorblind", max(len(sub), 1))
        for color, r in zip(palette, sub.itertuples(), strict=False):
            ax.errorbar(
                r.detection, r.interference,
                xerr=[[r.detection - r.detection_lo], [r.detection_hi - r.detection]],
                yerr=[[r.interference - r.interference_lo], [r.interference_hi - r.interference]],
                fmt="o", color=color, capsize=3,
                label=f"{r.candidate} (n={r.n_seeds}){' *' if r.selected else ''}",
            )  # fmt: skip
        ax.set_title(f"{e}: MADDPG stable rewards (dashed: ±{cal.TOLERANCE:.0%} of S)")
        ax.set_xlabel("detection (D23)")
        ax.set_ylabel("interference (D23)")
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return save_figure(fig, out, "fig_calibration")


def write_calibration(results: Path) -> list[Path]:
    out = Path(results) / "calibration"
    df = calibration_frame(results)
    csv = out / "table.csv"
    atomic_write_bytes(csv, df.to_csv(index=False, float_format="%.4f").encode())
    md = out / "table.md"
    head = (
        "# Calibration table\n\nPre-registered in `PREREGISTRATION.md`; written by "
        "`reproduce calibrate table`. Values are MADDPG stable rewards (D23), means over "
        "seeds with 95% bootstrap intervals over seeds (with 2 seeds the interval spans "
        "them). S = |D*| + |I*|; loss = max(|D - D*|, |I - I*|) / S; matched: loss <= "
        f"{cal.TOLERANCE}. The default rows are the committed protocol's 10 MADDPG seeds.\n\n"
    )
    atomic_write_bytes(md, (head + calibration_markdown(df)).encode())
    sel = out / "selection.json"
    atomic_write_json(sel, selection(df))
    return [csv, md, sel, *calibration_figure(df, out)]
