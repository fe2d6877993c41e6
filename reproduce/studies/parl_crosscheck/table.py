"""``reproduce parl-crosscheck report``: PARL 2.2.1's own MADDPG against our port on the
same ``simple_tag`` (``reproduce/parl_crosscheck/``), per team and for all agents: D23
stable reward and D22 stable time under the equivalence rule ``RULES``, both sides' curves,
and both sides' wall times with the speed ratio.

Ours are the standard benchmark's MADDPG runs of ``simple_tag`` (PARL's settings, the
same env config), reused as they are. ``RULES`` was committed in ``RULE_COMMIT`` while the
first two PARL runs trained, before either finished, and after ours had finished; the
report states when from the manifests (``rule_timing``). Where the control's runs exist
(ours in PARL's update order, ``control.py``), the same rule compares PARL with them and them
with ours in a section of its own (``table_control.csv``); without them every other output
is what it was before the control existed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ...analysis import metrics, stats
from ...analysis.figures import save_figure
from ...analysis.writers import csv_bytes, md_table
from ...parl_crosscheck import settings
from ...store.atomic import atomic_write_bytes
from ...store.runfolder import RunLog, finished_runs, read_manifest
from ..benchmark import plan as benchmark
from .control import root as control_root

SIDES = ("ours", "parl")
CONTROL = "ours_sequential"
LABEL = {"ours": "ours (torch)", "parl": "PARL 2.2.1 (Paddle)",
         CONTROL: "ours in PARL's order (torch)"}  # fmt: skip
SHORT = {"ours": "ours", "parl": "PARL", CONTROL: "ours in PARL's order"}
MAIN = ("parl", "ours")
"""The comparison the rule was written for: PARL - ours."""
CONTROL_PAIRS = (("parl", CONTROL), (CONTROL, "ours"))
"""Is a difference the update order? PARL - the control, then the control - ours."""
COLUMNS = ("ours", CONTROL, "parl")
"""The sides' left-to-right order in tables."""
CURVES = {"overall": "all agents", "detection": "adversaries", "interference": "good agent"}
MEASURES = {"stable_reward": "stable reward (D23)", "stable_time": "stable time (D22)"}
MIN_SEEDS = 3
RULES = (
    "Verdict rule ({timing}). Difference = PARL mean - ours mean, with its "
    f"95% bootstrap interval ({stats.N_BOOT} resamples, seeds resampled within each side). "
    "Margin m = the pooled across-seed standard deviation of the two sides (the learner "
    "should matter less than a change of seed; {spread}). 'equivalent' if the "
    "interval lies within [-m, +m]; otherwise 'differs' if it excludes 0; otherwise "
    f"'inconclusive'; 'inconclusive' too with fewer than {MIN_SEEDS} seeds a side. The "
    "standardized difference is the difference / m, its interval the interval / m. A "
    "stable time that never settled counts as the 25,000-episode budget."
)
"""The rule, with ``{timing}`` (``rule_timing``) and ``{spread}`` (``spread``) filled in
from the runs."""

RULE_COMMIT = ("9098fd5", "2026-12-17T05:01:12Z")
"""The commit that added ``RULES`` and its commit time in UTC (``git log``; a test checks
both against the history where it is at hand)."""


def side_runs(results: Path) -> dict[str, list[RunLog]]:
    """Each side's finished runs; the control's key only where it has a finished run."""
    ours = finished_runs(benchmark.root(results) / "runs")  # a missing folder: no runs
    out = {
        "parl": finished_runs(settings.root(results) / "runs"),
        "ours": [r for r in ours if r.experiment == "simple_tag" and r.method == "maddpg"],
    }
    if seq := finished_runs(control_root(results) / "runs"):
        out[CONTROL] = seq
    return out


def _values(runs: list[RunLog]) -> dict[tuple[str, str], np.ndarray]:
    out: dict[tuple[str, str], list[float]] = {}
    for run in runs:
        for curve, m in metrics.run_metrics(run).items():
            out.setdefault((curve, "stable_reward"), []).append(m["stable_reward"])
            t = m["stable_time"] if m["stable_time"] is not None else m["episodes"]
            out.setdefault((curve, "stable_time"), []).append(float(t))
    return {k: np.asarray(v) for k, v in out.items()}


def verdict(lo: float, hi: float, margin: float, n_min: int) -> str:
    """``RULES``, in its words."""
    if n_min < MIN_SEEDS or not math.isfinite(lo + hi + margin):
        return "inconclusive"
    if -margin <= lo and hi <= margin:
        return "equivalent"
    if lo > 0 or hi < 0:
        return "differs"
    return "inconclusive"


