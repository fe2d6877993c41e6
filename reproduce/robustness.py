"""Is the verdict a property of one reading? MPT-NCE under the readings the paper allows,
each against the same MADDPG runs, on the calibrated scenes (``results/calibration/
selection.json``: the scene readings the pre-registered calibration selected).

Readings (REPRODUCIBILITY.md, "The readings grid"):

- ``default``: D9 ``discounted``, D10 ``local``, D11 ``lookahead``, Table 3's numbers: the
  calibrated protocol's own runs (``results/calibrated/runs``), its first five seeds;
- ``own-masked``: D10 ``masked``, the paper's single θ^{Q'} for both Q' terms of Eq. 7;
- ``literal-terminal``: D9 ``literal`` (Eq. 7 as printed, no γ) with the 25-step limit
  treated as terminal (D15). Without D15 no step is terminal and the undiscounted target
  grows without bound (α + δ = 1). D15 is a setting MADDPG shares, so this reading has
  MADDPG runs of its own with D15;
- ``no-lookahead``: D11 ``none``, Eq. 9's φ-term without the look-ahead gradient;
- ``table3-strong``: α, δ, β, φ = 0.6, 0.4, 0.6, 0.4. The text fixes only that each pair
  "balances" the other (Table 3's pairs sum to 1) and that β keeps Q's "main guiding
  role" (β > φ); within those constraints this doubles both modules' weights (δ and φ
  from 0.2 to 0.4), the largest change the text still supports.

Runs of a reading other than ``default`` live in
``<results>/robustness/<reading>/runs/<experiment>/<method>/seed<k>/``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from .calibrated_report import ROWS
from .runlog import RunLog, atomic_write_bytes, is_finished, load_run, read_json
from .tables import _csv_bytes, _md_table, prediction_table, seed_metrics, table4, table5

SEEDS = (0, 1, 2, 3, 4)
EXPERIMENTS = ("prediction", "tracking")


@dataclass(frozen=True)
class Reading:
    name: str
    ids: str
    """The readings of REPRODUCIBILITY.md it selects."""
    mptnce: dict[str, Any] = field(default_factory=dict)
    """Overrides of ``MPTNCEConfig``."""
    maddpg: dict[str, Any] = field(default_factory=dict)
    """Overrides of ``MADDPGConfig`` both methods share (then MADDPG has runs of its own)."""


READINGS = (
    Reading("default", "D9 discounted, D10 local, D11 lookahead; Table 3"),
    Reading("own-masked", "D10 masked", {"own_q": "masked"}),
    Reading(
        "literal-terminal",
        "D9 literal + D15 terminal at step 25",
        {"target_form": "literal"},
        {"truncation_as_done": True},
    ),  # fmt: skip
    Reading("no-lookahead", "D11 none", {"policy_lookahead": "none"}),
    Reading(
        "table3-strong",
        "Table 3 variant: α, δ, β, φ = 0.6, 0.4, 0.6, 0.4",
        {"alpha": 0.6, "delta": 0.4, "beta": 0.6, "phi": 0.4},
    ),  # fmt: skip
)
NAMES = tuple(r.name for r in READINGS)
BY_NAME = {r.name: r for r in READINGS}


def root(results: Path) -> Path:
    return Path(results) / "robustness"


def _config(
    results: Path, reading: Reading, experiment: str, method: str, seed: int, is_quick: bool
):
    """A run's config and root; MADDPG without shared overrides is the calibrated
    protocol's run (the same config, so the same folder and hash). ``is_quick``: the
    ``--quick`` shrink of it (a pipeline check)."""
    from .calibration import calibrated_root
    from .calibration_table import read_selection
    from .config import ExperimentConfig, quick

    chosen = read_selection(results)
    if experiment not in chosen or chosen[experiment].get("provisional", True):
        raise ValueError(
            f"no final calibrated reading for {experiment} in selection.json "
            "(reproduce calibrate table, after every calibration run has finished)"
        )
    cfg = ExperimentConfig(experiment=experiment, method=method, seed=seed,
                           env=dict(chosen[experiment]["env"]))  # fmt: skip
    over: dict[str, Any] = {}
    if reading.maddpg:
        over["maddpg"] = dict(reading.maddpg)
    if method == "mptnce" and reading.mptnce:
        over["mptnce"] = dict(reading.mptnce)
    cfg = quick(cfg) if is_quick else cfg
    if reading.name == "default" or (method == "maddpg" and not reading.maddpg):
        return cfg, calibrated_root(results)
    return cfg.with_overrides(over), root(results) / reading.name


def plan(
    results: Path,
    readings: Sequence[str] = NAMES,
    seeds: Sequence[int] = SEEDS,
    is_quick: bool = False,
) -> list[tuple]:
    """``(config, root)`` of every run the readings need and do not share, seed-major
    (each reading gets a seed of both experiments before any gets two). The ``default``
    reading and the shared MADDPG runs are the calibrated protocol's."""
    out, seen = [], set()
    for s in seeds:
        for name in readings:
            reading = BY_NAME[name]
            for e in EXPERIMENTS:
                for m in ("maddpg", "mptnce"):
                    cfg, where = _config(results, reading, e, m, s, is_quick)
                    key = (cfg.hash(), str(where))
                    if key not in seen:
                        seen.add(key)
                        out.append((cfg, where))
    return out


