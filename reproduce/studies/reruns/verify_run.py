"""``reproduce verify-run RUN``: retrain the first episodes of a committed run on this
machine and say whether they come out byte-identical (REPRODUCIBILITY.md, "Rerunning on
your own machine").

A run is deterministic on one kind of CPU kernels; another CPU type can pick other MKL
kernels for the actors' products and the softmax's exponentials, and its runs part from
the committed ones in the last bits from the first episode on (measured by
``tests/benchmarks/cpu_bits.py``). This command tells which case a machine is in.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ...run.config import ExperimentConfig
from ...store.runfolder import is_finished, load_run, read_config, read_manifest

IDENTICAL, DIFFERS = 0, 1
"""Exit codes: byte-identical, or the returns differ (2: bad input, as every verb)."""
AFTER_FIRST_LEARN = 250
"""Episodes retrained past the first learn round by default, so learning is checked too."""


def default_episodes(cfg: ExperimentConfig) -> int:
    """The first learn round's episode plus ``AFTER_FIRST_LEARN``, at most the run's own."""
    per_episode = cfg.scene_config().max_cycles * cfg.n_worlds
    first = math.ceil((cfg.maddpg.learn_start + cfg.maddpg.learn_every) / per_episode)
    return min(cfg.episodes, first * cfg.n_worlds + AFTER_FIRST_LEARN)


def load_config(folder: Path) -> ExperimentConfig:
    """The run's config, checked against the hash it was trained under."""
    folder = Path(folder)
    if not (folder / "config.json").exists():
        raise ValueError(f"{folder} is not a run folder (no config.json)")
    if not is_finished(folder):
        raise ValueError(f"{folder} holds no finished run (manifest.json missing or unfinished)")
    stored = read_config(folder)
    want = stored.pop("config_hash", None)
    cfg = ExperimentConfig.from_dict(stored)
    if want is not None and cfg.hash() != want:
        raise ValueError(f"{folder}/config.json hashes to {cfg.hash()}, not its {want}")
    return cfg


def compare_returns(committed: np.ndarray, rerun: np.ndarray) -> dict[str, Any]:
    """``identical`` (bit for bit) or the first differing episode, the largest |difference|
    and how many episodes are identical, over the rerun's episodes."""
    n = rerun.shape[0]
    a = np.asarray(committed[:n], dtype=np.float32)
    b = np.asarray(rerun, dtype=np.float32)
    if a.shape != b.shape:
        raise ValueError(f"committed returns {a.shape} and rerun {b.shape} disagree in shape")
    same = (a.view(np.uint32) == b.view(np.uint32)).all(axis=1)
    out: dict[str, Any] = {"episodes": int(n), "identical": bool(same.all())}
    if not out["identical"]:
        diff = np.abs(a.astype(np.float64) - b.astype(np.float64))
        k = int(np.flatnonzero(~same)[0])
        out.update(
            first_difference=k,
            first_difference_max=float(diff[k].max()),
            max_abs_diff=float(diff.max()),
            identical_episodes=int(same.sum()),
            final_100_mean_diff=float(b[-100:].sum(1).mean() - a[-100:].sum(1).mean()),
        )
    return out


def _machine(record: dict) -> dict[str, Any]:
    """The hardware and versions a manifest (or this machine's provenance) records."""
    return {k: record.get(k, {}) for k in ("hardware", "versions")}


def verify(folder: Path, episodes: int | None = None, scratch: Path | None = None) -> dict:
    """Retrain ``folder``'s run for ``episodes`` (default ``default_episodes``) into
    ``scratch`` (a temporary folder by default) and compare its returns with the committed
    ones; returns the comparison and both machines' hardware and versions."""
    from agents import kernels

    from ...run.train import provenance, train

    folder = Path(folder)
    cfg = load_config(folder)
    committed = np.asarray(load_run(folder).returns)
    n = default_episodes(cfg) if episodes is None else int(episodes)
    if not 1 <= n <= committed.shape[0]:
        raise ValueError(f"--episodes must be in [1, {committed.shape[0]}] for {folder}, got {n}")
    short = dataclasses.replace(cfg, episodes=n)
    # the kernels its first sitting trained with (runs before them: exact)
    mode = (read_manifest(folder).get("kernels") or ["exact"])[0]
    with tempfile.TemporaryDirectory(prefix="verify-run-") as tmp:
        results = Path(scratch) if scratch is not None else Path(tmp)
        # progress lines to stderr: stdout is the verdict
        with contextlib.redirect_stdout(sys.stderr), kernels.using(mode):
            out_folder = train(short, results, progress=False)
        rerun = np.asarray(load_run(out_folder).returns)
    return {
        "run": str(folder),
        "rerun_folder": None if scratch is None else str(out_folder),
        **compare_returns(committed, rerun),
        "committed": _machine(read_manifest(folder)),
        "here": _machine(provenance()),
    }


def against(folder: Path, rerun: Path) -> dict:
    """Compare a rerun that already exists (``rerun``, a finished run folder of the same
    config) with ``folder``'s committed run, over all its episodes; no training."""
    folder, rerun = Path(folder), Path(rerun)
    cfg, other = load_config(folder), load_config(rerun)
    if cfg.hash() != other.hash():
        raise ValueError(f"--against {rerun} holds another config ({other.hash()}) than "
                         f"{folder} ({cfg.hash()})")  # fmt: skip
    committed, again = np.asarray(load_run(folder).returns), np.asarray(load_run(rerun).returns)
    return {"run": str(folder), "rerun_folder": str(rerun), **compare_returns(committed, again),
            "committed": _machine(read_manifest(folder)), "here": _machine(read_manifest(rerun)),
            "here_is": "rerun"}  # fmt: skip


def report(result: dict) -> str:
    """The outcome in a line, then both machines."""
    if result["identical"]:
        head = f"byte-identical: the first {result['episodes']:,} episodes of {result['run']}"
    else:
        head = (
            f"first difference at episode {result['first_difference']:,} "
            f"(max |Δ| there {result['first_difference_max']:.3g}); over the first "
            f"{result['episodes']:,} episodes max |Δ| {result['max_abs_diff']:.3g}, "
            f"{result['identical_episodes']:,} identical; the last 100 episodes' mean return "
            f"differs by {result['final_100_mean_diff']:+.3g}"
        )
    lines = [head]
    for side in ("committed", "here"):  # "here": this machine, or the rerun's manifest
        hw, v = result[side].get("hardware", {}), result[side].get("versions", {})
        label = result.get("here_is", side) if side == "here" else side
        lines.append(
            f"- {label}: {hw.get('processor') or '?'}, torch CPU capability "
            f"{hw.get('cpu_capability') or 'not recorded (older manifest)'}, "
            f"torch {v.get('torch', '?')}, "
            f"numpy {v.get('numpy', '?')}, python {v.get('python', '?')}"
        )
    return "\n".join(lines)