QUIET_LOAD = 2.25
"""A PARL run's mean 1-minute load average up to which it counts as two runs alone."""


def pooled_sd(a: np.ndarray, b: np.ndarray) -> float:
    if a.size < 2 or b.size < 2:
        return math.nan
    va, vb = np.var(a, ddof=1), np.var(b, ddof=1)
    return float(math.sqrt(((a.size - 1) * va + (b.size - 1) * vb) / (a.size + b.size - 2)))


def crosscheck_table(
    by_side: dict[str, list[RunLog]], pair: tuple[str, str] = MAIN, vals: dict | None = None
) -> pd.DataFrame:
    """Per measure and curve: both sides of ``pair`` (columns ``<side>_n``, ``_mean``, ...)
    and the difference ``pair[0] - pair[1]`` with its interval, margin and verdict;
    ``vals``: each side's ``_values`` where the caller has them."""
    a, b = pair
    vals = vals or {side: _values(by_side[side]) for side in pair}
    diff_key = "diff" if pair == MAIN else f"diff:{a}-{b}"  # MAIN keeps its first streams
    rows = []
    for measure in MEASURES:
        for curve in CURVES:
            key = (curve, measure)
            x = {s: vals[s].get(key, np.array([])) for s in pair}
            row = {"measure": measure, "curve": curve}
            for s in sorted(pair, key=COLUMNS.index):
                rng = stats.rng_for(0, "parl_crosscheck", measure, curve, s)
                summ = stats.summarize(x[s], rng)
                row.update({f"{s}_{k}": summ[k] for k in ("n", "mean", "mean_lo", "mean_hi")})
            diff = float(x[a].mean() - x[b].mean()) if min(map(len, x.values())) else math.nan
            rng = stats.rng_for(0, "parl_crosscheck", measure, curve, diff_key)
            lo, hi = stats.stratified_bootstrap_diff(x[a], x[b], rng=rng)
            m = pooled_sd(x[a], x[b])
            row.update({
                "diff": diff, "diff_lo": lo, "diff_hi": hi, "margin": m,
                "std_diff": diff / m if m else math.nan,
                "std_diff_lo": lo / m if m else math.nan,
                "std_diff_hi": hi / m if m else math.nan,
                "verdict": verdict(lo, hi, m, min(x[a].size, x[b].size)),
            })  # fmt: skip
            rows.append(row)
    return pd.DataFrame(rows)


def wall_times(by_side: dict[str, list[RunLog]]) -> pd.DataFrame:
    """One row per run: side, seed, wall time, and what it ran beside (PARL's manifests
    record the mean 1-minute load average while they trained)."""
    rows = []
    for side, runs in by_side.items():
        for run in runs:
            m = read_manifest(Path(run.folder))
            hw = m.get("hardware", {})
            rows.append({
                "side": side, "seed": int(run.seed), "wall_time_s": m.get("wall_time_s"),
                "load_avg_1min": hw.get("load_avg_1min"), "processor": hw.get("processor"),
                "started_utc": m.get("started_utc"), "command": m.get("command", ""),
            })  # fmt: skip
    return pd.DataFrame(rows).sort_values(["side", "seed"], ignore_index=True)


def _seeds(seeds: list[int]) -> str:
    """0 and 1 / 2-9 / 0, 3-5: three or more consecutive seeds as a range."""
    out: list[list[int]] = []
    for seed in sorted(seeds):
        if out and seed == out[-1][-1] + 1:
            out[-1].append(seed)
        else:
            out.append([seed])
    parts = [f"{g[0]}-{g[-1]}" if len(g) > 2 else ", ".join(map(str, g)) for g in out]
    return " and ".join(parts[0].split(", ")) if len(seeds) == 2 else ", ".join(parts)


WHOSE = {"ours": "our side's", "parl": "PARL's"}


