"""The PARL run's folder in our run format (``reproduce/store/runfolder.py``): ``config.json``,
``returns.npz``, ``manifest.json``, and while it trains ``resume.npz`` (``checkpoint.py``),
each written atomically with the run store's torch-free helpers. The manifest's provenance
follows ``reproduce/run/train.py``'s (commit and dirty flag of the checkout without
``results/``, versions, hardware), without importing torch."""

from __future__ import annotations

import os
import platform
import sys
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ..store.atomic import atomic_write_json
from ..store.identity import CHECKOUT, code_identity, processor
from ..store.runfolder import save_returns, teams_of

RESUME = "resume.npz"
"""An unfinished run's state at its last checkpoint (``checkpoint.py``); removed when the
run finishes."""
LEGACY_RESUME = "resume.pkl"
"""The pickled checkpoint of drivers before ``resume.npz``: refused, never loaded."""


def utc_now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def versions() -> dict:
    import paddle
    import parl
    import pettingzoo

    return {
        "python": platform.python_version(),
        "paddle": paddle.__version__,
        "parl": parl.__version__,
        "numpy": np.__version__,
        "pettingzoo": pettingzoo.__version__,
    }


def _hardware() -> dict:
    threads = os.environ.get("OMP_NUM_THREADS")
    return {
        "machine": platform.machine(),
        "processor": processor(),
        "cpus": os.cpu_count(),
        "omp_threads": int(threads) if threads and threads.isdigit() else None,
        "device": "cpu",
    }


def command() -> str:
    """This process's command line, paths under the checkout written relative to it."""

    def rel(arg: str) -> str:
        if os.path.isabs(arg):
            r = os.path.relpath(arg, CHECKOUT)
            return arg if r.startswith("..") else r
        return arg

    exe = rel(sys.executable)
    argv = list(sys.argv)
    if argv and argv[0].endswith("driver.py"):  # python -m reproduce.parl_crosscheck.driver
        argv = ["-m", "reproduce.parl_crosscheck.driver"] + argv[1:]
    return " ".join([exe, *(rel(a) for a in argv)])


def start(folder: Path, cfg: dict) -> dict:
    """Write ``config.json`` of a run started from scratch (one without a resume file);
    returns the provenance of the start."""
    folder.mkdir(parents=True, exist_ok=True)
    for stale in ("returns.npz", "manifest.json", RESUME):
        (folder / stale).unlink(missing_ok=True)
    atomic_write_json(folder / "config.json", cfg)
    commit, dirty = code_identity()
    return {"utc": utc_now(), "commit": commit, "dirty": dirty}


def finish(folder: Path, cfg: dict, start_prov: dict, run: dict) -> None:
    """``returns.npz`` then ``manifest.json`` (written last: it marks the run finished),
    then ``resume.npz`` is removed. ``start_prov``: the provenance of the first sitting;
    ``run``: the driver's ``train`` output. Its ``wall_s`` sums the sittings, each up to its
    last checkpoint (work redone after a crash is not counted), as our torch manifests;
    ``resumes`` counts the sittings after the first; ``load_avg_1min``: the machine's mean
    1-minute load average while it trained (2 runs side by side on 2 cores read about 2;
    more means something else shared the cores)."""
    names = run["names"]
    save_returns(folder, np.asarray(run["returns"], np.float32), names, teams_of(names))
    commit, dirty = code_identity()
    atomic_write_json(
        folder / "manifest.json",
        {
            "status": "finished",
            "experiment": cfg["experiment"],
            "method": cfg["method"],
            "seed": cfg["seed"],
            "config_hash": cfg["config_hash"],
            "episodes": cfg["episodes"],
            "learn_rounds": run["learn_rounds"],
            "env_steps": run["env_steps"],
            "wall_time_s": round(run["wall_s"], 1),
            "command": command(),
            "commit": start_prov["commit"],
            "dirty": start_prov["dirty"],
            "versions": versions(),
            "hardware": {**_hardware(), "load_avg_1min": run["load_avg_1min"]},
            "finished_commit": commit,
            "finished_dirty": dirty,
            "started_utc": start_prov["utc"],
            "finished_utc": utc_now(),
            "resumes": run["resumes"],
        },
    )
    (Path(folder) / RESUME).unlink(missing_ok=True)
