"""``reproduce compare-rerun OTHER``: a reviewer's rerun folder against the committed runs
of the same configs, per Table 4 / 5 row and for the prediction rate, with a rule-based
verdict at the top (REPRODUCIBILITY.md, "Rerunning on your own machine").

A rerun on another CPU type is not a copy of the committed run (its last bits part from
the first episode, and training amplifies them), but a new draw from the same
distribution over seeds. So each rerun value is judged against the committed runs of its
group (the same experiment, method and reading: the folder that holds the seeds): the
rerun mean of n seeds is **consistent** when it lies inside the 95% interval of the mean
of n seeds drawn from the committed ones, else it **differs**. Config hashes decide what
is compared with what: a rerun whose hash no committed run has is refused by name.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import binom

from ..run.runlog import RunLog, is_finished, load_run, read_json
from . import metrics, stats
from .tables import _md_table

N_BOOT = stats.N_BOOT
FALSE_ALARM = 0.05
"""Each row's chance of 'differs' when the rerun is a draw from the committed runs."""
RULES = (
    "Verdict rules. Per row, the rerun mean over its n seeds is compared with the committed "
    "runs of its group (same experiment, method and reading): 'consistent' if it lies "
    "inside the 95% interval of the mean of n seeds resampled from the committed seeds "
    f"({N_BOOT} seeded resamples), else 'differs'. Overall: 'consistent' if no more rows "
    "differ than chance allows (the 95% quantile of a binomial over the rows with p = "
    f"{FALSE_ALARM}), else 'differs'. A stable time that never settled counts as the "
    "episode budget, as in Table 5."
)


def _runs_by_hash(root: Path, skip: Path | None = None) -> dict[str, Path]:
    """Finished runs under ``root`` by config hash, leaving out those under ``skip``."""
    out = {}
    skip = Path(skip).resolve() if skip is not None else None
    for m in sorted(Path(root).rglob("manifest.json")):
        folder = m.parent
        if not (folder / "config.json").exists() or not is_finished(folder):
            continue
        if skip is not None and folder.resolve().is_relative_to(skip):
            continue
        h = read_json(folder / "config.json").get("config_hash")
        if h:
            out.setdefault(h, folder)
    return out


def pair(rerun_root: Path, committed_root: Path) -> list[tuple[Path, Path]]:
    """(rerun folder, committed folder) for every finished rerun, matched by config hash;
    ``ValueError`` naming every rerun without a committed twin. A rerun folder inside the
    committed one (``results/reruns/...``) is left out of the committed side, so no rerun
    is its own twin."""
    reruns = _runs_by_hash(rerun_root)
    committed = _runs_by_hash(committed_root, skip=rerun_root)
    if not reruns:
        raise ValueError(f"no finished run under {rerun_root} (nothing to compare)")
    lonely = [f"{p} (config_hash {h})" for h, p in reruns.items() if h not in committed]
    if lonely:
        raise ValueError(
            f"no committed run under {committed_root} has the config of: " + "; ".join(lonely)
        )
    return [(p, committed[h]) for h, p in reruns.items()]


def run_values(run: RunLog) -> dict[str, float]:
    """Every compared quantity of one run: ``table4 <curve>`` (D23), ``table5 <curve>``
    (D22, the budget if never stable) and, with an evaluation, ``prediction rate`` (D24
    default definition, the largest scene count)."""
    out = {}
    for curve, m in metrics.run_metrics(run).items():
        out[f"table4 {curve}"] = m["stable_reward"]
        out[f"table5 {curve}"] = float(m["stable_time"] or m["episodes"])
    rates = [
        r for r in metrics.prediction_rate(run.evaluation)
        if r["definition"] == metrics.SUCCESS_DEFINITIONS[0]
    ]  # fmt: skip
    if run.experiment == "prediction" and rates:
        out["prediction rate"] = rates[0]["rate"]
    return out