def rule_timing(by_side: dict[str, list[RunLog]], commit: tuple[str, str] = RULE_COMMIT) -> str:
    """When ``RULES`` was committed against each side's runs, from their manifests' start
    and finish times (ISO UTC strings compare in time order)."""
    sha, at = commit
    parts = []
    for side in SIDES:
        runs = by_side.get(side, [])
        when = {"done": [], "running": [], "after": [], "unknown": []}
        for run in runs:
            m = read_manifest(Path(run.folder))
            start, end = m.get("started_utc"), m.get("finished_utc")
            key = ("unknown" if not start or not end else "after" if start > at
                   else "running" if end > at else "done")  # fmt: skip
            when[key].append(int(run.seed))
        for key, text in (("done", "after {} had finished"), ("running", "while {} trained"),
                          ("after", "before {} started"),
                          ("unknown", "{}: start or finish not recorded")):  # fmt: skip
            if when[key]:
                whose, seeds = WHOSE[side], when[key]
                runs_ = (f"{len(runs)} runs" if len(seeds) == len(runs) else
                         f"seed{'s' if len(seeds) > 1 else ''} {_seeds(seeds)}")  # fmt: skip
                parts.append(text.format(f"{whose} {runs_}"))
    stamp = at.replace("T", " ").removesuffix("Z")[:16]
    return f"committed in {sha} at {stamp} UTC, " + ", ".join(parts)


def spread(vals: dict[str, dict]) -> str:
    """The across-seed sd of each side's stable reward as a % of its mean, per curve, and
    what it means for a fixed 10% margin (a normal 95% interval's half-width); ``vals``: each
    side's ``_values``."""
    pct, n = {}, {}
    for side in SIDES:
        for curve in CURVES:
            x = vals[side].get((curve, "stable_reward"), np.array([]))
            n[side] = x.size
            sd = np.std(x, ddof=1) if x.size > 1 else math.nan
            pct[side, curve] = 100 * sd / abs(x.mean()) if x.size > 1 and x.mean() else math.nan
    values = [v for v in pct.values() if math.isfinite(v)]
    if not values:
        return "on simple_tag that spread is not known yet (fewer than 2 seeds a side)"
    each = ", ".join(
        f"{SHORT[s]} " + " / ".join(f"{pct[s, c]:.1f}" for c in CURVES) + "%" for s in SIDES
    )
    text = (
        f"on simple_tag that spread is {min(values):.1f}-{max(values):.1f}% of the mean "
        f"stable reward in these runs, {each} for {' / '.join(CURVES.values())}"
    )
    if min(n.values()) < 2:
        return text
    half = 1.96 * math.sqrt(1 / n["ours"] + 1 / n["parl"])
    lo, hi = half * min(values), half * max(values)
    verb = "could not be met" if lo > 10 else "could be met" if hi <= 10 else "could not always"
    seeds = f"{n['ours']} seeds a side" if n["ours"] == n["parl"] else (
        f"{n['ours']} and {n['parl']} seeds")  # fmt: skip
    return text + (
        f"; so a fixed 10% margin {verb} with {seeds}, where a 95% interval's half-width, "
        f"1.96 sd sqrt(1/n + 1/n), is alone {lo:.1f}-{hi:.1f}% of the mean"
    )


def machines(walls: pd.DataFrame, by_side: dict[str, list[RunLog]]) -> str:
    """Where each side was timed: the CPU model and CPU count its manifests record, and
    the days its runs started."""
    out = []
    for side in SIDES:
        runs = by_side.get(side, [])
        if not runs:
            continue
        hw = [read_manifest(Path(r.folder)).get("hardware", {}) for r in runs]
        cpu = sorted({str(h.get("processor", "CPU not recorded")) for h in hw})
        cpus = sorted({int(h["cpus"]) for h in hw if h.get("cpus")})
        starts = walls[walls["side"] == side]["started_utc"]
        days = sorted({t[:10] for t in starts if isinstance(t, str)})
        where = " or ".join(f"'{c}'" for c in cpu)
        if cpus:
            where += f", {' or '.join(map(str, cpus))} CPUs"
        if days:
            where += f", started {days[0]}" + (f" to {days[-1]}" if len(days) > 1 else "")
        out.append(f"{SHORT[side]} on {where}")
    return "; ".join(out)


def _f(x: float, digits: int = 2) -> str:
    if not math.isfinite(float(x)):
        return "NA"
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.{digits}f}"


def _ci(r: pd.Series, key: str) -> str:
    """``r[key]`` with its interval, ``[<key>_lo, <key>_hi]``."""
    return f"{_f(r[key])} [{_f(r[f'{key}_lo'])}, {_f(r[f'{key}_hi'])}]"


