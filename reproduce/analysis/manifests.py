"""``runs.csv``: one row per finished run from its manifest (the code, command, machine and
wall time behind every number), and the protocol's wall-time totals for REPRODUCIBILITY.md."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from ..store.runfolder import RunLog, read_manifest

COLUMNS = [
    "experiment",
    "method",
    "seed",
    "episodes",
    "learn_rounds",
    "wall_time_s",
    "commit",
    "dirty",
    "finished_commit",
    "finished_dirty",
    "started_utc",
    "finished_utc",
    "resumes",
    "processor",
    "cpu_capability",
    "cpu_capability_changed",
    "torch_threads",
    "cpus",
    "device",
    "command",
]


def run_table(runs: Sequence[RunLog]) -> pd.DataFrame:
    """The manifests of ``runs`` (those with a folder), sorted by experiment, method, seed."""
    rows = []
    for run in runs:
        if run.folder is None or not (Path(run.folder) / "manifest.json").exists():
            continue
        m = read_manifest(Path(run.folder))
        hw = m.get("hardware", {})
        row = {"experiment": run.experiment, "method": run.method, "seed": run.seed}
        row |= {k: m.get(k) for k in ("episodes", "learn_rounds", "wall_time_s")}
        row |= {k: m.get(k) for k in ("started_utc", "finished_utc", "resumes")}
        row |= {k: str(m.get(k, ""))[:12] for k in ("commit", "finished_commit")}
        # cpu_capability: the torch kernels of its sittings (older manifests: not recorded);
        # a run resumed on another kind is flagged (_changed) and still counted in the tables
        row |= {k: bool(m.get(k)) for k in ("dirty", "finished_dirty", "cpu_capability_changed")}
        row |= {k: hw.get(k) for k in ("processor", "cpu_capability", "torch_threads", "cpus")}
        row |= {"device": hw.get("device"), "command": m.get("command", "")}
        rows.append(row)
    df = pd.DataFrame(rows, columns=COLUMNS)
    return df.sort_values(["experiment", "method", "seed"], ignore_index=True)


def wall_time_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per experiment and method: runs, and the mean, min, max and sum of wall times (s)."""
    g = df.groupby(["experiment", "method"])["wall_time_s"]
    out = g.agg(runs="count", mean_s="mean", min_s="min", max_s="max", total_s="sum")
    return out.reset_index()