def reading_runs(
    results: Path, reading: Reading, seeds: Sequence[int] = SEEDS, is_quick: bool = False
) -> list[RunLog]:
    """The finished runs a reading's verdicts rest on: its MPT-NCE runs and its MADDPG
    baseline, ``seeds`` only (so every column rests on the same seeds)."""
    from .train import run_folder

    out = []
    for e in EXPERIMENTS:
        for m in ("maddpg", "mptnce"):
            for s in seeds:
                cfg, where = _config(results, reading, e, m, s, is_quick)
                folder = run_folder(where, cfg)
                if (
                    is_finished(folder)
                    and read_json(folder / "config.json").get("config_hash") == cfg.hash()
                ):
                    out.append(load_run(folder))
    return out


def robustness_table(
    results: Path,
    readings: Sequence[str] = NAMES,
    seeds: Sequence[int] = SEEDS,
    is_quick: bool = False,
) -> pd.DataFrame:
    """Long form: one row per (claim, reading) with the verdict, the % and its interval
    (the prediction rate's row: the pooled rate and its interval), and the seeds."""
    rows = []
    for name in readings:
        reading = BY_NAME[name]
        runs = reading_runs(results, reading, seeds, is_quick)
        sm = seed_metrics(runs)
        frames = {"table4": table4(sm), "table5": table5(sm)}
        pr = prediction_table(runs)
        sel = pr[(pr["method"] == "mptnce") & (pr["definition"] == "random_detector_in_box")]
        sel = sel[sel["seeds"] > 0]
        rate = sel.iloc[0] if len(sel) else None
        n = {(e, m): sum(r.experiment == e and r.method == m for r in runs)
             for e in EXPERIMENTS for m in ("maddpg", "mptnce")}  # fmt: skip
        rows.append({
            "claim": "prediction rate > 90% (D24 default)", "reading": name,
            "verdict": "missing" if rate is None else rate["verdict_over_90"],
            "value": float("nan") if rate is None else rate["pooled_rate"],
            "lo": float("nan") if rate is None else rate["interval_lo"],
            "hi": float("nan") if rate is None else rate["interval_hi"],
            "mptnce_seeds": n[("prediction", "mptnce")],
            "maddpg_seeds": n[("prediction", "maddpg")],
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
                })  # fmt: skip
    return pd.DataFrame(rows)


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
    claims = list(dict.fromkeys(df["claim"]))
    rows = []
    for claim in claims:
        cells = [claim]
        for name in readings:
            sel = df[(df["claim"] == claim) & (df["reading"] == name)]
            cells.append(_cell(sel.iloc[0], claim.startswith("prediction rate")) if len(sel)
                         else "**missing**")  # fmt: skip
        rows.append(cells)
    counts = []
    for name in readings:
        sel = df[df["reading"] == name]
        counts.append(f"{name}: MPT-NCE {int(sel['mptnce_seeds'].min())}-"
                     f"{int(sel['mptnce_seeds'].max())}, MADDPG {int(sel['maddpg_seeds'].min())}-"
                     f"{int(sel['maddpg_seeds'].max())} seeds")  # fmt: skip
    lines = [
        "# Robustness: every claim's verdict under each reading of MPT-NCE",
        "",
        *(
            ["> **SMOKE RUN (`--quick`): a check of the pipeline, not a result.**", ""]
            if is_quick
            else []
        ),  # fmt: skip
        "Calibrated scenes (results/calibration/selection.json); seeds "
        f"{', '.join(map(str, seeds))} of each method; the verdict rules of tables/table4.md. "
        "Cells: verdict: MPT-NCE vs MADDPG % [95% CI] (prediction rate: pooled rate "
        "[interval]).",
        "",
        *[f"- `{r.name}`: {r.ids}" for r in READINGS if r.name in readings],
        "",
        "Finished runs per column: " + "; ".join(counts) + ".",
        "",
        _md_table(header, rows),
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
    out = root(results)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "table.csv", out / "table.md"]
    atomic_write_bytes(paths[0], _csv_bytes(df))
    atomic_write_bytes(paths[1], table_markdown(df, readings, seeds, is_quick).encode())
    return paths
