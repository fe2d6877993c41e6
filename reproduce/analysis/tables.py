"""Tables 4 and 5 and the prediction rate: the paper's value beside ours, with a verdict.
Same runs, same bytes: every interval is a seeded bootstrap (``stats.rng_for``)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..paper_numbers import PAPER_DIR, paper_table
from ..protocol import EXPERIMENTS, FINAL_SCENES, METHODS, PAPER_SCENES
from ..store.atomic import atomic_write_bytes
from ..store.runfolder import RunLog
from . import metrics, stats
from .manifests import run_table
from .stability import StabilityRule, stable_time
from .writers import csv_bytes, fmt_number, interval_text, md_table

METHOD_LABEL = {"maddpg": "MADDPG", "mptnce": "MPT-NCE"}
MIN_SEEDS = 3
TOLERANCE_PP = 0.01
"""Percentage points: the paper prints two decimals, truncated or rounded (D25)."""
COMPARED = {
    "table4": ("stable_reward", metrics.pct_increase_reward, True),
    "table5": ("stable_time", metrics.pct_increase_time, False),
}
"""Per table: the seed metric it compares, its percentage (D25), whether higher is better."""
VERDICTS = ("reproduced", "direction only", "not reproduced", "inconclusive", "missing")

VERDICT_RULES = (
    "Verdict rules. CI is the 95% stratified-bootstrap interval (2000 resamples, seeds "
    "resampled within each method independently) of our percentage improvement of MPT-NCE "
    "over MADDPG, computed from the across-seed means with the paper's formula (D25). "
    "'Contains the paper's percentage' means CI low - 0.01 <= paper % <= CI high + 0.01 "
    "(the paper prints two decimals, truncated or rounded). 'Excludes 0 on the paper's "
    "side' means CI low > 0 (every paper percentage is positive).",
    "reproduced: CI excludes 0 on the paper's side and contains the paper's percentage;",
    "direction only: CI excludes 0 on the paper's side but does not contain the paper's "
    "percentage;",
    "not reproduced: CI does not exclude 0 on the paper's side (it contains 0 or lies on "
    "the other side) and does not contain the paper's percentage;",
    "inconclusive: CI contains both 0 and the paper's percentage, or fewer than 3 seeds "
    "per method, or no finite CI (bootstrap resamples whose percentage is not finite, e.g. "
    "a zero MADDPG mean, are dropped; if none is left the CI is NA);",
    "missing: no finished run of one of the methods.",
    "Direction (a fact, not a verdict; positive % = MPT-NCE better, for times and rewards "
    "alike): 'MPT-NCE better' if CI low > 0, 'MPT-NCE worse' if CI high < 0, 'no clear "
    "difference' if the CI contains 0, 'NA' with fewer than 3 seeds per method or no CI.",
)
DIRECTIONS = ("MPT-NCE better", "MPT-NCE worse", "no clear difference", "NA")
PREDICTION_RULES = (
    "Prediction-rate rules (D24). Interval = the union of the Clopper-Pearson 95% interval "
    "of the successes pooled over seeds and the 95% bootstrap interval of the across-seed "
    "mean rate (pooling alone would ignore seed-to-seed variation).",
    "'> 90%' (MPT-NCE rows): reproduced if the interval's lower bound >= 0.90; not "
    "reproduced if its upper bound < 0.90; else inconclusive; inconclusive too with fewer "
    "than 3 seeds; missing without runs.",
    "'92/100': consistent if 0.92 lies inside the interval, else inconsistent.",
    "The paper gives no MADDPG prediction rate, so MADDPG rows carry 'n/a (no paper claim)'.",
)


# ------------------------------------------------------------------------ per seed
def seed_metrics(
    runs: Sequence[RunLog],
    rule: StabilityRule | None = None,
    per_run: Callable[..., dict] = metrics.run_metrics,
) -> pd.DataFrame:
    """One row per (experiment, method, seed, curve): ``episodes``, ``window``,
    ``stable_reward`` (D23), ``stable_time`` (D22, or the reading ``rule`` of D30-D32)
    and ``reached_stable``.

    A curve that never becomes stable gets ``stable_time = episodes`` (censored: it was not
    stable within the training budget) and ``reached_stable = False``. ``per_run``:
    ``metrics.run_metrics`` or a memo of it, for callers that read the same runs under
    many rules.
    """
    rows = []
    for run in runs:
        by_curve = per_run(run)
        for curve, m in by_curve.items():
            if rule is not None:
                overall = by_curve["overall"]["means"]
                m = {**m, "stable_time": stable_time(m["means"], overall, rule, m["window"])}
            reached = m["stable_time"] is not None
            rows.append(
                {
                    "experiment": run.experiment,
                    "method": run.method,
                    "seed": int(run.seed),
                    "curve": curve,
                    "episodes": m["episodes"],
                    "window": m["window"],
                    "stable_reward": m["stable_reward"],
                    "stable_time": float(m["stable_time"] if reached else m["episodes"]),
                    "reached_stable": reached,
                }
            )
    cols = ["experiment", "method", "seed", "curve", "episodes", "window"]
    cols += ["stable_reward", "stable_time", "reached_stable"]
    df = pd.DataFrame(rows, columns=cols)
    return df.sort_values(["experiment", "method", "seed", "curve"], ignore_index=True)


def _values(sm: pd.DataFrame, experiment: str, method: str, curve: str, col: str) -> np.ndarray:
    sel = (sm["experiment"] == experiment) & (sm["method"] == method) & (sm["curve"] == curve)
    return sm.loc[sel, col].to_numpy(dtype=np.float64)


# ------------------------------------------------------------------------ verdicts
def verdict(ci_low: float, ci_high: float, paper_pct: float, n_new: int, n_old: int) -> str:
    """One of ``VERDICTS`` under ``VERDICT_RULES`` (same words, same order)."""
    if n_new == 0 or n_old == 0:
        return "missing"
    if min(n_new, n_old) < MIN_SEEDS or not math.isfinite(ci_low + ci_high):
        return "inconclusive"
    excludes_zero = ci_low > 0 if paper_pct >= 0 else ci_high < 0
    contains_paper = ci_low - TOLERANCE_PP <= paper_pct <= ci_high + TOLERANCE_PP
    if excludes_zero:
        return "reproduced" if contains_paper else "direction only"
    return "inconclusive" if contains_paper else "not reproduced"


def direction(ci_low: float, ci_high: float, n_new: int, n_old: int) -> str:
    """One of ``DIRECTIONS`` under the last line of ``VERDICT_RULES``."""
    if min(n_new, n_old) < MIN_SEEDS or not math.isfinite(ci_low + ci_high):
        return "NA"
    if ci_low > 0:
        return "MPT-NCE better"
    if ci_high < 0:
        return "MPT-NCE worse"
    return "no clear difference"


# ------------------------------------------------------------------- Tables 4 and 5
def _compare_table(
    runs: Sequence[RunLog] | pd.DataFrame, name: str, paper_dir: Path, rng_seed: int
) -> pd.DataFrame:
    sm = runs if isinstance(runs, pd.DataFrame) else seed_metrics(runs)
    col, pct, higher_is_better = COMPARED[name]
    rows = []
    mode = metrics.PAPER_ROUNDING[name]
    for (experiment, curve), p in paper_table(name, paper_dir).items():
        row: dict[str, Any] = {
            "experiment": experiment,
            "curve": curve,
            "paper_maddpg": p.maddpg,
            "paper_mptnce": p.mptnce,
            "paper_pct": p.pct,
            "paper_pct_text": p.pct_text,
            "paper_pct_recomputed": pct(p.mptnce, p.maddpg),
            "paper_pct_recomputed_printed": metrics.paper_rounding(pct(p.mptnce, p.maddpg), mode),
        }
        xs = {}
        for method in METHODS:
            x = _values(sm, experiment, method, curve, col)
            xs[method] = x
            s = stats.summarize(x, stats.rng_for(rng_seed, name, experiment, curve, method))
            for key, value in s.items():
                row[f"{method}_{key}"] = value
            if name == "table5":
                reached = _values(sm, experiment, method, curve, "reached_stable")
                row[f"{method}_unstable"] = int(np.sum(reached == 0))
        new, old = xs["mptnce"], xs["maddpg"]
        row["our_pct"] = pct(row["mptnce_mean"], row["maddpg_mean"])
        row["our_pct_lo"], row["our_pct_hi"] = stats.stratified_bootstrap_compare(
            new, old, stats.mean, pct, rng=stats.rng_for(rng_seed, name, experiment, curve, "pct")
        )
        row["prob_improvement"] = stats.probability_of_improvement(new, old, higher_is_better)
        row["verdict"] = verdict(row["our_pct_lo"], row["our_pct_hi"], p.pct, new.size, old.size)
        row["direction"] = direction(row["our_pct_lo"], row["our_pct_hi"], new.size, old.size)
        rows.append(row)
    return pd.DataFrame(rows)


def table4(
    runs: Sequence[RunLog] | pd.DataFrame, paper_dir: Path = PAPER_DIR, rng_seed: int = 0
) -> pd.DataFrame:
    """Table 4 (stable reward values, D23), one row per (experiment, curve).

    ``runs`` are RunLogs or a ``seed_metrics`` frame. Columns: the paper's two values, its
    printed %, the text's %, the % recomputed from its values (exact and as printed);
    per method ``n``, ``mean``/``iqm`` with ``_lo``/``_hi`` 95% bootstrap bounds; ``our_pct``
    (D25, from the means) and its interval, ``prob_improvement``, ``verdict``.
    """
    return _compare_table(runs, "table4", paper_dir, rng_seed)


def table5(
    runs: Sequence[RunLog] | pd.DataFrame, paper_dir: Path = PAPER_DIR, rng_seed: int = 0
) -> pd.DataFrame:
    """Table 5 (stable training times in episodes, D22), laid out as ``table4`` plus
    ``<method>_unstable``: seeds whose curve never became stable (counted at their episode
    budget)."""
    return _compare_table(runs, "table5", paper_dir, rng_seed)


# ------------------------------------------------------------------ prediction rate
def prediction_table(runs: Sequence[RunLog], rng_seed: int = 0) -> pd.DataFrame:
    """Prediction rate per (method, success definition, scene count) of the prediction
    runs (D24): pooled successes with Clopper-Pearson bounds (``cp_lo``, ``cp_hi``), the
    across-seed mean with bootstrap bounds, the union interval, and the two verdicts of
    ``PREDICTION_RULES``. Scene counts 1000 and 100 always get a row ('missing' if absent).
    """
    per_seed: dict[tuple[str, str, int], list[tuple[int, int]]] = {}
    for run in runs:
        if run.experiment != "prediction":
            continue
        for r in metrics.prediction_rate(run.evaluation):
            per_seed.setdefault((run.method, r["definition"], r["scenes"]), []).append(
                (r["successes"], r["scenes"])
            )
    definitions = list(metrics.SUCCESS_DEFINITIONS)
    definitions += sorted({d for (_, d, _) in per_seed} - set(definitions))
    scenes = sorted({n for (_, _, n) in per_seed} | {FINAL_SCENES, PAPER_SCENES}, reverse=True)
    rows = []
    for method in METHODS:
        for definition in definitions:
            for n in scenes:
                obs = per_seed.get((method, definition, n), [])
                rows.append(_prediction_row(method, definition, n, obs, rng_seed))
    return pd.DataFrame(rows)


def _prediction_row(
    method: str, definition: str, n: int, obs: list[tuple[int, int]], rng_seed: int
) -> dict[str, Any]:
    nan = float("nan")
    row: dict[str, Any] = {"method": method, "definition": definition, "scenes": n}
    row["seeds"] = len(obs)
    if not obs:
        row.update(successes=0, trials=0, pooled_rate=nan, cp_lo=nan, cp_hi=nan)
        row.update(seed_mean=nan, seed_lo=nan, seed_hi=nan, seed_min=nan, seed_max=nan)
        row.update(interval_lo=nan, interval_hi=nan)
        missing = "missing" if method == "mptnce" else "n/a (no paper claim)"
        row["verdict_over_90"] = row["consistent_with_92"] = missing
        return row
    k = sum(o[0] for o in obs)
    trials = sum(o[1] for o in obs)
    cp_lo, cp_hi = metrics.clopper_pearson(k, trials)
    rates = np.array([o[0] / o[1] for o in obs])
    b_lo, b_hi = stats.bootstrap_ci(
        rates, stats.mean, rng=stats.rng_for(rng_seed, "prediction", method, definition, str(n))
    )
    lo, hi = min(cp_lo, b_lo), max(cp_hi, b_hi)
    row.update(successes=k, trials=trials, pooled_rate=k / trials, cp_lo=cp_lo, cp_hi=cp_hi)
    row.update(seed_mean=float(rates.mean()), seed_lo=b_lo, seed_hi=b_hi)
    row.update(seed_min=float(rates.min()), seed_max=float(rates.max()))
    row.update(interval_lo=lo, interval_hi=hi)
    if method != "mptnce":
        row["verdict_over_90"] = row["consistent_with_92"] = "n/a (no paper claim)"
        return row
    if len(obs) < MIN_SEEDS:
        row["verdict_over_90"] = "inconclusive"
    elif lo >= 0.90:
        row["verdict_over_90"] = "reproduced"
    elif hi < 0.90:
        row["verdict_over_90"] = "not reproduced"
    else:
        row["verdict_over_90"] = "inconclusive"
    row["consistent_with_92"] = "consistent" if lo <= 0.92 <= hi else "inconsistent"
    return row


# ------------------------------------------------------------------------- figures
FIGURE_NAMES = {
    ("prediction", "curves"): "fig5_prediction_curves",
    ("prediction", "bars"): "fig6_prediction_bars",
    ("tracking", "curves"): "fig9_tracking_curves",
    ("tracking", "bars"): "fig10_tracking_bars",
}
"""File stems of Figs. 5, 6, 9 and 10 (``reproduce/analysis/figures.py`` draws them)."""
FIGURE_CLAIMS = (
    # claim id, figure file stem, experiment, curves whose Table 4/5 rows it rests on
    ("fig5_curves", FIGURE_NAMES[("prediction", "curves")], "prediction", metrics.CURVES),
    ("fig6_bars", FIGURE_NAMES[("prediction", "bars")], "prediction", ("overall",)),
    ("fig9_curves", FIGURE_NAMES[("tracking", "curves")], "tracking", metrics.CURVES),
    ("fig10_bars", FIGURE_NAMES[("tracking", "bars")], "tracking", ("overall",)),
)
FIGURE_RULES = (
    "Figure verdicts combine the Table 4 and 5 verdicts of the rows each figure rests on "
    "(Figs. 5 and 9: all three curves of their experiment; Figs. 6 and 10: the overall "
    "rows), taking the first that applies: missing if any row is missing; inconclusive if "
    "either method has fewer than 3 seeds; not reproduced "
    "if any row is not reproduced, or (Figs. 5 and 9, whose claim includes 'every curve "
    "becomes steady') if any seed of either method has a curve that never became stable "
    "(D22); inconclusive if any row is inconclusive; direction only if any row is "
    "direction only; reproduced if every row is reproduced."
)
CURVE_FIGURES = ("fig5_curves", "fig9_curves")


def figure_verdict(
    verdicts: Sequence[str], never_stable: int, curves_claim: bool, seeds: int
) -> str:
    """A figure's verdict from its rows' verdicts under ``FIGURE_RULES``; ``seeds`` is the
    smaller of the two methods' seed counts."""
    if "missing" in verdicts:
        return "missing"
    if seeds < MIN_SEEDS:
        return "inconclusive"
    if "not reproduced" in verdicts or (curves_claim and never_stable > 0):
        return "not reproduced"
    for v in ("inconclusive", "direction only"):
        if v in verdicts:
            return v
    return "reproduced"