def compare(
    rerun_root: Path, committed_root: Path, pairs: list[tuple[Path, Path]] | None = None
) -> pd.DataFrame:
    """One row per (group, quantity); ``pairs``: those of ``pair`` where already found."""
    pairs = pair(rerun_root, committed_root) if pairs is None else pairs
    groups: dict[Path, list[tuple[Path, Path]]] = {}
    for rerun, committed in pairs:
        groups.setdefault(committed.parent, []).append((rerun, committed))
    rows = []
    for group, members in sorted(groups.items()):
        seeds_all = sorted(
            p.parent for p in group.glob("seed*/manifest.json") if is_finished(p.parent)
        )
        ref = [run_values(load_run(f)) for f in seeds_all]
        mine = [run_values(load_run(r)) for r, _ in members]
        same = [run_values(load_run(c)) for _, c in members]
        label = str(group.relative_to(committed_root))
        for q in mine[0]:
            x = np.array([v[q] for v in mine])
            c = np.array([v[q] for v in ref if q in v])
            rng = stats.rng_for(0, "rerun", label, q)
            draws = c[rng.integers(0, c.size, (N_BOOT, x.size))].mean(axis=1)
            lo, hi = np.percentile(draws, [2.5, 97.5])
            rows.append({
                "group": label, "quantity": q, "seeds": x.size,
                "rerun_seeds": ",".join(str(load_run(r).seed) for r, _ in members),
                "rerun_mean": float(x.mean()),
                "committed_same_seeds_mean": float(np.mean([v[q] for v in same])),
                "committed_mean": float(c.mean()), "committed_seeds": int(c.size),
                "interval_lo": float(lo), "interval_hi": float(hi),
                "verdict": "consistent" if lo <= x.mean() <= hi else "differs",
            })  # fmt: skip
    return pd.DataFrame(rows)


def overall(df: pd.DataFrame) -> tuple[str, int, int]:
    """The verdict over all rows, the rows that differ, and how many chance allows."""
    allowed = int(binom.ppf(0.95, len(df), FALSE_ALARM))
    n = int((df["verdict"] == "differs").sum())
    return ("consistent" if n <= allowed else "differs"), n, allowed


def _g(x: float) -> str:
    return "NA" if not math.isfinite(x) else (f"{x:,.0f}" if abs(x) >= 1000 else f"{x:.3f}")


def machines(pairs: Sequence[tuple[Path, Path]]) -> list[str]:
    """One line per side of ``pair``'s pairs: the CPU models and torch CPU capabilities its
    runs record."""
    out = []
    for side, folders in (("rerun", [r for r, _ in pairs]), ("committed", [c for _, c in pairs])):
        hws = [read_json(Path(f) / "manifest.json").get("hardware", {}) for f in folders]
        cpus = sorted({str(h.get("processor") or "?") for h in hws})
        caps = sorted(
            {str(h.get("cpu_capability") or "not recorded (older manifest)") for h in hws}
        )
        out.append(f"- {side}: {'; '.join(cpus)}; torch CPU capability {', '.join(caps)}")
    return out


TITLE = "# Rerun against the committed runs: "
FOLDER = " Rerun folder: "


def headline(text: str) -> str:
    """The verdict and the count of differing rows, from a ``markdown`` output (what
    ``results/README.md`` lists per rerun folder)."""
    lines = text.splitlines()
    if not lines or not lines[0].startswith(TITLE):
        raise ValueError("not a compare-rerun output: its first line is not the verdict")
    counts = next((t for t in lines[1:] if t.strip()), "").split(FOLDER)[0]
    return f"{lines[0][len(TITLE) :]}; {counts}"


def markdown(df: pd.DataFrame, rerun_root: Path, machines: Sequence[str] = ()) -> str:
    verdict, n, allowed = overall(df)
    head = [
        f"{TITLE}**{verdict}**",
        "",
        f"{n} of {len(df)} rows differ (chance allows up to {allowed}).{FOLDER}`{rerun_root}`.",
        *(["", *machines] if machines else []),
        "",
        RULES,
        "",
        "",
    ]
    header = ["group", "quantity", "rerun seeds", "rerun mean", "committed, same seeds"]
    header += ["committed, all seeds", "95% interval of an n-seed mean", "verdict"]
    rows = [
        [r["group"], r["quantity"], r["rerun_seeds"], _g(r["rerun_mean"]),
         _g(r["committed_same_seeds_mean"]),
         f"{_g(r['committed_mean'])} ({r['committed_seeds']} seeds)",
         f"[{_g(r['interval_lo'])}, {_g(r['interval_hi'])}]", f"**{r['verdict']}**"]
        for _, r in df.iterrows()
    ]  # fmt: skip
    return "\n".join(head) + _md_table(header, rows)