def comparison_markdown(df: pd.DataFrame, pair: tuple[str, str] = MAIN) -> str:
    """One comparison's table: each side's mean, the difference, margin and verdict."""
    a, b = pair
    cols = sorted(pair, key=COLUMNS.index)
    header = ["measure", "curve", *(LABEL[s] for s in cols), f"{SHORT[a]} - {SHORT[b]} [95% CI]"]
    header += ["margin (pooled sd)", "standardized [95% CI]", "verdict"]
    rows = []
    for _, r in df.iterrows():
        side = [f"{_ci(r, f'{s}_mean')} ({int(r[f'{s}_n'])} seeds)" for s in cols]
        rows.append([
            MEASURES[r["measure"]], CURVES[r["curve"]], *side,
            _ci(r, "diff"), _f(r["margin"]), _ci(r, "std_diff"), f"**{r['verdict']}**",
        ])  # fmt: skip
    return md_table(header, rows)


def verdict_sentence(df: pd.DataFrame, pair: tuple[str, str] = MAIN) -> str:
    """The comparison's verdict in a sentence: the rows under each verdict, which rows
    differ (if any) or are shown equivalent, and the range of the standardized differences."""
    a, b = pair
    by = {v: df[df["verdict"] == v] for v in ("equivalent", "differs", "inconclusive")}

    def name(r: pd.Series) -> str:
        return f"{MEASURES[r['measure']]} for {CURVES[r['curve']]}"

    text = (
        f"**Verdict, {SHORT[a]} - {SHORT[b]}** ({int(df[f'{a}_n'].min())} and "
        f"{int(df[f'{b}_n'].min())} seeds): {len(by['equivalent'])} of {len(df)} rows "
        f"equivalent, {len(by['differs'])} differ, {len(by['inconclusive'])} inconclusive. "
    )
    if len(by["differs"]):
        differ = [f"{name(r)}, {_ci(r, 'diff')}" for _, r in by["differs"].iterrows()]
        return text + "They differ in " + "; ".join(differ) + "."
    if len(by["equivalent"]) == len(df):
        return text + "Every difference lies within one pooled across-seed sd."
    equal = "; ".join(name(r) for _, r in by["equivalent"].iterrows())
    return text + (
        "No difference excludes 0: none was found. Equivalence (the interval within one "
        "pooled across-seed sd) is shown "
        + (f"for {equal} only" if equal else "for no row")
        + f"; the standardized differences run from {_f(df['std_diff'].min())} to "
        f"{_f(df['std_diff'].max())} sd."
    )


def _speed(walls: pd.DataFrame, side: str) -> str:
    w = walls[walls["side"] == side]["wall_time_s"].astype(float)
    return f"{LABEL[side]}: {len(w)} runs, mean {w.mean():.0f} s"


def control_markdown(control: dict[tuple[str, str], pd.DataFrame], walls: pd.DataFrame) -> str:
    """The control's section: PARL against ours in PARL's order, and that against ours."""
    lines = [
        "### Control: our MADDPG in PARL's update order",
        "",
        "The benchmark's MADDPG runs trained again with `maddpg.update_order=sequential` and "
        "nothing else changed (`reproduce parl-crosscheck control`, `control/runs/`): agents "
        "updated one after another in index order, as PARL's. PARL - this control is what "
        "the update order does not explain; this control - ours is what the order changes. "
        "The same rule.",
        "",
    ]
    for pair, df in control.items():
        lines += [
            f"**{SHORT[pair[0]]} - {SHORT[pair[1]]}**",
            "",
            comparison_markdown(df, pair),
            verdict_sentence(df, pair),
            "",
        ]
    lines += [f"Wall time per run: {_speed(walls, CONTROL)}; {_speed(walls, 'ours')}.", ""]
    return "\n".join(lines)