def figure_table(t4: pd.DataFrame, t5: pd.DataFrame) -> pd.DataFrame:
    """Each figure's verdict under ``FIGURE_RULES`` from the Table 4 and 5 rows it rests on:
    ``claim_id``, ``stem``, ``experiment``, ``rests_on`` (the rows and their verdicts),
    ``never_stable`` (seed-curves), ``seeds`` (the smaller method's count), ``verdict``."""
    frames, out = {"table4": t4, "table5": t5}, []
    for claim_id, stem, experiment, curves in FIGURE_CLAIMS:
        rows, verdicts = [], []
        for name in ("table5", "table4"):
            df = frames[name]
            for _, r in df[(df["experiment"] == experiment) & df["curve"].isin(curves)].iterrows():
                rows.append(f"{name} {r['curve']}: {r['verdict']}")
                verdicts.append(r["verdict"])
        times = t5[t5["experiment"] == experiment]
        never = int(sum(times[f"{m}_unstable"].sum() for m in METHODS))
        curves_claim = claim_id in CURVE_FIGURES
        if curves_claim:
            rows.append(f"seed-curves never stable: {never}")
        seeds = min(int(times[f"{m}_n"].min()) for m in METHODS) if len(times) else 0
        out.append({
            "claim_id": claim_id, "stem": stem, "experiment": experiment,
            "rests_on": "; ".join(rows), "never_stable": never, "seeds": seeds,
            "verdict": figure_verdict(verdicts, never, curves_claim, seeds),
        })  # fmt: skip
    return pd.DataFrame(out)


