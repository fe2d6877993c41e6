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
        rows.append(
            {
                "experiment": run.experiment,
                "method": run.method,
                "seed": run.seed,
                "episodes": m.get("episodes"),
                "learn_rounds": m.get("learn_rounds"),
                "wall_time_s": m.get("wall_time_s"),
                "commit": str(m.get("commit", ""))[:12],
                "dirty": bool(m.get("dirty")),
                "finished_commit": str(m.get("finished_commit", ""))[:12],
                "finished_dirty": bool(m.get("finished_dirty")),
                "started_utc": m.get("started_utc"),
                "finished_utc": m.get("finished_utc"),
                "resumes": m.get("resumes"),
                "processor": hw.get("processor"),
                # the torch kernels of its sittings (older manifests: not recorded); a run
                # resumed on another kind is flagged here and still counted in the tables
                "cpu_capability": hw.get("cpu_capability"),
                "cpu_capability_changed": bool(m.get("cpu_capability_changed", False)),
                "torch_threads": hw.get("torch_threads"),
                "cpus": hw.get("cpus"),
                "device": hw.get("device"),
                "command": m.get("command", ""),
            }
        )
    df = pd.DataFrame(rows, columns=COLUMNS)
    return df.sort_values(["experiment", "method", "seed"], ignore_index=True)


def wall_time_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per experiment and method: runs, and the mean, min, max and sum of wall times (s)."""
    g = df.groupby(["experiment", "method"])["wall_time_s"]
    out = g.agg(runs="count", mean_s="mean", min_s="min", max_s="max", total_s="sum")
    return out.reset_index()