def table_markdown(
    df: pd.DataFrame,
    walls: pd.DataFrame,
    by_side: dict[str, list[RunLog]],
    control: dict[tuple[str, str], pd.DataFrame],
    vals: dict[str, dict],
) -> str:
    speed = "; ".join(_speed(walls, s) for s in SIDES if (walls["side"] == s).any())
    parl = walls[walls["side"] == "parl"]
    parl_w, parl_loads = parl["wall_time_s"].astype(float), parl["load_avg_1min"].astype(float)
    ours_w = walls[walls["side"] == "ours"]["wall_time_s"].astype(float)
    ratio = parl_w.mean() / ours_w.mean() if len(parl_w) and len(ours_w) else math.nan
    loads = parl_loads.dropna()
    quiet = parl_w[parl_loads <= QUIET_LOAD]
    quiet_text = (
        f" Over the PARL runs with a load average of at most {QUIET_LOAD} (the two runs "
        f"alone, give or take): {len(quiet)} runs, mean {quiet.mean():.0f} s, PARL / ours = "
        f"**{_f(quiet.mean() / ours_w.mean())}x**."
        if len(quiet) and len(ours_w)
        else ""
    )
    lines = [
        "# PARL's own MADDPG against our port, end to end (`simple_tag`)",
        "",
        "PARL 2.2.1's `parl.algorithms.MADDPG` (PaddlePaddle 2.6.2) with PARL's example agent "
        "(sequential updates, per-agent memories and indices) on our `paper_env` "
        "`simple_tag`, against our MADDPG (batched, simultaneous updates) on the same scene "
        "and settings (`results/benchmark/runs/simple_tag/maddpg/`), 25,000 episodes each.",
        "",
        RULES.format(timing=rule_timing(by_side), spread=spread(vals)),
        "",
        comparison_markdown(df),
        verdict_sentence(df),
        "",
        "**Wall time per run** (one thread each, two runs side by side on the 2-core "
        f"machine): {speed}; PARL / ours = **{_f(ratio)}x**"
        + (
            f". PARL's runs ran at a mean load average of {loads.mean():.1f} (2 is two runs "
            "alone on the 2 cores; more means other work shared them, so the ratio is then "
            "an upper bound)." + quiet_text
            if len(loads)
            else "."
        )
        + f" Both ratios are of this machine type, as the manifests record it ("
        f"{machines(walls, by_side)}), each side timed on its own days, not both in one "
        "run; another CPU gives "
        "another ratio (REPRODUCIBILITY.md, the PARL crosscheck, quotes one measured "
        "elsewhere).",
        "",
    ]
    if control:
        lines += ["", control_markdown(control, walls)]
    return "\n".join(lines) + "\n"


def figure(by_side: dict[str, list[RunLog]], out_dir: Path) -> list[Path]:
    """Each side's window curves (mean and 95% band across seeds), one panel per curve."""
    import seaborn as sns
    from matplotlib.figure import Figure

    drawn = (*SIDES, CONTROL)  # the colorblind palette's first two stay ours and PARL's
    colors = dict(zip(drawn, sns.color_palette("colorblind", len(drawn)), strict=True))
    fig = Figure(figsize=(12, 3.8), layout="constrained")
    axes = fig.subplots(1, len(CURVES))
    for ax, curve in zip(axes, CURVES, strict=True):
        for side in drawn:
            runs = by_side.get(side, [])
            if not runs:
                continue
            curves = np.stack([metrics.window_means(metrics.team_curves(r)[curve]) for r in runs])
            rng = stats.rng_for(0, "parl_crosscheck_fig", curve, side)
            mean, lo, hi = stats.curve_band(curves, rng)
            x = metrics.window_ends(mean.size)
            ax.plot(x, mean, color=colors[side], label=f"{LABEL[side]} ({len(runs)} seeds)")
            ax.fill_between(x, lo, hi, color=colors[side], alpha=0.25, lw=0)
        ax.set_title(f"simple_tag: {CURVES[curve]}")
        ax.set_xlabel("episode")
    axes[0].set_ylabel("return per episode (1,000-episode window mean)")
    axes[0].legend(fontsize=8)
    return save_figure(fig, out_dir, "fig_curves")


def write(results: Path) -> list[Path]:
    by_side = side_runs(results)
    if not by_side["parl"]:
        raise ValueError(f"no finished PARL run under {results}/parl_crosscheck/runs")
    vals = {side: _values(runs) for side, runs in by_side.items()}  # once for every table
    df, walls = crosscheck_table(by_side, vals=vals), wall_times(by_side)
    control = (
        {pair: crosscheck_table(by_side, pair, vals) for pair in CONTROL_PAIRS}
        if CONTROL in by_side
        else {}
    )
    out = settings.root(results)
    paths = [out / "table.csv", out / "wall_times.csv", out / "table.md"]
    atomic_write_bytes(paths[0], csv_bytes(df))
    atomic_write_bytes(paths[1], csv_bytes(walls))
    atomic_write_bytes(paths[2], table_markdown(df, walls, by_side, control, vals).encode())
    if control:
        paths.append(out / "table_control.csv")
        long = pd.concat(
            [d.assign(comparison=f"{a} - {b}") for (a, b), d in control.items()], ignore_index=True
        )
        atomic_write_bytes(paths[-1], csv_bytes(long[["comparison", *long.columns[:-1]]]))
    return paths + figure(by_side, out)