# ------------------------------------------------------------------------- writing
def _notes(notes: dict[str, Sequence[str]]) -> bytes:
    out = ["# What each table file holds", "",
           "Written by `reproduce tables`; the CSVs are plain (no comment lines).", ""]  # fmt: skip
    for name, lines in notes.items():
        out += [f"## {name}", ""] + [f"- {line}" if i else line for i, line in enumerate(lines)]
        out.append("")
    return "\n".join(out).encode()


def compare_markdown(df: pd.DataFrame, title: str, value_digits: int) -> str:
    """Markdown of a ``table4``/``table5`` frame: title, rules, one row per comparison."""
    header = ["Experiment", "Curve", "Paper MADDPG", "Paper MPT-NCE", "Paper %"]
    for m in METHODS:
        header += [f"Ours {METHOD_LABEL[m]} mean [95% CI]", "IQM [95% CI]", "seeds"]
    header += ["Our % [95% CI]", "P(MPT-NCE better)", "Verdict", "Direction"]
    rows = []
    for _, r in df.iterrows():
        cells = [r["experiment"], r["curve"], fmt_number(r["paper_maddpg"], value_digits)]
        cells += [fmt_number(r["paper_mptnce"], value_digits)]
        pct = fmt_number(r["paper_pct"], 2)
        if r["paper_pct_text"] != r["paper_pct"]:
            pct += f" (text: {fmt_number(r['paper_pct_text'], 2)})"
        cells.append(pct)
        for m in METHODS:
            for s in (f"{m}_mean", f"{m}_iqm"):
                cells.append(interval_text(r[s], r[f"{s}_lo"], r[f"{s}_hi"], value_digits))
            seeds = str(int(r[f"{m}_n"]))
            if f"{m}_unstable" in r and r[f"{m}_unstable"]:
                seeds += f" ({int(r[f'{m}_unstable'])} never stable)"
            cells.append(seeds)
        cells.append(interval_text(r["our_pct"], r["our_pct_lo"], r["our_pct_hi"], 2))
        cells += [fmt_number(r["prob_improvement"], 2), f"**{r['verdict']}**", r["direction"]]
        rows.append(cells)
    rules = "\n".join(f"- {line}" if i else line for i, line in enumerate(VERDICT_RULES))
    return f"# {title}\n\n{rules}\n\n" + md_table(header, rows)


def prediction_markdown(df: pd.DataFrame) -> str:
    header = ["Method", "Success definition", "Scenes", "Seeds", "Pooled rate [CP 95%]"]
    header += ["Seed mean [bootstrap 95%]", "Seed min-max", "> 90%", "92/100"]
    rows = []
    for _, r in df.iterrows():
        rows.append(
            [
                METHOD_LABEL[r["method"]],
                r["definition"],
                str(int(r["scenes"])),
                str(int(r["seeds"])),
                interval_text(r["pooled_rate"], r["cp_lo"], r["cp_hi"], 3),
                interval_text(r["seed_mean"], r["seed_lo"], r["seed_hi"], 3),
                "NA" if not r["seeds"] else f"{r['seed_min']:.3f}-{r['seed_max']:.3f}",
                f"**{r['verdict_over_90']}**",
                r["consistent_with_92"],
            ]
        )
    rules = "\n".join(f"- {line}" if i else line for i, line in enumerate(PREDICTION_RULES))
    lo, hi = metrics.clopper_pearson(92, 100)
    return (
        f"# Prediction rate (Section 4.2, abstract)\n\n{rules}\n\n"
        f"The paper's own 92/100 has the Clopper-Pearson 95% interval [{lo:.3f}, {hi:.3f}]: "
        f"by itself it does not establish a rate above 90%.\n\n{md_table(header, rows)}"
    )


TABLE_FILES = (
    "table4.csv",
    "table4.md",
    "table5.csv",
    "table5.md",
    "prediction_rate.csv",
    "prediction_rate.md",
    "seed_metrics.csv",
    "figure_verdicts.csv",
    "curve_bands.csv",
    "runs.csv",
    "README.md",
)
"""What ``write_tables`` writes, in the order ``report.make_figures`` lists them."""


def method_curves(
    runs: Sequence[RunLog], experiment: str, method: str
) -> tuple[dict[str, np.ndarray], int] | None:
    """``{curve: [seeds, windows]}`` window means (cut to the shortest run, seeds in order)
    and the window, or None without runs."""
    chosen = sorted(
        (r for r in runs if r.experiment == experiment and r.method == method),
        key=lambda r: r.seed,
    )
    if not chosen:
        return None
    window = min(metrics.run_window(r) for r in chosen)
    per_run = [
        {k: metrics.window_means(v, window) for k, v in metrics.team_curves(r).items()}
        for r in chosen
    ]
    n = min(m["overall"].size for m in per_run)
    return {c: np.stack([m[c][:n] for m in per_run]) for c in metrics.CURVES}, window


def curve_bands(
    runs: Sequence[RunLog], rng_seed: int = 0, experiments: Sequence[str] = EXPERIMENTS
) -> pd.DataFrame:
    """Figs. 5 and 9: per (experiment, method, curve) and window end, the mean across seeds
    and its 95% bootstrap band (one resampling of seeds serves all windows of a curve), the
    seeds, and how many of them never became stable (D22)."""
    rows = []
    for experiment in experiments:
        for method in METHODS:
            data = method_curves(runs, experiment, method)
            if data is None:
                continue
            curves, window = data
            for curve in metrics.CURVES:
                rng = stats.rng_for(rng_seed, "curve", experiment, curve, method)
                mean, lo, hi = stats.curve_band(curves[curve], rng)
                never = sum(metrics.stable_training_time(c, window) is None for c in curves[curve])
                for x, m, a, b in zip(metrics.window_ends(mean.size, window), mean, lo, hi,
                                      strict=True):  # fmt: skip
                    rows.append({
                        "experiment": experiment, "method": method, "curve": curve,
                        "episode": int(x), "mean": m, "lo": a, "hi": b,
                        "seeds": curves[curve].shape[0], "never_stable": never,
                    })  # fmt: skip
    cols = ["experiment", "method", "curve", "episode", "mean", "lo", "hi", "seeds"]
    return pd.DataFrame(rows, columns=[*cols, "never_stable"])


def compute_tables(
    runs: Sequence[RunLog], paper_dir: Path = PAPER_DIR, rng_seed: int = 0
) -> dict[str, pd.DataFrame]:
    """``table4``, ``table5``, ``prediction_rate``, ``seed_metrics``, ``curve_bands`` and
    ``runs`` (the manifests) frames, unwritten: every statistic the figures and the README
    show is computed here, once."""
    sm = seed_metrics(runs)
    t4, t5 = table4(sm, paper_dir, rng_seed), table5(sm, paper_dir, rng_seed)
    return {
        "figures": figure_table(t4, t5),
        "curve_bands": curve_bands(runs, rng_seed),
        "table4": t4,
        "table5": t5,
        "prediction_rate": prediction_table(runs, rng_seed),
        "seed_metrics": sm,
        "runs": run_table(runs),
    }


def write_tables(
    runs: Sequence[RunLog],
    out_dir: Path,
    paper_dir: Path = PAPER_DIR,
    rng_seed: int = 0,
) -> dict[str, pd.DataFrame]:
    """Write ``TABLE_FILES`` into ``out_dir``; return the frames by name."""
    out_dir = Path(out_dir)
    frames = compute_tables(runs, paper_dir, rng_seed)
    titles = {
        "table4": ("Table 4: stable reward values (D23)", 2),
        "table5": ("Table 5: stable training times in episodes (D22)", 0),
    }
    notes = {f"{name}.csv": (f"{title}.", *VERDICT_RULES) for name, (title, _) in titles.items()}
    notes["prediction_rate.csv"] = PREDICTION_RULES
    notes["seed_metrics.csv"] = ("Per-seed values behind table4/table5 (D21-D23).",)
    notes["figure_verdicts.csv"] = (FIGURE_RULES,)
    notes["curve_bands.csv"] = (
        "Figs. 5 and 9: window-mean curves, mean across seeds with 95% bootstrap band (D21).",
    )
    notes["runs.csv"] = (
        "One row per finished run, from its manifest.json (wall time in seconds).",
    )
    for file in notes:
        frame = "figures" if file == "figure_verdicts.csv" else file.removesuffix(".csv")
        atomic_write_bytes(out_dir / file, csv_bytes(frames[frame]))
    for name, (title, digits) in titles.items():
        md = compare_markdown(frames[name], title, digits)
        atomic_write_bytes(out_dir / f"{name}.md", md.encode())
    md = prediction_markdown(frames["prediction_rate"])
    atomic_write_bytes(out_dir / "prediction_rate.md", md.encode())
    atomic_write_bytes(out_dir / "README.md", _notes(notes))
    return frames
